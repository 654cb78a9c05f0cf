//! Charts drawn with plotters, written as SVG and PNG side by side, with a TrueType font found
//! on the system (plotters draws no text without one).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, DrawingBackend, IntoDrawingArea, SVGBackend};
use plotters::style::FontStyle;

use super::image::RgbImage;
use crate::error::{PccnError, Result};
use crate::io::write_atomically;

/// The font family charts ask plotters for.
pub const CHART_FONT: &str = "sans-serif";

/// Where a sans-serif TrueType font usually is (Debian's and Fedora's DejaVu and Liberation,
/// Arch's, macOS's and Windows' Arial); `PCCN_FONT` comes first.
const FONT_FILES: [&str; 7] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Registers the chart font once per process, or says why there is none.
pub fn chart_font() -> std::result::Result<(), String> {
    static REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let from_env = std::env::var_os("PCCN_FONT").map(PathBuf::from);
            for path in from_env.into_iter().chain(FONT_FILES.iter().map(PathBuf::from)) {
                let Ok(bytes) = std::fs::read(&path) else { continue };
                // plotters keeps the font for the life of the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(CHART_FONT, FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
            Err(format!(
                "no TrueType font to write the charts' text with (looked for {} and PCCN_FONT); set PCCN_FONT to a .ttf file",
                FONT_FILES[0]
            ))
        })
        .clone()
}

/// A picture plotters can draw on any backend.
pub trait Chart {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);

    /// Draws the whole picture on `area`.
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> std::result::Result<(), String>;
}

/// Writes `chart` as `<stem>.svg` and `<stem>.png` (each file whole or not at all).
pub fn write_chart(chart: &impl Chart, stem: &Path) -> Result<()> {
    let unusable = |what: &str, message: String| PccnError::format(stem.with_extension(what), message);
    chart_font().map_err(|m| unusable("png", m))?;
    let (width, height) = chart.size();

    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        chart.draw(&area).and_then(|()| area.present().map_err(|e| e.to_string())).map_err(|m| unusable("svg", m))?;
    }
    write_atomically(&stem.with_extension("svg"), svg.as_bytes())?;

    let mut pixels = vec![255u8; width as usize * height as usize * 3];
    {
        let area = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        chart.draw(&area).and_then(|()| area.present().map_err(|e| e.to_string())).map_err(|m| unusable("png", m))?;
    }
    super::png_file::write_png(&stem.with_extension("png"), &RgbImage { width, height, pixels })
}
