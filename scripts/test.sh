#!/usr/bin/env bash
# The test command: the Rust workspace, then the README's scripts in quick mode
# (scripts/readme-scripts.sh), then the Python package (python/) built into a throwaway
# virtual environment and tested with pytest against the `hillfit` binary that
# `cargo test` built.
#   scripts/test.sh                    everything; the Python part is skipped, with a
#                                      message, where Python 3.9+, pip or venv is missing
#   REQUIRE_PYTHON=1 scripts/test.sh   a missing Python fails instead (CI)
#   PYTHON=python3.12 scripts/test.sh  another interpreter
#   scripts/test.sh --python-only      the Python part only (the debug `hillfit` of cargo's
#                                      target directory, CARGO_TARGET_DIR included, must exist)
#   scripts/readme-scripts.sh          the README scripts only (after cargo test)
# Other arguments go to pytest (e.g. `-k sweep`).
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "${1:-}" = --python-only ]; then
  shift
else
  echo "== cargo test --workspace"
  cargo test --workspace
  echo "== README scripts, quick mode (scripts/readme-scripts.sh)"
  scripts/readme-scripts.sh
fi

echo "== python: pip install ./python, pytest python/tests"
skip() {
  if [ "${REQUIRE_PYTHON:-0}" = 1 ]; then
    echo "error: $1; the Python tests cannot run (REQUIRE_PYTHON=1)" >&2
    exit 1
  fi
  echo "skipping the Python tests: $1 (set REQUIRE_PYTHON=1 to make this an error)"
  exit 0
}
py=${PYTHON:-python3}
command -v "$py" >/dev/null 2>&1 || skip "no $py on PATH"
"$py" -c 'import sys; sys.exit(sys.version_info < (3, 9))' || skip "$py is older than 3.9"
"$py" -m pip --version >/dev/null 2>&1 || skip "no pip for $py"
start=$(date +%s)
venv=$(mktemp -d "${TMPDIR:-/tmp}/hillfit-venv.XXXXXX")
trap 'rm -rf "$venv"' EXIT
"$py" -m venv "$venv" >/dev/null 2>&1 || skip "$py -m venv failed (is the venv module installed?)"
# As if activated: the build backend runs the `maturin` executable from PATH.
export PATH="$venv/bin:$PATH" VIRTUAL_ENV="$venv"
pip=("$venv/bin/python" -m pip --disable-pip-version-check --quiet)
"${pip[@]}" install maturin pytest numpy
# maturin is already in the environment: no second, isolated download of it.
"${pip[@]}" install --no-build-isolation ./python
built=$(date +%s)
# pytest from the repository root, so that python/hillfit (without the compiled
# extension) does not shadow the installed package.
# The binary `cargo test` built, wherever the target directory is (CARGO_TARGET_DIR,
# a build.target-dir setting): cargo says.
target=$(cargo metadata --format-version 1 --no-deps 2>/dev/null | "$py" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])' || echo "$PWD/target")
HILLFIT_BIN="$target/debug/hillfit" HILLFIT_REQUIRE_CLI=1 \
  "$venv/bin/pytest" -q -p no:cacheprovider python/tests "$@"
end=$(date +%s)
echo "python part: $((end - start)) s (venv and wheel $((built - start)) s, pytest $((end - built)) s)"
