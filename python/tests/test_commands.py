"""Every function against the `hillfit` command on the bundled configs and fixtures:
the same numbers, bit for bit (the same library calls on the same inputs)."""

import numpy as np
import pytest

import hillfit
from conftest import CONFIGS, DATA, FIXTURES, read_csv, read_json, same

BUNDLED = ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block", "calcium_train"]
SUMMARY_KEYS = ["work", "heat", "energy", "efficiency", "power", "peak_force", "n_pulses"]


@pytest.mark.parametrize("name", BUNDLED)
def test_simulate_matches_cli(cli, name):
    cfg = CONFIGS / f"{name}.toml"
    *_, out = cli("simulate", cfg)
    want = read_json(out / "summary.json")
    got = hillfit.simulate(str(cfg))
    for k in SUMMARY_KEYS:
        assert got[k] == want[k], k
    assert got["si"] == want["si"]
    for k in ["work", "heat", "energy"]:
        assert same(got["cycles"][k], [c[k] for c in want["cycles"]])
    assert same(got["cycles"]["efficiency"], [np.nan if c["efficiency"] is None else c["efficiency"] for c in want["cycles"]])
    assert got["solver"] == {k: v for k, v in want["solver"].items()}
    trace = read_csv(out / "trace.csv")
    assert list(got["trace"]) == list(trace)
    for k, v in trace.items():
        assert same(got["trace"][k], v), k
    # The summary does not depend on whether a trace is taken.
    lean = hillfit.simulate(str(cfg), trace=False)
    assert "trace" not in lean
    assert all(lean[k] == got[k] for k in SUMMARY_KEYS)


def test_synth_matches_cli(cli):
    cfg = CONFIGS / "dogfish_1.25.toml"
    *_, out = cli("synth", cfg, "--noise", "0.01", "--seed", "1")
    want = read_csv(out / "synth.csv")
    got = hillfit.synth(cfg, noise=0.01, seed=1)
    for k in ["time", "length", "force"]:
        assert same(got[k], want[k]), k
    assert same(got["stim"].astype(float), want["stim"])
    # The bundled fixture is this very file.
    fixture = read_csv(FIXTURES / "synth" / "dogfish_1.25_noise0.01_seed1.csv")
    assert same(got["force"], fixture["force"])


def test_estimate_matches_cli(cli):
    data = FIXTURES / "synth" / "dogfish_1.25_noise0.01_seed1.csv"
    cfg = CONFIGS / "dogfish_1.25.toml"
    *_, out = cli("estimate", data, "--config", cfg)
    want_rows = read_csv(out / "estimate.csv")
    want = read_json(out / "estimate.json")
    got = hillfit.estimate(data, cfg)
    for k in ["work", "heat", "energy", "efficiency", "clamped_samples"]:
        assert got[k] == want[k], k
    assert got["si"] == want["si"]
    for k, v in want_rows.items():
        assert same(got["trace"][k], v), k
    # A trace dict (read_trace or synth) gives the same as the path.
    again = hillfit.estimate(hillfit.read_trace(data), cfg)
    assert same(again["trace"]["act"], got["trace"]["act"])
    fresh = hillfit.estimate(hillfit.synth(cfg, noise=0.01, seed=1), cfg)
    assert same(fresh["trace"]["act"], got["trace"]["act"]) and fresh["work"] == got["work"]


@pytest.mark.parametrize("cycles", ["lo", "p2p", "t2t"])
def test_analyze_matches_cli(cli, cycles):
    data = FIXTURES / "workloopR" / "workloop.ddf"
    *_, out = cli("analyze", data, "--cycles", cycles, "--gear-ratio", "2")
    want = read_csv(out / "cycles.csv")
    got = hillfit.analyze(data, cycles=cycles, gear_ratio=2)
    for k, v in want.items():
        assert same(got[k], v), k
    # From the read_trace dict: the same cycles.
    again = hillfit.analyze(hillfit.read_trace(data), cycles=cycles, gear_ratio=2)
    assert same(again["work_j"], got["work_j"]) and same(again["mean_fv_power_w"], got["mean_fv_power_w"])


def test_isometric_matches_cli(cli):
    files = [FIXTURES / "workloopR" / "twitch.ddf", FIXTURES / "workloopR" / "tetanus.ddf"]
    *_, out = cli("isometric", *files, "--rising", "10,50,90", "--relaxing", "90,50,10")
    want = read_csv(out / "isometric.csv")
    got = hillfit.isometric(files, rising=(10, 50, 90), relaxing=(90, 50, 10))
    for k, v in want.items():
        if isinstance(v, list):
            assert list(got[k]) == v, k
        else:
            assert same(got[k], v), k
    one = hillfit.isometric(files[0])
    *_, out = cli("isometric", files[0])
    want = read_csv(out / "isometric.csv")
    for k, v in want.items():
        assert (one[k] == v[0]) if isinstance(v, list) else same([one[k]], v), k


def test_read_trace_csv_and_ddf():
    ddf = hillfit.read_trace(FIXTURES / "workloopR" / "workloop.ddf")
    assert ddf["length_unit"] == "mm" and ddf["force_unit"] == "mN"
    assert ddf["cycle_frequency"] == 28.0 and ddf["sample_rate"] == 10000.0
    assert ddf["time"].shape == ddf["force"].shape == ddf["stim"].shape
    path = FIXTURES / "synth" / "dogfish_1.25_noise0.01_seed1.csv"
    csv = hillfit.read_trace(path)
    want = read_csv(path)
    assert same(csv["time"], want["time"]) and same(csv["force"], want["force"])
    # hillfit synth's units line: L0 and P0, with the muscle's L0 and P0.
    assert (csv["length_unit"], csv["force_unit"], csv["l0_mm"], csv["p0_n"]) == ("L0", "P0", 7.3, 60.0)
    # A trace dict carries them back into analyze: work in joules, as the file gives.
    assert hillfit.analyze(csv, frequency=1.25)["work_j"][0] == hillfit.analyze(path, frequency=1.25)["work_j"][0]
    # Data options: the [data] table, normalised with the config's muscle.
    n = hillfit.read_trace(path, CONFIGS / "dogfish_1.25.toml", force_unit="N", gear_ratio=2.0)
    assert np.allclose(n["force_p0"], want["force"] / 60.0 * 2.0, rtol=0, atol=1e-15)
    assert n["pulses"].size == 3 and n["train_onsets"].size == 1


def test_read_trace_and_estimate_leave_out_the_ddf_end_of_record_row(cli):
    ddf = FIXTURES / "workloopR" / "workloop.ddf"
    tr = hillfit.read_trace(ddf)
    # The file has 3244 rows; the last (every channel 0 V) is the DMC's artefact.
    assert tr["dropped_artefact_rows"] == 1 and tr["time"].size == 3243
    assert tr["time"][-1] == 0.3242 and tr["length"][-1] != 0.0
    assert any("artefact" in n and "workloop.ddf" in n for n in tr["notes"])
    csv = hillfit.read_trace(FIXTURES / "synth" / "dogfish_1.25_noise0.01_seed1.csv")
    assert csv["dropped_artefact_rows"] == 0 and csv["notes"] == []
    # estimate from the path, as the command: the same 3243 samples.
    cfg = CONFIGS / "workloopR_muscle.toml"
    *_, out = cli("estimate", ddf, "--config", cfg)
    want = read_csv(out / "estimate.csv")
    got = hillfit.estimate(ddf, cfg)
    assert same(got["trace"]["t"], want["t"]) and got["trace"]["t"].size == 3243
    # analyze keeps workloopR's rows: the same cycles from the path and the dict.
    assert same(hillfit.analyze(ddf)["work_j"], hillfit.analyze(tr)["work_j"])


def test_fit_matches_cli(cli):
    cfg = DATA / "fit_small.toml"
    *_, out = cli("fit", cfg)
    want = read_csv(out / "table.csv")
    got = hillfit.fit(cfg, threads=2)
    table = got["table"]
    assert list(table) == list(want)
    for k, v in want.items():
        if k == "group":
            assert table[k] == read_csv_raw(out / "table.csv", k)
        elif k == "converged":
            assert [str(bool(x)).lower() for x in table[k]] == read_csv_raw(out / "table.csv", k)
        else:
            assert same(table[k], v), k
    assert (out / "table.md").read_text() == got["table_md"]
    fit_json = read_json(out / "fit.json")
    assert got["groups"] == fit_json["groups"]
    # An L&W gate caps Act at 1/(1 + K^n) (MODEL.md §11.3).
    g0 = got["groups"][0]
    cap = 1 / (1 + g0["values"]["k"] ** g0["values"]["n"])
    assert g0["act_at_full_activator"] == pytest.approx(cap, rel=1e-12)
    g = table["group"][0]
    assert set(got["se"][g]) == {"k", "n"}
    c = got["correlations"][g]
    assert c["parameters"] == ["k", "n"] and c["matrix"].shape == (2, 2)
    assert c["matrix"][0, 1] == pytest.approx(fit_json["groups"][0]["corr_k_n"], abs=1e-12)


def read_csv_raw(path, column):
    import csv

    with open(path, newline="") as f:
        r = list(csv.DictReader(f))
    return [row[column] for row in r]


def test_sweep_matches_cli(cli):
    cfg = DATA / "sweep_small.toml"
    *_, out = cli("sweep", cfg)
    want = read_csv(out / "sweep.csv")
    got = hillfit.sweep(cfg, threads=2)
    for k, v in want.items():
        assert same(got["table"][k], v), k
    assert got["power"].shape == (2, 3, 4)
    assert same(got["power"].ravel(), want["power"])
    assert same(got["duty"], [0.1, 0.2, 0.3])


def test_sweep_with_a_passive_element_matches_cli(cli, tmp_path):
    """A sweep file takes `[passive]`: both front ends give passive_work and total_work."""
    cfg = tmp_path / "passive.toml"
    passive = "[passive]\nk_pe = 0.1\ns_pe = 20.0\nl_slack = -0.02\nc_pe = 0.001\n\n"
    cfg.write_text(passive + (DATA / "sweep_small.toml").read_text())
    *_, out = cli("sweep", cfg)
    want = read_csv(out / "sweep.csv")
    assert list(want)[-2:] == ["passive_work", "total_work"]
    got = hillfit.sweep(cfg, threads=2)
    assert list(got["table"])[-2:] == ["passive_work", "total_work"]
    for k, v in want.items():
        assert same(got["table"][k], v), k
    assert got["passive_work"].shape == (2, 3, 4)
    assert np.all(got["passive_work"] != 0.0)


def test_sweep_axes_as_arguments():
    """A plain config and axes as arguments: the same conditions as a sweep file."""
    cfg = CONFIGS / "dogfish_1.25.toml"
    got = hillfit.sweep(cfg, duty=[0.1, 0.121], phase={"from": 0.0, "to": 10.0, "steps": 3})
    assert got["power"].shape == (1, 2, 3)
    assert same(got["frequency"], [1.25]) and same(got["phase"], [0.0, 5.0, 10.0])
    one = hillfit.simulate(cfg, trace=False)
    assert got["power"][0, 1, 1] == one["power"]
    assert got["efficiency"][0, 1, 1] == one["efficiency"]


def test_design_matches_cli(cli):
    cfg = CONFIGS / "design_dogfish.toml"
    *_, out = cli("design", cfg)
    want = read_csv(out / "compare.csv")
    got = hillfit.design(cfg, threads=2)
    assert list(got["parameters"]) == want["parameter"]
    assert same(got["chosen_se"], want["chosen_se"])
    assert same(got["baseline_se"], want["baseline_se"])
    steps = read_csv(out / "design.csv")
    assert same(got["candidates"].astype(float), steps["candidate"])
    assert got["correlations"].shape == (4, 4)
