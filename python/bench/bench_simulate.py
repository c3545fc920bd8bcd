"""Overhead of the Python binding: µs per `simulate(config, trace=False)` call from
Python against the same `simulate_summary` call in Rust, in one session.

    python python/bench/bench_simulate.py [CONFIG] [N] [ROUNDS] [--example]

Both are timed in this process and thread, interleaved, by thread CPU time (on a shared
machine wall time mostly measures the other processes), best of ROUNDS rounds of N
calls: `hillfit._hillfit._bench_rust(cfg, N)` runs the N calls inside the extension
with no Python in the loop; the Python side is a loop of N `hillfit.simulate` calls.
With `--example`, also the standalone Rust program `python/examples/bench_simulate.rs`
(release profile, as the wheel; wall time, its own process) for comparison.
"""

import subprocess
import sys
import time
from pathlib import Path

import hillfit
from hillfit import _hillfit

args = [a for a in sys.argv[1:] if not a.startswith("--")]
here = Path(__file__).resolve().parent.parent
config = Path(args[0] if args else here.parent / "configs" / "dogfish_1.25.toml").resolve()
n = int(args[1]) if len(args) > 1 else 50
rounds = int(args[2]) if len(args) > 2 else 20


def cpu(f):
    t = time.thread_time_ns()
    f()
    return (time.thread_time_ns() - t) / n / 1e3


cfg = hillfit.load_config(config)
text = config.read_text()
simulate = hillfit.simulate


def py_loop():
    for _ in range(n):
        simulate(cfg, trace=False)


def py_text_loop():
    for _ in range(n):
        simulate(text, trace=False)


py_loop()
rust, py, py_text = [], [], []
for _ in range(rounds):
    rust.append(cpu(lambda: _hillfit._bench_rust(cfg, n)))
    py.append(cpu(py_loop))
    py_text.append(cpu(py_text_loop))
r, p, q = min(rust), min(py), min(py_text)
print(f"config {config.name}: {n} calls per round, best of {rounds} interleaved rounds, thread CPU time")
print(f"  Rust   simulate_summary(&cfg), in the extension  {r:9.2f} µs/call")
print(f"  Python simulate(Config, trace=False)             {p:9.2f} µs/call  ({(p / r - 1) * 100:+.1f} %)")
print(f"  Python simulate(TOML text, trace=False)          {q:9.2f} µs/call  ({(q / r - 1) * 100:+.1f} %, parsing included)")
if "--example" in sys.argv:
    subprocess.run(["cargo", "build", "--quiet", "--release", "--example", "bench_simulate"], cwd=here, check=True)
    exe = here / "target" / "release" / "examples" / "bench_simulate"
    out = [float(subprocess.run([str(exe), str(config), str(n), "3"], capture_output=True, text=True,
                                check=True).stdout.split()[0]) for _ in range(5)]
    print(f"  Rust   examples/bench_simulate (own process, wall) {min(out):7.2f} µs/call")
