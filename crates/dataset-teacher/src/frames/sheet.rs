//! The teacher's image: a 3×3 contact sheet of the nine key frames.

use image::{Rgb, RgbImage, imageops::FilterType};

/// Tile width (the reference batch tool's `tile_max_w`).
pub const TILE_WIDTH: u32 = 320;

/// Sheet background.
pub const BACKGROUND: Rgb<u8> = Rgb([15, 15, 18]);

/// Columns and rows of the sheet.
pub const GRID: u32 = 3;

/// Lays out up to nine frames row-major on a 3×3 grid: each frame resized (bilinear) to
/// [`TILE_WIDTH`] keeping its aspect, tiles as large as the largest, no gaps, background
/// [`BACKGROUND`]; fewer than nine frames are padded by repeating the last. Each tile gets its
/// index label `[i]` at the top left and `src=i` at the bottom left.
pub fn contact_sheet(frames: &[RgbImage]) -> RgbImage {
    let cells = (GRID * GRID) as usize;
    let tiles: Vec<RgbImage> = frames
        .iter()
        .chain(std::iter::repeat(frames.last().expect("at least one frame")))
        .take(cells)
        .map(|frame| {
            let scale = TILE_WIDTH as f64 / frame.width() as f64;
            let width = ((frame.width() as f64 * scale) as u32).max(1);
            let height = ((frame.height() as f64 * scale) as u32).max(1);
            image::imageops::resize(frame, width, height, FilterType::Triangle)
        })
        .collect();
    let tile_w = tiles.iter().map(RgbImage::width).max().unwrap_or(1);
    let tile_h = tiles.iter().map(RgbImage::height).max().unwrap_or(1);
    let mut sheet = RgbImage::from_pixel(GRID * tile_w, GRID * tile_h, BACKGROUND);
    for (i, tile) in tiles.iter().enumerate() {
        let (x, y) = ((i as u32 % GRID) * tile_w, (i as u32 / GRID) * tile_h);
        image::imageops::replace(&mut sheet, tile, i64::from(x), i64::from(y));
        let index_size = 18.max((0.105 * f64::from(tile_w)) as u32);
        let pad = 2.max(index_size / 10);
        super::font::draw_label(&mut sheet, &format!("[{i}]"), x + 6, y + 4, index_size, Some(pad));
        let src_size = 12.max((0.06 * f64::from(tile_w)) as u32);
        let src_y = (y + tile_h).saturating_sub(18.max((1.2 * f64::from(src_size)) as u32));
        super::font::draw_label(&mut sheet, &format!("src={i}"), x + 6, src_y, src_size, None);
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_640x480_episode_gives_a_960x720_sheet_with_tiles_in_row_major_order() {
        let frames: Vec<RgbImage> = (0..9u8).map(|i| RgbImage::from_pixel(640, 480, Rgb([i * 20, 100, 200]))).collect();
        let sheet = contact_sheet(&frames);
        assert_eq!(sheet.dimensions(), (960, 720));
        // The middle of tile 5 (row 1, column 2), away from the labels.
        assert_eq!(*sheet.get_pixel(2 * 320 + 200, 240 + 120), Rgb([100, 100, 200]));
        // The index label's box is black behind the white glyphs.
        assert_eq!(*sheet.get_pixel(4, 2), Rgb([0, 0, 0]));
        assert_eq!(*sheet.get_pixel(6, 4), Rgb([255, 255, 255]));
    }

    #[test]
    fn fewer_frames_repeat_the_last_and_narrow_frames_leave_background() {
        let frames = vec![RgbImage::from_pixel(64, 64, Rgb([1, 2, 3])), RgbImage::from_pixel(32, 64, Rgb([9, 9, 9]))];
        let sheet = contact_sheet(&frames);
        // Tiles are 320 wide, 640 high (the 32×64 frame scales to 320×640).
        assert_eq!(sheet.dimensions(), (960, 1920));
        assert_eq!(*sheet.get_pixel(2 * 320 + 200, 2 * 640 + 300), Rgb([9, 9, 9]));
        // Tile 0 is 320×320: below it, background.
        assert_eq!(*sheet.get_pixel(200, 500), BACKGROUND);
    }
}
