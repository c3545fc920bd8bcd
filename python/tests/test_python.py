"""Config forms, errors with the command's messages, threads, progress, Ctrl-C, panics."""

import os
import signal
import sys
import threading
import time

import numpy as np
import pytest

import hillfit
from conftest import CONFIGS, DATA, FIXTURES, cli_message, same

DOGFISH = CONFIGS / "dogfish_1.25.toml"


def _toml_dict(path):
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        tomllib = pytest.importorskip("tomli")
    with open(path, "rb") as f:
        return tomllib.load(f)


def test_config_forms_agree():
    text = DOGFISH.read_text()
    forms = [DOGFISH, str(DOGFISH), text, _toml_dict(DOGFISH), hillfit.load_config(DOGFISH)]
    results = [hillfit.simulate(c) for c in forms]
    for r in results[1:]:
        assert r["work"] == results[0]["work"] and r["heat"] == results[0]["heat"]
        assert same(r["trace"]["force"], results[0]["trace"]["force"])
    cfg = hillfit.load_config(text)
    assert cfg.source == "<string>"
    assert hillfit.simulate(cfg.to_toml())["work"] == results[0]["work"]


def test_dict_config_overrides():
    d = _toml_dict(DOGFISH)
    d["protocol"]["phase"] = 10
    a = hillfit.simulate(d, trace=False)
    text = DOGFISH.read_text().replace("phase = 5.0", "phase = 10.0")
    assert hillfit.simulate(text, trace=False)["work"] == a["work"]


def test_unknown_key_message_is_the_cli_one(cli):
    path = DATA / "unknown_key.toml"
    rc, _, err, _ = cli("simulate", path, check=False)
    assert rc == 2
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.simulate(str(path))
    assert str(e.value) == cli_message(err)
    assert "vmaxx" in str(e.value) and "line 3" in str(e.value)
    assert isinstance(e.value, ValueError)
    # A dict names the key too.
    with pytest.raises(ValueError, match='unknown key "vmaxx" in \\[muscle\\]'):
        hillfit.simulate({"muscle": {"vmaxx": 3.8}})


def test_bad_value_message_is_the_cli_one(cli, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[muscle]\nvmax = -1.0\n")
    rc, _, err, _ = cli("simulate", path, check=False)
    assert rc == 2
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.simulate(path)
    assert str(e.value) == cli_message(err)
    assert "muscle.vmax" in str(e.value)


def test_missing_file_message_is_the_cli_one(cli):
    rc, _, err, _ = cli("simulate", "no/such.toml", check=False)
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.simulate("no/such.toml")
    assert rc == 2 and str(e.value) == cli_message(err)


def test_bad_csv_message_is_the_cli_one(cli):
    bad = DATA / "bad.csv"
    rc, _, err, _ = cli("estimate", bad, "--config", DOGFISH, check=False)
    assert rc == 2
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.estimate(bad, DOGFISH)
    assert str(e.value) == cli_message(err)
    assert "line 3" in str(e.value) and "force" in str(e.value)
    with pytest.raises(hillfit.HillfitError) as e2:
        hillfit.read_trace(bad)
    assert str(e2.value) == str(e.value)


def test_bad_ddf_message_is_the_cli_one(cli):
    bad = sorted((FIXTURES / "workloopR" / "testthat").glob("*.ddf"))
    if not bad:
        pytest.skip("no malformed .ddf fixtures")
    for path in bad[:3]:
        rc, _, err, _ = cli("analyze", path, check=False)
        if rc != 2:
            continue
        with pytest.raises(hillfit.HillfitError) as e:
            hillfit.analyze(path)
        assert str(e.value) == cli_message(err), path


def test_sweep_and_fit_errors_are_the_cli_ones(cli, tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text("[sweep]\nfrequency = [1.0]\nduty = [0.1]\nphase = []\n")
    rc, _, err, _ = cli("sweep", sweep, check=False)
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.sweep(sweep)
    assert rc == 2 and str(e.value) == cli_message(err)
    fit = tmp_path / "f.toml"
    fit.write_text('[fit]\nfree = ["kk"]\n[[trial]]\ndata = "x.csv"\nfrequency = 1.0\n')
    rc, _, err, _ = cli("fit", fit, check=False)
    with pytest.raises(hillfit.HillfitError) as e:
        hillfit.fit(fit)
    assert rc == 2 and str(e.value) == cli_message(err)


def test_threads_identical_and_checked():
    a = hillfit.sweep(DATA / "sweep_small.toml", threads=1)
    b = hillfit.sweep(DATA / "sweep_small.toml", threads=2)
    for k in ["work", "heat", "efficiency", "power", "peak_force", "n_pulses"]:
        assert same(a[k], b[k]), k
    f1 = hillfit.fit(DATA / "fit_small.toml", threads=1)
    f2 = hillfit.fit(DATA / "fit_small.toml", threads=2)
    for k, v in f1["table"].items():
        if k != "group":
            assert same(v, f2["table"][k]), k
    with pytest.raises(hillfit.HillfitError, match="threads must be at least 1"):
        hillfit.sweep(DATA / "sweep_small.toml", threads=0)
    with pytest.raises(hillfit.HillfitError, match="at most"):
        hillfit.sweep(DATA / "sweep_small.toml", threads=100000)


def test_progress_fractions():
    seen = []
    hillfit.sweep(DOGFISH, duty=[0.1, 0.2], phase={"from": -30, "to": 30, "steps": 200}, threads=1, progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0
    assert all(0.0 <= x <= 1.0 for x in seen) and seen == sorted(seen)
    fit_seen = []
    hillfit.fit(DATA / "fit_small.toml", progress=fit_seen.append)
    assert fit_seen[0] == 0.0 and fit_seen[-1] == 1.0 and fit_seen == sorted(fit_seen)


def test_progress_exception_stops_the_call():
    def boom(f):
        if f > 0:
            raise ZeroDivisionError("stop")

    with pytest.raises(ZeroDivisionError):
        hillfit.sweep(DOGFISH, duty=[0.1, 0.2], phase={"from": -30, "to": 30, "steps": 400}, threads=1, progress=boom)


def _interrupt_after(seconds):
    t = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    t.start()
    return t


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to self")
def test_keyboard_interrupt_stops_a_long_sweep():
    # About 40 000 conditions: minutes on one thread.
    start = time.monotonic()
    _interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        hillfit.sweep(DOGFISH, duty={"from": 0.05, "to": 0.6, "steps": 100}, phase={"from": -40, "to": 38, "steps": 400}, threads=1)
    elapsed = time.monotonic() - start
    assert elapsed < 1.5, elapsed
    # The module still works afterwards.
    assert hillfit.simulate(DOGFISH, trace=False)["n_pulses"] == 3


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to self")
def test_keyboard_interrupt_stops_a_fit():
    start = time.monotonic()
    _interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        hillfit.fit(CONFIGS / "fit_dogfish.toml", threads=1)
    assert time.monotonic() - start < 1.5


def test_panic_is_an_exception():
    with pytest.raises(RuntimeError, match="Rust panic"):
        hillfit._hillfit._panic_for_tests(False)
    with pytest.raises(RuntimeError, match="Rust panic"):
        hillfit._hillfit._panic_for_tests(True)


def test_gil_released_during_sweep():
    """Another Python thread runs while a sweep computes."""
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    hillfit.sweep(DOGFISH, duty=[0.1, 0.2], phase={"from": -30, "to": 30, "steps": 100}, threads=1)
    stop.set()
    t.join()
    assert len(ticks) > 10


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    df = hillfit.to_pandas(hillfit.sweep(DATA / "sweep_small.toml"))
    assert len(df) == 24 and "power" in df
    tr = hillfit.to_pandas(hillfit.simulate(DOGFISH))
    assert list(tr.columns)[:3] == ["t", "l_mtu", "v_mtu"]
    assert isinstance(tr, pd.DataFrame)
