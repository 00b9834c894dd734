//! What every picture shares: the output format from the path, the embedded font, the
//! backend, and the error.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, Palette, Palette99, RGBColor};

/// A picture that could not be made: which file and why.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The extension says neither SVG nor PNG.
    #[error("{}: unknown picture format `{ext}`; use a file name ending in .svg or .png", path.display())]
    UnknownFormat { path: PathBuf, ext: String },
    /// There is nothing to draw (no panel, no point).
    #[error("{}: nothing to plot: {reason}", path.display())]
    Empty { path: PathBuf, reason: String },
    /// Drawing or writing the file failed.
    #[error("{}: cannot draw the picture: {reason}", path.display())]
    Draw { path: PathBuf, reason: String },
}

impl PlotError {
    /// Refuses a path whose extension is neither .svg nor .png, before any work is done.
    pub fn check_extension(path: &Path) -> Result<(), PlotError> {
        Format::of(path).map(|_| ())
    }
}

/// SVG or PNG.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

impl Format {
    /// The format that `path`'s extension names (case-insensitive).
    pub fn of(path: &Path) -> Result<Format, PlotError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "svg" => Ok(Format::Svg),
            "png" => Ok(Format::Png),
            _ => Err(PlotError::UnknownFormat {
                path: path.to_path_buf(),
                ext: if ext.is_empty() {
                    "(none)".into()
                } else {
                    format!(".{ext}")
                },
            }),
        }
    }
}

/// The font family every picture uses (registered from the embedded DejaVu Sans).
pub const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans is a valid TrueType font: a failure here is a broken build of the
        // `dejavu` crate, and then the drawing itself reports the missing font.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// The i-th colour of a picture's series (a colour-blind-safe palette).
pub fn color(i: usize) -> RGBColor {
    let c = Palette99::pick(i).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// A drawing of a given size onto any plotters backend.
pub trait Figure {
    /// Width and height in pixels (SVG user units).
    fn size(&self) -> (u32, u32);
    /// Draws onto the whole `root` (already filled white).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>;
}

/// Draws `figure` into `path`, SVG or PNG by its extension.
pub fn render(path: &Path, figure: &impl Figure) -> Result<(), PlotError> {
    let format = Format::of(path)?;
    register_font();
    let draw_err = |reason: String| PlotError::Draw {
        path: path.to_path_buf(),
        reason,
    };
    let size = figure.size();
    match format {
        Format::Svg => {
            // The SVG backend writes the file when presented; say so if its folder is missing
            // (it would otherwise only fail on drop).
            check_folder(path).map_err(draw_err)?;
            let root = SVGBackend::new(path, size).into_drawing_area();
            paint(&root, figure).map_err(draw_err)?;
            root.present().map_err(|e| draw_err(e.to_string()))
        }
        Format::Png => {
            check_folder(path).map_err(draw_err)?;
            let root = BitMapBackend::new(path, size).into_drawing_area();
            paint(&root, figure).map_err(draw_err)?;
            root.present().map_err(|e| draw_err(e.to_string()))
        }
    }
}

fn paint<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &impl Figure,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    figure.draw(root).map_err(|e| e.to_string())
}

fn check_folder(path: &Path) -> Result<(), String> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => {
            Err(format!("folder {} does not exist", dir.display()))
        }
        _ => Ok(()),
    }
}

/// `[lo, hi]` widened by `pad` of its span on each side; a zero span becomes ±1 (or ±|x|/10)
/// around the value, so a flat line still gets an axis.
pub fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - pad * span, hi + pad * span)
    } else {
        let half = (lo.abs() / 10.0).max(1.0);
        (lo - half, hi + half)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extension_picks_the_format_case_insensitively() {
        assert_eq!(Format::of(Path::new("a/b.svg")).unwrap(), Format::Svg);
        assert_eq!(Format::of(Path::new("B.PNG")).unwrap(), Format::Png);
        let e = Format::of(Path::new("out.pdf")).unwrap_err().to_string();
        assert_eq!(
            e,
            "out.pdf: unknown picture format `.pdf`; use a file name ending in .svg or .png"
        );
        let e = Format::of(Path::new("out")).unwrap_err().to_string();
        assert!(e.contains("`(none)`"), "{e}");
    }

    #[test]
    fn a_flat_range_still_gets_a_span() {
        assert_eq!(padded(0.0, 10.0, 0.1), (-1.0, 11.0));
        assert_eq!(padded(5.0, 5.0, 0.1), (4.0, 6.0));
        assert_eq!(padded(-300.0, -300.0, 0.1), (-330.0, -270.0));
    }
}
