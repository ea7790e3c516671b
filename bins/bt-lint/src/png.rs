//! PNG pictures of a tree layout, drawn with plotters; labels in DejaVu Sans Mono embedded in the
//! binary (the font the layout measures text for), so no system font is needed.

use anyhow::{Result, anyhow, bail};
use bt_core::layout::{FONT_SIZE, TreeLayout};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// The font family name the labels are registered under.
const FONT: &str = "monospace";
/// Largest picture written, in pixels (three bytes each while drawing).
const MAX_PIXELS: f64 = 50e6;

/// Writes `layout` as a PNG at `path`, one pixel per layout unit.
pub fn write(layout: &TreeLayout, path: &Path) -> Result<()> {
    if layout.width * layout.height > MAX_PIXELS {
        bail!("the picture would be {}x{} pixels, too large for a PNG; use --render svg", layout.width, layout.height);
    }
    register_font()?;
    let size = (layout.width.ceil() as u32, layout.height.ceil() as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    draw(layout, &root).map_err(|e| anyhow!("cannot write {}: {e}", path.display()))
}

fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans_mono::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans_mono::bold()).is_ok()
    });
    if ok { Ok(()) } else { bail!("the embedded DejaVu Sans Mono font could not be read") }
}

fn point([x, y]: [f64; 2]) -> (i32, i32) {
    (x.round() as i32, y.round() as i32)
}

fn draw<DB: DrawingBackend>(
    layout: &TreeLayout,
    root: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let edge = RGBColor(0x55, 0x55, 0x55).stroke_width(2);
    for e in &layout.edges {
        root.draw(&PathElement::new(e.points.map(point).to_vec(), edge))?;
    }
    let border = RGBColor(0x33, 0x33, 0x33).stroke_width(1);
    for node in &layout.boxes {
        let corners = [point([node.x, node.y]), point([node.x + node.width - 1.0, node.y + node.height - 1.0])];
        let [r, g, b] = node.kind.fill();
        root.draw(&Rectangle::new(corners, RGBColor(r, g, b).filled()))?;
        root.draw(&Rectangle::new(corners, border))?;
        for (i, (text, x, y)) in node.lines().into_iter().enumerate() {
            let style = if i == 0 { FontStyle::Bold } else { FontStyle::Normal };
            let font = FontDesc::new(FontFamily::Name(FONT), FONT_SIZE, style)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center));
            root.draw(&Text::new(text, point([x, y]), font))?;
        }
    }
    root.present()
}
