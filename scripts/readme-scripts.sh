#!/usr/bin/env bash
# Every script the README and the guide tell users to run, in quick mode against an already built
# `hillfit` (the test command runs this after `cargo test`): the same commands and
# reports with fewer iterations, so that a script that breaks (an output key gone, a
# fixture that no longer remakes, a benchmark that no longer parses) fails the tests.
#   scripts/readme-scripts.sh           HILLFIT defaults to the binary `cargo test` built,
#                                       ${CARGO_TARGET_DIR:-target}/debug/hillfit
# Each script's output goes to a log, shown when it fails.
set -euo pipefail
cd "$(dirname "$0")/.."
target=${CARGO_TARGET_DIR:-target}
case "$target" in /*) ;; *) target=$PWD/$target ;; esac
export HILLFIT=${HILLFIT:-$target/debug/hillfit} QUICK=1
if [ ! -x "$HILLFIT" ]; then
  echo "error: no hillfit binary at $HILLFIT (run cargo test first, or set HILLFIT)" >&2
  exit 1
fi
command -v python3 > /dev/null || { echo "error: the README scripts need python3" >&2; exit 1; }
work=$(mktemp -d "${TMPDIR:-/tmp}/hillfit-readme-scripts.XXXXXX")
trap 'rm -rf "$work"' EXIT
start=$SECONDS
run() {
  local t0=$SECONDS log
  log="$work/$(echo "$*" | tr -c 'A-Za-z0-9\n' _).log"
  if "$@" > "$log" 2>&1; then
    echo "ok   $* ($((SECONDS - t0)) s)"
  else
    echo "FAIL $* ($((SECONDS - t0)) s); its output:" >&2
    tail -n 40 "$log" >&2
    exit 1
  fi
}
run scripts/real-recordings.sh "$work/real-recordings"
run scripts/recovery-8.sh "$work/recovery-8"
run scripts/readme-figures.sh
run scripts/make-fit-fixtures.sh --check
run scripts/bench.sh simulate
run scripts/bench.sh read-rounds 1
run scripts/bench.sh calcium-rounds 1
echo "README scripts (quick mode): $((SECONDS - start)) s"
