//! Turning a plot into files that need no system fonts: plotters draws an
//! SVG with `<text>`; usvg lays the text out with the one font we embed
//! (DejaVu Sans, `bridge/assets/`, its licence beside it) and turns it into
//! paths; the result is written back as SVG (text as outlines, so any
//! viewer shows the same glyphs) and rasterised by resvg into a PNG.

use std::path::Path;
use std::sync::{Arc, OnceLock};

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The plotting library failed.
    #[error("plot: {0}")]
    Draw(String),
    /// The SVG could not be parsed for rasterising.
    #[error("SVG: {0}")]
    Svg(String),
    /// The PNG could not be encoded.
    #[error("PNG: {0}")]
    Png(String),
    /// A plot file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
}

fn options() -> &'static resvg::usvg::Options<'static> {
    static OPT: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    OPT.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(FONT.to_vec());
        // Whatever family plotters names, our font answers.
        db.set_sans_serif_family("DejaVu Sans");
        db.set_serif_family("DejaVu Sans");
        db.set_monospace_family("DejaVu Sans");
        resvg::usvg::Options { fontdb: Arc::new(db), font_family: "DejaVu Sans".into(), ..Default::default() }
    })
}

/// An SVG document with text, as outlines (SVG) and pixels (PNG).
pub fn outline_and_raster(svg: &str) -> Result<(String, Vec<u8>), RenderError> {
    let svg = svg.replace("font-family=\"sans-serif\"", "font-family=\"DejaVu Sans\"");
    let tree = resvg::usvg::Tree::from_str(&svg, options()).map_err(|e| RenderError::Svg(e.to_string()))?;
    let outlined = tree.to_string(&resvg::usvg::WriteOptions::default());
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| RenderError::Png(format!("bad size {}×{}", size.width(), size.height())))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    let png = pixmap.encode_png().map_err(|e| RenderError::Png(e.to_string()))?;
    Ok((outlined, png))
}

/// Write `stem.svg` and `stem.png` in `dir` from an SVG with text.
pub fn write(dir: &Path, stem: &str, svg: &str) -> Result<(), RenderError> {
    let (outlined, png) = outline_and_raster(svg)?;
    for (ext, bytes) in [("svg", outlined.as_bytes()), ("png", png.as_slice())] {
        let p = dir.join(format!("{stem}.{ext}"));
        std::fs::write(&p, bytes)
            .map_err(|source| RenderError::Io { path: p.display().to_string(), source })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // ok: unit test
    use super::*;

    #[test]
    fn text_becomes_outlines_and_pixels_with_the_embedded_font() {
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" width="200" height="60"><text x="10" y="40" font-family="sans-serif" font-size="30">Exp 1</text></svg>"#;
        let (outlined, png) = outline_and_raster(svg).unwrap(); // ok: unit test
        assert!(!outlined.contains("<text"), "text left as text: {outlined}");
        assert!(outlined.contains("<path"), "no glyph outlines");
        // Some pixels are ink: the glyphs were drawn.
        let img = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap(); // ok: unit test
        let dark = img.pixels().iter().filter(|p| p.red() < 128).count();
        assert!(dark > 100, "only {dark} dark pixels");
    }
}
