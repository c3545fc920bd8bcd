//! The columns of `trace.csv` (INTERFACE.md): a [`TraceRow`] as values, normalised, with
//! the calcium model's buffer and available release when the model has them (MODEL.md
//! §11.1–11.2), the passive element's columns when there is one (§9.2) and, on request,
//! SI columns from `P0` (N) and `L0` (mm). No files here: front ends write the values.

use crate::TraceRow;
use crate::params::{Config, GateModel};

/// The normalised columns of every `trace.csv`.
pub const TRACE_HEADER: &str = "t,l_mtu,v_mtu,gate,a,act,force,x_see,l_ce,v_ce,work_rate,heat_rate,work,heat,energy";
/// The column added with `model = "calcium"`: the buffer occupancy `b` (MODEL.md §11.1).
pub const BUFFER_HEADER: &str = ",buffer";
/// The column added with release depletion (`release_use > 0`): the available release
/// `R` (MODEL.md §11.2).
pub const RELEASE_HEADER: &str = ",release";
/// Columns added with a `[passive]` element.
pub const PASSIVE_HEADER: &str = ",passive_force,total_force";
/// SI columns appended on request.
pub const SI_HEADER: &str =
    ",l_mtu_mm,v_mtu_mm_s,force_n,x_see_mm,l_ce_mm,v_ce_mm_s,work_rate_w,heat_rate_w,work_j,heat_j,energy_j";

/// The most columns a trace has: the normalised ones, the calcium model's, the passive
/// element's and the SI ones.
pub const MAX_COLUMNS: usize = 15 + 2 + 2 + 11;

/// Which columns a trace has: `buffer` (the calcium model), `release` (its depletion),
/// the passive element's, and SI columns from `(P0 in N, L0 in mm)`, in that order after
/// `energy`. The one description of `trace.csv`: its header, its rows and every other
/// front end's trace columns come from [`TraceColumns::names`] and
/// [`TraceColumns::row`]; [`TraceColumns::of`] chooses them for a config.
#[derive(Clone, Copy, Debug, Default)]
pub struct TraceColumns {
    /// `buffer`, the calcium model's `b` (MODEL.md §11.1).
    pub buffer: bool,
    /// `release`, the available release `R` (MODEL.md §11.2).
    pub release: bool,
    pub passive: bool,
    pub si: Option<(f64, f64)>,
}

/// One row's values, in the order of [`TraceColumns::names`].
#[derive(Clone, Copy, Debug)]
pub struct Row {
    values: [f64; MAX_COLUMNS],
    len: usize,
}

impl std::ops::Deref for Row {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

impl TraceColumns {
    /// The columns of a run of `cfg`: `buffer` with `model = "calcium"`, `release` with
    /// its depletion on (`release_use > 0`), the passive element's with a `[passive]`
    /// table; SI columns from `[muscle] p0, l0` if `si`. L&W's gates give the columns
    /// they always had.
    pub fn of(cfg: &Config, si: bool) -> Self {
        let calcium = cfg.activation.model == GateModel::Calcium;
        TraceColumns {
            buffer: calcium,
            release: calcium && cfg.activation.release_use > 0.0,
            passive: cfg.passive.is_some(),
            si: si.then_some((cfg.muscle.p0, cfg.muscle.l0)),
        }
    }

    /// The column names, in order.
    pub fn names(&self) -> Vec<&'static str> {
        let mut n: Vec<&'static str> = TRACE_HEADER.split(',').collect();
        if self.buffer {
            n.push(&BUFFER_HEADER[1..]);
        }
        if self.release {
            n.push(&RELEASE_HEADER[1..]);
        }
        if self.passive {
            n.extend(PASSIVE_HEADER[1..].split(','));
        }
        if self.si.is_some() {
            n.extend(SI_HEADER[1..].split(','));
        }
        n
    }

    /// The header line (without its newline).
    pub fn header(&self) -> String {
        let buffer = if self.buffer { BUFFER_HEADER } else { "" };
        let release = if self.release { RELEASE_HEADER } else { "" };
        let passive = if self.passive { PASSIVE_HEADER } else { "" };
        let si = if self.si.is_some() { SI_HEADER } else { "" };
        format!("{TRACE_HEADER}{buffer}{release}{passive}{si}")
    }

    /// One row's values (the gate as 0 or 1).
    pub fn row(&self, r: &TraceRow) -> Row {
        let mut values = [0.0; MAX_COLUMNS];
        values[..15].copy_from_slice(&self::values(r));
        let mut len = 15;
        let mut push = |x: f64| {
            values[len] = x;
            len += 1;
        };
        if self.buffer {
            push(r.buffer);
        }
        if self.release {
            push(r.release);
        }
        if self.passive {
            push(r.passive_force);
            push(r.total_force);
        }
        if let Some((n, mm)) = self.si {
            let j = n * mm * 1e-3;
            for x in [r.l_mtu * mm, r.v_mtu * mm, r.force * n, r.x_see * mm, r.l_ce * mm, r.v_ce * mm] {
                push(x);
            }
            for x in [r.work_rate, r.heat_rate, r.work, r.heat, r.energy] {
                push(x * j);
            }
        }
        Row { values, len }
    }
}

/// The values of [`TRACE_HEADER`]'s columns, in its order (the gate as 0 or 1).
pub fn values(r: &TraceRow) -> [f64; 15] {
    [
        r.t,
        r.l_mtu,
        r.v_mtu,
        f64::from(r.gate),
        r.a,
        r.act,
        r.force,
        r.x_see,
        r.l_ce,
        r.v_ce,
        r.work_rate,
        r.heat_rate,
        r.work,
        r.heat,
        r.energy,
    ]
}

/// The names of [`TRACE_HEADER`]'s columns.
pub fn names() -> impl Iterator<Item = &'static str> {
    TRACE_HEADER.split(',')
}

/// Whether every value of a trace row is finite (`energy`, their sum, aside), the
/// calcium model's `buffer` and `release` included.
pub fn row_is_finite(r: &TraceRow) -> bool {
    values(r)[..14].iter().all(|v| v.is_finite()) && r.buffer.is_finite() && r.release.is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header, the names and every row agree, whatever the columns.
    #[test]
    fn names_header_and_rows_agree() {
        let r = TraceRow {
            t: 0.5,
            passive_force: 0.25,
            total_force: 1.5,
            force: 1.25,
            buffer: 0.125,
            release: 0.75,
            ..Default::default()
        };
        for (buffer, release) in [(false, false), (true, false), (true, true)] {
            for passive in [false, true] {
                for si in [None, Some((60.0, 7.3))] {
                    let c = TraceColumns { buffer, release, passive, si };
                    let names = c.names();
                    assert_eq!(names.join(","), c.header());
                    assert_eq!(names.len(), c.row(&r).len());
                    assert!(names.len() <= MAX_COLUMNS);
                    let at = |name: &str| c.row(&r)[names.iter().position(|n| *n == name).unwrap()];
                    assert_eq!(names.contains(&"buffer"), buffer);
                    assert_eq!(names.contains(&"release"), release);
                    if buffer {
                        assert_eq!(at("buffer"), 0.125);
                    }
                    if release {
                        assert_eq!(at("release"), 0.75);
                    }
                    if passive {
                        assert_eq!((at("passive_force"), at("total_force")), (0.25, 1.5));
                    }
                    if si.is_some() {
                        assert_eq!(at("force_n"), 1.25 * 60.0);
                    }
                }
            }
        }
    }

    /// A config's columns: L&W's gates keep the columns they had; the calcium model adds
    /// `buffer`, and `release` with its depletion on (MODEL.md §11.1–11.2).
    #[test]
    fn a_config_chooses_its_columns() {
        let mut cfg = Config::default();
        assert_eq!(TraceColumns::of(&cfg, false).header(), TRACE_HEADER);
        cfg.activation.model = GateModel::Block;
        assert_eq!(TraceColumns::of(&cfg, false).header(), TRACE_HEADER);
        cfg.activation.model = GateModel::Calcium;
        assert_eq!(TraceColumns::of(&cfg, false).header(), format!("{TRACE_HEADER},buffer"));
        cfg.activation.release_use = 0.3;
        cfg.passive = Some(Default::default());
        let c = TraceColumns::of(&cfg, true);
        assert_eq!(c.header(), format!("{TRACE_HEADER},buffer,release{PASSIVE_HEADER}{SI_HEADER}"));
        assert_eq!(c.si, Some((cfg.muscle.p0, cfg.muscle.l0)));
    }
}
