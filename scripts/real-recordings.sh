#!/usr/bin/env bash
# The real-recordings studies (the guide's "Real recordings", docs/guide/src/real-recordings.md): workloopR's twitch, tetanus and
# work loops (fixtures/workloopR), gear ratio 2, P0 = 4.97 N, L0 = 30 mm assumed.
#   before  configs/fit_workloopR_isometric.toml: activation only, twitch + tetanus,
#           no passive element, baseline force removed; loops predicted
#   after   configs/fit_workloopR.toml: L&W's activation, vmax and the passive element on
#           twitch + tetanus + 02_2pulse + 04_4pulse; 01_4pulse, 03_6pulse and
#           workloop.ddf predicted unfitted (RMSE, each cycle's work against the
#           measured, residuals by cycle and phase)
#   gfree   the same with g (held at the dogfish 4 in `after`) free too
#   calcium configs/fit_workloopR_calcium.toml: the same trials and data options with the
#           calcium activation of MODEL.md §11.1 and release depletion (§11.2)
#   rundown the calcium optimum with rundown across the day (§11.4, times from
#           wl_duration_trials/ddfmtimes.csv): the rate δ fitted with K, the rest held
#   workloop configs/fit_workloopR_calcium_workloop.toml: the calcium study with
#           workloop.ddf fitted too, each fitted trial's act_scale and workloop.ddf's
#           passive constants its own (§11.5)
#   splits  the duration series split other ways (fit 01+03, predict 02+04; fit 01+02,
#           predict 03+04; twitch and tetanus always fitted) with after's and calcium's
#           free sets, each from its committed start: held-out RMSEs side by side
#   analyze every work-loop file (hillfit analyze, gear ratio 2): the measured work
#   estimate every work-loop file with configs/workloopR_muscle.toml (the `after` fit's
#           muscle, no force offset), clamps counted where P > 0.05 P0 and elsewhere
#   scripts/real-recordings.sh [OUT_DIR]     (default hillfit-out/real-recordings)
# About 30 minutes on both cores of a loaded machine (23 min of CPU; the calcium fits of
# the two other splits take 20 of the 30, the main calcium fit under 2), 1.5 min in QUICK
# mode with the release binary.
#   HILLFIT=PATH   run that binary instead of building the release one
#   QUICK=1        the same runs and report with each fit stopped after QUICK_ITERS
#                  (default 20) Nelder–Mead iterations: checks the script, not the study
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-hillfit-out/real-recordings}
if [ -n "${HILLFIT:-}" ]; then
  bin=$HILLFIT
else
  cargo build --release -q -p hillfit-cli
  bin=${CARGO_TARGET_DIR:-target}/release/hillfit
fi
mkdir -p "$out"
# A fit file as run: the bundled one, or in quick mode a copy in $out with fewer
# iterations (its data paths made absolute).
config() {
  if [ "${QUICK:-0}" = 1 ]; then
    sed -e "s/^max_iters = .*/max_iters = ${QUICK_ITERS:-20}/" -e "s|\"\.\./fixtures|\"$PWD/fixtures|" "$1" > "$out/quick_$(basename "$1")"
    echo "$out/quick_$(basename "$1")"
  else
    echo "$1"
  fi
}
fx=fixtures/workloopR
loops="$fx/wl_duration_trials/01_4pulse.ddf $fx/wl_duration_trials/02_2pulse.ddf $fx/wl_duration_trials/03_6pulse.ddf $fx/wl_duration_trials/04_4pulse.ddf $fx/workloop.ddf"
/usr/bin/time -f "before: %e s" "$bin" fit "$(config configs/fit_workloopR_isometric.toml)" --out "$out/before" --force --quiet > "$out/before.log"
/usr/bin/time -f "after: %e s" "$bin" fit "$(config configs/fit_workloopR.toml)" --out "$out/after" --force --quiet > "$out/after.log"
/usr/bin/time -f "calcium: %e s" "$bin" fit "$(config configs/fit_workloopR_calcium.toml)" --out "$out/calcium" --force --quiet > "$out/calcium.log"
# Rundown on top of the calcium optimum: δ and K fitted, the rest held (the joint fit
# with every constant free and δ did not converge within 6 minutes of CPU).
sed -e 's/^max_iters = .*/&\nrundown = true\nmtimes = "..\/fixtures\/workloopR\/wl_duration_trials\/ddfmtimes.csv"/' \
  -e 's/^free = .*/free = ["k"]/' -e 's/^name = "\(twitch\|tetanus\|workloop.ddf\)"$/&\nrundown = false/' \
  -e "s|\"\.\./fixtures|\"$PWD/fixtures|" "$(config configs/fit_workloopR_calcium.toml)" > "$out/fit_rundown.toml"
/usr/bin/time -f "rundown: %e s" "$bin" fit "$out/fit_rundown.toml" --out "$out/rundown" --force --quiet > "$out/rundown.log"
/usr/bin/time -f "workloop: %e s" "$bin" fit "$(config configs/fit_workloopR_calcium_workloop.toml)" --out "$out/workloop" --force --quiet > "$out/workloop.log"
# Other splits of the duration series: the same configs with other loops fitted and
# predicted (twitch, tetanus and workloop.ddf keep their roles).
split() {  # split CONFIG FITTED... : the config on stdout with those duration loops fitted
  python3 - "$@" <<'PY'
import re, sys
text, fitted = open(sys.argv[1]).read(), sys.argv[2:]
head, *blocks = re.split(r"(?m)^(?=\[\[(?:trial|predict)\]\])", text)
out = {"trial": [], "predict": []}
for b in blocks:
    m = re.search(r"wl_duration_trials/(\d\d)_", b)
    kind = "trial" if b.startswith("[[trial]]") else "predict"
    if m:
        kind = "trial" if m.group(1) in fitted else "predict"
        b = re.sub(r"\[\[(?:trial|predict)\]\]", f"[[{kind}]]", b, count=1)
        b = re.sub(r"\[(?:trial|predict)\.data\]", f"[{kind}.data]", b)
    out[kind].append(b)
sys.stdout.write(head + "".join(out["trial"]) + "".join(out["predict"]))
PY
}
# Quick mode runs one of the two other splits (the script is checked, not the study).
splits="01+03 01+02"
if [ "${QUICK:-0}" = 1 ]; then splits="01+03"; fi
for sp in $splits; do
  for model in after calcium; do
    if [ "$model" = calcium ]; then src=configs/fit_workloopR_calcium.toml; else src=configs/fit_workloopR.toml; fi
    split "$(config "$src")" ${sp//+/ } | sed -e "s|\"\.\./fixtures|\"$PWD/fixtures|" > "$out/split_${sp}_$model.toml"
    /usr/bin/time -f "split $sp $model: %e s" "$bin" fit "$out/split_${sp}_$model.toml" --out "$out/split_${sp}_$model" --force --quiet > "$out/split_${sp}_$model.log"
  done
done
# g freed too, started where that fit ends (it runs g to its lower bound from the
# after-fit's values too, in about 10 minutes).
sed -e 's/^free = \["tau1", "tau2", "k", "n", "delay", "vmax", /free = ["tau1", "tau2", "k", "n", "delay", "vmax", "g", /' \
  -e 's/^vmax = .*/vmax = 15.82/' -e 's/^g = .*/g = 0.2001/' -e 's/^tau1 = .*/tau1 = 0.005018/' \
  -e 's/^tau2 = .*/tau2 = 0.02221/' -e 's/^k = .*/k = 0.9487/' -e 's/^n = .*/n = 7.945/' -e 's/^delay = .*/delay = 0.001061/' \
  -e 's/^k_pe = .*/k_pe = 0.3238/' -e 's/^s_pe = .*/s_pe = 2.516/' -e 's/^l_slack = .*/l_slack = -0.0742/' \
  -e 's/^c_pe = .*/c_pe = 0.0006686/' -e "s|\"\.\./fixtures|\"$PWD/fixtures|" configs/fit_workloopR.toml > "$out/fit_gfree.toml"
if [ "${QUICK:-0}" = 1 ]; then sed -i "s/^max_iters = .*/max_iters = ${QUICK_ITERS:-20}/" "$out/fit_gfree.toml"; fi
/usr/bin/time -f "gfree: %e s" "$bin" fit "$out/fit_gfree.toml" --out "$out/gfree" --force --quiet > "$out/gfree.log"
# tau1, tau2 from twitch.ddf's kinetics with the fitted K, n and delay (one
# evaluation: fit.json's twitch_starts).
sed -e 's/^max_iters = .*/max_iters = 1\nstart_from_twitch = "twitch"/' -e "s|\"\.\./fixtures|\"$PWD/fixtures|" \
  configs/fit_workloopR.toml > "$out/fit_twitch_start.toml"
"$bin" fit "$out/fit_twitch_start.toml" --out "$out/twitch_start" --force --quiet > /dev/null
for f in $loops; do
  name=$(basename "$f" .ddf)
  "$bin" analyze "$f" --gear-ratio 2 --out "$out/analyze/$name" --force --quiet > /dev/null
  "$bin" estimate "$f" --config configs/workloopR_muscle.toml --out "$out/estimate/$name" --force --quiet > /dev/null
done
python3 - "$out" <<'PY'
import csv, glob, json, math, os, sys
out = sys.argv[1]
P0 = 4.97

def fit(kind):
    return json.load(open(f"{out}/{kind}/fit.json"))

def rmse(rows):
    r = [float(x["measured_p0"]) - float(x["model_p0"]) for x in rows]
    return math.sqrt(sum(v * v for v in r) / len(r))

for kind in ["before", "after", "gfree", "calcium", "rundown", "workloop"]:
    d = fit(kind)
    g = d["groups"][0]
    print(f"\n## {kind}: joint RMSE {g['rmse']:.4f} P0, cost {g['cost']:.4g}, converged {g['converged']}, "
          f"at bounds {g['at_bounds']}")
    if g.get("rundown"):
        r = g["rundown"]
        print(f"rundown δ = {r['value']:+.4f} ± {r['se']:.2g} per hour" if r["se"] else f"rundown δ = {r['value']:+.4f} per hour (unpinned)")
    for trial, vals in (g.get("trial_values") or {}).items():
        print(f"{trial}: " + ", ".join(f"{k} {v['value']:.4g}" + (f" ± {v['se']:.2g}" if v["se"] else " (held)" if k == "act_scale" else " (unpinned)")
                                   for k, v in vals.items()))
    print("| parameter | value | SE |")
    print("|---|---|---|")
    for k, v in g["values"].items():
        se = g["se"][k]
        print(f"| {k} | {v:.4g} | {se:.2g} |" if se else f"| {k} | {v:.4g} | unpinned |")
    corr, free = g["joint"]["corr"], g["joint"]["free"]
    if corr:
        pairs = sorted(((abs(corr[a][b]), free[a], free[b], corr[a][b]) for a in range(len(free)) for b in range(a)),
                       reverse=True)
        print("largest correlations: " + ", ".join(f"{a}–{b} {c:+.3f}" for _, a, b, c in pairs[:6]))
    print("| trace | fitted or predicted | RMSE (P0) | RMSE (N) | cycle work: measured / predicted (mJ) | worst cycle error |")
    print("|---|---|---|---|---|---|")
    for f in sorted(glob.glob(f"{out}/{kind}/trial_*.csv")):
        rows = list(csv.DictReader(open(f)))
        e = rmse(rows)
        print(f"| {os.path.basename(f)[6:-4]} | fitted | {e:.4f} | {e * P0:.3f} | | |")
    for p in d["predictions"]:
        cyc = p["cycles"]
        work = " ".join(f"{c['measured_j'] * 1e3:.2f}/{c['predicted_j'] * 1e3:.2f}" for c in cyc)
        worst = max((abs(c["rel_error"]) for c in cyc), default=float("nan"))
        print(f"| {p['trial']} | predicted | {p['rmse']:.4f} | {p['rmse'] * P0:.3f} | {work} | {100 * worst:.0f} % |")

# Where in the cycle the held-out residual lies: the sine starts at 0.010 s (28 Hz, six
# cycles, lengthening first: the length peaks at phase 0.25, shortening runs 0.25-0.75);
# the pulses start at phase 0.056, 300 Hz.
t0, f = 0.010, 28.0
for kind, p in [(k, p) for k in ["after", "calcium"] for p in sorted(glob.glob(f"{out}/{k}/predict_*.csv"))]:
    rows = [(float(r["time_s"]), float(r["measured_p0"]), float(r["model_p0"])) for r in csv.DictReader(open(p))]
    name = os.path.basename(p)[8:-4]
    bins = [[] for _ in range(10)]
    per_cycle = [[] for _ in range(6)]
    peaks = [[0.0, 0.0] for _ in range(6)]
    rest = []
    for t, m, q in rows[:-1]:  # the files' last row reads 0 force
        x = (t - t0) * f
        if 0 <= x < 6:
            c = int(x)
            bins[int((x - c) * 10)].append(m - q)
            per_cycle[c].append(m - q)
            peaks[c] = [max(peaks[c][0], m), max(peaks[c][1], q)]
        elif x >= 6.5:
            rest.append(m - q)
    mean = lambda v: sum(v) / len(v) if v else float("nan")
    print(f"\n## residual structure of {name} ({kind}): measured − predicted, P0")
    print("  phase bin (0.1 cycle):  " + " ".join(f"{mean(b):+.3f}" for b in bins))
    print("  per cycle mean:         " + " ".join(f"{mean(c):+.3f}" for c in per_cycle))
    print("  per cycle RMSE:         " + " ".join(f"{math.sqrt(mean([v * v for v in c])):.3f}" for c in per_cycle))
    print("  peak force meas/pred:   " + " ".join(f"{a:.2f}/{b:.2f}" for a, b in peaks))
    print(f"  after the loops (rest, t > {t0 + 6.5 / f:.3f} s): mean {mean(rest):+.4f}")


print("\n## work per held-out cycle (mJ): measured / L&W (after) / calcium; median |work_rel_error|")
preds = {k: {p["trial"]: p for p in fit(k)["predictions"]} for k in ["after", "calcium"]}
for trial in preds["after"]:
    a, c = preds["after"][trial]["cycles"], preds["calcium"][trial]["cycles"]
    med = lambda cyc: sorted(abs(x["rel_error"]) for x in cyc)[len(cyc) // 2] if len(cyc) % 2 else \
        sum(sorted(abs(x["rel_error"]) for x in cyc)[len(cyc) // 2 - 1:len(cyc) // 2 + 1]) / 2
    print(f"  {trial}: " + " ".join(f"{x['measured_j'] * 1e3:.2f}/{x['predicted_j'] * 1e3:.2f}/{y['predicted_j'] * 1e3:.2f}"
                                    for x, y in zip(a, c))
          + f"; median |error| L&W {med(a):.3f}, calcium {med(c):.3f}")

print("\n## splits of the duration series: held-out RMSE (P0), L&W (after's free set) / calcium")
print("| fitted loops | held-out | L&W | calcium | fitted tetanus L&W / calcium | joint cost L&W / calcium |")
print("|---|---|---|---|---|---|")
def trial_rmse(kind, stem):
    return rmse(list(csv.DictReader(open(glob.glob(f"{out}/{kind}/trial_{stem}*.csv")[0]))))
for sp, kinds in [("02+04", ("after", "calcium")), ("01+03", ("split_01+03_after", "split_01+03_calcium")),
                  ("01+02", ("split_01+02_after", "split_01+02_calcium"))]:
    if not all(os.path.isdir(f"{out}/{k}") for k in kinds):
        print(f"| {sp} | (not run in quick mode) | | | | |")
        continue
    a, c = ({p["trial"]: p["rmse"] for p in fit(k)["predictions"]} for k in kinds)
    tet = "/".join(f"{trial_rmse(k, 'tetanus'):.4f}" for k in kinds)
    cost = "/".join(f"{fit(k)['groups'][0]['cost']:.4g}" for k in kinds)
    for i, trial in enumerate(t for t in a if t != "workloop.ddf"):
        print(f"| {sp if i == 0 else ''} | {trial} | {a[trial]:.4f} | {c[trial]:.4f} | {tet if i == 0 else ''} | {cost if i == 0 else ''} |")

print("\n## start_from_twitch on twitch.ddf (K, n, delay of the after fit's start)")
for g, t in fit("twitch_start")["twitch_starts"]:
    m, q = t["measured"], t["model"]
    print(f"  tau1 {t['tau1']:.4g} s, tau2 {t['tau2']:.4g} s; time to peak measured {m['time_to_peak'] * 1e3:.2f} ms, "
          f"model {q['time_to_peak'] * 1e3:.2f} ms; half-relaxation measured {m['half_relaxation'] * 1e3:.2f} ms, "
          f"model {q['half_relaxation'] * 1e3:.2f} ms")

print("\n## analyze (measured work per cycle, mJ, gear ratio 2)")
for c in sorted(glob.glob(f"{out}/analyze/*/cycles.csv")):
    rows = list(csv.DictReader(open(c)))
    print(f"  {c.split('/')[-2]}: " + " ".join(f"{float(r['work_j']) * 1e3:.3f}" for r in rows)
          + f"  (sum {sum(float(r['work_j']) for r in rows) * 1e3:.2f})")

print("\n## estimate with configs/workloopR_muscle.toml (no force offset)")
print("| file | samples | P > 0.05 P0 | clamped (all) | clamped where P > 0.05 (Act = 1) | P < 0 (Act clamped to 0) | work (mJ) | heat (mJ) | efficiency |")
print("|---|---|---|---|---|---|---|---|---|")
for d in sorted(glob.glob(f"{out}/estimate/*")):
    j = json.load(open(f"{d}/estimate.json"))
    rows = list(csv.DictReader(open(f"{d}/estimate.csv")))
    active = [r for r in rows if float(r["force"]) > 0.05]
    top = sum(1 for r in active if float(r["act"]) >= 1.0)
    neg = sum(1 for r in rows if float(r["force"]) < 0.0)
    s, si = j, j["si"]
    eff = s["efficiency"]
    print(f"| {os.path.basename(d)} | {s['samples']} | {len(active)} | {s['clamped_samples']} "
          f"({100 * s['clamped_samples'] / max(len(active), 1):.0f} % of P > 0.05) | {top} | {neg} | "
          f"{si['work_j'] * 1e3:.2f} | {si['heat_j'] * 1e3:.1f} | "
          f"{eff if eff is None else round(eff, 4)} |")
PY
