//! Fits and sweeps: the budgets, runs and results of `hillfit fit` and `hillfit sweep`.

use super::*;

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
pub(crate) fn axis_value(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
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
