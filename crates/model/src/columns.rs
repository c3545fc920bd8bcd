//! The columns of `trace.csv` (INTERFACE.md): a [`TraceRow`] as text, normalised, with
//! the passive element's columns when there is one (MODEL.md §9.2) and, on request, SI
//! columns from `P0` (N) and `L0` (mm), as values; the CLI writes them.

use crate::TraceRow;

/// The normalised columns of every `trace.csv`.
pub const TRACE_HEADER: &str = "t,l_mtu,v_mtu,gate,a,act,force,x_see,l_ce,v_ce,work_rate,heat_rate,work,heat,energy";
/// Columns added with a `[passive]` element.
pub const PASSIVE_HEADER: &str = ",passive_force,total_force";
/// SI columns appended on request.
pub const SI_HEADER: &str =
    ",l_mtu_mm,v_mtu_mm_s,force_n,x_see_mm,l_ce_mm,v_ce_mm_s,work_rate_w,heat_rate_w,work_j,heat_j,energy_j";

/// Which columns a trace has: the passive element's, and SI columns from `(P0 in N,
/// L0 in mm)`.
#[derive(Clone, Copy, Debug, Default)]
pub struct TraceColumns {
    pub passive: bool,
    pub si: Option<(f64, f64)>,
}

impl TraceColumns {
    /// The header line (without its newline).
    pub fn header(&self) -> String {
        let passive = if self.passive { PASSIVE_HEADER } else { "" };
        let si = if self.si.is_some() { SI_HEADER } else { "" };
        format!("{TRACE_HEADER}{passive}{si}")
    }

    /// One row's values in the header's order (the caller writes them as CSV fields).
    pub fn cells(&self, r: &TraceRow) -> impl Iterator<Item = f64> {
        let passive = if self.passive { vec![r.passive_force, r.total_force] } else { Vec::new() };
        let si = self.si.map_or(Vec::new(), |(n, mm)| {
            let j = n * mm * 1e-3;
            let (l, f, e) = ([r.l_mtu, r.v_mtu], r.force, [r.work_rate, r.heat_rate, r.work, r.heat, r.energy]);
            vec![
                l[0] * mm,
                l[1] * mm,
                f * n,
                r.x_see * mm,
                r.l_ce * mm,
                r.v_ce * mm,
                e[0] * j,
                e[1] * j,
                e[2] * j,
                e[3] * j,
                e[4] * j,
            ]
        });
        values(r).into_iter().chain(passive).chain(si)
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
