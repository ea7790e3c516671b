//! Antialiased separable resampling exactly as Pillow's `Image.resize` does it for 8-bit RGB
//! (`libImaging/Resample.c`): the filter support widens by the downscale factor, weights are
//! normalised then rounded to 22-bit fixed point, the horizontal pass runs first and its result
//! is rounded to u8 before the vertical pass. transformers' PIL image-processor backend is this
//! code; its torchvision backend differs from it by at most one level.

use image::RgbImage;

use super::image::Resample;

const PRECISION_BITS: u32 = 32 - 8 - 2;

fn sinc(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        let x = x * std::f64::consts::PI;
        x.sin() / x
    }
}

/// (support, filter) of a resampling kernel.
fn kernel(resample: Resample) -> (f64, fn(f64) -> f64) {
    match resample {
        Resample::Nearest => (0.5, |x| if (-0.5..0.5).contains(&x) { 1.0 } else { 0.0 }),
        Resample::Bilinear => (1.0, |x| {
            let x = x.abs();
            if x < 1.0 { 1.0 - x } else { 0.0 }
        }),
        Resample::Bicubic => (2.0, |x| {
            const A: f64 = -0.5;
            let x = x.abs();
            if x < 1.0 {
                ((A + 2.0) * x - (A + 3.0)) * x * x + 1.0
            } else if x < 2.0 {
                (((x - 5.0) * x + 8.0) * x - 4.0) * A
            } else {
                0.0
            }
        }),
        Resample::Lanczos => (3.0, |x| if (-3.0..3.0).contains(&x) { sinc(x) * sinc(x / 3.0) } else { 0.0 }),
    }
}

/// For each output position: the first input index and fixed-point weights.
fn coefficients(in_size: usize, out_size: usize, resample: Resample) -> Vec<(usize, Vec<i32>)> {
    let (base_support, filter) = kernel(resample);
    let scale = in_size as f64 / out_size as f64;
    let filter_scale = scale.max(1.0);
    let support = base_support * filter_scale;
    (0..out_size)
        .map(|xx| {
            let center = (xx as f64 + 0.5) * scale;
            let xmin = ((center - support + 0.5) as i64).max(0) as usize;
            let xmax = ((center + support + 0.5) as i64).min(in_size as i64) as usize;
            let weights: Vec<f64> = (xmin..xmax).map(|x| filter((x as f64 - center + 0.5) / filter_scale)).collect();
            let total: f64 = weights.iter().sum();
            let fixed = weights
                .iter()
                .map(|w| {
                    let w = if total != 0.0 { w / total } else { *w };
                    let scaled = w * (1u64 << PRECISION_BITS) as f64;
                    (if w < 0.0 { scaled - 0.5 } else { scaled + 0.5 }) as i32
                })
                .collect();
            (xmin, fixed)
        })
        .collect()
}

fn clip8(acc: i64) -> u8 {
    (acc >> PRECISION_BITS).clamp(0, 255) as u8
}

fn horizontal(img: &RgbImage, out_w: u32, resample: Resample) -> RgbImage {
    let coeffs = coefficients(img.width() as usize, out_w as usize, resample);
    let mut out = RgbImage::new(out_w, img.height());
    for y in 0..img.height() {
        for (xx, (xmin, k)) in coeffs.iter().enumerate() {
            let mut acc = [1i64 << (PRECISION_BITS - 1); 3];
            for (i, &w) in k.iter().enumerate() {
                let p = img.get_pixel((xmin + i) as u32, y);
                for c in 0..3 {
                    acc[c] += p[c] as i64 * w as i64;
                }
            }
            out.put_pixel(xx as u32, y, image::Rgb([clip8(acc[0]), clip8(acc[1]), clip8(acc[2])]));
        }
    }
    out
}

fn vertical(img: &RgbImage, out_h: u32, resample: Resample) -> RgbImage {
    let coeffs = coefficients(img.height() as usize, out_h as usize, resample);
    let mut out = RgbImage::new(img.width(), out_h);
    for (yy, (ymin, k)) in coeffs.iter().enumerate() {
        for x in 0..img.width() {
            let mut acc = [1i64 << (PRECISION_BITS - 1); 3];
            for (i, &w) in k.iter().enumerate() {
                let p = img.get_pixel(x, (ymin + i) as u32);
                for c in 0..3 {
                    acc[c] += p[c] as i64 * w as i64;
                }
            }
            out.put_pixel(x, yy as u32, image::Rgb([clip8(acc[0]), clip8(acc[1]), clip8(acc[2])]));
        }
    }
    out
}

/// Resizes like `PIL.Image.resize((width, height), resample)`.
pub fn pil_resize(img: &RgbImage, width: u32, height: u32, resample: Resample) -> RgbImage {
    let (width, height) = (width.max(1), height.max(1));
    if resample == Resample::Nearest {
        return image::imageops::resize(img, width, height, image::imageops::FilterType::Nearest);
    }
    let mut out = img.clone();
    if width != out.width() {
        out = horizontal(&out, width, resample);
    }
    if height != out.height() {
        out = vertical(&out, height, resample);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_in_fixed_point() {
        for resample in [Resample::Bilinear, Resample::Bicubic, Resample::Lanczos] {
            for (from, to) in [(80, 64), (38, 64), (64, 32), (7, 3)] {
                for (_, k) in coefficients(from, to, resample) {
                    let sum: i64 = k.iter().map(|&w| w as i64).sum();
                    assert!((sum - (1 << PRECISION_BITS)).abs() <= k.len() as i64, "{resample:?} {from}->{to}: {sum}");
                }
            }
        }
    }

    #[test]
    fn a_flat_image_stays_flat() {
        let img = RgbImage::from_pixel(80, 48, image::Rgb([200, 10, 128]));
        let out = pil_resize(&img, 64, 38, Resample::Lanczos);
        assert!(out.pixels().all(|p| p.0 == [200, 10, 128]));
    }
}
