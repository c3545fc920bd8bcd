"""Type stubs of hillfit. Units: see each function's docstring (normalised P0, L0, s
unless a key says _j, _w, _m, _n)."""

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
MAX_CONDITIONS: int

class HillfitError(ValueError):
    """Bad input; the message is the one ``hillfit`` prints after ``error:``."""

class Config:
    """A loaded, checked config."""

    @property
    def source(self) -> str: ...
    def to_toml(self) -> str: ...

ConfigLike = Union[str, os.PathLike[str], Mapping[str, Any], Config]
PathLike = Union[str, os.PathLike[str]]
F64 = npt.NDArray[np.float64]
Fraction = Callable[[float], Any]

def load_config(config: ConfigLike) -> Config: ...
def simulate(config: ConfigLike, trace: bool = True) -> Dict[str, Any]:
    """work/heat/energy P0·L0, power P0·L0/s, peak_force P0; trace columns t s, l_mtu L0,
    force P0, ... (see hillfit.simulate.__doc__)."""
def read_trace(path: PathLike, config: Optional[ConfigLike] = None, **data_options: Any) -> Dict[str, Any]:
    """time s, length and force in the file's units; with config/data options also
    length_l0 L0, force_p0 P0, pulses s."""
def analyze(
    trace_or_path: Union[PathLike, Mapping[str, Any]],
    cycles: str = "lo",
    gear_ratio: float = 1.0,
    frequency: Optional[float] = None,
    length_unit: Optional[str] = None,
    force_unit: Optional[str] = None,
) -> Dict[str, Any]:
    """Per cycle: t_start/t_end s, work_j J, net_power_w W, mean_fv_power_w W.
    length_unit ("mm", "m", "um") and force_unit ("mN", "N", "g") are for columns that
    state no unit; none is assumed."""
def isometric(
    path: Union[PathLike, Sequence[PathLike]],
    rising: Sequence[float] = (10, 90),
    relaxing: Sequence[float] = (90, 50),
    gear_ratio: float = 1.0,
    kind: str = "auto",
) -> Dict[str, Any]:
    """Times s, forces in the file's units × gear_ratio; set points in percent."""
def estimate(trace: Union[PathLike, Mapping[str, Any]], config: ConfigLike) -> Dict[str, Any]:
    """work/heat/energy P0·L0; trace t s, l_mtu L0, force P0, v_ce L0/s, act 0–1."""
def synth(config: ConfigLike, noise: float = 0.0, seed: int = 0, length_noise: float = 0.0) -> Dict[str, Any]:
    """noise SD P0, length_noise SD L0; time s, length L0, force P0, stim bool."""
def fit(
    fit_config: ConfigLike,
    threads: Optional[int] = None,
    progress: Optional[Fraction] = None,
    base_dir: Optional[PathLike] = None,
) -> Dict[str, Any]:
    """table (table.csv columns: tau1/tau2 s, k, n, rmse P0, <name>_se), se, correlations."""
def sweep(
    config: ConfigLike,
    frequency: Any = None,
    duty: Any = None,
    phase: Any = None,
    threads: Optional[int] = None,
    progress: Optional[Fraction] = None,
    max_conditions: int = ...,
) -> Dict[str, Any]:
    """frequency Hz × duty (fraction) × phase (% of cycle); arrays (nf, nd, np): work P0·L0,
    power P0·L0/s, efficiency, peak_force P0, n_pulses; with [passive] also passive_work and
    total_work P0·L0."""
def to_pandas(result: Mapping[str, Any]) -> Any: ...

def design(
    config: ConfigLike,
    threads: Optional[int] = ...,
    progress: Optional[Callable[[float], Any]] = ...,
) -> Dict[str, Any]: ...
