//! Traces: the unit names of Python's options, a `Trace` as a dict and back, and a
//! config with `[data]` options given as a dict.

use super::*;

pub(crate) fn length_unit_of(s: &str) -> Option<LengthUnit> {
    match s.to_ascii_lowercase().as_str() {
        "l0" => Some(LengthUnit::L0),
        "mm" => Some(LengthUnit::Mm),
        "m" => Some(LengthUnit::M),
        _ => None,
    }
}

pub(crate) fn force_unit_of(s: &str) -> Option<ForceUnit> {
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
