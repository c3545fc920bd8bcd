"""hillfit: the Lichtwark & Wilson (2005) Hill muscle model, from Python.

The functions mirror the ``hillfit`` commands and give the same numbers (the same Rust
library runs underneath); they return plain Python objects: dicts of numpy arrays,
floats, ints and strings. Units are normalised unless a name says otherwise: force in
``P0`` (maximum isometric force), length in ``L0`` (optimal fibre length), time in s,
work and heat in ``P0·L0``, power in ``P0·L0/s``; ``*_j`` keys are joules, ``*_w`` watts,
``*_m`` metres and ``*_n`` newtons.

A config is a path (``str`` or ``os.PathLike``), a TOML string, a nested dict
(``{"muscle": {"vmax": 3.8}, "protocol": {"frequency": 1.25}}``) or a :class:`Config`
from :func:`load_config`. A dict holds bool, int, float, str, dict, list and tuple values
and numpy scalars or arrays of numbers (``np.int64(2)`` is the int 2); ``None`` is
refused (leave a key out for its default), and so is a dict or list that contains itself
or nests more than 32 levels deep. Bad input raises :class:`HillfitError` (a
``ValueError``) with the message the command prints after ``error:``; where the command
names one of its options, the message names the Python argument instead.

Results carry every field of the command's outputs: the dicts are built from the same
descriptions as ``summary.json``, ``estimate.json``, ``fit.json``, ``trace.csv`` and
``table.csv``, so a field the command writes (a ``[passive]`` element's, a free
parameter's column) is never missing here.

Long calls (:func:`sweep`, :func:`fit`, :func:`design`) release the GIL, run on
``threads`` worker threads (default: every core; at most 4 per core), report the
fraction done to ``progress(fraction)`` and stop with ``KeyboardInterrupt`` within a
fraction of a second of Ctrl-C (a design within about one candidate's evaluation).
"""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Union

from . import _hillfit
from ._hillfit import MAX_CONDITIONS, Config, HillfitError, __version__

__all__ = [
    "design",
    "Config",
    "HillfitError",
    "MAX_CONDITIONS",
    "__version__",
    "analyze",
    "estimate",
    "fit",
    "isometric",
    "load_config",
    "read_trace",
    "simulate",
    "sweep",
    "synth",
    "to_pandas",
]

ConfigLike = Union[str, "os.PathLike[str]", Mapping[str, Any], Config]
PathLike = Union[str, "os.PathLike[str]"]


def load_config(config: ConfigLike) -> Config:
    """Read and check a config once (INTERFACE.md "Config"); pass the result to
    :func:`simulate`, :func:`synth`, :func:`estimate` or :func:`read_trace` to skip
    parsing on every call. ``Config.to_toml()`` gives every key of the config's
    activation model with its value (only that model's keys, MODEL.md §11.1, so the text
    reads back as the same config)."""
    return _hillfit.load_config(config)


def simulate(config: ConfigLike, trace: bool = True) -> Dict[str, Any]:
    """Run the forward model on a config's protocol (``hillfit simulate``).

    Returns ``summary.json`` as a dict: ``work``, ``heat``, ``energy`` (P0·L0),
    ``efficiency`` (W/E, ``None`` when E <= 0), ``power`` (P0·L0/s), ``peak_force``
    (P0), ``peak_act`` (the continuous maximum of Act), ``n_pulses``; ``cycles`` (arrays per cycle: ``index``, ``work``, ``heat``,
    ``energy`` in P0·L0, ``efficiency``, NaN when undefined); ``si`` (``work_j``,
    ``heat_j``, ``energy_j`` in J, ``power_w`` in W); ``solver`` (method, steps, ...).
    With a ``[passive]`` element also ``passive_work``, ``passive_heat``,
    ``total_work`` (P0·L0) and ``total_power`` (P0·L0/s), per cycle too.

    With ``trace=True`` also ``trace``: the columns of ``trace.csv`` sampled every
    ``output.dt`` s from 0 to the end inclusive: ``t`` (s), ``l_mtu`` (L0), ``v_mtu``
    (L0/s, shortening positive), ``gate`` (0/1, int8), ``a`` and ``act`` (0–1),
    ``force`` (P0), ``x_see`` (L0), ``l_ce`` (L0), ``v_ce`` (L0/s), ``work_rate`` and
    ``heat_rate`` (P0·L0/s), ``work``, ``heat``, ``energy`` (P0·L0, cumulative); with
    ``[activation] model = "calcium"`` also ``buffer`` (the slow buffer's occupancy b,
    0–1; ``a`` is then the activator c and ``gate`` 0), and ``release`` (the available
    release R, 0–1) when ``release_use > 0`` (MODEL.md §11.1–11.2); with a
    ``[passive]`` element also ``passive_force`` and ``total_force`` (P0).
    """
    return _hillfit.simulate(config, trace)


def read_trace(path: PathLike, config: Optional[ConfigLike] = None, **data_options: Any) -> Dict[str, Any]:
    """Read a measured trace: a CSV (``time`` s, ``length``, ``force``, optional
    ``stim`` 0/1) or an Aurora Scientific ``.ddf`` file.

    Returns ``time`` (s), ``length`` and ``force`` in the file's units, ``stim``
    (bool; empty without a stimulus channel), ``length_unit`` / ``force_unit`` (what
    the file states, or ``None``), ``cycle_frequency`` and ``train_frequency`` (Hz,
    from a ``.ddf`` protocol, else ``None``), ``sample_rate`` (Hz, ``None`` unless
    uniform) and ``source``.

    With a ``config`` (its ``[muscle]`` p0 in N and l0 in mm, ``[data]`` table) or
    ``[data]`` keys as keyword arguments (``length_unit`` = "L0" | "mm" | "m",
    ``force_unit`` = "P0" | "N" | "mN", ``gear_ratio``, ``force_offset`` (a value or
    "baseline"), ``length_offset`` (a value or "mean"), ``train_gap`` s), also the
    trace in model units, as ``estimate`` and ``fit`` see it: ``length_l0`` (L0),
    ``force_p0`` (P0), ``pulses`` (s), ``train_onsets`` (s) and ``train_pulses``.
    """
    return _hillfit.read_trace(path, config, **data_options)


def analyze(
    trace_or_path: Union[PathLike, Mapping[str, Any]],
    cycles: str = "lo",
    gear_ratio: float = 1.0,
    frequency: Optional[float] = None,
    length_unit: Optional[str] = None,
    force_unit: Optional[str] = None,
) -> Dict[str, Any]:
    """Work-loop analysis of a measured trace as workloopR does it (``hillfit analyze
    DATA``, one file): cycles by ``cycles`` = "lo" (L0 to L0) | "p2p" | "t2t".

    ``gear_ratio``: position ÷ ratio, force × ratio. ``frequency`` (Hz): the cycle
    frequency, default the ``.ddf`` protocol's sine wave. ``length_unit`` ("mm" | "m" |
    "um") and ``force_unit`` ("mN" | "N" | "g"): units of CSV columns that state none (a
    ``.ddf``, a header such as "force (mN)" and hillfit's own synth files state theirs);
    no unit is assumed, so a column with neither is refused, as by ``hillfit analyze``.

    Returns per cycle (arrays): ``cycle`` (1-based), ``t_start``, ``t_end`` (s),
    ``work_j`` (J), ``net_power_w`` (W, work × frequency), ``mean_fv_power_w`` (W,
    workloopR's mean F·v), ``first``/``last`` (sample indices); and ``frequency`` (Hz),
    ``sample_rate`` (Hz), ``length_m`` (m) and ``force_n`` (N) after the gear ratio.
    """
    return _hillfit.analyze(trace_or_path, cycles, gear_ratio, frequency, length_unit, force_unit)


def isometric(
    path: Union[PathLike, Sequence[PathLike]],
    rising: Sequence[float] = (10, 90),
    relaxing: Sequence[float] = (90, 50),
    gear_ratio: float = 1.0,
    kind: str = "auto",
) -> Dict[str, Any]:
    """Twitch and tetanus kinetics as workloopR's ``isometric_timing`` (``hillfit
    isometric``). ``rising``/``relaxing``: set points in percent, each in (0, 100)
    (relaxing ones are ignored for a tetanus); ``gear_ratio``: force × ratio; ``kind``:
    "auto" | "twitch" | "tetanus" for files whose protocol does not say.

    Returns the columns of ``isometric.csv``: ``file_id``, ``time_stim``,
    ``force_stim``, ``time_peak``, ``force_peak``, ``time_rising_X``/``force_rising_X``,
    ``time_relaxing_X``/``force_relaxing_X``, ``type``, ``time_to_peak``,
    ``half_relaxation_time``, ``developed_force``; times in s as workloopR gives them,
    forces in the file's units (``force_unit``) after the gear ratio; NaN where the CSV
    has an empty cell. For one path, scalars; for a list of paths, arrays (one per file).
    """
    return _hillfit.isometric(path, rising, relaxing, gear_ratio, kind)


def estimate(trace: Union[PathLike, Mapping[str, Any]], config: ConfigLike) -> Dict[str, Any]:
    """Activation and energy from a measured trace (MODEL.md §8, ``hillfit estimate``).
    ``trace``: a path or a dict from :func:`read_trace` / :func:`synth`; ``config``:
    muscle properties, ``[data]`` units and ``[estimate]`` options.

    Returns ``work``, ``heat``, ``energy`` (P0·L0), ``efficiency`` (or ``None``), with a
    ``[passive]`` element ``passive_work`` and ``total_work`` (P0·L0),
    ``clamped_samples``, ``samples``, ``si`` (``work_j``, ``heat_j``, ``energy_j`` in J)
    and ``trace``: the columns of ``estimate.csv``: ``t`` (s), ``l_mtu`` (L0), ``force``
    (P0), ``x_see``, ``l_ce`` (L0), ``v_ce`` (L0/s), ``act`` (0–1), ``heat_rate``
    (P0·L0/s), ``work``, ``heat``, ``energy`` (P0·L0).
    """
    return _hillfit.estimate(trace, config)


def synth(config: ConfigLike, noise: float = 0.0, seed: int = 0, length_noise: float = 0.0) -> Dict[str, Any]:
    """A synthetic measured trace from the forward model (``hillfit synth``): sampled
    every ``output.dt`` s, Gaussian noise of SD ``noise`` (P0) on force and
    ``length_noise`` (L0) on length, seeded by ``seed`` (ChaCha8; the same seed gives
    the same trace as ``hillfit synth --seed``).

    Returns ``time`` (s), ``length`` (L0), ``force`` (P0), ``stim`` (bool), the units,
    ``n_pulses`` and ``dt`` (s): a dict :func:`estimate` and :func:`analyze` accept.
    """
    return _hillfit.synth(config, noise, seed, length_noise)


def fit(
    fit_config: ConfigLike,
    threads: Optional[int] = None,
    progress: Optional[Callable[[float], Any]] = None,
    base_dir: Optional[PathLike] = None,
) -> Dict[str, Any]:
    """Fit free parameters to measured force traces (``hillfit fit FIT.toml``).
    ``fit_config``: a FIT.toml path (trial paths relative to it), TOML string or dict
    (trial paths relative to ``base_dir``, default the working directory).

    Returns ``table``: the columns of ``table.csv`` (L&W Table 1 layout): ``group``,
    ``frequency`` (Hz), ``p0`` (N), ``l0`` (mm), ``vmax`` (L0/s), ``g``, ``s_l``,
    ``s_h`` (P0/L0), ``x0`` (P0), ``tau1``, ``tau2`` (s), ``k``, ``n``, ``rmse`` (P0),
    ``r2``, ``cost``, ``evaluations``, ``converged``, ``<name>_se`` for each free
    parameter (NaN where singular), then ``<name>`` for each free parameter that is not
    a column already (``k_pe``, ``delay``, ...); ``se`` ({group: {parameter: SE or None}});
    ``correlations`` ({group: {"parameters": [...], "matrix": 2-D array}} or None,
    Gauss–Newton at the fit); ``config``, ``loss``, ``groups`` and ``predictions`` (as
    ``fit.json``); ``table_md`` (``table.md``'s text).

    ``progress`` receives the fraction of the evaluation budget (starts × max_iters per
    fit) used so far, an upper bound that fits rarely reach, then 1.0.
    """
    return _hillfit.fit(fit_config, threads, progress, None if base_dir is None else os.fspath(base_dir))


def sweep(
    config: ConfigLike,
    frequency: Any = None,
    duty: Any = None,
    phase: Any = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[float], Any]] = None,
    max_conditions: int = MAX_CONDITIONS,
) -> Dict[str, Any]:
    """Power and efficiency over a grid of frequency (Hz) × duty (fraction of the cycle)
    × phase (% of the cycle) (``hillfit sweep``). ``config``: a sweep file (a base config
    and a ``[sweep]`` table) or a plain config; each axis given here (a number, a
    sequence or ``{"from": a, "to": b, "steps": n}``) replaces the file's, and an axis
    given nowhere is the config's protocol value.

    Returns the axes ``frequency``, ``duty``, ``phase`` (1-D) and arrays of shape
    (frequencies, duties, phases): ``work``, ``heat``, ``energy`` (P0·L0),
    ``efficiency`` (NaN when undefined), ``power`` (P0·L0/s), ``peak_force`` (P0),
    ``n_pulses``; and ``table``: the same as flat columns in ``sweep.csv`` order.
    """
    return _hillfit.sweep(config, frequency, duty, phase, threads, progress, max_conditions)


def design(
    config: ConfigLike,
    threads: Optional[int] = None,
    progress: Optional[Callable[[float], Any]] = None,
) -> Dict[str, Any]:
    """Which trials pin the free parameters best (``hillfit design``, MODEL.md §10).
    ``config``: a DESIGN.toml (path, TOML text or dict). Returns ``parameters`` (names),
    ``chosen`` (labels of the chosen trials, in order of choice), ``candidates`` (their
    indices in grid order), ``chosen_se`` and ``baseline_se`` (predicted standard errors
    in each parameter's unit, NaN where not pinned) and ``correlations`` (the chosen
    design's predicted correlation matrix, or None). Runs as :func:`sweep` does: off the
    GIL on ``threads`` workers, ``progress`` per candidate, Ctrl-C within about one
    candidate's evaluation."""
    return _hillfit.design(config, threads, progress)


def to_pandas(result: Mapping[str, Any]):
    """A ``pandas.DataFrame`` of a result's table: ``fit``'s and ``sweep``'s ``table``,
    ``simulate``'s and ``estimate``'s ``trace``, or the equal-length 1-D columns of any
    other result (``read_trace``, ``synth``, ``analyze``, ``isometric`` of several
    files). Needs pandas (not a dependency of hillfit)."""
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas needs pandas: pip install pandas") from e
    import numpy as np

    for key in ("table", "trace"):
        if isinstance(result.get(key), Mapping):
            return pd.DataFrame(dict(result[key]))
    cols = {}
    n = None
    for k, v in result.items():
        if isinstance(v, (np.ndarray, list)) and np.ndim(v) == 1:
            if n is None:
                n = len(v)
            if len(v) == n:
                cols[k] = v
    if not cols:
        return pd.DataFrame([{k: v for k, v in result.items() if np.isscalar(v) or v is None}])
    return pd.DataFrame(cols)
