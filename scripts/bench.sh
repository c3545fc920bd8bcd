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
#                               simulate_calcium): twitch, calcium and calcium with buffer
#                               and depletion alternately, one process each, N rounds
#                               (default 5); the median of each round's medians and their
#                               ratios to twitch (the contract: calcium at most 1.3×)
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
    variants="twitch calcium calcium_buffer_depletion"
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
    for b in calcium calcium_buffer_depletion; do
      m=$(median "$b")
      if [ -z "$twitch" ] || [ -z "$m" ]; then
        echo "error: no timing of simulate_calcium::twitch or ::$b in divan's output" >&2
        exit 1
      fi
      line="$line, $b $m ($(awk -v a="$m" -v t="$twitch" 'BEGIN { printf "%.2f", a / t }')×)"
    done
    echo "$line"
    ;;
  all)
    bench hillfit-model simulate
    bench hillfit-data read
    ;;
  *) echo "unknown benchmark: $1 (simulate, read, read-rounds, calcium-rounds)" >&2; exit 2 ;;
esac
