//! What a fit writes as text: `fit.json`'s fields, `table.csv` and `table.md` laid out
//! like L&W Table 1, and the number format they share.

use std::fmt::Write as _;

use hillfit_data::csvout::Table;
use serde::Serialize;

use super::fit_plan::FitPlan;
use super::run::{GroupOut, Prediction};
use crate::fit::{Loss, Param};

/// `fit.json`'s figures (without the provenance the command adds): every front end's
/// fit result carries these fields.
#[derive(Serialize)]
pub struct FitJson<'a> {
    /// The fit file.
    pub config: String,
    pub loss: Loss,
    pub groups: &'a [GroupOut],
    pub predictions: &'a [Prediction],
    /// `[fit] start_from_twitch`: each group's τ1, τ2 starts from the twitch's kinetics
    /// (empty without it).
    pub twitch_starts: &'a [(String, crate::twitch::TwitchStart)],
}

impl<'a> FitJson<'a> {
    pub fn of(plan: &'a FitPlan, groups: &'a [GroupOut], predictions: &'a [Prediction]) -> Self {
        FitJson {
            config: plan.path.display().to_string(),
            loss: plan.loss,
            groups,
            predictions,
            twitch_starts: &plan.twitch_starts,
        }
    }
}

/// The leading columns of `table.csv`.
pub const COLUMNS: [&str; 13] =
    ["group", "frequency", "p0", "l0", "vmax", "g", "s_l", "s_h", "x0", "tau1", "tau2", "k", "n"];

/// A number for people: four significant digits, in exponent form only when very large
/// or small (`0.1679`, `1.234e-7`, not `1.6794e0`).
pub fn readable(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let mag = x.abs().log10().floor();
    if (-3.0..5.0).contains(&mag) {
        let decimals = (3.0 - mag).max(0.0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

/// `table.csv` and `table.md` (INTERFACE.md `hillfit fit`, laid out like L&W Table 1)
/// of a fit's results; `free` are the parameters whose SE columns the CSV carries.
pub fn tables(outputs: &[GroupOut], free: &[Param]) -> (String, String) {
    (csv_table(outputs, free), md_table(outputs, free))
}

/// [`table_columns`] for these results: with `rundown` and `rundown_se` (δ per hour,
/// MODEL.md §11.4) when any group fitted a rundown.
pub fn table_columns_of(outputs: &[GroupOut], free: &[Param]) -> Vec<TableColumn> {
    let mut cols = table_columns(free);
    if outputs.iter().any(|o| o.rundown.is_some()) {
        let value: fn(&GroupOut) -> Cell = |o| Cell::Maybe(o.rundown.map(|r| r.value));
        let se: fn(&GroupOut) -> Cell = |o| Cell::Maybe(o.rundown.and_then(|r| r.se));
        cols.push(TableColumn { name: "rundown".into(), kind: CellKind::Number, get: Get::Of(value) });
        cols.push(TableColumn { name: "rundown_se".into(), kind: CellKind::Number, get: Get::Of(se) });
    }
    cols
}

/// A cell of the fit table.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Text(String),
    Number(f64),
    /// A figure that may be undefined (a standard error): an empty CSV cell.
    Maybe(Option<f64>),
    Count(u64),
    Flag(bool),
}

impl std::fmt::Display for Cell {
    /// The cell as `table.csv` writes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cell::Text(s) => f.write_str(s),
            Cell::Number(v) | Cell::Maybe(Some(v)) => write!(f, "{v}"),
            Cell::Maybe(None) => Ok(()),
            Cell::Count(n) => write!(f, "{n}"),
            Cell::Flag(b) => write!(f, "{b}"),
        }
    }
}

/// What a column of the fit table holds (a front end's type for it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellKind {
    Text,
    /// Numbers, some possibly undefined.
    Number,
    Count,
    Flag,
}

/// How a column reads a group's result.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Get {
    Of(fn(&GroupOut) -> Cell),
    Value(Param),
    Se(Param),
}

/// A column of the fit table (`table.csv`, and every front end's fit table).
#[derive(Clone, Debug)]
pub struct TableColumn {
    pub name: String,
    pub kind: CellKind,
    get: Get,
}

impl TableColumn {
    /// This column's cell of a group's row.
    pub fn cell(&self, o: &GroupOut) -> Cell {
        match self.get {
            Get::Of(f) => f(o),
            Get::Value(q) => Cell::Number(q.get(&o.params)),
            Get::Se(q) => Cell::Maybe(o.se.get(q).copied().flatten()),
        }
    }
}

/// The columns of the fit table, in order: every parameter of the leading [`COLUMNS`],
/// the fit's figures, an SE column per free parameter, then each free parameter that is
/// not among the leading columns (MODEL.md §9.5). The one description `table.csv` and
/// the other front ends' tables are built from.
pub fn table_columns(free: &[Param]) -> Vec<TableColumn> {
    type Of = fn(&GroupOut) -> Cell;
    let fixed: [(&str, CellKind, Of); 18] = [
        ("group", CellKind::Text, |o| Cell::Text(o.group.clone())),
        ("frequency", CellKind::Number, |o| Cell::Maybe(o.frequency.is_finite().then_some(o.frequency))),
        ("p0", CellKind::Number, |o| Cell::Number(o.params.muscle.p0)),
        ("l0", CellKind::Number, |o| Cell::Number(o.params.muscle.l0)),
        ("vmax", CellKind::Number, |o| Cell::Number(o.params.muscle.vmax)),
        ("g", CellKind::Number, |o| Cell::Number(o.params.muscle.g)),
        ("s_l", CellKind::Number, |o| Cell::Number(o.params.muscle.s_l)),
        ("s_h", CellKind::Number, |o| Cell::Number(o.params.muscle.s_h)),
        ("x0", CellKind::Number, |o| Cell::Number(o.params.muscle.x0)),
        ("tau1", CellKind::Number, |o| Cell::Number(o.params.activation.tau1)),
        ("tau2", CellKind::Number, |o| Cell::Number(o.params.activation.tau2)),
        ("k", CellKind::Number, |o| Cell::Number(o.params.activation.k)),
        ("n", CellKind::Number, |o| Cell::Number(o.params.activation.n)),
        ("rmse", CellKind::Number, |o| Cell::Number(o.rmse)),
        ("r2", CellKind::Number, |o| Cell::Number(o.r2)),
        ("cost", CellKind::Number, |o| Cell::Number(o.cost)),
        ("evaluations", CellKind::Count, |o| Cell::Count(o.evaluations)),
        ("converged", CellKind::Flag, |o| Cell::Flag(o.converged)),
    ];
    let mut cols: Vec<TableColumn> =
        fixed.into_iter().map(|(name, kind, f)| TableColumn { name: name.to_owned(), kind, get: Get::Of(f) }).collect();
    debug_assert!(cols.iter().zip(COLUMNS).all(|(c, n)| c.name == n));
    for &q in free {
        cols.push(TableColumn { name: format!("{}_se", q.name()), kind: CellKind::Number, get: Get::Se(q) });
    }
    for &q in free.iter().filter(|q| !COLUMNS.contains(&q.name())) {
        cols.push(TableColumn { name: q.name().to_owned(), kind: CellKind::Number, get: Get::Value(q) });
    }
    cols
}

/// `table.csv`: the columns of [`table_columns`], a row per group.
pub(crate) fn csv_table(outputs: &[GroupOut], free: &[Param]) -> String {
    let cols = table_columns_of(outputs, free);
    let mut csv = Table::header(cols.iter().map(|c| c.name.as_str()));
    for o in outputs {
        csv.push(cols.iter().map(|c| c.cell(o).to_string()));
    }
    csv.finish()
}

/// `table.md`: L&W Table 1's columns (τ1, τ2, K, n with their SEs), then any other free
/// parameter, then the fit's figures.
pub(crate) fn md_table(outputs: &[GroupOut], free: &[Param]) -> String {
    let shown = [Param::Tau1, Param::Tau2, Param::K, Param::N];
    let more: Vec<Param> = free.iter().copied().filter(|q| !shown.contains(q)).collect();
    let mut md = String::from("| group | f (Hz) | τ1 (s) | τ2 (s) | K | n |");
    let mut rule = String::from("|---|---|---|---|---|---|");
    for q in &more {
        let unit = q.info().unit;
        let _ = if unit.is_empty() { write!(md, " {} |", q.name()) } else { write!(md, " {} ({unit}) |", q.name()) };
        rule.push_str("---|");
    }
    md.push_str(" RMSE (P0) | R² | cost | evals | converged |\n");
    md.push_str(&rule);
    md.push_str("---|---|---|---|---|\n");
    for o in outputs {
        let (p, a) = (&o.params, &o.params.activation);
        let cell = |q: Param, v: f64| match o.se.get(q).copied().flatten() {
            Some(s) if s >= 1e-4 => format!("{v:.4} ± {s:.4}"),
            Some(s) => format!("{v:.6} ± {s:.1e}"),
            None if o.values.contains(q) => format!("{v:.4} ± ?"),
            None => format!("{v:.4} (fixed)"),
        };
        let _ = write!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            o.group,
            if o.frequency.is_finite() { o.frequency.to_string() } else { "—".into() },
            cell(Param::Tau1, a.tau1),
            cell(Param::Tau2, a.tau2),
            cell(Param::K, a.k),
            cell(Param::N, a.n)
        );
        for &q in &more {
            let _ = write!(md, " {} |", cell(q, q.get(p)));
        }
        let r2 = if o.r2 < 0.0 { format!("{:.4} ⚠", o.r2) } else { format!("{:.4}", o.r2) };
        let _ = writeln!(md, " {:.4} | {r2} | {} | {} | {} |", o.rmse, readable(o.cost), o.evaluations, o.converged);
    }
    if outputs.iter().any(|o| o.r2 < 0.0) {
        md.push_str("\n⚠ R² < 0: the fitted model predicts the measured force worse than the force's mean does\n");
    }
    md
}

/// What a negative R² means, for a warning: the fit is worse than no model at all.
pub fn negative_r2(r2: f64) -> String {
    format!(
        "R² {r2:.4} is negative: the model predicts the measured force worse than the force's mean does (check the \
         trial's units, offsets and smoothing)"
    )
}
