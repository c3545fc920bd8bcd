"""Python against the `hillfit` command, field for field: every key of summary.json,
estimate.json and fit.json (but the provenance the command adds), in the file's order,
and every column of trace.csv, estimate.csv and table.csv, on every bundled config, a
config with a `[passive]` element, and a fit with passive constants free."""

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
