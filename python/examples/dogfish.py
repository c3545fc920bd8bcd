"""The README example: simulate L&W's dogfish 1.25 Hz row, plot force and the work
loop, fit tau1, tau2, K and n back from a synthetic trace, show the Table 1 row.
Run from the repository root: python python/examples/dogfish.py
It writes its files (the plot, the synthetic trace) into a new temporary folder, whose
path it prints: nothing lands in the repository."""

import tempfile
from pathlib import Path

import numpy as np

import hillfit

out = Path(tempfile.mkdtemp(prefix="hillfit-example-"))

# 1. Simulate the dogfish 1.25 Hz row (L&W Table 1; Fig. 3's duty 0.121, phase 5 %).
r = hillfit.simulate("configs/dogfish_1.25.toml")
print(f"work {r['work']:.6f} P0·L0 = {r['si']['work_j'] * 1e3:.4f} mJ, "
      f"efficiency {r['efficiency']:.4f}, power {r['si']['power_w'] * 1e3:.4f} mW, "
      f"peak force {r['peak_force']:.4f} P0, {r['n_pulses']} pulses")
tr = r["trace"]  # numpy arrays: t (s), l_mtu (L0), force (P0), gate (0/1), ...

# 2. Force against time and the work loop, with matplotlib if it is installed.
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no plot")
else:
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
    a.plot(tr["t"], tr["force"])
    a.set(xlabel="time (s)", ylabel="force (P0)", title="dogfish 1.25 Hz")
    on = tr["gate"] == 1
    b.plot(tr["l_mtu"], tr["force"])
    b.plot(tr["l_mtu"][on], tr["force"][on], ".", ms=3, label="Ca²⁺ gate open")
    b.set(xlabel="MTU length change (L0)", ylabel="force (P0)", title="work loop")
    b.legend()
    fig.tight_layout()
    fig.savefig(out / "dogfish_1.25.png", dpi=120)
    print(f"wrote {out / 'dogfish_1.25.png'}")

# 3. A synthetic measured trace (force noise SD 0.01 P0), written as hillfit's CSV ...
s = hillfit.synth("configs/dogfish_1.25.toml", noise=0.01, seed=1)
np.savetxt(out / "synth_1.25.csv", np.column_stack([s["time"], s["length"], s["force"], s["stim"]]),
           delimiter=",", header="time,length,force,stim", comments="", fmt="%.17g")

# ... and tau1, tau2, K, n fitted back to it, started 30 % off (a FIT.toml as a dict).
fitted = hillfit.fit({
    "muscle": {"name": "dogfish 1.25 Hz", "p0": 60.0, "l0": 7.3, "vmax": 3.8, "g": 4.0,
               "s_l": 16.0, "s_h": 22.0, "x0": 0.15},
    "activation": {"tau1": 0.0455, "tau2": 0.07, "k": 0.247, "n": 1.96},
    "fit": {"free": ["tau1", "tau2", "k", "n"], "starts": 2, "seed": 1},
    "trial": [{"data": "synth_1.25.csv", "frequency": 1.25}],
}, base_dir=out)

# 4. The Table 1 row (truth: tau1 0.035 s, tau2 0.1 s, K 0.19, n 2.8).
print(fitted["table_md"], end="")
t = fitted["table"]
print("K–n correlation", np.round(fitted["correlations"]["1.25"]["matrix"][2, 3], 3),
      "| RMSE", np.round(t["rmse"][0], 5), "P0")
