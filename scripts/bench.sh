#!/usr/bin/env bash
# Benchmarks, release build (divan; medians are the figures to quote).
#   scripts/bench.sh            all benchmarks
#   scripts/bench.sh simulate   one simulation per bundled config, summary only
#   scripts/bench.sh read       reading a 1-million-row CSV
#   scripts/bench.sh read-rounds [N] [BENCH]
#                               the old reader and BENCH (default read_csv_1m_rows; a
#                               scan_* bench is compared with old_scan_csv_1m_rows)
#                               alternately, one process each, N rounds (default 5): each
#                               round's median, then the median of those and the ratio
#   scripts/bench.sh calcium-rounds [N]
#                               the calcium activation model (MODEL.md §11) against the
#                               twitch gate on one protocol (benches/simulate.rs's
#                               simulate_calcium): twitch, calcium, calcium with buffer
#                               and depletion, and calcium with the twitch's time
#                               constants (calcium_matched) alternately, one process each, N rounds
#                               (default 5); the median of each round's medians and their
#                               ratios to twitch (the contract: calcium at most 1.3×)
#   scripts/bench.sh ab COMMIT [ROUNDS] [fit]
#                               COMMIT (any name git knows) against the work tree, on the
#                               same inputs, alternately (the order swaps every round),
#                               ROUNDS rounds (default 5; fewer than 5 are refused, exit 2,
#                               or than 3 with `fit`): for each item the median of each
#                               build, and the ratio work tree / COMMIT. COMMIT's release
#                               `hillfit` and `simulate` bench are built in a git worktree
#                               ${TMPDIR:-/tmp}/hillfit-ab-FULLHASH/src with its own target
#                               dir beside it, both kept for the next run. Items: whole runs
#                               of `hillfit sweep --threads 1 --quiet` (summaries and plots,
#                               each into a fresh folder removed afterwards) over
#                               configs/sweep_bench_3600.toml and configs/sweep_dogfish.toml,
#                               user+sys CPU time first (the machine is shared), wall
#                               beside; then every divan bench of benches/simulate.rs that
#                               both builds have (median per process, µs), a † marking a
#                               bench whose function, or one it calls in that file, differs
#                               between the builds (its ratio then mixes a workload change
#                               in); then the work tree's simulate_extension and
#                               simulate_calcium medians as ratios to
#                               simulate_extension::plain of the same rounds.
#                               With `fit`, instead whole fits (default threads):
#                               configs/fit_workloopR.toml and configs/fit_dogfish.toml as
#                               at COMMIT (from its worktree, with its data), and the
#                               clean, noisy and p0 fits of scripts/recovery-8.sh (trials
#                               synthesised once by the work tree's build); CPU, wall and
#                               each fit.json's final cost (sum of groups[].cost) per build.
#                               QUICK does not apply. Needs python3 and, for the first run
#                               of a COMMIT, crates.io (or a filled cargo cache).
#   QUICK=1 scripts/bench.sh ...  the same benchmarks built with the test profile (the
#                               one `cargo test` builds) and sampled twice each: checks
#                               the script, not the speed
set -euo pipefail
cd "$(dirname "$0")/.."
# `bench PACKAGE BENCH [DIVAN_ARGS]`: cargo bench; in quick mode with the test profile
# and the whole workspace's features (so that what `cargo test --workspace` built is
# reused), two samples of one iteration per benchmark.
bench() {
  local pkg=$1 name=$2
  shift 2
  if [ "${QUICK:-0}" = 1 ]; then
    cargo bench -q --profile test --workspace --bench "$name" -- "$@" --sample-count 2 --sample-size 1
  else
    cargo bench -p "$pkg" --bench "$name" -- "$@"
  fi
}
# `ab COMMIT [ROUNDS] [fit]`: see the header. Builds, then runs the items alternately;
# every measurement is printed as it is taken ("round R BUILD ITEM ..."), then the table.
ab() {
  local commit=${1:-} rounds=${2:-5} set=${3:-run}
  if [ -z "$commit" ] || [ $# -gt 3 ]; then
    echo "usage: scripts/bench.sh ab COMMIT [ROUNDS] [fit]" >&2
    exit 2
  fi
  case "$set" in run | fit) ;; *)
    echo "error: ab: unknown item set '$set' (give none for sweeps and benches, or fit)" >&2
    exit 2
    ;;
  esac
  local min=5
  [ "$set" = fit ] && min=3
  if ! [[ $rounds =~ ^[0-9]+$ ]] || [ "$rounds" -lt "$min" ]; then
    echo "error: ab: ROUNDS = '$rounds': at least $min alternating rounds (medians of fewer are noise here)" >&2
    exit 2
  fi
  local full
  if ! full=$(git rev-parse --verify --quiet "$commit^{commit}"); then
    echo "error: ab: '$commit' is not a commit of this repository (git rev-parse knows no such name; fetch it first?)" >&2
    exit 2
  fi
  local short=${full:0:7}
  local root=${TMPDIR:-/tmp}/hillfit-ab-$full
  local src=$root/src old_target=$root/target
  if [ ! -e "$src/Cargo.toml" ]; then
    mkdir -p "$root"
    # -f: the folder may be registered from an earlier run whose /tmp was cleaned.
    git worktree add -q -f --detach "$src" "$full"
  fi
  local new_target
  new_target=$(realpath -m "${CARGO_TARGET_DIR:-target}")
  # The path of the `simulate` bench executable cargo builds (in the current folder).
  bench_exe() {
    cargo bench -q -p hillfit-model --bench simulate --no-run --message-format=json |
      sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1
  }
  echo "building $short: release hillfit and the simulate bench in $src (target $old_target)" >&2
  local old_bin=$old_target/release/hillfit new_bin=$new_target/release/hillfit old_exe new_exe
  (cd "$src" && CARGO_TARGET_DIR=$old_target cargo build --release -q -p hillfit-cli --bin hillfit)
  old_exe=$(cd "$src" && CARGO_TARGET_DIR=$old_target bench_exe)
  echo "building the work tree: release hillfit and the simulate bench (target $new_target)" >&2
  CARGO_TARGET_DIR=$new_target cargo build --release -q -p hillfit-cli --bin hillfit
  new_exe=$(CARGO_TARGET_DIR=$new_target bench_exe)
  if [ -z "$old_exe" ] || [ -z "$new_exe" ]; then
    echo "error: ab: cargo named no simulate bench executable ($short: '$old_exe', work tree: '$new_exe')" >&2
    exit 1
  fi
  local work
  work=$(mktemp -d "${TMPDIR:-/tmp}/hillfit-ab-run.XXXXXX")
  # shellcheck disable=SC2064 # expand now: $work is local
  trap "rm -rf '$work'" EXIT
  local log=$work/log
  : > "$log"
  echo "A/B: $short (${full}) against the work tree ($(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ', with uncommitted changes')), $rounds rounds, $(nproc) cores, $(date -u '+%F %H:%M UTC')"
  # `timed ROUND BUILD ITEM CMD...`: runs CMD (its output to files under $work), logs
  # "round ROUND BUILD ITEM cpu S wall S" with cpu = user + sys.
  timed() {
    local r=$1 b=$2 item=$3
    shift 3
    local TIMEFORMAT='%R %U %S' wall user sys
    if ! { time "$@" > "$work/stdout" 2> "$work/stderr"; } 2> "$work/time"; then
      echo "error: ab: $b: $* failed:" >&2
      cat "$work/stderr" >&2
      exit 1
    fi
    read -r wall user sys < "$work/time"
    printf 'round %d %s %s cpu %.3f wall %.3f\n' "$r" "$b" "$item" \
      "$(awk -v u="$user" -v s="$sys" 'BEGIN { print u + s }')" "$wall" | tee -a "$log"
  }
  # `cost ITEM BUILD DIR`: logs the sum of the final costs of DIR/fit.json's groups.
  cost() {
    python3 - "$3/fit.json" "$1" "$2" >> "$log" <<'PY'
import json, sys
groups = json.load(open(sys.argv[1]))["groups"]
print(f"cost {sys.argv[3]} {sys.argv[2]} {sum(g['cost'] for g in groups):.10g} {len(groups)}")
PY
  }
  local r b order item f
  if [ "$set" = run ]; then
    local sweeps="sweep_bench_3600 sweep_dogfish"
    for item in $sweeps; do
      if ! git diff --quiet "$full" -- "configs/$item.toml" 2> /dev/null; then
        echo "note: configs/$item.toml differs from $short's (or is new); both builds run the work tree's"
      fi
    done
    for r in $(seq "$rounds"); do
      if [ $((r % 2)) = 1 ]; then order="old new"; else order="new old"; fi
      for item in $sweeps; do
        for b in $order; do
          f=$old_bin
          [ "$b" = new ] && f=$new_bin
          timed "$r" "$b" "$item" "$f" sweep "configs/$item.toml" --threads 1 --quiet --out "$work/out"
          if [ "$r" = 1 ]; then
            echo "conditions $item $b $(($(wc -l < "$work/out/sweep.csv") - 1))" >> "$log"
          fi
          rm -rf "$work/out"
        done
      done
      for b in $order; do
        f=$old_exe
        [ "$b" = new ] && f=$new_exe
        echo "round $r $b divan simulate ($f)" >&2
        "$f" --bench > "$work/divan" 2> "$work/stderr" || {
          echo "error: ab: $b: $f --bench failed:" >&2
          cat "$work/stderr" >&2
          exit 1
        }
        ab_report divan "$r" "$b" "$work/divan" | tee -a "$log"
      done
    done
    git show "$full:crates/model/benches/simulate.rs" > "$work/old_simulate.rs" 2> /dev/null || : > "$work/old_simulate.rs"
    ab_report table "$log" "$short" "$work/old_simulate.rs" crates/model/benches/simulate.rs
  else
    local fits="fit_workloopR fit_dogfish" kind
    local r8=$work/recovery-8
    echo "synthesising the recovery-8 trials once with the work tree's build" >&2
    HILLFIT=$new_bin QUICK=1 QUICK_ITERS=1 scripts/recovery-8.sh "$r8" 1 > /dev/null
    # QUICK capped max_iters: put the study's value back.
    local iters
    iters=$(sed -n 's/^max_iters = //p' configs/recovery8/fit.toml)
    if [ -n "$iters" ]; then
      sed -i "s/^max_iters = .*/max_iters = $iters/" "$r8"/{clean,noisy,p0}/fit.toml
    fi
    if ! git diff --quiet "$full" -- scripts/recovery-8.sh configs/recovery8 2> /dev/null; then
      echo "note: scripts/recovery-8.sh or configs/recovery8 differ from $short's; the work tree's made the trials"
    fi
    for r in $(seq "$rounds"); do
      if [ $((r % 2)) = 1 ]; then order="old new"; else order="new old"; fi
      for item in $fits recovery8_clean recovery8_noisy recovery8_p0; do
        case "$item" in
          recovery8_*) kind=${item#recovery8_} f=$r8/$kind/fit.toml ;;
          *) f=$src/configs/$item.toml ;;
        esac
        for b in $order; do
          local bin=$old_bin
          [ "$b" = new ] && bin=$new_bin
          timed "$r" "$b" "$item" "$bin" fit "$f" --quiet --out "$work/out"
          cost "$item" "$b" "$work/out"
          rm -rf "$work/out"
        done
      done
    done
    ab_report table "$log" "$short"
  fi
}

# `ab_report divan ROUND BUILD DIVAN_OUTPUT`: one "bench ROUND BUILD PATH MEDIAN_µs"
# line per benchmark of divan's tree; `ab_report table LOG SHORT [OLD_RS NEW_RS]`: the
# medians, ratios and notes of `ab`'s log.
ab_report() {
  python3 - "$@" <<'PY'
import re, statistics, sys

def divan(r, b, path):
    # The script itself comes on stdin (the here-document), so divan's output is a file.
    stack = []
    for line in open(path):
        # A row: the tree prefix (which may hold │ of enclosing groups), the name, then
        # the columns fastest │ slowest │ median │ mean │ samples │ iters.
        m = re.match(r"^([│├╰─ ]*)(\S+)(.*)$", line.rstrip("\n"))
        if not m or "fastest" in line:
            continue
        depth = len(m.group(1)) // 3
        stack[depth - 1:] = [m.group(2)]
        cols = m.group(3).split("│")
        if len(cols) < 4:
            continue
        med = cols[2].split()
        if len(med) != 2:
            continue
        scale = {"ps": 1e-6, "ns": 1e-3, "µs": 1.0, "us": 1.0, "ms": 1e3, "s": 1e6}[med[1]]
        print(f"bench {r} {b} {'::'.join(stack)} {float(med[0]) * scale:.4f}")

def bodies(path):
    """Each top-level function's text (from `fn` through the closing `}` at column 0)."""
    text = open(path).read() if path else ""
    return {m.group(1): m.group(2) for m in re.finditer(r"^fn (\w+)(.*?\n\}\n)", text, re.M | re.S)}

def calls(fn, fns):
    """`fn` and the functions of the same file it calls, directly or not."""
    seen, todo = set(), [fn]
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            todo += [g for g in re.findall(r"\b(\w+)\(", fns.get(f, "")) if g in fns]
    return seen

def med(xs):
    return statistics.median(xs) if xs else float("nan")

def table(log, short, old_rs=None, new_rs=None):
    runs, benches, conds, costs = {}, {}, {}, {}
    for line in open(log):
        w = line.split()
        if w[0] == "round":
            runs.setdefault(w[3], {}).setdefault(w[2], []).append((float(w[5]), float(w[7])))
        elif w[0] == "bench":
            benches.setdefault(w[3], {}).setdefault(w[2], []).append(float(w[4]))
        elif w[0] == "conditions":
            conds.setdefault(w[1], {})[w[2]] = w[3]
        elif w[0] == "cost":
            costs.setdefault(w[2], {})[w[1]] = (w[3], w[4])
    name = {"old": short, "new": "work tree"}
    if runs:
        n = len(next(iter(next(iter(runs.values())).values())))
        print(f"\nwhole runs, medians of {n} rounds (s; CPU = user + sys, the primary figure; wall beside)")
        print(f"| item | {short} CPU | work tree CPU | ratio | {short} wall | work tree wall | ratio |" +
              (" final cost " + short + " / work tree |" if costs else ""))
        print("|---|---:|---:|---:|---:|---:|---:|" + ("---|" if costs else ""))
        for item, by in runs.items():
            o, w = by.get("old", []), by.get("new", [])
            oc, wc = med([c for c, _ in o]), med([c for c, _ in w])
            ow, ww = med([x for _, x in o]), med([x for _, x in w])
            label = item
            if item in conds:
                c = conds[item]
                label += f" ({c.get('old', '?')} conditions)" if c.get("old") == c.get("new") else \
                    f" ({c.get('old', '?')} / {c.get('new', '?')} conditions)"
            row = f"| {label} | {oc:.3f} | {wc:.3f} | {wc / oc:.3f} | {ow:.3f} | {ww:.3f} | {ww / ow:.3f} |"
            if costs:
                c = costs.get(item, {})
                co, cn = c.get("old", ("?", "?")), c.get("new", ("?", "?"))
                groups = f" ({co[1]} groups)" if co[1] not in ("1", "?") else ""
                rel = ""
                try:
                    rel = f", rel. {float(cn[0]) / float(co[0]) - 1:+.2e}"
                except (ValueError, ZeroDivisionError):
                    pass
                row += f" {co[0]} / {cn[0]}{groups}{rel} |"
            print(row)
    if benches:
        old_b, new_b = bodies(old_rs), bodies(new_rs)
        common = [k for k, v in benches.items() if v.get("old") and v.get("new")]
        only = sorted(set(benches) - set(common))
        n = len(benches[common[0]]["old"]) if common else 0
        print(f"\ndivan simulate benches both builds have, median of {n} processes' medians (µs)")
        print(f"| bench | {short} | work tree | ratio |")
        print("|---|---:|---:|---:|")
        marked = False
        for k in common:
            fn = k.split("::")[0]
            mark = " †" if any(old_b.get(f) != new_b.get(f) for f in calls(fn, old_b) | calls(fn, new_b)) else ""
            marked |= bool(mark)
            o, w = med(benches[k]["old"]), med(benches[k]["new"])
            print(f"| {k}{mark} | {o:.1f} | {w:.1f} | {w / o:.3f} |")
        if marked:
            print(f"† the bench function, or a function of the file it calls, differs between {short}'s benches/simulate.rs and the work tree's:"
                  " the ratio mixes a workload change with the code's")
        if only:
            print("in one build only: " + ", ".join(f"{k} ({'work tree' if benches[k].get('new') else short})"
                                                    for k in only))
        plain = benches.get("simulate_extension::plain", {}).get("new")
        if plain:
            p = med(plain)
            print(f"\nwork tree, ratio to simulate_extension::plain ({p:.1f} µs) of the same rounds")
            print("| bench | median µs | ratio to plain |")
            print("|---|---:|---:|")
            for k, v in benches.items():
                if k.startswith(("simulate_extension::", "simulate_calcium::")) and v.get("new"):
                    print(f"| {k} | {med(v['new']):.1f} | {med(v['new']) / p:.3f} |")

if sys.argv[1] == "divan":
    divan(int(sys.argv[2]), sys.argv[3], sys.argv[4])
else:
    table(*sys.argv[2:])
PY
}
case "${1:-all}" in
  simulate) bench hillfit-model simulate ;;
  read) bench hillfit-data read ;;
  read-rounds)
    rounds=${2:-5}
    new=${3:-read_csv_1m_rows}
    case "$new" in scan_*) base=old_scan_csv_1m_rows ;; *) base=old_read_csv_1m_rows ;; esac
    if [ "${QUICK:-0}" = 1 ]; then cargo bench -q --profile test --workspace --bench read --no-run; else
      cargo bench -q -p hillfit-data --bench read --no-run; fi
    log=$(mktemp)
    trap 'rm -f "$log"' EXIT
    for r in $(seq "$rounds"); do
      for b in "$base" "$new"; do
        bench hillfit-data read --exact "read::$b" 2>/dev/null |
          awk -F'│' -v r="$r" -v b="$b" '/_1m_rows/ {
            split($3, m, " "); v = m[1]; u = m[2]
            if (u == "s") v *= 1000; else if (u == "µs") v /= 1000
            printf "round %d %s %.2f\n", r, b, v }' | tee -a "$log"
      done
    done
    median() { awk -v b="$1" '$3 == b { print $4 }' "$log" | sort -n |
      awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
    old=$(median "$base")
    now=$(median "$new")
    if [ -z "$old" ] || [ -z "$now" ]; then
      echo "error: no timing of read::$base or read::$new in divan's output" >&2
      exit 1
    fi
    echo "medians of $rounds rounds (wall ms): $base $old, $new $now; ratio $(awk -v a="$now" -v b="$old" 'BEGIN { printf "%.3f", a / b }')"
    ;;
  calcium-rounds)
    rounds=${2:-5}
    if [ "${QUICK:-0}" = 1 ]; then cargo bench -q --profile test --workspace --bench simulate --no-run; else
      cargo bench -q -p hillfit-model --bench simulate --no-run; fi
    log=$(mktemp)
    trap 'rm -f "$log"' EXIT
    variants="twitch calcium calcium_buffer_depletion calcium_matched"
    for r in $(seq "$rounds"); do
      for b in $variants; do
        bench hillfit-model simulate "simulate_calcium::$b\$" 2>/dev/null |
          awk -F'│' -v r="$r" -v b="$b" '$1 ~ ("─ " b " ") {
            split($3, m, " "); v = m[1]; u = m[2]
            if (u == "ms") v *= 1000; else if (u == "s") v *= 1e6; else if (u == "ns") v /= 1000
            printf "round %d %s %.2f\n", r, b, v }' | tee -a "$log"
      done
    done
    median() { awk -v b="$1" '$3 == b { print $4 }' "$log" | sort -n |
      awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
    twitch=$(median twitch)
    line="medians of $rounds rounds (wall µs): twitch $twitch"
    for b in calcium calcium_buffer_depletion calcium_matched; do
      m=$(median "$b")
      if [ -z "$twitch" ] || [ -z "$m" ]; then
        echo "error: no timing of simulate_calcium::twitch or ::$b in divan's output" >&2
        exit 1
      fi
      line="$line, $b $m ($(awk -v a="$m" -v t="$twitch" 'BEGIN { printf "%.2f", a / t }')×)"
    done
    echo "$line"
    ;;
  ab)
    shift
    ab "$@"
    ;;
  all)
    bench hillfit-model simulate
    bench hillfit-data read
    ;;
  *) echo "unknown benchmark: $1 (simulate, read, read-rounds, calcium-rounds, ab)" >&2; exit 2 ;;
esac
