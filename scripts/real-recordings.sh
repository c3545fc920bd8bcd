#!/usr/bin/env bash
# The real-recordings study of issue #12 §4 (README "Real recordings"): workloopR's
# twitch, tetanus and work loops (fixtures/workloopR), gear ratio 2, P0 = 4.97 N,
# L0 = 30 mm assumed.
#   before  configs/fit_workloopR_isometric.toml: activation only, twitch + tetanus,
#           no passive element, baseline force removed; loops predicted
#   after   configs/fit_workloopR.toml: activation, vmax, g and the passive element on
#           twitch + tetanus + 02_2pulse + 04_4pulse; 01_4pulse, 03_6pulse and
#           workloop.ddf predicted unfitted (RMSE, each cycle's work against the
#           measured, residuals by cycle and phase)
#   gfree   the same with g (held at the dogfish 4 in `after`) free too
#   analyze every work-loop file (hillfit analyze, gear ratio 2): the measured work
#   estimate every work-loop file with configs/workloopR_muscle.toml (the `after` fit's
#           muscle, no force offset), clamps counted where P > 0.05 P0 and elsewhere
#   scripts/real-recordings.sh [OUT_DIR]     (default hillfit-out/real-recordings)
# About 80 s on one core.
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
# g freed too, started where that fit ends (it runs g to its lower bound from the
# after-fit's values too, in about 10 minutes).
sed -e 's/^free = \["tau1", "tau2", "k", "n", "delay", "vmax", /free = ["tau1", "tau2", "k", "n", "delay", "vmax", "g", /' \
  -e 's/^vmax = .*/vmax = 15.82/' -e 's/^g = .*/g = 0.2001/' -e 's/^tau1 = .*/tau1 = 0.005018/' \
  -e 's/^tau2 = .*/tau2 = 0.02221/' -e 's/^k = .*/k = 0.9487/' -e 's/^n = .*/n = 7.945/' -e 's/^delay = .*/delay = 0.001061/' \
  -e 's/^k_pe = .*/k_pe = 0.3238/' -e 's/^s_pe = .*/s_pe = 2.516/' -e 's/^l_slack = .*/l_slack = -0.0742/' \
  -e 's/^c_pe = .*/c_pe = 0.0006686/' -e "s|\"\.\./fixtures|\"$PWD/fixtures|" configs/fit_workloopR.toml > "$out/fit_gfree.toml"
if [ "${QUICK:-0}" = 1 ]; then sed -i "s/^max_iters = .*/max_iters = ${QUICK_ITERS:-20}/" "$out/fit_gfree.toml"; fi
/usr/bin/time -f "gfree: %e s" "$bin" fit "$out/fit_gfree.toml" --out "$out/gfree" --force --quiet > "$out/gfree.log"
# Issue #13: tau1, tau2 from twitch.ddf's kinetics with the fitted K, n and delay (one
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

for kind in ["before", "after", "gfree"]:
    d = fit(kind)
    g = d["groups"][0]
    print(f"\n## {kind}: joint RMSE {g['rmse']:.4f} P0, cost {g['cost']:.4g}, converged {g['converged']}, "
          f"at bounds {g['at_bounds']}")
    print("| parameter | value | SE |")
    print("|---|---|---|")
    for k, v in g["values"].items():
        se = g["se"][k]
        print(f"| {k} | {v:.4g} | {se:.2g} |" if se else f"| {k} | {v:.4g} | unpinned |")
    corr, free = g["joint"]["corr"], g["joint"]["free"]
    if corr:
        pairs = sorted(((abs(corr[a][b]), free[a], free[b], corr[a][b]) for a in range(len(free)) for b in range(a)),
                       reverse=True)
        print("largest correlations: " + ", ".join(f"{a}–{b} {c:+.3f}" for _, a, b, c in pairs[:5]))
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
print("\n## residual structure of the held-out loops (after): measured − predicted, P0")
t0, f = 0.010, 28.0
for p in sorted(glob.glob(f"{out}/after/predict_*.csv")):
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
    print(f"\n{name}")
    print("  phase bin (0.1 cycle):  " + " ".join(f"{mean(b):+.3f}" for b in bins))
    print("  per cycle mean:         " + " ".join(f"{mean(c):+.3f}" for c in per_cycle))
    print("  per cycle RMSE:         " + " ".join(f"{math.sqrt(mean([v * v for v in c])):.3f}" for c in per_cycle))
    print("  peak force meas/pred:   " + " ".join(f"{a:.2f}/{b:.2f}" for a, b in peaks))
    print(f"  after the loops (rest, t > {t0 + 6.5 / f:.3f} s): mean {mean(rest):+.4f}")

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
