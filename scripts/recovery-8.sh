#!/usr/bin/env bash
# The 8-parameter recovery study (the guide's "Recovering muscle properties", docs/guide/src/fitting.md):
# one muscle with force-length and passive elements on (configs/recovery8/*.toml);
# trials an isometric twitch, an isometric tetanus and work loops at 1.25, 2.5 and 5 Hz,
# sampled at 2 kHz by `hillfit synth`; free vmax, g, tau1, tau2, k, n, k_pe, s_pe
# (configs/recovery8/fit.toml). Three fits:
#   clean  noise-free trials: every value within 1 % of the truth
#   noisy  force noise SD 0.005 P0 (seed S, S+1, ... per trial): every value within 3 SE
#          of the truth, cost at or below the cost of the true parameters ("truth", the
#          same fit started at the truth and stopped after its first evaluation)
#   p0     the noisy trials in N (truth p0 = 60 N), with p0 free too, started at 50 N
#   scripts/recovery-8.sh [OUT_DIR] [SEED]      (default hillfit-out/recovery-8, seed 1)
# About 2 minutes on one core.
#   HILLFIT=PATH   run that binary instead of building the release one
#   QUICK=1        the same runs and report with each fit stopped after QUICK_ITERS
#                  (default 20) Nelder–Mead iterations: checks the script, not the study
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-hillfit-out/recovery-8}
seed=${2:-1}
if [ -n "${HILLFIT:-}" ]; then
  bin=$HILLFIT
else
  cargo build --release -q -p hillfit-cli
  bin=${CARGO_TARGET_DIR:-target}/release/hillfit
fi
mkdir -p "$out"
trials="twitch tetanus wl_1.25 wl_2.5 wl_5"
for kind in clean noisy p0 truth; do mkdir -p "$out/$kind"; done
s=$seed
for t in $trials; do
  "$bin" synth configs/recovery8/$t.toml --out "$out/synth/clean_$t" --force --quiet > /dev/null
  "$bin" synth configs/recovery8/$t.toml --noise 0.005 --seed $s --out "$out/synth/noisy_$t" --force --quiet > /dev/null
  cp "$out/synth/clean_$t/synth.csv" "$out/clean/$t.csv"
  for kind in noisy truth; do cp "$out/synth/noisy_$t/synth.csv" "$out/$kind/$t.csv"; done
  # The same noisy trial in N (p0 = 60 N, the truth's default); synth's units line is
  # dropped (the force is no longer in P0) and the header kept.
  awk -F, '/^#/ {next} !head {print; head = 1; next} {printf "%s,%s,%.12g,%s\n", $1, $2, 60 * $3, $4}' \
    "$out/synth/noisy_$t/synth.csv" > "$out/p0/$t.csv"
  s=$((s + 1))
done
cp configs/recovery8/fit.toml "$out/clean/fit.toml"
cp configs/recovery8/fit.toml "$out/noisy/fit.toml"
# At the truth: one evaluation (the start's cost is fit.json's starts[0].start_cost).
sed 's/^max_iters = .*/max_iters = 1/' configs/recovery8/fit.toml > "$out/truth/fit.toml"
cat >> "$out/truth/fit.toml" <<'TOML'

[fit.start."all"]
vmax = 3.8
g = 4.0
tau1 = 0.035
tau2 = 0.1
k = 0.19
n = 2.8
k_pe = 0.1
s_pe = 20.0
TOML
# p0 free: the trials are in N and the fit starts at p0 = 50 N.
sed -e 's/^free = \[\(.*\)\]/free = [\1, "p0"]/' -e 's/^g = 5.0/g = 5.0\np0 = 50.0/' \
  -e 's/^data = "\(.*\)"/data = { path = "\1", force_unit = "N", length_unit = "L0", gear_ratio = 1.0 }/' \
  configs/recovery8/fit.toml > "$out/p0/fit.toml"
if [ "${QUICK:-0}" = 1 ]; then
  sed -i "s/^max_iters = .*/max_iters = ${QUICK_ITERS:-20}/" "$out/clean/fit.toml" "$out/noisy/fit.toml" "$out/p0/fit.toml"
fi
for kind in clean noisy truth p0; do
  /usr/bin/time -f "$kind: %e s" "$bin" fit "$out/$kind/fit.toml" --out "$out/$kind/fit" --force --quiet > "$out/$kind/fit.log"
done
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
truth = dict(vmax=3.8, g=4.0, tau1=0.035, tau2=0.1, k=0.19, n=2.8, k_pe=0.1, s_pe=20.0, p0=60.0)
def load(kind):
    return json.load(open(f"{out}/{kind}/fit/fit.json"))["groups"][0]
truth_cost = load("truth")["joint"]["starts"][0]["start_cost"]
for kind in ["clean", "noisy", "p0"]:
    g = load(kind)
    # With p0 free the residuals are in units of the starting p0 (50 N): costs in N².
    cost, tc, unit = (g["cost"] * 50**2, truth_cost * 60**2, " N²") if kind == "p0" else (g["cost"], truth_cost, "")
    print(f"\n{kind}: cost {cost:.6g}{unit} (truth {tc:.6g}{unit}), RMSE {g['rmse']:.5f}, "
          f"{g['evaluations']} evaluations, converged {g['converged']}, at bounds {g['at_bounds']}")
    print("| parameter | truth | fitted | error % | SE | (fitted - truth)/SE |")
    print("|---|---|---|---|---|---|")
    for k, v in g["values"].items():
        se = g["se"][k]
        # Noise-free, the SEs are the solver's noise: no z-score.
        z = ("–" if kind == "clean" else f"{(v - truth[k]) / se:+.2f}") if se else "unpinned"
        print(f"| {k} | {truth[k]:g} | {v:.6g} | {100 * (v / truth[k] - 1):+.3f} | "
              f"{se:.3g} | {z} |" if se else f"| {k} | {truth[k]:g} | {v:.6g} | {100 * (v / truth[k] - 1):+.3f} | – | {z} |")
    corr = g["joint"]["corr"]
    if corr:
        names = list(g["values"])
        free = g["joint"]["free"]
        pairs = [(abs(corr[a][b]), free[a], free[b], corr[a][b]) for a in range(len(free)) for b in range(a)]
        pairs.sort(reverse=True)
        print("largest correlations: " + ", ".join(f"{a}-{b} {c:+.3f}" for _, a, b, c in pairs[:4]))
PY
