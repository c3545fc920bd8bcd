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

// ---------------------------------------------------------------------------------------
// Configs: a path, a TOML string, a nested dict, or a loaded `Config`.

/// A config's text and the name messages give it.
pub(crate) struct Source {
    /// The file (as given) or `<string>` / `<dict>`.
    pub name: String,
    pub text: String,
    /// The file's path, when the config is a file.
    pub path: Option<PathBuf>,
}

/// Whether a string is TOML text rather than a path: a path names an existing file;
/// otherwise text with `=`, `[` or a newline is TOML.
fn looks_like_toml(s: &str) -> bool {
    !Path::new(s).is_file() && (s.contains('=') || s.contains('\n') || s.trim_start().starts_with('['))
}

pub(crate) fn source_of(obj: &Bound<'_, PyAny>) -> PyResult<Source> {
    if let Ok(d) = obj.downcast::<PyDict>() {
        let table = dict_to_toml(d, "")?;
        let text = toml::to_string(&table).map_err(|e| bad(format!("<dict>: {e}")))?;
        return Ok(Source { name: "<dict>".into(), text, path: None });
    }
    if let Ok(s) = obj.downcast::<PyString>() {
        let s = &*s.to_cow()?;
        if looks_like_toml(s) {
            return Ok(Source { name: "<string>".into(), text: s.to_owned(), path: None });
        }
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        bad(format!(
            "a config must be a path, a TOML string or a dict, not {}",
            obj.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    let text = adapt::read_text(&path).map_err(|e| bad(e.to_string()))?;
    Ok(Source { name: path.display().to_string(), text, path: Some(path) })
}

/// How deep a dict config may nest (a config is a few tables deep; the limit keeps a
/// hostile or runaway structure from exhausting the stack).
const MAX_DEPTH: usize = 32;

/// The Python type of a value, for messages.
pub(crate) fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_default()
}

/// A dict config's value as TOML: bool, int, float, str, dict, list or tuple, and numpy
/// scalars and arrays as the Python values they hold. `stack` holds the containers
/// being converted (a container inside itself is refused), `key` names the value.
fn py_to_toml(v: &Bound<'_, PyAny>, key: &str, stack: &mut Vec<usize>) -> PyResult<toml::Value> {
    let int = |v: &Bound<'_, PyAny>| {
        v.extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| bad(format!("<dict>: {key} = {v}: an integer must be between {} and {}", i64::MIN, i64::MAX)))
    };
    if v.is_none() {
        return Err(bad(format!("<dict>: {key} is None: give a value, or leave the key out for its default")));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return int(v);
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.downcast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    let d = v.downcast::<PyDict>().ok();
    let seq = v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>();
    if d.is_some() || seq {
        let id = v.as_ptr() as usize;
        if stack.contains(&id) {
            return Err(bad(format!("<dict>: {key}: the {} contains itself", type_name(v))));
        }
        if stack.len() >= MAX_DEPTH {
            return Err(bad(format!("<dict>: {key}: nested more than {MAX_DEPTH} levels deep")));
        }
        stack.push(id);
        let out = match d {
            Some(d) => dict_to_toml_in(d, key, stack).map(toml::Value::Table),
            None => {
                let mut out = Vec::new();
                for (i, x) in v.try_iter()?.enumerate() {
                    out.push(py_to_toml(&x?, &format!("{key}[{i}]"), stack)?);
                }
                Ok(toml::Value::Array(out))
            }
        };
        stack.pop();
        return out;
    }
    // numpy scalars and arrays: the value by its dtype's kind (0-d), or a list.
    if let Ok(dtype) = v.getattr("dtype") {
        let kind: String = dtype.getattr("kind").and_then(|k| k.extract()).unwrap_or_default();
        let ndim: usize = v.getattr("ndim").and_then(|n| n.extract()).unwrap_or(0);
        if ndim == 0 {
            match kind.as_str() {
                "b" => return Ok(toml::Value::Boolean(v.is_truthy()?)),
                "i" | "u" => return int(&v.call_method0("item")?),
                "f" => return Ok(toml::Value::Float(v.extract()?)),
                _ => {}
            }
        } else if matches!(kind.as_str(), "b" | "i" | "u" | "f") {
            return py_to_toml(&v.call_method0("tolist")?, key, stack);
        }
    }
    Err(bad(format!("<dict>: {key}: a {} is not a config value (bool, int, float, str, dict or list)", type_name(v))))
}

fn dict_to_toml(d: &Bound<'_, PyDict>, prefix: &str) -> PyResult<toml::Table> {
    dict_to_toml_in(d, prefix, &mut vec![d.as_ptr() as usize])
}

fn dict_to_toml_in(d: &Bound<'_, PyDict>, prefix: &str, stack: &mut Vec<usize>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let k: String = k.extract().map_err(|_| {
            let at = if prefix.is_empty() { String::new() } else { format!(" {prefix}:") };
            bad(format!("<dict>:{at} keys must be strings, not {}", type_name(&k)))
        })?;
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        t.insert(k, py_to_toml(&v, &key, stack)?);
    }
    Ok(t)
}

/// A loaded, checked config (INTERFACE.md "Config"): pass it to `simulate`, `synth`,
/// `estimate` or `read_trace` to skip parsing on every call.
#[pyclass(module = "hillfit", name = "Config", frozen)]
pub struct PyConfig {
    pub cfg: Config,
    #[pyo3(get)]
    pub source: String,
}

#[pymethods]
impl PyConfig {
    /// The whole config as TOML (every key, defaults included).
    fn to_toml(&self) -> PyResult<String> {
        self.cfg.to_toml().map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
    fn __repr__(&self) -> String {
        format!("hillfit.Config({:?}, muscle={:?})", self.source, self.cfg.muscle.name)
    }
}

/// The `hillfit simulate` reading of a config: messages `SOURCE: <what>`.
fn parse_config(src: &Source) -> PyResult<Config> {
    hillfit_config::parse(&src.text).map_err(|e| bad(format!("{}: {e}", src.name)))
}

/// A config from anything accepted, without copying an already loaded one.
fn with_config<T>(obj: &Bound<'_, PyAny>, f: impl FnOnce(&Config, &str) -> PyResult<T>) -> PyResult<T> {
    if let Ok(c) = obj.downcast::<PyConfig>() {
        let c = c.get();
        return f(&c.cfg, &c.source);
    }
    let src = source_of(obj)?;
    let cfg = parse_config(&src)?;
    f(&cfg, &src.name)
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
// Long calls: off the GIL, on a local rayon pool, interruptible, with progress.

/// What a long call's workers share with the thread that waits for them.
pub(crate) struct Ctl {
    cancel: AtomicBool,
    done: AtomicU64,
    total: u64,
}

/// The payload of the unwinding that stops a cancelled fit (no panic message printed).
pub(crate) struct Cancelled;

impl Ctl {
    pub fn tick(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
    /// Stop the current worker if the call was cancelled (unwinds; caught by [`long_call`]).
    pub fn stop_if_cancelled(&self) {
        if self.cancelled() {
            std::panic::resume_unwind(Box::new(Cancelled));
        }
    }
    fn fraction(&self) -> f64 {
        if self.total == 0 { 0.0 } else { (self.done.load(Ordering::Relaxed) as f64 / self.total as f64).min(1.0) }
    }
}

/// Check `threads` as `hillfit --threads` does; `None` is every core.
fn pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let n = threads.unwrap_or(cores);
    adapt::check_threads(n, cores).map_err(|e| bad(e.to_string()))?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("hillfit-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("threads = {n}: {e}")))
}

/// Run `work` on a local pool of `threads` workers with the GIL released. The calling
/// thread waits, checking for signals (Ctrl-C raises `KeyboardInterrupt` within 0.1 s:
/// the workers see the cancel flag and stop) and handing the fraction done to
/// `progress` as it changes (and 1.0 at the end).
fn long_call<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
    total: u64,
    work: impl FnOnce(&Ctl) -> PyResult<T> + Send,
) -> PyResult<T> {
    let pool = pool(threads)?;
    let ctl = Ctl { cancel: AtomicBool::new(false), done: AtomicU64::new(0), total };
    let progress: Option<Py<PyAny>> = progress.filter(|p| !p.is_none()).map(|p| p.clone().unbind());
    if let Some(cb) = &progress {
        cb.call1(py, (0.0,))?;
    }
    let mut interrupt: Option<PyErr> = None;
    let outcome = py.allow_threads(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel();
            let ctl = &ctl;
            let pool = &pool;
            s.spawn(move || {
                let r = catch_unwind(AssertUnwindSafe(|| pool.install(|| work(ctl))));
                let _ = tx.send(r);
            });
            let mut last = 0.0;
            loop {
                match rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(r) => return r,
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(Box::new("worker thread ended without a result") as Box<dyn std::any::Any + Send>);
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                }
                if interrupt.is_some() {
                    continue;
                }
                Python::with_gil(|py| {
                    if let Err(e) = py.check_signals() {
                        interrupt = Some(e);
                    } else if let Some(cb) = &progress {
                        let f = ctl.fraction();
                        if f > last {
                            last = f;
                            if let Err(e) = cb.call1(py, (f,)) {
                                interrupt = Some(e);
                            }
                        }
                    }
                });
                if interrupt.is_some() {
                    ctl.cancel.store(true, Ordering::SeqCst);
                }
            }
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    match outcome {
        Ok(r) => {
            let r = r?;
            if let Some(cb) = &progress {
                cb.call1(py, (1.0,))?;
            }
            Ok(r)
        }
        Err(p) if p.is::<Cancelled>() => Err(PyKeyboardInterrupt::new_err("interrupted")),
        Err(p) => Err(panic_error(p)),
    }
}

// ---------------------------------------------------------------------------------------
// Helpers for results.

pub(crate) fn arr<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}

fn opt_f64(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

/// Plain Python from JSON (fit.json's groups).
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value as J;
    Ok(match v {
        J::Null => py.None().into_bound(py),
        J::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        J::Number(n) => match n.as_i64() {
            Some(i) if !n.is_f64() => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        J::String(s) => PyString::new(py, s).into_any(),
        J::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json_to_py(py, x)?)?;
            }
            l.into_any()
        }
        J::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// An output struct as a dict, from its serde value (the one description the CLI's JSON
/// files are written from): every field, in order. Fields named in `columnar` (lists of
/// records) become dicts of columns: numpy arrays (`int64` where every value is an
/// integer, `float64` with NaN for `null` where they are numbers), lists otherwise.
pub(crate) fn json_dict<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
    columnar: &[&str],
) -> PyResult<Bound<'py, PyDict>> {
    let v = serde_json::to_value(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let serde_json::Value::Object(o) = v else {
        return Err(PyRuntimeError::new_err("an output is not a JSON object"));
    };
    let d = PyDict::new(py);
    for (k, x) in &o {
        match x {
            serde_json::Value::Array(rows) if columnar.contains(&k.as_str()) => {
                d.set_item(k, records_to_columns(py, rows)?)?
            }
            _ => d.set_item(k, json_to_py(py, x)?)?,
        }
    }
    Ok(d)
}

/// A list of JSON records as a dict of columns (the keys of the first record, in order).
fn records_to_columns<'py>(py: Python<'py>, rows: &[serde_json::Value]) -> PyResult<Bound<'py, PyDict>> {
    use serde_json::Value as J;
    let d = PyDict::new(py);
    let Some(J::Object(first)) = rows.first() else { return Ok(d) };
    for k in first.keys() {
        let cells: Vec<&J> = rows.iter().map(|r| r.get(k).unwrap_or(&J::Null)).collect();
        let ints: Option<Vec<i64>> = cells.iter().map(|c| c.as_i64().filter(|_| !c.is_f64())).collect();
        let numbers = cells.iter().all(|c| c.is_number() || c.is_null());
        if let Some(ints) = ints {
            d.set_item(k, ints.into_pyarray(py))?;
        } else if numbers {
            d.set_item(k, arr(py, cells.iter().map(|c| c.as_f64().unwrap_or(f64::NAN)).collect()))?;
        } else {
            let l = PyList::empty(py);
            for c in cells {
                l.append(json_to_py(py, c)?)?;
            }
            d.set_item(k, l)?;
        }
    }
    Ok(d)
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

pub(crate) use opt_f64 as nan_if_none;

/// A column of numbers: a 1-D numpy array of any numeric dtype (float64 without a copy
/// of Python objects) or a sequence of numbers; `what` names the argument in messages.
pub(crate) fn vec_f64(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<f64>>() {
        return Ok(a.as_array().to_vec());
    }
    if let Ok(ndim) = obj.getattr("ndim").and_then(|n| n.extract::<usize>()) {
        let shape = obj.getattr("shape").map(|s| s.to_string()).unwrap_or_default();
        if ndim != 1 {
            return Err(bad(format!(
                "{what} must be 1-D (one value per sample), not an array of {ndim} dimensions (shape {shape})"
            )));
        }
        let dtype = obj.getattr("dtype").map(|d| d.to_string()).unwrap_or_default();
        let as_float = obj.call_method1("astype", ("float64",));
        return match as_float.as_ref().map(|a| a.extract::<PyReadonlyArray1<f64>>()) {
            Ok(Ok(a)) => Ok(a.as_array().to_vec()),
            _ => Err(bad(format!("{what} must hold numbers, not values of dtype {dtype}"))),
        };
    }
    if obj.is_instance_of::<PyString>() {
        return Err(bad(format!("{what} must be a sequence of numbers, not a str")));
    }
    obj.extract::<Vec<f64>>()
        .map_err(|_| bad(format!("{what} must be a 1-D sequence of numbers, not a {}", type_name(obj))))
}

pub(crate) fn vec_bool(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<bool>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<bool>>() {
        return Ok(a.as_array().to_vec());
    }
    let v: Vec<f64> = vec_f64(obj, what)?;
    Ok(v.into_iter().map(|x| x != 0.0).collect())
}

pub(crate) fn matrix<'py>(py: Python<'py>, m: &[Vec<f64>]) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray2::from_vec2(py, m).map_err(|e| PyRuntimeError::new_err(e.to_string()))?.into_any())
}
