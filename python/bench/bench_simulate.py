"""Overhead of the Python binding: µs per `simulate(config, trace=False)` call from
Python against `simulate_summary` in Rust, in one session, interleaved, best of rounds
(the machine may be shared: the minimum is the least disturbed figure).

    python python/bench/bench_simulate.py [CONFIG] [N] [ROUNDS]

Builds and runs `python/examples/bench_simulate.rs` with cargo (release profile, as
the wheel); needs hillfit installed in the running Python.
"""

import subprocess
import sys
import timeit
from pathlib import Path

import hillfit

here = Path(__file__).resolve().parent.parent
config = Path(sys.argv[1] if len(sys.argv) > 1 else here.parent / "configs" / "dogfish_1.25.toml").resolve()
n = int(sys.argv[2]) if len(sys.argv) > 2 else 200
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 5

subprocess.run(["cargo", "build", "--quiet", "--release", "--example", "bench_simulate"], cwd=here, check=True)
exe = here / "target" / "release" / "examples" / "bench_simulate"

cfg = hillfit.load_config(config)
hillfit.simulate(cfg, trace=False)
rust, py, py_path = [], [], []
for _ in range(rounds):
    out = subprocess.run([str(exe), str(config), str(n), "3"], capture_output=True, text=True, check=True)
    rust.append(float(out.stdout.split()[0]))
    py.append(min(timeit.repeat(lambda: hillfit.simulate(cfg, trace=False), number=n, repeat=3)) / n * 1e6)
    py_path.append(min(timeit.repeat(lambda: hillfit.simulate(config, trace=False), number=n, repeat=3)) / n * 1e6)
r, p, q = min(rust), min(py), min(py_path)
print(f"config {config.name}, {n} calls per round, best of {rounds} rounds")
print(f"  Rust   simulate_summary(&cfg)                {r:9.2f} µs/call")
print(f"  Python simulate(Config, trace=False)         {p:9.2f} µs/call  ({(p / r - 1) * 100:+.1f} %)")
print(f"  Python simulate(path, trace=False)           {q:9.2f} µs/call  ({(q / r - 1) * 100:+.1f} %, read and parse included)")
