#!/usr/bin/env bash
# Print the README's result blocks anew (the simulate summary, the Table 1 fit, the sweep
# optima, the isometric and folder analyses, the design), with their run times. The
# simulate summary and the fit table are held to the README by the tests; the others
# are for pasting after a change that moves them.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
h=target/release/hillfit
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
run() { local t0=$SECONDS; echo "\$ hillfit $*"; "$h" "$@" --out "$out/$RANDOM" --quiet | sed 's/^/    /'; echo "    ($((SECONDS - t0)) s)"; echo; }
run simulate configs/dogfish_1.25.toml
run fit configs/fit_dogfish.toml
run sweep configs/sweep_dogfish.toml
run isometric fixtures/workloopR/twitch.ddf fixtures/workloopR/tetanus.ddf
run analyze fixtures/workloopR/wl_duration_trials --keep-cycles 2:4 --cycles p2p --gear-ratio 2 \
  --mtimes fixtures/workloopR/wl_duration_trials/ddfmtimes.csv --time-correct
run fit configs/fit_workloopR_isometric.toml
run fit configs/fit_workloopR.toml
run design configs/design_dogfish.toml
