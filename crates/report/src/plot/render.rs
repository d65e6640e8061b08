//! Drawing a figure to both backends: `{stem}.svg` and `{stem}.png`.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;

use super::text::{FONT, FONT_BYTES, Pen};
use super::{HEIGHT, WIDTH};

/// A figure's drawing routine, generic over the backend. Closures cannot be generic, so each
/// figure is a small struct that `render` draws once per backend.
pub(crate) trait Figure {
    /// Size in pixels.
    fn size(&self) -> (u32, u32) {
        (WIDTH, HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, pen: Pen) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Registers the embedded font under [`FONT`] (and `sans-serif`, so text whose family we
/// forgot to set still renders instead of failing) exactly once per process.
pub(crate) fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        [FONT, "sans-serif"]
            .iter()
            .all(|name| register_font(name, FontStyle::Normal, FONT_BYTES).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!(
            "embedded font assets/DejaVuSans.ttf is not a valid font"
        ))
    }
}

/// `stem` with `.ext` appended (not replaced: stems like `gamma_0.5` contain dots).
pub(crate) fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders `figure` to `{stem}.svg` and `{stem}.png`, creating the parent directory.
pub(crate) fn render(stem: &Path, figure: &impl Figure) -> Result<()> {
    ensure_font()?;
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating directory {}", dir.display()))?;
    }

    let svg = with_suffix(stem, "svg");
    {
        let root = SVGBackend::new(&svg, figure.size()).into_drawing_area();
        figure
            .draw(&root, Pen { per_glyph: false })
            .and_then(|()| Ok(root.present()?))
            .with_context(|| format!("writing {}", svg.display()))?;
    }

    let png = with_suffix(stem, "png");
    {
        let root = BitMapBackend::new(&png, figure.size()).into_drawing_area();
        figure
            .draw(&root, Pen { per_glyph: true })
            .and_then(|()| Ok(root.present()?))
            .with_context(|| format!("writing {}", png.display()))?;
    }
    Ok(())
}
