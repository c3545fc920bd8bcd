//! The best phase for power and for efficiency at each (frequency, duty) of a sweep
//! (INTERFACE.md `optima.csv`), from `sweep.csv` rows. Rows come in grid order, phase
//! fastest, so each (frequency, duty) is one run of rows and its optimum is known as
//! soon as the run ends: any grid is summarised in bounded memory.

use std::io::{BufRead, Write};

use hillfit_data::csvout::CsvWriter;

use crate::run::{HEADER, PASSIVE_COLUMNS};
use crate::{RowError, StudyError};

/// The columns of `sweep.csv` a summary needs.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub frequency: f64,
    pub duty: f64,
    pub phase: f64,
    /// Net work, `P0·L0`.
    pub work: f64,
    /// `E = W + H`, `P0·L0`.
    pub energy: f64,
    pub efficiency: Option<f64>,
    pub power: f64,
}

/// Per (frequency, duty): the phase of maximum power and of maximum efficiency.
#[derive(Clone, Copy, Debug, Default)]
pub struct Optimum {
    /// `(phase, power, efficiency there)`.
    pub best_power: Option<(f64, f64, Option<f64>)>,
    /// `(phase, efficiency, power there)`.
    pub best_eff: Option<(f64, f64, f64)>,
}

impl Optimum {
    fn add(&mut self, p: &Point) {
        if self.best_power.is_none_or(|(_, pw, _)| p.power > pw) {
            self.best_power = Some((p.phase, p.power, p.efficiency));
        }
        if let Some(eff) = p.efficiency
            && self.best_eff.is_none_or(|(_, e, _)| eff > e)
        {
            self.best_eff = Some((p.phase, eff, p.power));
        }
    }
}

/// The optimum of one (frequency, duty) over its phases.
#[derive(Clone, Copy, Debug)]
pub struct Block {
    pub frequency: f64,
    pub duty: f64,
    pub optimum: Optimum,
}

/// The header of `optima.csv`.
pub const OPTIMA_HEADER: &str = "frequency,duty,phase_max_power,max_power,efficiency_at_max_power,phase_max_efficiency,max_efficiency,power_at_max_efficiency";

/// One `optima.csv` row.
pub fn optima_row(out: &mut CsvWriter<impl Write>, b: &Block) -> std::io::Result<()> {
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    let m = &b.optimum;
    let (pp, pw, pe) = m.best_power.map_or((None, None, None), |(a, b, c)| (Some(a), Some(b), c));
    let (ep, ee, epw) = m.best_eff.map_or((None, None, None), |(a, b, c)| (Some(a), Some(b), Some(c)));
    out.row([b.frequency.to_string(), b.duty.to_string(), opt(pp), opt(pw), opt(pe), opt(ep), opt(ee), opt(epw)])
}

/// Read `sweep.csv` rows from `r` (`source` names it in messages), calling `each` on
/// every point and `block` on every finished (frequency, duty) run; returns the row count.
pub fn scan(
    r: impl BufRead,
    source: &str,
    each: &mut dyn FnMut(&Point),
    block: &mut dyn FnMut(&Block) -> std::io::Result<()>,
) -> Result<u64, StudyError> {
    let io = |what: String| move |source| StudyError::Io { what, source };
    let mut current: Option<Block> = None;
    let mut rows = 0u64;
    let mut columns = 10;
    for (n, line) in r.lines().enumerate() {
        let line = line.map_err(io(format!("reading {source}")))?;
        if n == 0 {
            if line.strip_prefix(HEADER) == Some(PASSIVE_COLUMNS) {
                columns = 12;
            } else if line != HEADER {
                return Err(StudyError::Header { path: source.into() });
            }
            continue;
        }
        let p = parse_point(&line, columns).map_err(|problem| StudyError::Line {
            path: source.into(),
            line: n + 1,
            problem,
        })?;
        rows += 1;
        each(&p);
        match &mut current {
            Some(b) if b.frequency == p.frequency && b.duty == p.duty => b.optimum.add(&p),
            _ => {
                if let Some(b) = current.take() {
                    block(&b).map_err(io("writing optima.csv".into()))?;
                }
                let mut b = Block { frequency: p.frequency, duty: p.duty, optimum: Optimum::default() };
                b.optimum.add(&p);
                current = Some(b);
            }
        }
    }
    if let Some(b) = current.take() {
        block(&b).map_err(io("writing optima.csv".into()))?;
    }
    Ok(rows)
}

fn parse_point(line: &str, columns: usize) -> Result<Point, RowError> {
    let c: Vec<&str> = line.split(',').collect();
    if c.len() != columns {
        return Err(RowError::Columns);
    }
    let num = |i: usize| -> Result<f64, RowError> { c[i].parse().map_err(|_| RowError::Value { column: i + 1 }) };
    Ok(Point {
        frequency: num(0)?,
        duty: num(1)?,
        phase: num(2)?,
        work: num(3)?,
        energy: num(5)?,
        efficiency: if c[6].is_empty() { None } else { Some(num(6)?) },
        power: num(7)?,
    })
}

/// The best condition of one frequency over all its duties and phases.
#[derive(Clone, Copy, Debug)]
pub struct FrequencyBest {
    pub frequency: f64,
    /// `(power, duty, phase)` of maximum power.
    pub power: Option<(f64, f64, f64)>,
    /// `(efficiency, duty, phase)` of maximum efficiency.
    pub efficiency: Option<(f64, f64, f64)>,
}

/// Fold a finished block into the per-frequency bests (frequencies in order of first
/// appearance; on ties the earlier duty stays).
pub fn add_best(best: &mut Vec<FrequencyBest>, b: &Block) {
    let i = match best.iter().position(|x| x.frequency == b.frequency) {
        Some(i) => i,
        None => {
            best.push(FrequencyBest { frequency: b.frequency, power: None, efficiency: None });
            best.len() - 1
        }
    };
    let x = &mut best[i];
    if let Some((phase, p, _)) = b.optimum.best_power
        && x.power.is_none_or(|(q, _, _)| p > q)
    {
        x.power = Some((p, b.duty, phase));
    }
    if let Some((phase, e, _)) = b.optimum.best_eff
        && x.efficiency.is_none_or(|(q, _, _)| e > q)
    {
        x.efficiency = Some((e, b.duty, phase));
    }
}
