//! The figures of each hillfit command: the libraries' results turned into the plain
//! series, bars and grids that `hillfit-plot` draws. A command calls one function per
//! figure; `lw` makes the L&W analogues of `reproduce`.

pub mod design;
pub mod isometric;
pub mod lw;
pub mod runs;
pub mod sweep;

use hillfit_plot::{PALETTE, Series, Style};

/// A line series in the `k`-th colour of the palette (markers' colour excluded).
pub fn line(name: &str, points: Vec<(f64, f64)>, k: usize) -> Series {
    Series { name: name.into(), points, style: Style::Line, color: PALETTE[k % (PALETTE.len() - 1)] }
}

/// A file-name-safe form of a trial name (letters, digits, `.` and `-` kept): the
/// estimator's [`hillfit_inverse::trial::file_stem`], the rule a fit's trial names are
/// checked unique by.
pub fn safe_name(name: &str) -> String {
    hillfit_inverse::trial::file_stem(name)
}
