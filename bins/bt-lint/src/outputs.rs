//! The files `--groot` and `--render` write from the one input.

use crate::args::Picture;
use crate::png;
use anyhow::{Context, Result};
use bt_core::layout::layout_document;
use bt_core::{Registry, groot, svg};
use std::path::Path;

/// Writes a Groot2-ready copy of `xml` to `path`.
pub fn write_groot(xml: &str, registry: &Registry, path: &Path) -> Result<()> {
    let text = groot::to_groot(xml, registry).context("cannot make a Groot file")?;
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Draws the tree of `xml` to `path` as `picture`.
pub fn write_picture(xml: &str, registry: &Registry, picture: Picture, path: &Path) -> Result<()> {
    let document = bt_core::parse(xml, registry).context("cannot draw the tree")?;
    let layout = layout_document(&document).context("cannot draw the tree")?;
    let bytes = match picture {
        Picture::Svg => svg::to_svg(&layout).into_bytes(),
        Picture::Json => serde_json::to_vec(&layout)?,
        Picture::Png => return png::write(&layout, path),
    };
    std::fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}
