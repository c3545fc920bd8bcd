#!/usr/bin/env bash
# Regenerate the guide's figures (docs/guide/src/img) from the bundled configs and
# fixtures with the release binary, so that they show what the code draws today.
#   scripts/guide-images.sh        about 6 minutes on two cores (the calcium fits)
# report.png is a browser's view of reproduce's report.html and is not remade here.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p hillfit-cli
bin=${CARGO_TARGET_DIR:-target}/release/hillfit
img=docs/guide/src/img
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hillfit-images.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
run() { "$bin" --quiet --force "$@" >/dev/null; }
put() { cp "$tmp/$1" "$img/$2"; }
# The first figure under $tmp matching a glob (trial names become file names).
glob() { local f; for f in $tmp/$1; do [ -e "$f" ] && { echo "${f#"$tmp"/}"; return; }; done; echo "no figure $1" >&2; return 1; }
wl=fixtures/workloopR
run fit configs/fit_dogfish.toml --out "$tmp/fit"
put fit/trial_dogfish_1.25_c2.png fit_dogfish_1.25_c2.png
run analyze "$wl/workloop.ddf" --out "$tmp/an"
put an/workloop.png analyze_workloop.png
run estimate "$wl/workloop.ddf" --config configs/workloopR_muscle.toml --out "$tmp/est"
put est/activation.png estimate_workloop.png
run estimate "$wl/wl_duration_trials/01_4pulse.ddf" --config configs/workloopR_muscle.toml --out "$tmp/est1"
put est1/activation.png estimate_01_4pulse.png
run sweep configs/sweep_dogfish.toml --out "$tmp/sw"
put sw/heatmap_power_1.25Hz.png heatmap_power_1.25Hz.png
put sw/heatmap_efficiency_5Hz.png heatmap_efficiency_5Hz.png
run fit configs/fit_workloopR_isometric.toml --out "$tmp/before"
put before/trial_twitch.png fit_workloopR_twitch.png
put before/trial_tetanus.png fit_workloopR_tetanus.png
for n in 2 4 6; do
  put "before/predict_${n}-pulse_work_loop.png" "predict_${n}pulse.png"
done
run fit configs/fit_workloopR.toml --out "$tmp/after"
for t in 01_4pulse:__01_ 03_6pulse:__03_ workloop:workloop.ddf; do
  name=${t%%:*} key=${t#*:}
  put "$(glob "after/predict_*$key.png")" "after_predict_$name.png"
  put "$(glob "after/predict_*${key}_loops.png")" "after_predict_${name}_loops.png"
done
run fit configs/fit_workloopR_calcium.toml --out "$tmp/calcium"
for t in 01_4pulse:__01_ 03_6pulse:__03_; do
  name=${t%%:*} key=${t#*:}
  put "$(glob "calcium/predict_*$key.png")" "calcium_predict_$name.png"
  put "$(glob "calcium/predict_*${key}_loops.png")" "calcium_predict_${name}_loops.png"
done
put calcium/trial_tetanus.png calcium_tetanus.png
put calcium/trial_twitch.png calcium_twitch.png
run fit configs/fit_workloopR_calcium_workloop.toml --out "$tmp/cw"
put "$(glob "cw/trial_*workloop.ddf.png")" calcium_workloop_fitted.png
echo "regenerated the figures in $img"
