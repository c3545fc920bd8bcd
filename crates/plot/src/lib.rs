//! # hillfit-plot
//!
//! Figures of hillfit: line and point charts ([`Chart`]) and heat maps ([`HeatMap`])
//! drawn once with plotters as vector graphics, at [`K`] times the figure's size so that
//! coordinates have quarter-pixel resolution, then written in the [`Formats`] asked for:
//! SVG, PNG rasterised by resvg with antialiasing, and PDF by svg2pdf — all with the
//! embedded DejaVu Sans font (no system font libraries, no text lost on a bare
//! machine). One look for every figure: a journal column at 300 dpi (3.5 × 2.33 in,
//! 1050 × 700 px), the same fonts, line widths and colour set; axis labels carry their
//! units; legends sit in the emptiest corner, or beside the plot where every corner
//! holds data; series are clipped to their frame; tick labels never read `-0`. The
//! callers assemble the data: this crate takes plain series, bars and grids and depends
//! on no other hillfit crate.

mod chart;
mod heatmap;
pub mod output;
pub mod report;

use std::path::{Path, PathBuf};
use std::sync::Once;

pub use output::{Formats, formats, set_formats};

use plotters::prelude::*;
pub use plotters::style::RGBColor;
use thiserror::Error;

pub use chart::{Bars, Chart, Series, Span, Style, bars, write, write_stacked};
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

/// What drawing a figure returns.
pub type Result<T> = std::result::Result<T, PlotError>;

/// Figure size in pixels: 3.5 × 2.33 in at 300 dpi (a journal column).
pub const SIZE: (u32, u32) = (1050, 700);
/// The drawing's scale: figures are drawn `K` times [`SIZE`] in the SVG's own units and
/// shown at [`SIZE`] (its `viewBox`), so plotters' whole-unit coordinates are quarter
/// pixels.
pub const K: u32 = 4;
/// `v` pixels of the shown figure in drawing units.
pub(crate) const fn px(v: u32) -> u32 {
    v * K
}
/// [`px`] for signed offsets.
pub(crate) const fn pxi(v: i32) -> i32 {
    v * K as i32
}
/// The drawing's size in its own units.
pub(crate) const DRAWN: (u32, u32) = (SIZE.0 * K, SIZE.1 * K);
/// Font sizes (drawing units): title, tick labels, axis descriptions, legend.
const TITLE: u32 = px(26);
const TICKS: u32 = px(18);
const AXIS: u32 = px(20);
const LEGEND: u32 = px(17);
/// Line width of data (drawing units).
const LINE: u32 = px(3);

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

fn drawing_cause<E: std::error::Error + Send + Sync + 'static>(e: &DrawingAreaErrorKind<E>) -> String {
    use plotters::drawing::DrawingAreaErrorKind as Area;
    use plotters_backend::DrawingErrorKind as Backend;
    let inner: &dyn std::any::Any = match e {
        Area::BackendError(Backend::DrawingError(inner)) => inner,
        Area::BackendError(Backend::FontError(f)) => return format!("the font could not be drawn ({f})"),
        Area::SharingError | Area::LayoutError => return "the figure could not be laid out".into(),
    };
    match inner.downcast_ref::<std::io::Error>() {
        Some(io) => io_cause(io),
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
pub(crate) fn at(path: &Path) -> impl FnOnce(PlotError) -> PlotError + '_ {
    move |e| match e {
        PlotError::Draw { msg, .. } => PlotError::Draw { path: path.to_path_buf(), msg },
        other => other,
    }
}

/// `stem.EXT` (the extension is appended: stems may hold dots).
fn file(stem: &Path, ext: &str) -> PathBuf {
    PathBuf::from(format!("{}.{ext}", stem.display()))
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
            [("div", Scale::Diverging { lo: -2.5, hi: 0.5 }), ("seq", Scale::Sequential { lo: -2.5, hi: 2.5 })]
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
        let png = output::write_error(Path::new("power.png"), &full());
        let pdf = output::write_error(Path::new("heat.pdf"), &full());
        for (name, e) in
            [("power.svg", at(Path::new("power.svg"))(drawing(svg))), ("power.png", png), ("heat.pdf", pdf)]
        {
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

    /// Every `points="…"` of the SVG's polylines drawn in `stroke`, and every circle's
    /// centre filled with it, in the SVG's own units.
    fn series_points(svg: &str, colour: &str) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for el in svg.split('<').filter(|e| e.contains(colour)) {
            let attr = |name: &str| {
                el.split(&format!(" {name}=\"")).nth(1).and_then(|r| r.split('"').next()).map(str::to_owned)
            };
            if el.starts_with("polyline") {
                for p in attr("points").unwrap_or_default().split_whitespace() {
                    let (x, y) = p.split_once(',').unwrap();
                    out.push((x.parse().unwrap(), y.parse().unwrap()));
                }
            } else if el.starts_with("circle") {
                out.push((attr("cx").unwrap().parse().unwrap(), attr("cy").unwrap().parse().unwrap()));
            }
        }
        out
    }

    /// The plotting frame, from the mesh's lines: `(left, right, top, bottom)`.
    fn frame(svg: &str) -> (f64, f64, f64, f64) {
        let (mut l, mut r, mut t, mut b) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for el in svg.split('<').filter(|e| e.starts_with("line") && e.contains("#EBEBEB")) {
            let v = |name: &str| -> f64 {
                el.split(&format!(" {name}=\"")).nth(1).unwrap().split('"').next().unwrap().parse().unwrap()
            };
            let (x1, y1, x2, y2) = (v("x1"), v("y1"), v("x2"), v("y2"));
            (l, r, t, b) = (l.min(x1.min(x2)), r.max(x1.max(x2)), t.min(y1.min(y2)), b.max(y1.max(y2)));
        }
        (l, r, t, b)
    }

    /// PNGs are antialiased: across a sloped line, sampled well inside the frame (≥ 20 px
    /// from text, ticks and the other series), pixels blend the line's colour with the
    /// white background; and every series point (lines and markers) lies inside the
    /// plotting frame of the SVG the PNG is rendered from.
    #[test]
    fn pngs_are_antialiased_and_series_stay_in_their_frame() {
        let dir = scratch("antialias");
        let slope: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64 * 0.01, 0.2 + 0.37 * i as f64 * 0.01)).collect();
        let marks: Vec<(f64, f64)> = vec![(0.0, 1.0), (1.0, -0.2), (0.5, 1.0)];
        let chart = Chart {
            title: "antialiasing".into(),
            x_label: "x (1)".into(),
            y_label: "y (1)".into(),
            series: vec![
                Series { name: String::new(), points: slope.clone(), style: Style::Line, color: PALETTE[0] },
                Series { name: String::new(), points: marks, style: Style::Points, color: PALETTE[1] },
            ],
        };
        write(&dir.join("aa"), &chart).unwrap();
        let svg = std::fs::read_to_string(dir.join("aa.svg")).unwrap();
        assert!(svg.starts_with(&format!(
            "<svg width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\"",
            SIZE.0, SIZE.1, DRAWN.0, DRAWN.1
        )));
        let (l, r, t, b) = frame(&svg);
        assert!(l.is_finite() && r > l && b > t, "no frame found");
        for colour in ["#0072B2", "#D55E00"] {
            let pts = series_points(&svg, colour);
            assert!(!pts.is_empty(), "{colour}: no points found");
            for &(x, y) in &pts {
                assert!(
                    x >= l - 1.0 && x <= r + 1.0 && y >= t - 1.0 && y <= b + 1.0,
                    "{colour}: ({x}, {y}) outside the frame"
                );
            }
        }
        // The sloped line in PNG pixels, sampled between 30 % and 70 % of its length.
        let line = series_points(&svg, "#0072B2");
        let png = tiny_skia::Pixmap::load_png(dir.join("aa.png")).unwrap();
        assert_eq!((png.width(), png.height()), SIZE);
        let (cr, cg, cb) = (0.0, 114.0, 178.0);
        let blend = |p: tiny_skia::PremultipliedColorU8| {
            let a = [
                (255.0 - p.red() as f64) / (255.0 - cr),
                (255.0 - p.green() as f64) / (255.0 - cg),
                (255.0 - p.blue() as f64) / (255.0 - cb),
            ];
            let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            lo > 0.12 && hi < 0.88 && hi - lo < 0.12
        };
        let n = line.len();
        let mut scans = 0;
        let mut blended = 0;
        for &(x, y) in &line[3 * n / 10..7 * n / 10] {
            let (px, py) = ((x / K as f64).round() as u32, y / K as f64);
            let hit = (-8..=8).any(|d: i32| {
                let yy = (py.round() as i32 + d) as u32;
                png.pixel(px, yy).is_some_and(blend)
            });
            scans += 1;
            blended += usize::from(hit);
        }
        assert!(
            scans >= 20 && blended * 4 >= scans * 3,
            "{blended} of {scans} scans across the line show a blended shade"
        );
        // (Grid lines crossing the line account for the rest.) A PNG drawn on whole
        // pixels without antialiasing would have none: the check
        // fails on the line's own colour and on white alone.
        let solid = tiny_skia::PremultipliedColorU8::from_rgba(0, 114, 178, 255).unwrap();
        let white = tiny_skia::PremultipliedColorU8::from_rgba(255, 255, 255, 255).unwrap();
        assert!(!blend(solid) && !blend(white));
    }
}
