//! The Python side of each `hillfit` command: the library calls the command makes
//! (`crates/cli/src/*.rs`), with Python's argument names in the messages, turned into
//! numpy arrays and dicts. Each block names the command file it follows. Where a command
//! still does work beyond one library call, that work is repeated here (the estimate's
//! finiteness checks, the fit's correlations, the sweep's columns).

use std::path::PathBuf;

use hillfit_config::Config;
use hillfit_data::Trace;
use hillfit_data::ddf::{Action, ProtocolStep};
use hillfit_data::isometric::{self, Kind};
use hillfit_data::workloop::{self, CycleDef};
use hillfit_data::{ForceFlag, ForceUnit, LengthFlag, LengthUnit};
use hillfit_inverse::fit::{Param, Trial};
use hillfit_inverse::outputs;
use hillfit_inverse::plan::{Cell, CellKind, FitJson, FitPlan, GroupOut, Mode, table_columns_of};
use hillfit_model::columns::{self, TraceColumns};
use hillfit_model::{Model, Summary};
use hillfit_study::StudyError;
use hillfit_study::grid::Grid;
use hillfit_study::synth::SynthOptions;
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use rayon::prelude::*;

use crate::{Ctl, Source, arr, bad, nan_if_none, vec_bool, vec_f64};

// --- crates/cli/src/input.rs (hillfit_data::text) -------------------------------------

pub use hillfit_data::text::read_text;

/// [`hillfit_data::text::finite`] as a Python error.
fn finite(source: &str, values: &[(&str, f64)]) -> PyResult<()> {
    hillfit_data::text::finite(source, values).map_err(|e| bad(e.to_string()))
}

/// [`hillfit_data::text::check_threads`], naming the argument `threads`.
pub fn check_threads(n: usize, cores: usize) -> Result<(), hillfit_data::text::InputError> {
    hillfit_data::text::check_threads("threads =", n, cores)
}

/// A fit plan's error as the CLI's exit status chooses it: bad input (`HillfitError`),
/// or a failed solve (`RuntimeError`).
pub fn plan_error(e: hillfit_inverse::plan::PlanError) -> PyErr {
    if e.is_input() { bad(e.to_string()) } else { PyRuntimeError::new_err(e.to_string()) }
}

/// `main::study_error`: bad input naming the source, unless the machine failed. The
/// variants that name a command-line option say the Python argument instead.
fn study_error(source: &str, e: StudyError) -> PyErr {
    let msg = match &e {
        StudyError::Noise { flag, value } => {
            format!("{} = {value} must be >= 0", flag.trim_start_matches("--").replace('-', "_"))
        }
        StudyError::TooManyConditions { count, frequencies, duties, phases, max } => format!(
            "the grid has {count} conditions ({frequencies} frequencies × {duties} duties × {phases} phases), more \
             than max_conditions = {max}; pass a larger max_conditions if you mean it"
        ),
        _ if !e.is_input() => return PyRuntimeError::new_err(e.to_string()),
        _ => e.to_string(),
    };
    bad(format!("{source}: {msg}"))
}

// --- crates/cli/src/simulate.rs --------------------------------------------------------

/// `hillfit simulate` without the files: `summary.json`'s fields (the same serde value,
/// `cycles` as columns), and the `trace.csv` columns.
pub fn simulate<'py>(py: Python<'py>, cfg: &Config, source: &str, trace: bool) -> PyResult<Bound<'py, PyDict>> {
    let columns = TraceColumns::of(cfg, false);
    let names = columns.names();
    let mut cols: Vec<Vec<f64>> = if trace { vec![Vec::new(); names.len()] } else { Vec::new() };
    let mut bad_row = None;
    let summary = py
        .allow_threads(|| {
            hillfit_model::simulate(cfg, trace, &mut |r| {
                if bad_row.is_none() && !columns::row_is_finite(r) {
                    bad_row = Some(r.t);
                }
                for (c, x) in cols.iter_mut().zip(columns.row(r).iter()) {
                    c.push(*x);
                }
            })
        })
        .map_err(|e| bad(format!("{source}: the model could not be solved: {e}")))?;
    if let Some(t) = bad_row {
        finite(source, &[(&format!("trace at t = {t} s"), f64::NAN)])?;
    }
    if let Some(bad) = summary.first_non_finite() {
        finite(source, &[bad])?;
    }
    let d = crate::json_dict(py, &summary, &["cycles"])?;
    if trace {
        let t = PyDict::new(py);
        for (name, c) in names.into_iter().zip(cols) {
            if name == "gate" {
                t.set_item(name, c.into_iter().map(|g| g as i8).collect::<Vec<i8>>().into_pyarray(py))?;
            } else {
                t.set_item(name, arr(py, c))?;
            }
        }
        d.set_item("trace", t)?;
    }
    Ok(d)
}

// --- traces ----------------------------------------------------------------------------


fn length_unit_of(s: &str) -> Option<LengthUnit> {
    match s.to_ascii_lowercase().as_str() {
        "l0" => Some(LengthUnit::L0),
        "mm" => Some(LengthUnit::Mm),
        "m" => Some(LengthUnit::M),
        _ => None,
    }
}

fn force_unit_of(s: &str) -> Option<ForceUnit> {
    match s {
        "mN" | "mn" => Some(ForceUnit::MN),
        "N" | "n" => Some(ForceUnit::N),
        "P0" | "p0" => Some(ForceUnit::P0),
        _ => None,
    }
}

/// A measured trace as a dict: columns in the file's units, and what the file states.
pub fn trace_dict<'py>(py: Python<'py>, tr: &Trace) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("source", &tr.source)?;
    d.set_item("time", arr(py, tr.time_s.clone()))?;
    d.set_item("length", arr(py, tr.length.clone()))?;
    d.set_item("force", arr(py, tr.force.clone()))?;
    d.set_item("stim", tr.stim.clone().into_pyarray(py))?;
    d.set_item("length_unit", tr.length_unit.map(LengthUnit::name))?;
    d.set_item("force_unit", tr.force_unit.map(ForceUnit::name))?;
    // The muscle's L0 (mm) and P0 (N) a file in L0 and P0 states (hillfit synth's).
    d.set_item("l0_mm", tr.l0_mm)?;
    d.set_item("p0_n", tr.p0_n)?;
    d.set_item("cycle_frequency", tr.cycle_frequency())?;
    d.set_item("train_frequency", tr.train_frequency())?;
    d.set_item("sample_rate", tr.uniform_dt().map(|dt| 1.0 / dt))?;
    Ok(d)
}

/// A trace from a path (read as the commands read it) or from a `read_trace` dict
/// (columns, units and the protocol's cycle and train frequencies).
pub fn trace_of(obj: &Bound<'_, PyAny>) -> PyResult<Trace> {
    let Ok(d) = obj.downcast::<PyDict>() else {
        let path: PathBuf = obj.extract().map_err(|_| bad("a trace must be a path or a dict from read_trace"))?;
        return hillfit_data::read_trace(&path).map_err(|e| bad(e.to_string()));
    };
    let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> { Ok(d.get_item(k)?.filter(|v| !v.is_none())) };
    let need = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        get(k)?.ok_or_else(|| bad(format!("trace dict: missing {k:?} (time, length, force; stim optional)")))
    };
    let text = |k: &str, v: Bound<'_, PyAny>| -> PyResult<String> {
        v.extract().map_err(|_| bad(format!("trace[{k:?}] must be a str, not a {}", crate::type_name(&v))))
    };
    let number = |k: &str, v: Bound<'_, PyAny>| -> PyResult<f64> {
        v.extract().map_err(|_| bad(format!("trace[{k:?}] must be a number, not a {}", crate::type_name(&v))))
    };
    let source: String = match get("source")? {
        Some(s) => text("source", s)?,
        None => "<trace>".into(),
    };
    let mut tr = Trace {
        source,
        time_s: vec_f64(&need("time")?, "trace[\"time\"]")?,
        length: vec_f64(&need("length")?, "trace[\"length\"]")?,
        force: vec_f64(&need("force")?, "trace[\"force\"]")?,
        stim: match get("stim")? {
            Some(s) => vec_bool(&s, "trace[\"stim\"]")?,
            None => Vec::new(),
        },
        ..Default::default()
    };
    let n = tr.time_s.len();
    if tr.length.len() != n || tr.force.len() != n || !(tr.stim.is_empty() || tr.stim.len() == n) {
        return Err(bad(format!("{}: the trace's columns differ in length", tr.source)));
    }
    if let Some(u) = get("length_unit")? {
        let s = text("length_unit", u)?;
        tr.length_unit = Some(length_unit_of(&s).ok_or_else(|| bad(format!("length_unit {s:?}: mm, m or L0")))?);
    }
    for (key, slot) in [("l0_mm", &mut tr.l0_mm), ("p0_n", &mut tr.p0_n)] {
        if let Some(v) = get(key)?
            && !v.is_none()
        {
            let x = number(key, v)?;
            if !(x > 0.0 && x.is_finite()) {
                return Err(bad(format!("trace[{key:?}] = {x}: must be > 0")));
            }
            *slot = Some(x);
        }
    }
    if let Some(u) = get("force_unit")? {
        let s = text("force_unit", u)?;
        tr.force_unit = Some(force_unit_of(&s).ok_or_else(|| bad(format!("force_unit {s:?}: mN, N or P0")))?);
    }
    if let Some(f) = get("cycle_frequency")? {
        let frequency_hz = number("cycle_frequency", f)?;
        tr.protocol.push(ProtocolStep {
            wait_s: 0.0,
            action: Action::SineWave { frequency_hz, amplitude: 0.0, cycles: 0.0 },
            port: String::new(),
        });
    }
    if let Some(f) = get("train_frequency")? {
        let train_hz = number("train_frequency", f)?;
        tr.protocol.push(ProtocolStep {
            wait_s: 0.0,
            action: Action::StimulusTrain { offset_s: 0.0, pulse_hz: 0.0, width_ms: 0.0, pulses: 1, train_hz },
            port: String::new(),
        });
    }
    Ok(tr)
}

/// A config (default: the defaults) with `[data]` keys set from `read_trace`'s
/// keyword arguments, checked as a config's `[data]` table is.
pub fn config_with_data(config: Option<&Bound<'_, PyAny>>, options: Option<&Bound<'_, PyDict>>) -> PyResult<Config> {
    let (name, mut table): (String, toml::Table) = match config {
        Some(c) if c.downcast::<crate::PyConfig>().is_ok() => {
            let c = c.downcast::<crate::PyConfig>()?.get();
            if options.is_none() {
                return Ok(c.cfg.clone());
            }
            let t = c.cfg.to_toml().map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            (c.source.clone(), toml::from_str(&t).map_err(|e| PyRuntimeError::new_err(e.to_string()))?)
        }
        Some(c) => {
            let src = crate::source_of(c)?;
            if options.is_none() {
                return hillfit_config::parse(&src.text).map_err(|e| bad(format!("{}: {e}", src.name)));
            }
            let t = hillfit_data::toml_file::parse(&src.text).map_err(|e| bad(format!("{}: {e}", src.name)))?;
            (src.name, t)
        }
        None => ("<data options>".into(), toml::Table::new()),
    };
    if let Some(opts) = options {
        let data = table.entry("data").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(data) = data else { return Err(bad(format!("{name}: data must be a table"))) };
        for (k, v) in crate::dict_to_toml(opts, "data")? {
            data.insert(k, v);
        }
    }
    let text = toml::to_string(&table).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    hillfit_config::parse(&text).map_err(|e| bad(format!("{name}: {e}")))
}

// --- crates/cli/src/analyze.rs (one file: hillfit_data::workloop::analyze_trace) --------

pub struct AnalyzeOptions {
    def: CycleDef,
    gear_ratio: f64,
    frequency: Option<f64>,
    length_unit: Option<LengthFlag>,
    force_unit: Option<ForceFlag>,
}

impl AnalyzeOptions {
    pub fn parse(
        cycles: &str,
        gear_ratio: f64,
        frequency: Option<f64>,
        lu: Option<&str>,
        fu: Option<&str>,
    ) -> PyResult<Self> {
        let def = match cycles {
            "lo" => CycleDef::Lo,
            "p2p" => CycleDef::P2p,
            "t2t" => CycleDef::T2t,
            other => return Err(bad(format!("cycles = {other:?}: must be \"lo\", \"p2p\" or \"t2t\""))),
        };
        if !(gear_ratio > 0.0 && gear_ratio.is_finite()) {
            return Err(bad(format!("gear_ratio = {gear_ratio} must be > 0")));
        }
        let length_unit = match lu.map(str::to_ascii_lowercase).as_deref() {
            None => None,
            Some("mm") => Some(LengthFlag::Mm),
            Some("m") => Some(LengthFlag::M),
            Some("um" | "µm") => Some(LengthFlag::Um),
            Some(_) => return Err(bad(format!("length_unit = {lu:?}: must be \"mm\", \"m\" or \"um\""))),
        };
        let force_unit = match fu {
            None => None,
            Some("mN" | "mn") => Some(ForceFlag::MN),
            Some("N" | "n") => Some(ForceFlag::N),
            Some("g" | "gf") => Some(ForceFlag::Gf),
            Some(_) => return Err(bad(format!("force_unit = {fu:?}: must be \"mN\", \"N\" or \"g\""))),
        };
        Ok(Self { def, gear_ratio, frequency, length_unit, force_unit })
    }
}

pub fn analyze<'py>(py: Python<'py>, mut tr: Trace, o: &AnalyzeOptions) -> PyResult<Bound<'py, PyDict>> {
    let src = tr.source.clone();
    tr.resolve_units(o.length_unit, o.force_unit, ("length_unit", "force_unit")).map_err(|e| bad(e.to_string()))?;
    if tr.time_s.len() < 3 {
        return Err(bad(format!("{src}: too few samples ({}) for a work-loop analysis", tr.time_s.len())));
    }
    tr.sample_interval().map_err(|e| bad(e.to_string()))?;
    let an =
        workloop::analyze_trace(&tr, o.frequency, o.gear_ratio, o.def).map_err(|e| bad(e.message("frequency =")))?;
    let (freq, rate, cycles) = (an.frequency, an.sample_rate, &an.cycles);
    let d = PyDict::new(py);
    d.set_item("cycle", cycles.iter().map(|c| c.cycle as i64).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("t_start", arr(py, cycles.iter().map(|c| c.t_start).collect()))?;
    d.set_item("t_end", arr(py, cycles.iter().map(|c| c.t_end).collect()))?;
    d.set_item("work_j", arr(py, cycles.iter().map(|c| c.work_j).collect()))?;
    d.set_item("net_power_w", arr(py, cycles.iter().map(|c| c.net_power_w).collect()))?;
    d.set_item("mean_fv_power_w", arr(py, cycles.iter().map(|c| c.mean_fv_power_w).collect()))?;
    d.set_item("first", cycles.iter().map(|c| c.first as i64).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("last", cycles.iter().map(|c| c.last as i64).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("frequency", freq)?;
    d.set_item("sample_rate", rate)?;
    d.set_item("length_m", arr(py, an.length_m))?;
    d.set_item("force_n", arr(py, an.force_n))?;
    Ok(d)
}

// --- crates/cli/src/isometric.rs (hillfit_data::isometric::{analyze_file, columns}) ----

pub fn isometric<'py>(
    py: Python<'py>,
    paths: &[PathBuf],
    single: bool,
    rising: &[f64],
    relaxing: &[f64],
    gear_ratio: f64,
    kind: &str,
) -> PyResult<Bound<'py, PyDict>> {
    isometric::check_set_points("rising", rising).map_err(|e| bad(e.to_string()))?;
    isometric::check_set_points("relaxing", relaxing).map_err(|e| bad(e.to_string()))?;
    if !(gear_ratio > 0.0 && gear_ratio.is_finite()) {
        return Err(bad(format!("gear_ratio = {gear_ratio} must be > 0")));
    }
    let fallback = match kind {
        "auto" => None,
        "twitch" => Some(Kind::Twitch),
        "tetanus" => Some(Kind::Tetanus),
        other => return Err(bad(format!("kind = {other:?}: must be \"auto\", \"twitch\" or \"tetanus\""))),
    };
    if paths.is_empty() {
        return Err(bad("isometric: no files"));
    }
    let files = paths
        .iter()
        .map(|p| isometric::analyze_file(p, fallback, gear_ratio, rising, relaxing))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| bad(e.to_string()))?;
    let (names, cols) = isometric::columns(&files, rising, relaxing);
    let rows: Vec<(&str, &str, &isometric::Timing)> =
        files.iter().map(|f| (f.id.as_str(), f.unit, &f.timing)).collect();
    let d = PyDict::new(py);
    let ids: Vec<&str> = rows.iter().map(|r| r.0).collect();
    let types: Vec<&str> = rows.iter().map(|r| r.2.kind.name()).collect();
    let units: Vec<&str> = rows.iter().map(|r| r.1).collect();
    if single {
        d.set_item("file_id", ids[0])?;
        for (n, c) in names.iter().zip(&cols) {
            d.set_item(n, c[0])?;
        }
        d.set_item("type", types[0])?;
        d.set_item("force_unit", units[0])?;
        d.set_item("last_row_used", rows[0].2.last_row_used)?;
    } else {
        d.set_item("file_id", PyList::new(py, &ids)?)?;
        for (n, c) in names.iter().zip(cols) {
            d.set_item(n, arr(py, c))?;
        }
        d.set_item("type", PyList::new(py, &types)?)?;
        d.set_item("force_unit", PyList::new(py, &units)?)?;
        d.set_item("last_row_used", rows.iter().map(|r| r.2.last_row_used).collect::<Vec<_>>().into_pyarray(py))?;
    }
    Ok(d)
}

// --- crates/cli/src/estimate.rs --------------------------------------------------------

pub fn estimate<'py>(py: Python<'py>, tr: &Trace, cfg: &Config) -> PyResult<Bound<'py, PyDict>> {
    let m = tr.normalise(&cfg.data, &cfg.muscle, cfg.activation.gate_width).map_err(|e| bad(e.to_string()))?;
    let model = Model::from_config(cfg);
    let src = tr.source.clone();
    let (rows, summary) = py
        .allow_threads(|| hillfit_inverse::estimate(&model, &m, &cfg.estimate))
        .map_err(|e| bad(format!("{src}: {e}")))?;
    let si = outputs::EstimateSi::of(&summary, cfg.muscle.p0, cfg.muscle.l0);
    if let Some((name, v)) = outputs::estimate_non_finite(&rows, &summary, &si, "trace") {
        finite(&src, &[(&name, v)])?;
    }
    let d = crate::json_dict(py, &outputs::EstimateJson { summary: &summary, si }, &[])?;
    let t = PyDict::new(py);
    let cols: Vec<[f64; 11]> = rows.iter().map(|r| r.columns()).collect();
    for (j, name) in outputs::ESTIMATE_HEADER.split(',').enumerate() {
        t.set_item(name, arr(py, cols.iter().map(|c| c[j]).collect()))?;
    }
    d.set_item("trace", t)?;
    Ok(d)
}

// --- crates/cli/src/synth.rs -----------------------------------------------------------

pub fn synth<'py>(
    py: Python<'py>,
    cfg: &Config,
    source: &str,
    noise: f64,
    seed: u64,
    length_noise: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = SynthOptions { noise, length_noise, seed };
    let (rows, pulses) =
        py.allow_threads(|| hillfit_study::synth::synth(cfg, &opts)).map_err(|e| study_error(source, e))?;
    let d = PyDict::new(py);
    d.set_item("time", arr(py, rows.iter().map(|r| r.t).collect()))?;
    d.set_item("length", arr(py, rows.iter().map(|r| r.length).collect()))?;
    d.set_item("force", arr(py, rows.iter().map(|r| r.force).collect()))?;
    d.set_item("stim", rows.iter().map(|r| r.stim).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("length_unit", "L0")?;
    d.set_item("force_unit", "P0")?;
    d.set_item("source", format!("synth({source})"))?;
    d.set_item("n_pulses", pulses)?;
    d.set_item("dt", cfg.output.dt)?;
    Ok(d)
}

// --- crates/cli/src/fit.rs -------------------------------------------------------------

/// An upper bound of the cost evaluations of a plan (`fit.starts × fit.max_iters` per
/// fitted group or trial and stage): `progress` gets evaluations ÷ this, then 1.0.
pub fn fit_budget(plan: &FitPlan, text: &str) -> u64 {
    let t: toml::Table = toml::from_str(text).unwrap_or_default();
    let fit = t.get("fit").and_then(|f| f.as_table());
    let int = |k: &str, d: i64| fit.and_then(|f| f.get(k)).and_then(|v| v.as_integer()).unwrap_or(d).max(1) as u64;
    let (starts, iters) = (int("starts", 4), int("max_iters", 4000));
    let mut n = 0;
    for hillfit_inverse::plan::Stage { groups: chosen, mode, .. } in &plan.stages {
        let groups = chosen.clone().unwrap_or_else(|| plan.groups.clone());
        for g in &groups {
            let members = plan.trials.iter().filter(|t| &t.group == g).count() as u64;
            n += if *mode == Mode::PerTrialAverage { members } else { 1 };
        }
    }
    (n * starts * (iters + 1)).max(1)
}

/// Each group's free parameters (of the stage that fitted it) and their correlation
/// matrix (Gauss–Newton, as the fit's standard errors), where `JᵀJ` is invertible.
pub type Correlations = Vec<(Vec<Param>, Option<Vec<Vec<f64>>>)>;

pub fn run_fit(plan: &FitPlan, ctl: &Ctl) -> PyResult<(Vec<GroupOut>, Correlations)> {
    let outputs = plan
        .run(&|_cost| {
            ctl.tick();
            ctl.stop_if_cancelled();
        })
        .map_err(plan_error)?;
    let corr = outputs
        .par_iter()
        .map(|o| {
            ctl.stop_if_cancelled();
            let free = plan.stages[o.stage - 1].free.clone();
            // With rundown or per-trial values, the fit's own covariance (over every
            // coordinate, its shared block here).
            if let Some(j) = o.joint.as_ref().filter(|j| !j.extra_values.is_empty()) {
                return (free, j.corr.clone());
            }
            let members: Vec<&Trial> = plan.trials.iter().filter(|t| t.group == o.group).collect();
            let (_, c) = hillfit_inverse::sensitivity::gauss_newton(&o.params, &free, &members);
            (free, c)
        })
        .collect();
    Ok((outputs, corr))
}

pub fn fit_result<'py>(
    py: Python<'py>,
    plan: &FitPlan,
    outputs: &[GroupOut],
    corr: &Correlations,
) -> PyResult<Bound<'py, PyDict>> {
    let free = plan.last_free();
    let table = PyDict::new(py);
    for col in table_columns_of(outputs, free) {
        let cells: Vec<Cell> = outputs.iter().map(|o| col.cell(o)).collect();
        let number = |c: &Cell| match c {
            Cell::Number(v) | Cell::Maybe(Some(v)) => *v,
            _ => f64::NAN,
        };
        match col.kind {
            CellKind::Text => {
                let text: Vec<String> = cells.iter().map(|c| c.to_string()).collect();
                table.set_item(&col.name, PyList::new(py, text)?)?
            }
            CellKind::Number => table.set_item(&col.name, arr(py, cells.iter().map(number).collect()))?,
            CellKind::Count => {
                let n: Vec<u64> = cells.iter().map(|c| if let Cell::Count(n) = c { *n } else { 0 }).collect();
                table.set_item(&col.name, n.into_pyarray(py))?
            }
            CellKind::Flag => {
                let b: Vec<bool> = cells.iter().map(|c| matches!(c, Cell::Flag(true))).collect();
                table.set_item(&col.name, b.into_pyarray(py))?
            }
        }
    }
    let predictions: Vec<_> = plan.predict(outputs).into_iter().map(|(p, _)| p).collect();
    let d = crate::json_dict(py, &FitJson::of(plan, outputs, &predictions), &[])?;
    d.set_item("table", table)?;
    let se = PyDict::new(py);
    let correlations = PyDict::new(py);
    for (o, (names, c)) in outputs.iter().zip(corr) {
        let g = PyDict::new(py);
        for (q, v) in o.se.iter() {
            g.set_item(q.name(), *v)?;
        }
        se.set_item(&o.group, g)?;
        let names: Vec<&str> = names.iter().map(|q| q.name()).collect();
        match c {
            Some(m) => {
                let e = PyDict::new(py);
                e.set_item("parameters", PyList::new(py, &names)?)?;
                e.set_item("matrix", crate::matrix(py, m)?)?;
                correlations.set_item(&o.group, e)?;
            }
            None => correlations.set_item(&o.group, py.None())?,
        }
    }
    d.set_item("se", se)?;
    d.set_item("correlations", correlations)?;
    d.set_item("table_md", hillfit_inverse::plan::tables(outputs, free).1)?;
    Ok(d)
}

// --- crates/cli/src/sweep.rs, hillfit_study::run::run_range ----------------------------

/// An axis from a keyword argument: a number, a sequence (list, tuple, numpy array) or
/// `{"from": a, "to": b, "steps": n}`.
fn axis_value(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if let Ok(d) = v.downcast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String =
                k.extract().map_err(|_| bad(format!("{key}: the keys are \"from\", \"to\" and \"steps\"")))?;
            let val = if k == "steps" {
                toml::Value::Integer(x.extract().map_err(|_| bad(format!("{key}[\"steps\"] must be an integer")))?)
            } else {
                toml::Value::Float(x.extract().map_err(|_| bad(format!("{key}[{k:?}] must be a number")))?)
            };
            t.insert(k, val);
        }
        return Ok(toml::Value::Table(t));
    }
    if !v.is_instance_of::<PyString>() && !v.hasattr("ndim")? {
        if let Ok(x) = v.extract::<f64>() {
            return Ok(toml::Value::Array(vec![toml::Value::Float(x)]));
        }
    }
    if let Ok(0) = v.getattr("ndim").and_then(|n| n.extract::<usize>()) {
        let x: f64 = v.extract().map_err(|_| bad(format!("{key} must hold numbers")))?;
        return Ok(toml::Value::Array(vec![toml::Value::Float(x)]));
    }
    let xs = vec_f64(v, key).map_err(|e| {
        let why = e.value(v.py()).to_string();
        bad(format!("{why}: give {key} as a number, a sequence of numbers or {{\"from\": a, \"to\": b, \"steps\": n}}"))
    })?;
    Ok(toml::Value::Array(xs.into_iter().map(toml::Value::Float).collect()))
}

/// The grid of a sweep file, or of a config with axes given as arguments (an axis not
/// given is the file's `[sweep]` one, else the config's protocol value).
pub fn sweep_grid(
    src: &Source,
    frequency: Option<&Bound<'_, PyAny>>,
    duty: Option<&Bound<'_, PyAny>>,
    phase: Option<&Bound<'_, PyAny>>,
    max_conditions: u64,
) -> PyResult<Grid> {
    let given: Vec<(&str, &Bound<'_, PyAny>)> = [("frequency", frequency), ("duty", duty), ("phase", phase)]
        .into_iter()
        .filter_map(|(k, v)| Some((k, v?)))
        .collect();
    let text = if given.is_empty() {
        src.text.clone()
    } else {
        let mut table: toml::Table =
            hillfit_data::toml_file::parse(&src.text).map_err(|e| bad(format!("{}: {e}", src.name)))?;
        let protocol = table.get("protocol").and_then(|p| p.as_table()).cloned().unwrap_or_default();
        let defaults = hillfit_model::Config::default().protocol;
        let sweep = table.entry("sweep").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(sweep) = sweep else { return Err(bad(format!("{}: sweep must be a table", src.name))) };
        for (k, v) in &given {
            sweep.insert(k.to_string(), axis_value(v, k)?);
        }
        for (k, d) in [("frequency", defaults.frequency), ("duty", defaults.duty), ("phase", defaults.phase)] {
            if !sweep.contains_key(k) {
                let x = protocol.get(k).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
                sweep.insert(k.into(), toml::Value::Array(vec![toml::Value::Float(x.unwrap_or(d))]));
            }
        }
        toml::to_string(&table).map_err(|e| PyRuntimeError::new_err(e.to_string()))?
    };
    hillfit_study::load_str(&text, max_conditions).map_err(|e| study_error(&src.name, e))
}

/// The scalar summary fields of `sweep.csv`, one value per condition in grid order.
pub struct SweepCols {
    work: Vec<f64>,
    heat: Vec<f64>,
    energy: Vec<f64>,
    efficiency: Vec<f64>,
    power: Vec<f64>,
    peak_force: Vec<f64>,
    n_pulses: Vec<i64>,
    /// `passive_work` and `total_work`, with a `[passive]` table (MODEL.md §9.2).
    passive: Option<(Vec<f64>, Vec<f64>)>,
}

/// `run_range` over the whole grid, keeping the summaries instead of CSV text.
pub fn run_sweep(g: &Grid, source: &str, ctl: &Ctl) -> PyResult<SweepCols> {
    const CHUNK: u64 = 4096;
    let len = g.len() as usize;
    let mut c = SweepCols {
        work: Vec::with_capacity(len),
        heat: Vec::with_capacity(len),
        energy: Vec::with_capacity(len),
        efficiency: Vec::with_capacity(len),
        power: Vec::with_capacity(len),
        peak_force: Vec::with_capacity(len),
        n_pulses: Vec::with_capacity(len),
        passive: g.base().passive.is_some().then(|| (Vec::with_capacity(len), Vec::with_capacity(len))),
    };
    let mut at = 0;
    while at < g.len() {
        let stop = (at + CHUNK).min(g.len());
        let results: Vec<Result<Summary, StudyError>> = (at..stop)
            .into_par_iter()
            .map(|i| {
                ctl.stop_if_cancelled();
                let s = hillfit_study::run::condition(g, i)?;
                ctl.tick();
                Ok(s)
            })
            .collect();
        for r in results {
            let s = r.map_err(|e| study_error(source, e))?;
            c.work.push(s.work);
            c.heat.push(s.heat);
            c.energy.push(s.energy);
            c.efficiency.push(nan_if_none(s.efficiency));
            c.power.push(nan_if_none(s.power));
            c.peak_force.push(s.peak_force);
            c.n_pulses.push(s.n_pulses as i64);
            if let (Some((pw, tw)), Some(p)) = (&mut c.passive, s.passive) {
                pw.push(p.passive_work);
                tw.push(p.total_work);
            }
        }
        at = stop;
    }
    Ok(c)
}

pub fn sweep_result<'py>(py: Python<'py>, g: &Grid, c: SweepCols) -> PyResult<Bound<'py, PyDict>> {
    let (nf, nd, np) = (g.freqs.len() as usize, g.duties.len() as usize, g.phases.len() as usize);
    let d = PyDict::new(py);
    let axis = |a: &hillfit_study::Axis| a.values().collect::<Vec<f64>>();
    d.set_item("frequency", arr(py, axis(&g.freqs)))?;
    d.set_item("duty", arr(py, axis(&g.duties)))?;
    d.set_item("phase", arr(py, axis(&g.phases)))?;
    // Flat columns in grid order, as sweep.csv.
    let table = PyDict::new(py);
    let n = g.len();
    let idx: Vec<(u64, u64, u64)> = (0..n).map(|i| g.index(i)).collect();
    table.set_item("frequency", arr(py, idx.iter().map(|i| g.freqs.get(i.0)).collect()))?;
    table.set_item("duty", arr(py, idx.iter().map(|i| g.duties.get(i.1)).collect()))?;
    table.set_item("phase", arr(py, idx.iter().map(|i| g.phases.get(i.2)).collect()))?;
    let shape = [nf, nd, np];
    let float_cols = [
        ("work", c.work),
        ("heat", c.heat),
        ("energy", c.energy),
        ("efficiency", c.efficiency),
        ("power", c.power),
        ("peak_force", c.peak_force),
    ];
    // The grid-shaped arrays and the flat columns do not share memory.
    let put = |name: &str, v: Vec<f64>| -> PyResult<()> {
        d.set_item(name, v.clone().into_pyarray(py).reshape(shape)?)?;
        table.set_item(name, v.into_pyarray(py))
    };
    for (name, v) in float_cols {
        put(name, v)?;
    }
    d.set_item("n_pulses", c.n_pulses.clone().into_pyarray(py).reshape(shape)?)?;
    table.set_item("n_pulses", c.n_pulses.into_pyarray(py))?;
    // With `[passive]`, its columns last, as in sweep.csv.
    if let Some((pw, tw)) = c.passive {
        put("passive_work", pw)?;
        put("total_work", tw)?;
    }
    d.set_item("table", table)?;
    Ok(d)
}
