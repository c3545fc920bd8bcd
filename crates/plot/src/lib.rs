//! # hillfit-plot
//!
//! Figures of hillfit: line and point charts ([`Chart`]) and heat maps ([`HeatMap`])
//! drawn with plotters and the embedded DejaVu Sans font (no system font libraries),
//! written as SVG (vector) and PNG side by side. One look for every figure: a journal
//! column at 300 dpi (3.5 × 2.33 in, 1050 × 700 px), the same fonts, line widths and
//! colour set; axis labels carry their units; legends sit in the emptiest corner; tick
//! labels never read `-0`. The callers assemble the data.

mod chart;
pub mod figures;
mod heatmap;
pub mod lw;
pub mod report;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
pub use plotters::style::RGBColor;
use thiserror::Error;

pub use chart::{Chart, Series, Span, Style, write};
pub use heatmap::{HeatMap, Scale, heatmap};

/// A figure that could not be drawn.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The data span a range no axis can show (e.g. forces near `f64::MAX`): the input's
    /// fault, not the program's.
    #[error("{what}: values from {lo:e} to {hi:e} are too large to plot")]
    Range { what: String, lo: f64, hi: f64 },
    /// The backend failed (a full disk, an unwritable folder).
    #[error("writing {}: {msg}", path.display())]
    Draw { path: PathBuf, msg: String },
}

impl PlotError {
    /// Whether the input, not the program or the machine, is at fault.
    pub fn is_input(&self) -> bool {
        matches!(self, PlotError::Range { .. })
    }
}

type Result<T> = std::result::Result<T, PlotError>;

/// Figure size in pixels: 3.5 × 2.33 in at 300 dpi (a journal column).
pub const SIZE: (u32, u32) = (1050, 700);
/// Font sizes (px at [`SIZE`]): title, tick labels, axis descriptions, legend.
const TITLE: u32 = 26;
const TICKS: u32 = 18;
const AXIS: u32 = 20;
const LEGEND: u32 = 17;
/// Line width of data, px.
const LINE: u32 = 3;

/// Colours for successive series (colour-blind-safe set of Wong 2011; the last,
/// near-black, is kept for markers).
pub const PALETTE: [RGBColor; 9] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(120, 120, 120),
    RGBColor(23, 23, 23),
];

/// The marker colour.
pub const MARK: RGBColor = PALETTE[8];

fn fonts() {
    static INIT: Once = Once::new();
    INIT.call_once(|| {
        // Registration can only fail on a malformed font, and the bytes are DejaVu's.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// A drawing error in plain words: the file system's cause when there is one (a full
/// disk, no permission), never the backend's type names.
fn drawing<E: std::error::Error + Send + Sync + 'static>(e: DrawingAreaErrorKind<E>) -> PlotError {
    PlotError::Draw { path: PathBuf::new(), msg: drawing_cause(&e) }
}

/// The PNG backend's error type.
type BitmapError = <BitMapBackend<'static> as plotters::backend::DrawingBackend>::ErrorType;

fn drawing_cause<E: std::error::Error + Send + Sync + 'static>(e: &DrawingAreaErrorKind<E>) -> String {
    use plotters::drawing::DrawingAreaErrorKind as Area;
    use plotters_backend::DrawingErrorKind as Backend;
    let inner: &dyn std::any::Any = match e {
        Area::BackendError(Backend::DrawingError(inner)) => inner,
        Area::BackendError(Backend::FontError(f)) => return format!("the font could not be drawn ({f})"),
        Area::SharingError | Area::LayoutError => return "the figure could not be laid out".into(),
    };
    if let Some(io) = inner.downcast_ref::<std::io::Error>() {
        return io_cause(io);
    }
    match inner.downcast_ref::<BitmapError>() {
        Some(BitmapError::IOError(io)) => io_cause(io),
        Some(BitmapError::ImageError(image::ImageError::IoError(io))) => io_cause(io),
        Some(BitmapError::ImageError(other)) => format!("the PNG could not be encoded ({other})"),
        Some(BitmapError::InvalidBuffer) => "the PNG's pixel buffer is invalid".into(),
        None => e.to_string(),
    }
}

/// What a failed file write means for the user: the disk is full, the folder is gone,
/// permission is denied, or the system's own words (once).
pub fn io_cause(e: &std::io::Error) -> String {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::StorageFull => "the disk is full (no space left on the device); free some space and run again".into(),
        K::QuotaExceeded => "the disk quota is exceeded; free some space and run again".into(),
        K::FileTooLarge => "the file is larger than this system allows (a file size limit)".into(),
        K::PermissionDenied => "permission denied".into(),
        K::ReadOnlyFilesystem => "the file system is read-only".into(),
        K::NotFound => "its folder is gone (removed while writing)".into(),
        _ => e.to_string(),
    }
}

/// Name the file a backend failure happened in.
fn at(path: &Path) -> impl FnOnce(PlotError) -> PlotError + '_ {
    move |e| match e {
        PlotError::Draw { msg, .. } => PlotError::Draw { path: path.to_path_buf(), msg },
        other => other,
    }
}

/// `stem.svg` and `stem.png` (the extension is appended: stems may hold dots).
fn files(stem: &Path) -> (PathBuf, PathBuf) {
    (PathBuf::from(format!("{}.svg", stem.display())), PathBuf::from(format!("{}.png", stem.display())))
}

/// Axis ranges plotters can draw: finite, with a finite span (the tick search of a
/// range near ±f64::MAX never ends).
fn drawable(what: &str, lo: f64, hi: f64) -> Result<()> {
    if lo.is_finite() && hi.is_finite() && (hi - lo).is_finite() && hi - lo < 1e300 {
        Ok(())
    } else {
        Err(PlotError::Range { what: what.to_owned(), lo, hi })
    }
}

/// A tick label: as few digits as the axis' span needs, and never `-0`.
pub fn tick(v: f64, span: f64) -> String {
    let span = if span > 0.0 && span.is_finite() { span } else { v.abs().max(1.0) };
    if v.abs() <= 1e-9 * span {
        return "0".into();
    }
    let mag = v.abs().max(span / 10.0);
    if !(1e-3..1e5).contains(&mag) {
        return format!("{v:.1e}");
    }
    let decimals = (1.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') { "0".into() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hillfit-plot-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn tick_labels_never_read_minus_zero() {
        for (v, span) in [(-0.0, 1.0), (-1e-17, 0.6), (1e-18, 80.0), (-0.00001, 0.6)] {
            assert_eq!(tick(v, span), "0", "{v} over {span}");
        }
        assert_eq!(tick(-40.0, 80.0), "-40");
        assert_eq!(tick(0.45, 0.6), "0.45");
        assert_eq!(tick(2.5e-5, 1e-4), "2.5e-5");
    }

    #[test]
    fn every_plot_kind_renders_without_non_finite_data() {
        let dir = scratch("kinds");
        let line = Chart {
            title: "t".into(),
            x_label: "Time (s)".into(),
            y_label: "Force (P0)".into(),
            series: vec![
                Series {
                    name: "a".into(),
                    points: vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 0.5)],
                    style: Style::Line,
                    color: PALETTE[0],
                },
                Series {
                    name: "b".into(),
                    points: vec![(0.0, 0.0), (1.0, 1.0), (0.0, 1.0)],
                    style: Style::Arrows,
                    color: PALETTE[1],
                },
                Series { name: String::new(), points: vec![(1.0, 0.2)], style: Style::Points, color: MARK },
            ],
        };
        write(&dir.join("line"), &line).unwrap();
        line.with_spans(vec![Span { name: "band".into(), from: 0.5, to: 1.5, color: PALETTE[3] }])
            .write(&dir.join("spans"))
            .unwrap();
        let cells: Vec<(f64, f64, Option<f64>)> = (0..6)
            .flat_map(|i| (0..4).map(move |j| (i as f64, j as f64 * 0.1, (i != 2).then_some(i as f64 - 2.5))))
            .collect();
        for (name, scale) in
            [("div", Scale::Diverging { limit: 2.5 }), ("seq", Scale::Sequential { lo: -2.5, hi: 2.5 })]
        {
            let m = HeatMap {
                title: "h",
                x_label: "Phase (%)",
                y_label: "Duty",
                value_label: "Power (P0·L0/s)",
                cells: &cells,
                scale,
                mask_label: "masked",
                marks: &[(3.0, 0.1)],
                star: Some((5.0, 0.3)),
            };
            heatmap(&dir.join(name), &m).unwrap();
            let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
            assert!(!svg.contains("NaN") && !svg.contains("inf"), "{name}: non-finite coordinates");
            assert!(svg.to_ascii_uppercase().contains("#BEBEBE"), "{name}: masked cells are grey");
            assert!(std::fs::metadata(dir.join(format!("{name}.png"))).unwrap().len() > 10_000);
        }
        for f in ["line.svg", "spans.svg"] {
            let svg = std::fs::read_to_string(dir.join(f)).unwrap();
            assert!(!svg.contains("NaN"), "{f}");
        }
    }

    #[test]
    fn a_figure_on_a_full_disk_names_its_file_and_says_the_disk_is_full() {
        use plotters::drawing::DrawingAreaErrorKind as Area;
        use plotters_backend::DrawingErrorKind as Backend;
        use std::io::{Error, ErrorKind};
        let full = || Error::from(ErrorKind::StorageFull);
        let svg: Area<Error> = Area::BackendError(Backend::DrawingError(full()));
        let png: Area<BitmapError> =
            Area::BackendError(Backend::DrawingError(BitmapError::ImageError(image::ImageError::IoError(full()))));
        let raw: Area<BitmapError> = Area::BackendError(Backend::DrawingError(BitmapError::IOError(full())));
        for (name, e) in [("power.svg", drawing(svg)), ("power.png", drawing(png)), ("heat.png", drawing(raw))] {
            let e = at(Path::new(name))(e);
            let msg = e.to_string();
            assert!(msg.contains(&format!("writing {name}")) && msg.contains("the disk is full"), "{msg}");
            for word in ["BackendError", "DrawingError", "IoError", "StorageFull", "os error"] {
                assert!(!msg.contains(word), "{word} in {msg}");
            }
            assert!(!e.is_input(), "a full disk is the machine's failure");
        }
        let denied: Area<Error> = Area::BackendError(Backend::DrawingError(Error::from(ErrorKind::PermissionDenied)));
        assert!(at(Path::new("x.svg"))(drawing(denied)).to_string().ends_with("x.svg: permission denied"));
    }

    #[test]
    fn ranges_that_cannot_be_drawn_are_the_inputs_fault() {
        let dir = scratch("range");
        let c = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series {
                name: "a".into(),
                points: vec![(0.0, -1.7e308), (1.0, 1.7e308)],
                style: Style::Line,
                color: PALETTE[0],
            }],
        };
        let e = write(&dir.join("x"), &c).unwrap_err();
        assert!(e.is_input(), "{e}");
    }
}
