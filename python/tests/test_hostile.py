"""Hostile or careless Python input: structures that refer to themselves or nest without
end, numpy scalars, None, arrays of the wrong shape; messages in Python's words; Ctrl-C
during a design."""

import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import hillfit
from conftest import CONFIGS, FIXTURES, REPO, same

DOGFISH = CONFIGS / "dogfish_1.25.toml"


def run_python(code):
    """`code` in a fresh interpreter (a crash fails the test instead of ending the run)."""
    p = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert p.returncode == 0, f"exit {p.returncode}: {p.stderr}"
    return p.stdout


@pytest.mark.parametrize(
    "build, words",
    [
        ("d = {}; d['muscle'] = d", "muscle: the dict contains itself"),
        ("l = []; l.append(l); d = {'protocol': {'stimulated_cycles': l}}", "stimulated_cycles[0]: the list contains itself"),
        ("t = {'a': 1}; d = {'muscle': {'x': [t, (t,)]}, 'activation': t}", "ok"),
        ("d = {}\ncur = d\nfor _ in range(10000):\n    cur['a'] = {}\n    cur = cur['a']", "nested more than"),
        ("d = {'protocol': {'stimulated_cycles': []}}\ncur = d['protocol']['stimulated_cycles']\n"
         "for _ in range(10000):\n    cur.append([])\n    cur = cur[0]", "nested more than"),
    ],
    ids=["dict-in-itself", "list-in-itself", "shared-not-cyclic", "dict-10000-deep", "list-10000-deep"],
)
def test_self_reference_and_deep_nesting_raise_value_error(build, words):
    out = run_python(
        f"""
        import hillfit
{textwrap.indent(build, " " * 8)}
        try:
            hillfit.simulate(d, trace=False)
        except ValueError as e:
            print(type(e).__name__, e)
        else:
            print("no error")
        """
    )
    if words == "ok":
        # The same dict twice is no cycle: refused for its keys, not as a cycle.
        assert "HillfitError" in out and "contains itself" not in out, out
    else:
        assert out.startswith("HillfitError <dict>: "), out
        assert words in out, out


def test_numpy_scalars_are_their_python_values():
    want = hillfit.simulate({"protocol": {"cycles": 3, "phase": 10.0, "stimulated_cycles": [0, 1]}}, trace=False)
    cfgs = [
        {"protocol": {"cycles": np.int64(3), "phase": np.float64(10.0), "stimulated_cycles": np.array([0, 1])}},
        {"protocol": {"cycles": np.int32(3), "phase": np.float32(10.0), "stimulated_cycles": [np.uint8(0), np.int16(1)]}},
        {"protocol": {"cycles": np.array(3), "phase": np.array(10.0), "stimulated_cycles": (0, 1)}},
    ]
    for cfg in cfgs:
        got = hillfit.simulate(cfg, trace=False)
        assert got["work"] == want["work"] and got["n_pulses"] == want["n_pulses"], cfg
    labile = hillfit.simulate({"energetics": {"lengthening_adds_labile": np.bool_(True)}}, trace=False)
    assert labile["heat"] == hillfit.simulate({"energetics": {"lengthening_adds_labile": True}}, trace=False)["heat"]
    # Out of TOML's integer range: a message, not an OverflowError.
    with pytest.raises(hillfit.HillfitError, match=r"protocol\.cycles = 1180591620717411303424"):
        hillfit.simulate({"protocol": {"cycles": 2**70}})


@pytest.mark.parametrize(
    "cfg, key",
    [
        ({"muscle": {"vmax": None}}, "muscle.vmax"),
        ({"protocol": {"stimulated_cycles": [0, None]}}, r"protocol.stimulated_cycles\[1\]"),
        ({"activation": None}, "activation"),
    ],
)
def test_none_is_refused_naming_the_key(cfg, key):
    with pytest.raises(hillfit.HillfitError, match=rf"<dict>: {key} is None"):
        hillfit.simulate(cfg)


def test_other_values_are_refused_naming_the_key():
    with pytest.raises(hillfit.HillfitError, match=r"muscle\.vmax: a set is not a config value"):
        hillfit.simulate({"muscle": {"vmax": {3.8}}})
    with pytest.raises(hillfit.HillfitError, match=r"<dict>: muscle: keys must be strings, not int"):
        hillfit.simulate({"muscle": {1: 3.8}})


def _trace(**change):
    tr = hillfit.synth(DOGFISH)
    tr.update(change)
    return tr


@pytest.mark.parametrize("column", ["time", "length", "force", "stim"])
def test_a_2d_column_names_the_argument(column):
    tr = _trace()
    tr[column] = np.column_stack([tr[column], tr[column]])
    with pytest.raises(hillfit.HillfitError, match=rf'trace\["{column}"\] must be 1-D .*shape \({tr[column].shape[0]}, 2\)'):
        hillfit.estimate(tr, DOGFISH)


def test_columns_of_any_numeric_dtype_and_lists():
    tr = _trace()
    want = hillfit.estimate(tr, DOGFISH)
    as_lists = _trace(time=list(tr["time"]), force=[float(x) for x in tr["force"]], stim=tr["stim"].astype(np.int8))
    assert same(hillfit.estimate(as_lists, DOGFISH)["trace"]["act"], want["trace"]["act"])
    with pytest.raises(hillfit.HillfitError, match=r'trace\["force"\] must hold numbers'):
        hillfit.estimate(_trace(force=np.array(["a"] * tr["force"].size)), DOGFISH)
    with pytest.raises(hillfit.HillfitError, match=r'trace\["force"\] must be a sequence of numbers, not a str'):
        hillfit.estimate(_trace(force="1,2,3"), DOGFISH)
    with pytest.raises(hillfit.HillfitError, match=r'trace\["source"\] must be a str, not a int'):
        hillfit.estimate(_trace(source=3), DOGFISH)
    with pytest.raises(hillfit.HillfitError, match=r"duty must be 1-D"):
        hillfit.sweep(DOGFISH, duty=np.ones((2, 2)))
    twitch = FIXTURES / "workloopR" / "twitch.ddf"
    with pytest.raises(hillfit.HillfitError, match=r"rising must be 1-D"):
        hillfit.isometric(twitch, rising=np.array([[10.0, 90.0]]))
    a = hillfit.isometric(twitch, rising=np.array([10, 90]), relaxing=(90.0, 50.0))
    assert a["time_to_peak"] == hillfit.isometric(twitch)["time_to_peak"]


CLI_WORDS = re.compile(r"--[a-z]|\.csv row|synth\.csv")


def _message(call):
    with pytest.raises(hillfit.HillfitError) as e:
        call()
    msg = str(e.value)
    assert not CLI_WORDS.search(msg), msg
    return msg


def test_messages_speak_python():
    assert "noise = -1 must be >= 0" in _message(lambda: hillfit.synth(DOGFISH, noise=-1.0))
    assert "length_noise = inf must be >= 0" in _message(lambda: hillfit.synth(DOGFISH, length_noise=float("inf")))
    msg = _message(lambda: hillfit.sweep(DOGFISH, duty=[0.1, 0.2], phase=[0.0, 1.0], max_conditions=3))
    assert "more than max_conditions = 3" in msg and "pass a larger max_conditions" in msg
    msg = _message(lambda: hillfit.synth(DOGFISH, noise=1e308, seed=1))
    assert "the result force is not finite" in msg
    assert "threads must be at least 1" in _message(lambda: hillfit.sweep(DOGFISH, duty=[0.1], threads=0))
    assert "frequency =" in _message(
        lambda: hillfit.analyze(FIXTURES / "synth" / "dogfish_1.25_noise0.01_seed1.csv", frequency=-1.0)
    )


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to self")
def test_keyboard_interrupt_stops_a_design():
    # 402 candidates of ~16 tight solves each: tens of seconds on one thread.
    start = time.monotonic()
    threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    with pytest.raises(KeyboardInterrupt):
        hillfit.design(CONFIGS / "design_dogfish.toml", threads=1)
    elapsed = time.monotonic() - start
    assert elapsed < 1.5, elapsed
    # The module still works afterwards.
    assert hillfit.simulate(DOGFISH, trace=False)["n_pulses"] == 3
