//! A 5×7 bitmap font for the sheet's labels (`[0]`…`[8]`, `src=0`…): the reference draws them
//! with DejaVuSans, which mmbt does not ship; the labels' places and sizes are the reference's.

use image::{Rgb, RgbImage};

const GLYPH_W: u32 = 5;
const GLYPH_H: u32 = 7;

/// Rows of a glyph, most significant of 5 bits = leftmost pixel.
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e],
        '1' => [0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e],
        '2' => [0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f],
        '3' => [0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e],
        '4' => [0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02],
        '5' => [0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e],
        '6' => [0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e],
        '7' => [0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e],
        '9' => [0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c],
        '[' => [0x1c, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1c],
        ']' => [0x07, 0x01, 0x01, 0x01, 0x01, 0x01, 0x07],
        's' => [0x00, 0x00, 0x0f, 0x10, 0x0e, 0x01, 0x1e],
        'r' => [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10],
        'c' => [0x00, 0x00, 0x0e, 0x10, 0x10, 0x11, 0x0e],
        '=' => [0x00, 0x00, 0x1f, 0x00, 0x1f, 0x00, 0x00],
        _ => [0; 7],
    }
}

/// The lit pixels of `text` at pixel size `scale`, relative to its top-left corner.
fn lit_pixels(text: &str, scale: u32) -> impl Iterator<Item = (u32, u32)> + '_ {
    text.chars().enumerate().flat_map(move |(i, c)| {
        let rows = glyph(c);
        (0..GLYPH_H).flat_map(move |gy| {
            (0..GLYPH_W).filter(move |gx| rows[gy as usize] >> (GLYPH_W - 1 - gx) & 1 == 1).flat_map(move |gx| {
                let (px, py) = ((i as u32 * (GLYPH_W + 1) + gx) * scale, gy * scale);
                (0..scale).flat_map(move |dy| (0..scale).map(move |dx| (px + dx, py + dy)))
            })
        })
    })
}

/// Draws `text` in white, `size` pixels high, with its top-left corner at (`x`, `y`): on a black
/// box padded by `box_pad` when given, else with a 1-pixel black outline. Clipped to the image.
pub fn draw_label(image: &mut RgbImage, text: &str, x: u32, y: u32, size: u32, box_pad: Option<u32>) {
    let scale = (size / GLYPH_H).max(1);
    let width = text.chars().count() as u32 * (GLYPH_W + 1) * scale;
    let mut put = |px: i64, py: i64, color: Rgb<u8>| {
        if px >= 0 && py >= 0 && (px as u32) < image.width() && (py as u32) < image.height() {
            image.put_pixel(px as u32, py as u32, color);
        }
    };
    let (x, y) = (i64::from(x), i64::from(y));
    match box_pad {
        Some(pad) => {
            let pad = i64::from(pad);
            for py in y - pad..y + i64::from(GLYPH_H * scale) + pad {
                for px in x - pad..x + i64::from(width) + pad {
                    put(px, py, Rgb([0, 0, 0]));
                }
            }
        }
        None => {
            for (px, py) in lit_pixels(text, scale) {
                for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
                    put(x + i64::from(px) + dx, y + i64::from(py) + dy, Rgb([0, 0, 0]));
                }
            }
        }
    }
    for (px, py) in lit_pixels(text, scale) {
        put(x + i64::from(px), y + i64::from(py), Rgb([255, 255, 255]));
    }
}
