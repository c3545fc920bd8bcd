//! A figure's files: the drawing as SVG text, shown at [`crate::SIZE`] (drawn at [`crate::K`] times
//! it), rasterised to PNG by resvg (antialiased, the embedded DejaVu fonts loaded into its
//! font database) and converted to PDF by svg2pdf, in the [`Formats`] the run asked for.

use std::path::Path;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, OnceLock};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{DRAWN, PlotError, Result, SIZE, file, fonts, io_cause};

/// Which files a figure is written as (`--format`): any of SVG, PNG and PDF.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Formats {
    pub svg: bool,
    pub png: bool,
    pub pdf: bool,
}

impl Default for Formats {
    /// SVG and PNG side by side.
    fn default() -> Self {
        Formats { svg: true, png: true, pdf: false }
    }
}

impl Formats {
    fn bits(self) -> u8 {
        u8::from(self.svg) | u8::from(self.png) << 1 | u8::from(self.pdf) << 2
    }
    fn of(b: u8) -> Self {
        Formats { svg: b & 1 != 0, png: b & 2 != 0, pdf: b & 4 != 0 }
    }
    /// The extensions, in the order written, as a message shows them (`svg/png`).
    pub fn names(self) -> String {
        let mut v = Vec::new();
        for (on, name) in [(self.svg, "svg"), (self.png, "png"), (self.pdf, "pdf")] {
            if on {
                v.push(name);
            }
        }
        v.join("/")
    }
}

/// `0`: not set (the default).
static FORMATS: AtomicU8 = AtomicU8::new(0);

/// Set the formats every figure of this process is written in (a front end's
/// `--format`); at least one.
pub fn set_formats(f: Formats) {
    let b = f.bits();
    FORMATS.store(if b == 0 { Formats::default().bits() } else { b }, Ordering::Relaxed);
}

/// The formats figures are written in.
pub fn formats() -> Formats {
    match FORMATS.load(Ordering::Relaxed) {
        0 => Formats::default(),
        b => Formats::of(b),
    }
}

/// The failure to write `path`, in plain words.
pub(crate) fn write_error(path: &Path, e: &std::io::Error) -> PlotError {
    PlotError::Draw { path: path.to_path_buf(), msg: io_cause(e) }
}

/// resvg's options: the embedded DejaVu Sans (regular and bold) as the only fonts, and
/// the family of `sans-serif`.
fn usvg_options() -> &'static resvg::usvg::Options<'static> {
    static OPTS: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    OPTS.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.load_font_data(dejavu::sans::bold().to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        resvg::usvg::Options {
            font_family: "DejaVu Sans".into(),
            fontdb: Arc::new(db),
            ..resvg::usvg::Options::default()
        }
    })
}

/// The drawing's SVG shown at [`SIZE`]: plotters writes the root as `width`/`height` of
/// the drawing with a matching `viewBox`; the shown size replaces the first two.
fn shown_at_size(svg: &str) -> String {
    let (w, h) = DRAWN;
    let from = format!("width=\"{w}\" height=\"{h}\"");
    svg.replacen(&from, &format!("width=\"{}\" height=\"{}\"", SIZE.0, SIZE.1), 1)
}

/// Draw a figure with `draw` and write `stem.svg`, `stem.png` and `stem.pdf` as
/// [`formats`] says.
pub(crate) fn emit(stem: &Path, draw: impl Fn(DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>) -> Result<()> {
    emit_svg(stem, draw, false)
}

/// [`emit`] with filled rectangles drawn edge-exact (`shape-rendering="crispEdges"`):
/// for heat maps, whose cells would otherwise show hairlines where they meet.
pub(crate) fn emit_crisp(stem: &Path, draw: impl Fn(DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>) -> Result<()> {
    emit_svg(stem, draw, true)
}

fn emit_svg(stem: &Path, draw: impl Fn(DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>, crisp: bool) -> Result<()> {
    fonts();
    let mut text = String::new();
    {
        let area = SVGBackend::with_string(&mut text, DRAWN).into_drawing_area();
        draw(area).map_err(crate::at(&file(stem, "svg")))?;
    }
    let mut svg = shown_at_size(&text);
    if crisp {
        svg = svg.replace("<rect ", "<rect shape-rendering=\"crispEdges\" ");
    }
    let f = formats();
    if f.svg {
        let path = file(stem, "svg");
        std::fs::write(&path, &svg).map_err(|e| write_error(&path, &e))?;
    }
    if !(f.png || f.pdf) {
        return Ok(());
    }
    let tree = resvg::usvg::Tree::from_str(&svg, usvg_options()).map_err(|e| PlotError::Draw {
        path: file(stem, "svg"),
        msg: format!("the drawing could not be read back for rasterising ({e})"),
    })?;
    if f.png {
        let path = file(stem, "png");
        let mut pixmap = tiny_skia::Pixmap::new(SIZE.0, SIZE.1)
            .ok_or_else(|| PlotError::Draw { path: path.clone(), msg: "no pixel buffer".into() })?;
        pixmap.fill(tiny_skia::Color::WHITE);
        resvg::render(&tree, tiny_skia::Transform::identity(), &mut pixmap.as_mut());
        let bytes = pixmap
            .encode_png()
            .map_err(|e| PlotError::Draw { path: path.clone(), msg: format!("the PNG could not be encoded ({e})") })?;
        std::fs::write(&path, bytes).map_err(|e| write_error(&path, &e))?;
    }
    if f.pdf {
        let path = file(stem, "pdf");
        let pdf = svg2pdf::to_pdf(&tree, svg2pdf::ConversionOptions::default(), svg2pdf::PageOptions::default())
            .map_err(|e| PlotError::Draw { path: path.clone(), msg: format!("the PDF could not be made ({e})") })?;
        std::fs::write(&path, pdf).map_err(|e| write_error(&path, &e))?;
    }
    Ok(())
}
