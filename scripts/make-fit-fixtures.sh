#!/usr/bin/env bash
# Remake fixtures/synth/fit_dogfish/*.csv (force noise SD 0.01 P0, one seed per file:
# its position in the sorted list) and fixtures/synth/fit_dogfish_clean/*.csv (no
# noise) from configs/fit_dogfish/*.toml.
#   scripts/make-fit-fixtures.sh           remake them in place
#   scripts/make-fit-fixtures.sh --check   remake them in a temporary folder and fail if
#                                          any differs from the committed file
#   HILLFIT=PATH                           run that binary instead of building the
#                                          release one
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -n "${HILLFIT:-}" ]; then
  bin=$HILLFIT
else
  cargo build --release -q
  bin=${CARGO_TARGET_DIR:-target}/release/hillfit
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
dest=fixtures/synth
if [ "${1:-}" = --check ]; then dest=$tmp/synth; fi
mkdir -p "$dest/fit_dogfish" "$dest/fit_dogfish_clean"
seed=1
for cfg in configs/fit_dogfish/*.toml; do
  name=$(basename "$cfg" .toml)
  "$bin" synth "$cfg" --noise 0.01 --seed "$seed" --out "$tmp/$name" --quiet > /dev/null
  cp "$tmp/$name/synth.csv" "$dest/fit_dogfish/$name.csv"
  "$bin" synth "$cfg" --out "$tmp/clean_$name" --quiet > /dev/null
  cp "$tmp/clean_$name/synth.csv" "$dest/fit_dogfish_clean/$name.csv"
  seed=$((seed + 1))
done
if [ "${1:-}" = --check ]; then
  for d in fit_dogfish fit_dogfish_clean; do
    diff -r -q "fixtures/synth/$d" "$dest/$d" || {
      echo "error: fixtures/synth/$d differs from what scripts/make-fit-fixtures.sh makes" >&2
      exit 1
    }
  done
  echo "fixtures/synth/fit_dogfish and fit_dogfish_clean are as scripts/make-fit-fixtures.sh makes them"
else
  ls "$dest/fit_dogfish" "$dest/fit_dogfish_clean"
fi
