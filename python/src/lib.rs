//! `hillfit._hillfit`: the Python extension over the hillfit crates (pyo3 + numpy).
//!
//! Every function mirrors a `hillfit` command and gives the same numbers: the same
//! library calls, in the same order, on the same inputs. Where the command does more
//! than call the library (checks and messages in `crates/cli`), [`adapt`] repeats it;
//! those are the entry points the library should grow (see `python/README.md`).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

mod adapt;
mod calls;
mod config;
mod convert;

use calls::*;
use config::*;
use convert::*;

use hillfit_config::Config;

create_exception!(
    _hillfit,
    HillfitError,
    PyValueError,
    "Bad input (a config, data file, option or condition): the message is the one the `hillfit` \
     command prints after `error: `, naming the file, line or key."
);

/// An input error: a `HillfitError` (a `ValueError`).
pub(crate) fn bad(msg: impl Into<String>) -> PyErr {
    HillfitError::new_err(msg.into())
}

/// Run `f`, turning a Rust panic into a `RuntimeError` (never an abort, never pyo3's
/// `PanicException`, which is not an `Exception`).
fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(panic_error(p)),
    }
}

fn panic_error(p: Box<dyn std::any::Any + Send>) -> PyErr {
    let msg = p
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    PyRuntimeError::new_err(format!("internal error in hillfit (Rust panic): {msg}"))
}

/// load_config(config) -> Config
///
/// Read and check a config: a path, a TOML string or a nested dict
/// (``{"muscle": {"p0": 60.0}, ...}``). Raises ``HillfitError`` with the message of
/// ``hillfit simulate`` (naming the file, line or key).
#[pyfunction]
fn load_config(config: &Bound<'_, PyAny>) -> PyResult<PyConfig> {
    guarded(|| {
        if let Ok(c) = config.downcast::<PyConfig>() {
            let c = c.get();
            return Ok(PyConfig { cfg: c.cfg.clone(), source: c.source.clone() });
        }
        let src = source_of(config)?;
        Ok(PyConfig { cfg: parse_config(&src)?, source: src.name })
    })
}

// ---------------------------------------------------------------------------------------
// The commands.

/// simulate(config, trace=True) -> dict
#[pyfunction]
#[pyo3(signature = (config, trace = true))]
fn simulate<'py>(py: Python<'py>, config: &Bound<'py, PyAny>, trace: bool) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| with_config(config, |cfg, source| adapt::simulate(py, cfg, source, trace)))
}

/// read_trace(path, config=None, **data_options) -> dict
#[pyfunction]
#[pyo3(signature = (path, config = None, **data_options))]
fn read_trace<'py>(
    py: Python<'py>,
    path: PathBuf,
    config: Option<&Bound<'py, PyAny>>,
    data_options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| {
        // As the fits and estimates read it: without a `.ddf`'s end-of-record artefact row.
        let mut tr = hillfit_data::read_trace(&path).map_err(|e| bad(e.to_string()))?;
        let dropped = tr.drop_artefact();
        let out = adapt::trace_dict(py, &tr)?;
        out.set_item("dropped_artefact_rows", dropped)?;
        out.set_item("notes", tr.notes.clone())?;
        let options = data_options.filter(|d| !d.is_empty());
        if config.is_none() && options.is_none() {
            return Ok(out);
        }
        let cfg = adapt::config_with_data(config, options)?;
        let m = tr.normalise(&cfg.data, &cfg.muscle, cfg.activation.gate_width).map_err(|e| bad(e.to_string()))?;
        out.set_item("length_l0", arr(py, m.length_l0))?;
        out.set_item("force_p0", arr(py, m.force_p0))?;
        out.set_item("pulses", arr(py, m.pulses))?;
        let onsets: Vec<f64> = m.trains.iter().map(|t| t.onset).collect();
        out.set_item("train_onsets", arr(py, onsets))?;
        let counts: Vec<usize> = m.trains.iter().map(|t| t.pulses.len()).collect();
        out.set_item("train_pulses", counts.into_pyarray(py))?;
        Ok(out)
    })
}

/// analyze(trace_or_path, cycles="lo", gear_ratio=1, frequency=None, length_unit=None, force_unit=None) -> dict
///
/// `length_unit` ("mm", "m", "um") and `force_unit` ("mN", "N", "g") give the units of
/// columns that state none; no unit is assumed (as `hillfit analyze`).
#[pyfunction]
#[pyo3(signature = (trace_or_path, cycles = "lo", gear_ratio = 1.0, frequency = None, length_unit = None, force_unit = None))]
fn analyze<'py>(
    py: Python<'py>,
    trace_or_path: &Bound<'py, PyAny>,
    cycles: &str,
    gear_ratio: f64,
    frequency: Option<f64>,
    length_unit: Option<&str>,
    force_unit: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| {
        let opts = adapt::AnalyzeOptions::parse(cycles, gear_ratio, frequency, length_unit, force_unit)?;
        let tr = adapt::trace_of(trace_or_path)?;
        adapt::analyze(py, tr, &opts)
    })
}

/// isometric(path, rising=(10, 90), relaxing=(90, 50), gear_ratio=1, kind="auto") -> dict
#[pyfunction]
#[pyo3(signature = (path, rising = None, relaxing = None, gear_ratio = 1.0, kind = "auto"))]
fn isometric<'py>(
    py: Python<'py>,
    path: &Bound<'py, PyAny>,
    rising: Option<&Bound<'py, PyAny>>,
    relaxing: Option<&Bound<'py, PyAny>>,
    gear_ratio: f64,
    kind: &str,
) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| {
        let points = |v: Option<&Bound<'py, PyAny>>, what: &str, default: [f64; 2]| match v {
            Some(v) if !v.is_none() => vec_f64(v, what),
            _ => Ok(default.to_vec()),
        };
        let rising = points(rising, "rising", [10.0, 90.0])?;
        let relaxing = points(relaxing, "relaxing", [90.0, 50.0])?;
        let (paths, single): (Vec<PathBuf>, bool) = match path.extract::<PathBuf>() {
            Ok(p) if !path.is_instance_of::<PyList>() && !path.is_instance_of::<PyTuple>() => (vec![p], true),
            _ => (path.extract().map_err(|_| bad("isometric: path must be a path or a list of paths"))?, false),
        };
        adapt::isometric(py, &paths, single, &rising, &relaxing, gear_ratio, kind)
    })
}

/// estimate(trace, config) -> dict
#[pyfunction]
fn estimate<'py>(
    py: Python<'py>,
    trace: &Bound<'py, PyAny>,
    config: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| {
        // As `hillfit estimate`: the config is read first, then the data.
        with_config(config, |cfg, _| {
            let mut tr = adapt::trace_of(trace)?;
            tr.drop_artefact();
            adapt::estimate(py, &tr, cfg)
        })
    })
}

/// synth(config, noise=0.0, seed=0, length_noise=0.0) -> dict
#[pyfunction]
#[pyo3(signature = (config, noise = 0.0, seed = 0, length_noise = 0.0))]
fn synth<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    noise: f64,
    seed: u64,
    length_noise: f64,
) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| with_config(config, |cfg, source| adapt::synth(py, cfg, source, noise, seed, length_noise)))
}

/// fit(fit_config, threads=None, progress=None, base_dir=None) -> dict
#[pyfunction]
#[pyo3(signature = (fit_config, threads = None, progress = None, base_dir = None))]
fn fit<'py>(
    py: Python<'py>,
    fit_config: &Bound<'py, PyAny>,
    threads: Option<usize>,
    progress: Option<&Bound<'py, PyAny>>,
    base_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| {
        let src = source_of(fit_config)?;
        // Paths in the file are relative to it; for a string or dict, to `base_dir`
        // (default: the working directory).
        let path = match (&src.path, &base_dir) {
            (Some(p), _) => p.clone(),
            (None, Some(d)) => d.join(&src.name),
            (None, None) => PathBuf::from(&src.name),
        };
        let plan = hillfit_inverse::plan::FitPlan::from_file(&path, &src.text).map_err(adapt::plan_error)?;
        let budget = adapt::fit_budget(&plan, &src.text);
        let (outputs, corr) = long_call(py, threads, progress, budget, |ctl| adapt::run_fit(&plan, ctl))?;
        adapt::fit_result(py, &plan, &outputs, &corr)
    })
}

/// sweep(config, frequency=None, duty=None, phase=None, threads=None, progress=None, max_conditions=100_000_000) -> dict
#[pyfunction]
#[pyo3(signature = (config, frequency = None, duty = None, phase = None, threads = None, progress = None, max_conditions = hillfit_study::MAX_CONDITIONS))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    frequency: Option<&Bound<'py, PyAny>>,
    duty: Option<&Bound<'py, PyAny>>,
    phase: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
    progress: Option<&Bound<'py, PyAny>>,
    max_conditions: u64,
) -> PyResult<Bound<'py, PyDict>> {
    guarded(|| {
        let src = source_of(config)?;
        let grid = adapt::sweep_grid(&src, frequency, duty, phase, max_conditions)?;
        let cols = long_call(py, threads, progress, grid.len(), |ctl| adapt::run_sweep(&grid, &src.name, ctl))?;
        adapt::sweep_result(py, &grid, cols)
    })
}

/// design(config, threads=None, progress=None) -> dict
#[pyfunction]
#[pyo3(signature = (config, threads = None, progress = None))]
fn design<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    threads: Option<usize>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    use hillfit_inverse::design::{DesignError, DesignPlan};
    guarded(|| {
        let src = source_of(config)?;
        let err = |e: DesignError| bad(format!("{}: {e}", src.name));
        let plan = DesignPlan::parse(&src.text).map_err(err)?;
        let opts = hillfit_inverse::sensitivity::SensOptions::default();
        // As `hillfit design`: one library call, polled for Ctrl-C before every candidate.
        let out = long_call(py, threads, progress, plan.n_candidates(), |ctl| {
            hillfit_inverse::outputs::design(&plan, &opts, &|| ctl.tick(), &|| ctl.cancelled()).map_err(err)
        })?;
        let d = PyDict::new(py);
        d.set_item("parameters", PyList::new(py, plan.free.iter().map(|q| q.name()))?)?;
        d.set_item("chosen", PyList::new(py, out.chosen().iter().map(|c| c.label()))?)?;
        d.set_item("candidates", out.selection.chosen.iter().map(|&i| i as u64).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("chosen_se", arr(py, out.chosen_se.iter().map(|v| nan_if_none(*v)).collect()))?;
        d.set_item("baseline_se", arr(py, out.baseline_se.iter().map(|v| nan_if_none(*v)).collect()))?;
        match &out.chosen_corr {
            Some(m) => d.set_item("correlations", matrix(py, m)?)?,
            None => d.set_item("correlations", py.None())?,
        }
        Ok(d)
    })
}

/// `n` calls of `simulate_summary` from Rust, no Python in the loop (for the overhead
/// benchmark: the same call, timed by the caller in the same session and thread).
#[pyfunction]
fn _bench_rust(config: &Bound<'_, PyAny>, n: u32) -> PyResult<f64> {
    with_config(config, |cfg, _| {
        let mut sink = 0.0;
        for _ in 0..n {
            sink += hillfit_model::simulate_summary(std::hint::black_box(cfg)).map(|s| s.work).unwrap_or(f64::NAN);
        }
        Ok(sink)
    })
}

/// Raise a Rust panic (for the tests: it must surface as RuntimeError).
#[pyfunction]
fn _panic_for_tests(in_worker: bool, py: Python<'_>) -> PyResult<()> {
    guarded(|| {
        if in_worker {
            long_call(py, Some(1), None, 1, |_| -> PyResult<()> { panic!("test panic in a worker") })
        } else {
            panic!("test panic")
        }
    })
}

#[pymodule]
fn _hillfit(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("HillfitError", m.py().get_type::<HillfitError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_CONDITIONS", hillfit_study::MAX_CONDITIONS)?;
    m.add_class::<PyConfig>()?;
    m.add_function(wrap_pyfunction!(load_config, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(read_trace, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(isometric, m)?)?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(synth, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(_bench_rust, m)?)?;
    Ok(())
}
