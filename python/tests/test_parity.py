"""Python against the `hillfit` command, field for field: every key of summary.json,
estimate.json and fit.json (but the provenance the command adds), in the file's order,
and every column of trace.csv, estimate.csv and table.csv, on every bundled config, a
config with a `[passive]` element, a fit with passive constants free, and calcium
activation configs (MODEL.md §11) as dicts and files."""

import math

import numpy as np
import pytest

import hillfit
from conftest import CONFIGS, FIXTURES, REPO, cli_message, read_csv, read_json, same

# What the command adds to a JSON output about the run, not about the result.
PROVENANCE = {"hillfit_version", "config_sha256", "energetics"}
PASSIVE = CONFIGS / "workloopR_muscle.toml"
ALL_CONFIGS = sorted(CONFIGS.rglob("*.toml"))


def same_json(got, want, where="result", ordered=True):
    """A Python value against a JSON one: dicts key for key (in the file's order unless
    `ordered` is false: fit.json's keys are sorted), numbers bit for bit and of the same
    type (None for null), lists item for item."""
    if isinstance(want, dict):
        assert isinstance(got, dict), where
        if ordered:
            assert list(got) == list(want), where
        else:
            assert sorted(got) == sorted(want), where
        for k in want:
            same_json(got[k], want[k], f"{where}[{k!r}]", ordered)
    elif isinstance(want, list):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want)):
            same_json(g, w, f"{where}[{i}]", ordered)
    elif want is None:
        assert got is None or (isinstance(got, float) and math.isnan(got)), where
    else:
        assert got == want and type(got) is type(want), (where, got, want)


def same_records(columns, records, where):
    """A dict of columns against a JSON list of records."""
    assert list(columns) == list(records[0]), where
    for k in records[0]:
        want = [np.nan if r[k] is None else r[k] for r in records]
        assert same(columns[k], want), f"{where}[{k!r}]"


def without_provenance(j):
    return {k: v for k, v in j.items() if k not in PROVENANCE}


def check_trace(got, csv_path):
    want = read_csv(csv_path)
    assert list(got) == list(want), csv_path
    for k, v in want.items():
        assert same(got[k], v), k


@pytest.mark.parametrize("path", ALL_CONFIGS, ids=lambda p: str(p.relative_to(CONFIGS)))
def test_simulate_every_bundled_config(cli, path):
    rc, _, err, out = cli("simulate", path, check=False)
    if rc != 0:
        # Not a plain config (a fit, sweep or design file): refused in the same words.
        assert rc == 2, err
        with pytest.raises(hillfit.HillfitError) as e:
            hillfit.simulate(str(path))
        assert str(e.value) == cli_message(err)
        return
    want = without_provenance(read_json(out / "summary.json"))
    got = hillfit.simulate(str(path))
    assert list(got) == list(want) + ["trace"]
    for k, v in want.items():
        if k == "cycles":
            same_records(got[k], v, k)
        else:
            same_json(got[k], v, k)
    check_trace(got["trace"], out / "trace.csv")


def test_bundled_configs_include_plain_and_passive_ones(cli):
    """The parametrised test above covers simulations, not only refusals."""
    names = {p.name for p in ALL_CONFIGS}
    assert {"dogfish_1.25.toml", "workloopR_muscle.toml"} <= names
    *_, out = cli("simulate", PASSIVE)
    assert {"passive_work", "passive_heat", "total_work", "total_power"} <= set(read_json(out / "summary.json"))
    got = hillfit.simulate(PASSIVE)
    assert {"passive_work", "passive_heat", "total_work", "total_power"} <= set(got)
    assert {"passive_force", "total_force"} <= set(got["trace"])


@pytest.mark.parametrize(
    "data, config",
    [
        (FIXTURES / "synth" / "dogfish_1.25_noise0.01_seed1.csv", CONFIGS / "dogfish_1.25.toml"),
        (FIXTURES / "workloopR" / "workloop.ddf", PASSIVE),
    ],
    ids=["dogfish", "passive"],
)
def test_estimate_field_for_field(cli, data, config):
    *_, out = cli("estimate", data, "--config", config)
    want = without_provenance(read_json(out / "estimate.json"))
    got = hillfit.estimate(data, config)
    assert list(got) == list(want) + ["trace"]
    same_json({k: got[k] for k in want}, want)
    check_trace(got["trace"], out / "estimate.csv")
    if config == PASSIVE:
        assert {"passive_work", "total_work"} <= set(got)


def _write_passive_fit(cli, tmp_path):
    """A synthetic trial of the dogfish muscle with a passive element, and a short fit
    of K and three passive constants to it (a few iterations: parity, not accuracy)."""
    muscle = (CONFIGS / "dogfish_1.25.toml").read_text()
    passive = "\n[passive]\nk_pe = 0.05\ns_pe = 12.0\nl_slack = -0.02\nc_pe = 0.01\n"
    truth = tmp_path / "truth.toml"
    truth.write_text(muscle + passive + "\n[output]\ndt = 0.002\n")
    *_, synth_out = cli("synth", truth, "--noise", "0.005", "--seed", "3")
    (tmp_path / "trial.csv").write_bytes((synth_out / "synth.csv").read_bytes())
    fit = tmp_path / "fit.toml"
    fit.write_text(
        '[muscle]\nname = "dogfish 1.25 Hz"\n'
        "[activation]\nk = 0.2\n"
        "[passive]\nk_pe = 0.04\ns_pe = 12.0\nl_slack = -0.02\nc_pe = 0.012\n"
        '[fit]\nfree = ["k", "k_pe", "c_pe", "s_pe"]\nstarts = 1\nseed = 1\nmax_iters = 25\n'
        '[[trial]]\ndata = "trial.csv"\nfrequency = 1.25\n'
    )
    return fit


def test_fit_with_passive_constants_free(cli, tmp_path):
    fit = _write_passive_fit(cli, tmp_path)
    *_, out = cli("fit", fit)
    got = hillfit.fit(fit, threads=1)
    # table.csv: every column, free passive constants and their SEs included.
    want = read_csv(out / "table.csv")
    assert list(got["table"]) == list(want)
    for k in ["k_pe", "c_pe", "s_pe", "k_pe_se", "c_pe_se", "s_pe_se", "k_se"]:
        assert k in want, k
    raw = (out / "table.csv").read_text().splitlines()
    for k, v in want.items():
        if k == "group":
            assert list(got["table"][k]) == [line.split(",")[0] for line in raw[1:]]
        elif k == "converged":
            assert [str(bool(x)).lower() for x in got["table"][k]] == v
        else:
            assert same(got["table"][k], v), k
    assert got["table_md"] == (out / "table.md").read_text()
    # fit.json: every field, among Python's own keys (table, se, correlations, table_md).
    fit_json = without_provenance(read_json(out / "fit.json"))
    assert set(fit_json) <= set(got)
    for k, v in fit_json.items():
        same_json(got[k], v, k, ordered=False)
    g = got["table"]["group"][0]
    assert set(got["se"][g]) == {"k", "k_pe", "c_pe", "s_pe"}


# The calcium activation model (MODEL.md §11.1–11.2): a dict config with the buffer
# and depletion, the same config as a file for the command.
CALCIUM = {
    "muscle": {"name": "calcium parity"},
    "activation": {
        "model": "calcium",
        "tau_r": 0.003,
        "tau_d": 0.025,
        "rho": 3.0,
        "tau_on": 0.04,
        "tau_off": 1.5,
        "release_use": 0.15,
        "release_recovery": 0.25,
        "k": 0.35,
        "n": 3.0,
    },
    "protocol": {"frequency": 4.0, "amplitude_pp": 0.05, "duty": 0.3, "stim_frequency": 80.0, "cycles": 3,
                 "stimulated_cycles": "all"},
}


def _toml(d):
    """A nested dict of the simple values above as TOML text."""
    def value(v):
        if isinstance(v, str):
            return f'"{v}"'
        return repr(v)
    return "".join(f"[{t}]\n" + "".join(f"{k} = {value(v)}\n" for k, v in kv.items()) + "\n" for t, kv in d.items())


def _calcium_file(tmp_path, d=CALCIUM, name="calcium.toml"):
    p = tmp_path / name
    p.write_text(_toml(d))
    return p


@pytest.mark.parametrize("depletion", [True, False], ids=["depletion", "buffer_only"])
def test_simulate_a_calcium_dict_field_for_field(cli, tmp_path, depletion):
    d = {**CALCIUM, "activation": {**CALCIUM["activation"], "release_use": 0.15 if depletion else 0.0}}
    path = _calcium_file(tmp_path, d)
    *_, out = cli("simulate", path)
    want = without_provenance(read_json(out / "summary.json"))
    assert "peak_act" in want
    for config in (d, str(path), hillfit.load_config(d)):
        got = hillfit.simulate(config)
        assert list(got) == list(want) + ["trace"]
        for k, v in want.items():
            if k == "cycles":
                same_records(got[k], v, k)
            else:
                same_json(got[k], v, k)
        check_trace(got["trace"], out / "trace.csv")
    trace = got["trace"]
    assert "buffer" in trace and ("release" in trace) == depletion
    assert list(trace)[15:] == (["buffer", "release"] if depletion else ["buffer"])
    assert np.all((trace["buffer"] >= 0) & (trace["buffer"] < 1)) and np.all(trace["gate"] == 0)
    assert got["peak_act"] >= trace["act"].max()


def test_synth_estimate_and_sweep_on_a_calcium_config(cli, tmp_path):
    path = _calcium_file(tmp_path)
    *_, out = cli("synth", path, "--noise", "0.003", "--seed", "5")
    want = read_csv(out / "synth.csv")
    got = hillfit.synth(CALCIUM, noise=0.003, seed=5)
    for k in ["time", "length", "force"]:
        assert same(got[k], want[k]), k
    assert same(got["stim"].astype(float), want["stim"])
    data = out / "synth.csv"
    *_, est = cli("estimate", data, "--config", path)
    want = without_provenance(read_json(est / "estimate.json"))
    got = hillfit.estimate(data, CALCIUM)
    same_json({k: got[k] for k in want}, want)
    check_trace(got["trace"], est / "estimate.csv")
    # A sweep around the calcium base, with calcium keys per frequency.
    sweep = _toml(CALCIUM) + (
        "[sweep]\nfrequency = [2.0, 4.0]\nduty = [0.2, 0.3]\nphase = [0.0, 10.0]\n\n"
        '[sweep.activation."2"]\ntau_d = 0.04\nrelease_use = 0.05\n'
    )
    sp = tmp_path / "sweep.toml"
    sp.write_text(sweep)
    *_, sw = cli("sweep", sp)
    want = read_csv(sw / "sweep.csv")
    got = hillfit.sweep(sp, threads=2)
    for k, v in want.items():
        assert same(got["table"][k], v), k
    assert np.all(np.isfinite(got["work"]))


def test_a_calcium_config_is_written_with_its_own_keys_and_reads_back():
    cfg = hillfit.load_config(CALCIUM)
    text = cfg.to_toml()
    for k in ["tau1", "tau2", "gate_width"]:
        assert f"\n{k} =" not in text, text
    for k in ["tau_r", "rho", "release_use", "release_recovery"]:
        assert f"\n{k} =" in text, text
    back = hillfit.load_config(text)
    assert back.to_toml() == text
    assert hillfit.simulate(back, trace=False)["work"] == hillfit.simulate(CALCIUM, trace=False)["work"]
    twitch = hillfit.load_config(CONFIGS / "dogfish_1.25.toml").to_toml()
    assert "\ntau1 =" in twitch and "\nrho =" not in twitch and "\nrelease_use =" not in twitch


@pytest.mark.parametrize(
    "activation, key, model",
    [
        ({"model": "calcium", "tau1": 0.03}, "tau1", "calcium"),
        ({"model": "calcium", "gate_width": 0.01}, "gate_width", "calcium"),
        ({"model": "twitch", "rho": 2.0}, "rho", "twitch"),
        ({"release_use": 0.2}, "release_use", "twitch"),
    ],
    ids=["calcium_tau1", "calcium_gate_width", "twitch_rho", "default_release_use"],
)
def test_keys_of_the_other_model_are_refused_as_the_command_refuses_them(cli, tmp_path, activation, key, model):
    d = {"activation": activation}
    path = _calcium_file(tmp_path, d, "bad.toml")
    rc, _, err, _ = cli("simulate", path, check=False)
    assert rc == 2, err
    message = cli_message(err)
    assert f"activation.{key}" in message and f'activation.model = "{model}"' in message, message
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.simulate(d)
    assert f"activation.{key}" in str(e.value) and f'activation.model = "{model}"' in str(e.value)
    # The same text from a file, word for word.
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.simulate(str(path))
    assert str(e.value) == message


@pytest.mark.parametrize("velocity", [2.0, -1.5])
def test_simulate_an_isovelocity_ramp_field_for_field(cli, tmp_path, velocity):
    """MODEL.md §12: a ramp config as a file and as a dict gives the command's
    summary.json (ramp_force, ramp_ce_velocity, power None) and trace.csv."""
    d = {"protocol": {"kind": "isovelocity", "ramp_velocity": velocity, "ramp_duration": 0.04}}
    path = tmp_path / "ramp.toml"
    path.write_text(_toml(d))
    _, _, _, out = cli("simulate", path)
    want = without_provenance(read_json(out / "summary.json"))
    assert want["power"] is None and want["cycles"] == []
    for got in (hillfit.simulate(str(path)), hillfit.simulate(d)):
        assert list(got) == list(want) + ["trace"]
        for k, v in want.items():
            same_json(got[k], v, k)
        check_trace(got["trace"], out / "trace.csv")
