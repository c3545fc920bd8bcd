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

mod study;
mod traces;

pub use study::*;
pub use traces::*;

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
