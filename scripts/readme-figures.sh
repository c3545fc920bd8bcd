#!/usr/bin/env bash
# Print the result blocks of the README and the guide anew (the simulate summary, the Table 1 fit, the sweep
# optima, the isometric and folder analyses, the design), with their run times. The
# simulate summary and the fit table are held to the README and the guide by the tests; the others
# are for pasting after a change that moves them.
#   HILLFIT=PATH   run that binary instead of building the release one
#   QUICK=1        the same commands with each fit stopped after QUICK_ITERS (default 20)
#                  Nelder–Mead iterations and the design on a 5 × 2 × 3 grid: checks
#                  the script, not the figures
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -n "${HILLFIT:-}" ]; then
  h=$HILLFIT
else
  cargo build --release -q
  h=${CARGO_TARGET_DIR:-target}/release/hillfit
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
run() { local t0=$SECONDS; echo "\$ hillfit $*"; "$h" "$@" --out "$out/$RANDOM" --quiet | sed 's/^/    /'; echo "    ($((SECONDS - t0)) s)"; echo; }
# A config as run: the bundled one, or in quick mode a copy with fewer iterations (and
# a smaller design grid), its data paths made absolute.
config() {
  if [ "${QUICK:-0}" = 1 ]; then
    sed -e "s/^max_iters = .*/max_iters = ${QUICK_ITERS:-20}/" -e "s|\"\.\./fixtures|\"$PWD/fixtures|" \
      -e 's/^duty = { from = \(.*\), steps = .* }/duty = { from = \1, steps = 2 }/' \
      -e 's/^phase = { from = \(.*\), steps = .* }/phase = { from = \1, steps = 3 }/' "$1" > "$out/$(basename "$1")"
    echo "$out/$(basename "$1")"
  else
    echo "$1"
  fi
}
run simulate configs/dogfish_1.25.toml
run fit "$(config configs/fit_dogfish.toml)"
run sweep configs/sweep_dogfish.toml
run isometric fixtures/workloopR/twitch.ddf fixtures/workloopR/tetanus.ddf
run analyze fixtures/workloopR/wl_duration_trials --keep-cycles 2:4 --cycles p2p --gear-ratio 2 \
  --mtimes fixtures/workloopR/wl_duration_trials/ddfmtimes.csv --time-correct
run fit "$(config configs/fit_workloopR_isometric.toml)"
run fit "$(config configs/fit_workloopR.toml)"
run design "$(config configs/design_dogfish.toml)"
