"""The guide's Python examples run as printed and give the library's numbers."""

import subprocess
import sys
from pathlib import Path

import hillfit

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_the_pool_example_gives_what_one_process_gives():
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "pool.py")], capture_output=True, text=True, check=True, timeout=300
    ).stdout.splitlines()
    assert len(out) == 5, out
    import importlib.util

    spec = importlib.util.spec_from_file_location("pool", EXAMPLES / "pool.py")
    pool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pool)
    a, power, eff = pool.power_at(0.12)
    assert f"amplitude 0.12 L0: power {power:.6f} P0·L0/s, efficiency {eff:.4f}" in out
    # The dict is the bundled config: the same numbers as the file.
    one = hillfit.simulate(Path(__file__).resolve().parents[2] / "configs" / "dogfish_1.25.toml", trace=False)
    assert (power, eff) == (one["power"], one["efficiency"])


def test_the_readme_example_writes_nothing_where_it_runs(tmp_path):
    """dogfish.py (run from the repository root, as the README says) writes its plot and
    synthetic trace into a temporary folder it names, not into the working folder."""
    root = Path(__file__).resolve().parents[2]
    before = sorted(p.name for p in root.iterdir())
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "dogfish.py")], cwd=root, capture_output=True, text=True, check=True,
        timeout=300,
    ).stdout
    assert sorted(p.name for p in root.iterdir()) == before, "the example wrote into the repository"
    assert "| 1.25 |" in out, out
