"""Independent forward runs in a pool of worker processes: the pattern that dask's
`delayed` and ray's `remote` follow on a cluster. Each task's config is a dict (plain
data, so it pickles) and each returns plain numbers.

    python python/examples/pool.py
"""

from concurrent.futures import ProcessPoolExecutor

import hillfit

# The dogfish 1.25 Hz row of L&W Table 1 (configs/dogfish_1.25.toml) as a dict.
BASE = {
    "muscle": {"name": "dogfish 1.25 Hz", "p0": 60.0, "l0": 7.3},
    "activation": {"model": "twitch", "tau1": 0.035, "tau2": 0.1, "k": 0.19, "n": 2.8},
    "protocol": {"frequency": 1.25, "amplitude_pp": 0.12, "phase": 5.0, "duty": 0.121,
                 "stim_frequency": 22.0, "cycles": 2, "stimulated_cycles": [0]},
}


def power_at(amplitude):
    cfg = {**BASE, "protocol": {**BASE["protocol"], "amplitude_pp": amplitude}}
    r = hillfit.simulate(cfg, trace=False)
    return amplitude, r["power"], r["efficiency"]


if __name__ == "__main__":
    amplitudes = [0.04, 0.08, 0.12, 0.16, 0.20]
    with ProcessPoolExecutor(max_workers=2) as pool:
        for a, power, eff in pool.map(power_at, amplitudes):
            print(f"amplitude {a:.2f} L0: power {power:.6f} P0·L0/s, efficiency {eff:.4f}")
