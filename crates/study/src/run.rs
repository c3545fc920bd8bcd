//! Running a sweep: conditions in parallel, rows in grid order (INTERFACE.md
//! `sweep.csv`), and the contiguous shards of `--shard I/N`.

use std::fmt::Display;

use hillfit_data::csvout::CsvWriter;

use hillfit_model::{Summary, simulate_summary};
use rayon::prelude::*;

use crate::StudyError;
use crate::grid::Grid;

/// The header of `sweep.csv`.
pub const HEADER: &str = "frequency,duty,phase,work,heat,energy,efficiency,power,peak_force,n_pulses";

/// The columns `sweep.csv` gains when the base config has a `[passive]` table
/// (MODEL.md §9.2).
pub const PASSIVE_COLUMNS: &str = ",passive_work,total_work";

/// The `sweep.csv` header of grid `g`: [`HEADER`], with [`PASSIVE_COLUMNS`] when its base
/// config has the passive element.
pub fn header(g: &Grid) -> String {
    let passive = if g.base().passive.is_some() { PASSIVE_COLUMNS } else { "" };
    format!("{HEADER}{passive}")
}

/// One `sweep.csv` row of condition `i`.
fn row(out: &mut CsvWriter<Vec<u8>>, g: &Grid, i: u64, s: &Summary) -> std::io::Result<()> {
    let (f, d, p) = g.index(i);
    let eff: &dyn Display = match &s.efficiency {
        Some(e) => e,
        None => &"",
    };
    let (fr, du, ph) = (g.freqs.get(f), g.duties.get(d), g.phases.get(p));
    // A work loop's power is always defined (only a ramp's is not, MODEL.md §12).
    let power = s.power.unwrap_or(f64::NAN);
    let plain: [&dyn Display; 10] =
        [&fr, &du, &ph, &s.work, &s.heat, &s.energy, eff, &power, &s.peak_force, &s.n_pulses];
    // With `[passive]`, its two columns follow (MODEL.md §9.2).
    let extra = s.passive.as_ref().map(|p| [&p.passive_work as &dyn Display, &p.total_work as &dyn Display]);
    out.row_of(plain.into_iter().chain(extra.into_iter().flatten()))
}

/// Parse a shard spec `I/N` (0 ≤ I < N).
pub fn parse_shard(spec: &str) -> Result<(u64, u64), StudyError> {
    let bad = || StudyError::ShardSpec { spec: spec.to_owned() };
    let (i, n) = spec.split_once('/').ok_or_else(bad)?;
    let (i, n): (u64, u64) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Conditions `[start, end)` of shard `i` of `n`: contiguous blocks in grid order, so
/// concatenating the shards in order is the unsharded file.
pub fn shard_range(len: u64, i: u64, n: u64) -> (u64, u64) {
    let at = |k: u64| (len as u128 * k as u128 / n as u128) as u64;
    (at(i), at(i + 1))
}

/// Condition `i` of `g`, simulated: its summary, or an error naming the condition when
/// it fails or gives a non-finite value (every front end's sweep runs its conditions
/// through this).
pub fn condition(g: &Grid, i: u64) -> Result<Summary, StudyError> {
    let c = g.config(i)?;
    let condition =
        || format!("frequency {}, duty {}, phase {}", c.protocol.frequency, c.protocol.duty, c.protocol.phase);
    let s = simulate_summary(&c).map_err(|source| StudyError::Solve { condition: condition(), source })?;
    let passive =
        [("passive_work", s.passive.map(|p| p.passive_work)), ("total_work", s.passive.map(|p| p.total_work))];
    let power = s.power.unwrap_or(f64::NAN);
    for (what, value) in [("work", s.work), ("heat", s.heat), ("power", power), ("peak_force", s.peak_force)]
        .into_iter()
        .chain(passive.into_iter().filter_map(|(w, v)| Some((w, v?))))
    {
        if !value.is_finite() {
            return Err(StudyError::NonFinite { condition: condition(), what, value });
        }
    }
    Ok(s)
}

/// Conditions per chunk of [`run_chunks`].
pub const CHUNK: u64 = 4096;

/// Run conditions `[start, end)` in parallel, handing the rows in grid order to `write`
/// in chunks (memory stays bounded whatever the grid size); `tick` is called with the
/// number of conditions finished (for a progress bar). A condition that fails or gives a
/// non-finite value stops the run with an error naming it.
pub fn run_range(
    g: &Grid,
    start: u64,
    end: u64,
    write: &mut dyn FnMut(&str) -> std::io::Result<()>,
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(), StudyError> {
    run_chunks(g, start, end, &|_| false, &mut |_, text| write(text), tick)
}

/// [`run_range`] chunk by chunk: chunk `k` holds conditions `start + k·CHUNK …`; chunks
/// for which `have(k)` is true are skipped (already written by an interrupted run), the
/// others are handed to `write(k, rows)`.
pub fn run_chunks(
    g: &Grid,
    start: u64,
    end: u64,
    have: &dyn Fn(u64) -> bool,
    write: &mut dyn FnMut(u64, &str) -> std::io::Result<()>,
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(), StudyError> {
    let mut at = start;
    while at < end {
        let stop = (at + CHUNK).min(end);
        let k = (at - start) / CHUNK;
        if have(k) {
            tick(stop - at);
            at = stop;
            continue;
        }
        let results: Vec<Result<(u64, Summary), StudyError>> = (at..stop)
            .into_par_iter()
            .map(|i| {
                let s = condition(g, i)?;
                tick(1);
                Ok((i, s))
            })
            .collect();
        let io = |source| StudyError::Io { what: "writing sweep.csv".into(), source };
        let mut rows = CsvWriter::new(Vec::with_capacity(results.len() * 160));
        for r in results {
            let (i, s) = r?;
            row(&mut rows, g, i, &s).map_err(io)?;
        }
        let text = String::from_utf8(rows.into_inner().map_err(io)?).map_err(|e| io(std::io::Error::other(e)))?;
        write(k, &text).map_err(io)?;
        at = stop;
    }
    Ok(())
}
