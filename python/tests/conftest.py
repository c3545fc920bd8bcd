"""Shared helpers: the repository, the `hillfit` binary and CSV reading that keeps
every digit (Python's float() of Rust's shortest round-trip output is the same f64)."""

import csv
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
CONFIGS = REPO / "configs"
FIXTURES = REPO / "fixtures"


def _find_cli():
    env = os.environ.get("HILLFIT_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "hillfit"
        if p.exists():
            return str(p)
    return shutil.which("hillfit")


@pytest.fixture(scope="session")
def cli_bin():
    b = _find_cli()
    if b is None:
        if os.environ.get("HILLFIT_REQUIRE_CLI") == "1":
            pytest.fail("no hillfit binary (set HILLFIT_BIN or run cargo build)")
        pytest.skip("no hillfit binary (set HILLFIT_BIN or run cargo build)")
    return b


@pytest.fixture
def cli(cli_bin, tmp_path):
    """Run `hillfit ARGS` with --out in a fresh folder; returns (rc, stdout, stderr, out)."""
    counter = [0]

    def run(*args, check=True):
        counter[0] += 1
        out = tmp_path / f"out{counter[0]}"
        p = subprocess.run(
            [cli_bin, "--quiet", "--out", str(out), *map(str, args)],
            capture_output=True,
            text=True,
            cwd=REPO,
        )
        if check and p.returncode != 0:
            raise AssertionError(f"hillfit {' '.join(map(str, args))} failed ({p.returncode}): {p.stderr}")
        return p.returncode, p.stdout, p.stderr, out

    return run


def read_csv(path):
    """Columns of a CSV as float arrays (NaN for empty cells), strings where not numbers."""
    with open(path, newline="") as f:
        # `#` lines are comments (synth.csv's units line).
        rows = [r for r in csv.reader(f) if not (r and r[0].startswith("#"))]
    head, body = rows[0], rows[1:]
    out = {}
    for j, name in enumerate(head):
        cells = [r[j] for r in body]
        try:
            out[name] = np.array([float(c) if c != "" else np.nan for c in cells])
        except ValueError:
            out[name] = cells
    return out


def read_json(path):
    with open(path) as f:
        return json.load(f)


def same(a, b):
    """Bit for bit: equal arrays with NaN where the other has NaN."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def cli_message(stderr):
    """The message `hillfit` prints after `error: `."""
    lines = stderr.strip()
    assert lines.startswith("error: "), stderr
    return lines[len("error: "):]
