//! The columns of `trace.csv` (INTERFACE.md): a [`TraceRow`] as text, normalised, with
//! the passive element's columns when there is one (MODEL.md §9.2) and, on request, SI
//! columns from `P0` (N) and `L0` (mm). Writing goes to any `io::Write`; no files here.

use std::io::{self, Write};

use crate::TraceRow;

/// The normalised columns of every `trace.csv`.
pub const TRACE_HEADER: &str = "t,l_mtu,v_mtu,gate,a,act,force,x_see,l_ce,v_ce,work_rate,heat_rate,work,heat,energy";
/// Columns added with a `[passive]` element.
pub const PASSIVE_HEADER: &str = ",passive_force,total_force";
/// SI columns appended on request.
pub const SI_HEADER: &str =
    ",l_mtu_mm,v_mtu_mm_s,force_n,x_see_mm,l_ce_mm,v_ce_mm_s,work_rate_w,heat_rate_w,work_j,heat_j,energy_j";

/// The most columns a trace has: the normalised ones, the passive element's and the SI
/// ones.
pub const MAX_COLUMNS: usize = 15 + 2 + 11;

/// Which columns a trace has: the passive element's, and SI columns from `(P0 in N,
/// L0 in mm)`. The one description of `trace.csv`: its header, its rows and every other
/// front end's trace columns come from [`TraceColumns::names`] and
/// [`TraceColumns::row`].
#[derive(Clone, Copy, Debug, Default)]
pub struct TraceColumns {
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
    /// The column names, in order.
    pub fn names(&self) -> Vec<&'static str> {
        let mut n: Vec<&'static str> = TRACE_HEADER.split(',').collect();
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
        let passive = if self.passive { PASSIVE_HEADER } else { "" };
        let si = if self.si.is_some() { SI_HEADER } else { "" };
        format!("{TRACE_HEADER}{passive}{si}")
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

    /// One row, with its newline.
    pub fn write(&self, w: &mut impl Write, r: &TraceRow) -> io::Result<()> {
        let v = self.row(r);
        write!(w, "{}", v[0])?;
        for x in &v[1..] {
            write!(w, ",{x}")?;
        }
        writeln!(w)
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

/// Whether every value of a trace row is finite (`energy`, their sum, aside).
pub fn row_is_finite(r: &TraceRow) -> bool {
    values(r)[..14].iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header, the names and every row agree, whatever the columns.
    #[test]
    fn names_header_and_rows_agree() {
        let r = TraceRow { t: 0.5, passive_force: 0.25, total_force: 1.5, force: 1.25, ..Default::default() };
        for passive in [false, true] {
            for si in [None, Some((60.0, 7.3))] {
                let c = TraceColumns { passive, si };
                let names = c.names();
                assert_eq!(names.join(","), c.header());
                assert_eq!(names.len(), c.row(&r).len());
                let mut line = Vec::new();
                c.write(&mut line, &r).unwrap();
                let text = String::from_utf8(line).unwrap();
                assert_eq!(text.trim_end().split(',').count(), names.len());
                let at = |name: &str| c.row(&r)[names.iter().position(|n| *n == name).unwrap()];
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
