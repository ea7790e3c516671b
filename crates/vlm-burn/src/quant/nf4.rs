//! Bit-exact bitsandbytes NF4 (`quantize_4bit(quant_type="nf4")` of bitsandbytes 0.50.2 on CPU),
//! with optional double quantisation of the per-block absmax (docs/formats.md#nf4-bitsandbytes-4-bit-qlora);
//! the tensors a checkpoint stores for it are [`bnb`](super::bnb)'s.
//!
//! What "bit-exact" needs, beyond the layout in docs/formats.md:
//! * full 4-bit blocks are scaled by the float32 reciprocal of their absmax, a trailing partial
//!   block is *divided* by its absmax (bnb's default backend does exactly this);
//! * the code is the number of code-book midpoints strictly below the scaled value
//!   (`bucketize(right=False)`: a value on a midpoint takes the lower code); an odd element
//!   count is padded with a scaled 0.0 (code 7) before packing, high nibble first;
//! * double quantisation runs bnb's native CPU `quantize_blockwise`: 65,536-entry look-up
//!   table over [-1, 1] built from the 8-bit map's midpoints, index
//!   `trunc(((v + 1) · 0.5) · 65535 + 0.5)`, an all-zero block gets code 0;
//! * `offset = absmax.mean()` is torch's float32 sum (8-lane cascade summation, as one CPU thread
//!   computes it) divided by the count. torch splits sums of more than 32,768 values over its
//!   threads, so for matrices above 2 M weights the offset can differ from a multi-threaded
//!   torch's in the last bit (the codes follow it); everything read from a checkpoint is exact.

use std::sync::OnceLock;

use crate::error::{Result, VlmError};

/// The NF4 code book, indexed by the 4-bit code (bnb `get_4bit_type("nf4")`).
pub const NF4_CODEBOOK: [f32; 16] = [
    -1.0,
    -0.696_192_8,
    -0.525_073_05,
    -0.394_917_5,
    -0.284_441_38,
    -0.184_773_43,
    -0.091_050_036,
    0.0,
    0.079_580_3,
    0.160_930_2,
    0.246_112_3,
    0.337_915_24,
    0.440_709_83,
    0.562_617,
    0.722_956_84,
    1.0,
];

/// Bit patterns of bnb's `create_dynamic_map(signed=True)` (bitsandbytes 0.50.2), sorted.
/// Kept as data: the map comes out of torch's float32 `linspace` and Python's float products, and
/// copying those roundings would be more fragile than the table (which the golden test checks).
const DYNAMIC_MAP_SIGNED_BITS: [u32; 256] = [
    0xbf7e3333, 0xbf7a999a, 0xbf770000, 0xbf736666, 0xbf6fcccd, 0xbf6c3333, 0xbf68999a, 0xbf650000, 0xbf616666,
    0xbf5dcccd, 0xbf5a3333, 0xbf56999a, 0xbf530000, 0xbf4f6666, 0xbf4bcccd, 0xbf483333, 0xbf44999a, 0xbf410000,
    0xbf3d6666, 0xbf39cccd, 0xbf363334, 0xbf32999a, 0xbf2f0000, 0xbf2b6666, 0xbf27cccd, 0xbf243334, 0xbf20999a,
    0xbf1d0000, 0xbf196666, 0xbf15cccd, 0xbf123334, 0xbf0e999a, 0xbf0b0000, 0xbf076666, 0xbf03cccc, 0xbf003333,
    0xbef93332, 0xbef20000, 0xbeeacccc, 0xbee3999a, 0xbedc6666, 0xbed53333, 0xbece0000, 0xbec6cccc, 0xbebf999a,
    0xbeb86666, 0xbeb13333, 0xbeaa0000, 0xbea2cccc, 0xbe9b999a, 0xbe946666, 0xbe8d3334, 0xbe860000, 0xbe7d9999,
    0xbe6f3333, 0xbe60cccd, 0xbe526666, 0xbe440000, 0xbe35999a, 0xbe273333, 0xbe18cccd, 0xbe0a6666, 0xbdf80000,
    0xbddb3334, 0xbdc9eb85, 0xbdc428f7, 0xbdbe6667, 0xbdb8a3d7, 0xbdb2e148, 0xbdad1eb8, 0xbda75c2a, 0xbda1999a,
    0xbd9bd70a, 0xbd96147b, 0xbd9051eb, 0xbd8a8f5d, 0xbd84cccd, 0xbd7e147b, 0xbd728f5d, 0xbd670a3d, 0xbd5b851f,
    0xbd500000, 0xbd447ae1, 0xbd38f5c3, 0xbd2d70a3, 0xbd21eb85, 0xbd166667, 0xbd0ae148, 0xbcfeb852, 0xbce7ae15,
    0xbcd0a3d7, 0xbcb9999a, 0xbca28f5d, 0xbc8b851f, 0xbc68f5c3, 0xbc3ae148, 0xbc1f3b64, 0xbc160418, 0xbc0ccccd,
    0xbc039581, 0xbbf4bc6a, 0xbbe24dd3, 0xbbcfdf3b, 0xbbbd70a4, 0xbbab020d, 0xbb989374, 0xbb8624dd, 0xbb676c8a,
    0xbb428f5c, 0xbb1db22d, 0xbaf1a9fc, 0xbaa7ef9d, 0xba7765ff, 0xba59e83e, 0xba3c6a80, 0xba1eecc1, 0xba016f01,
    0xb9c7e283, 0xb98ce705, 0xb923d70b, 0xb8ba1f4b, 0xb88aefb3, 0xb8378034, 0xb7b24206, 0xb70205ff, 0xb65a1a94,
    0xb513a3b7, 0x00000000, 0x3513a3b7, 0x365a1a94, 0x370205ff, 0x37b24206, 0x38378034, 0x388aefb3, 0x38ba1f4b,
    0x3923d70b, 0x398ce705, 0x39c7e283, 0x3a016f01, 0x3a1eecc1, 0x3a3c6a80, 0x3a59e83e, 0x3a7765ff, 0x3aa7ef9d,
    0x3af1a9fc, 0x3b1db22d, 0x3b428f5c, 0x3b676c8a, 0x3b8624dd, 0x3b989374, 0x3bab020d, 0x3bbd70a4, 0x3bcfdf3b,
    0x3be24dd3, 0x3bf4bc6a, 0x3c039581, 0x3c0ccccd, 0x3c160418, 0x3c1f3b64, 0x3c3ae148, 0x3c68f5c3, 0x3c8b851f,
    0x3ca28f5d, 0x3cb9999a, 0x3cd0a3d7, 0x3ce7ae15, 0x3cfeb852, 0x3d0ae148, 0x3d166667, 0x3d21eb85, 0x3d2d70a3,
    0x3d38f5c3, 0x3d447ae1, 0x3d500000, 0x3d5b851f, 0x3d670a3d, 0x3d728f5d, 0x3d7e147b, 0x3d84cccd, 0x3d8a8f5d,
    0x3d9051eb, 0x3d96147b, 0x3d9bd70a, 0x3da1999a, 0x3da75c2a, 0x3dad1eb8, 0x3db2e148, 0x3db8a3d7, 0x3dbe6667,
    0x3dc428f7, 0x3dc9eb85, 0x3ddb3334, 0x3df80000, 0x3e0a6666, 0x3e18cccd, 0x3e273333, 0x3e35999a, 0x3e440000,
    0x3e526666, 0x3e60cccd, 0x3e6f3333, 0x3e7d9999, 0x3e860000, 0x3e8d3334, 0x3e946666, 0x3e9b999a, 0x3ea2cccc,
    0x3eaa0000, 0x3eb13333, 0x3eb86666, 0x3ebf999a, 0x3ec6cccc, 0x3ece0000, 0x3ed53333, 0x3edc6666, 0x3ee3999a,
    0x3eeacccc, 0x3ef20000, 0x3ef93332, 0x3f003333, 0x3f03cccc, 0x3f076666, 0x3f0b0000, 0x3f0e999a, 0x3f123334,
    0x3f15cccd, 0x3f196666, 0x3f1d0000, 0x3f20999a, 0x3f243334, 0x3f27cccd, 0x3f2b6666, 0x3f2f0000, 0x3f32999a,
    0x3f363334, 0x3f39cccd, 0x3f3d6666, 0x3f410000, 0x3f44999a, 0x3f483333, 0x3f4bcccd, 0x3f4f6666, 0x3f530000,
    0x3f56999a, 0x3f5a3333, 0x3f5dcccd, 0x3f616666, 0x3f650000, 0x3f68999a, 0x3f6c3333, 0x3f6fcccd, 0x3f736666,
    0x3f770000, 0x3f7a999a, 0x3f7e3333, 0x3f800000,
];

/// bnb `create_dynamic_map(signed=True)`: 256 sorted values in [-1, 1] (0 at index 127, 1 at 255),
/// the 8-bit map of double quantisation.
pub fn dynamic_map_signed() -> [f32; 256] {
    DYNAMIC_MAP_SIGNED_BITS.map(f32::from_bits)
}

/// Block size of the second (absmax) quantisation, fixed by bnb.
const NESTED_BLOCKSIZE: usize = 256;

/// How a weight is quantised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nf4Params {
    /// Weights per absmax block (bnb: a power of two, 32..=4096).
    pub blocksize: usize,
    /// Quantise the absmax values again to 8 bits (`bnb_4bit_use_double_quant`).
    pub double_quant: bool,
}

impl Default for Nf4Params {
    /// bnb's QLoRA setting: blocks of 64, double quantisation on.
    fn default() -> Self {
        Nf4Params { blocksize: 64, double_quant: true }
    }
}

/// The per-block scales of an NF4 matrix.
#[derive(Debug, Clone, PartialEq)]
pub enum Absmax {
    /// One float32 absmax per block.
    Plain(Vec<f32>),
    /// Double quantisation: `absmax[j] = map[codes[j]] * absmax2[j / blocksize2] + offset`.
    Double {
        /// One 8-bit code per block of the weight.
        codes: Vec<u8>,
        /// One float32 scale per `blocksize2` codes.
        absmax2: Vec<f32>,
        /// The mean absmax, subtracted before the second quantisation.
        offset: f32,
        /// The 8-bit code map (256 values; [`dynamic_map_signed`] when we quantised).
        map: Vec<f32>,
        /// Codes per `absmax2` block (256 in bnb).
        blocksize2: usize,
    },
}

/// A row-major `[rows, cols]` (`[out, in]`) weight in bnb's packed NF4 layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Nf4Matrix {
    /// Output features.
    pub rows: usize,
    /// Input features.
    pub cols: usize,
    /// Weights per absmax block; blocks run over the flattened matrix and may straddle rows.
    pub blocksize: usize,
    /// `(rows * cols + 1) / 2` bytes, element `2k` in the high nibble of byte `k`.
    pub packed: Vec<u8>,
    /// The per-block scales.
    pub absmax: Absmax,
    /// The dtype of the weight before quantisation: `"float32"`, `"bfloat16"` or `"float16"`.
    pub source_dtype: String,
}

pub(super) fn err(message: impl Into<String>) -> VlmError {
    VlmError::Quant(message.into())
}

/// The 15 decision thresholds of NF4: midpoints of consecutive code-book entries, in float32.
fn nf4_thresholds() -> [f32; 15] {
    std::array::from_fn(|i| (NF4_CODEBOOK[i] + NF4_CODEBOOK[i + 1]) / 2.0)
}

/// Codes of `scaled` values: how many thresholds lie strictly below each value. Written as
/// 15 passes of compares so that it vectorises (no per-value search).
fn codes_of(scaled: &[f32], thresholds: &[f32; 15], codes: &mut [u8]) {
    codes.iter_mut().for_each(|c| *c = 0);
    for &t in thresholds {
        for (c, &s) in codes.iter_mut().zip(scaled) {
            *c += u8::from(s > t);
        }
    }
}

/// Absmax of a slice (NaN-free input).
fn abs_max(values: &[f32]) -> f32 {
    values.iter().fold(0.0f32, |m, v| m.max(v.abs()))
}

/// Quantises one block into `codes` (one code per value); returns the block's absmax.
fn quantize_block(block: &[f32], full: bool, thresholds: &[f32; 15], scaled: &mut [f32], codes: &mut [u8]) -> f32 {
    let absmax = abs_max(block);
    let clamped = absmax.max(1e-38);
    let scaled = &mut scaled[..block.len()];
    if full {
        let inv = 1.0f32 / clamped;
        for (s, &v) in scaled.iter_mut().zip(block) {
            *s = (v * inv).clamp(-1.0, 1.0);
        }
    } else {
        for (s, &v) in scaled.iter_mut().zip(block) {
            *s = (v / clamped).clamp(-1.0, 1.0);
        }
    }
    codes_of(scaled, thresholds, &mut codes[..block.len()]);
    absmax
}

/// `acc + x` for float32 lanes, the unit of torch's vectorised sum.
#[derive(Clone, Copy, Default)]
struct Lanes([f32; 8]);

impl std::ops::Add for Lanes {
    type Output = Lanes;
    fn add(self, o: Lanes) -> Lanes {
        Lanes(std::array::from_fn(|i| self.0[i] + o.0[i]))
    }
}

/// c10 `CeilLog2`.
fn ceil_log2(x: usize) -> i64 {
    if x <= 2 { x as i64 - 1 } else { 64 - i64::from((x as u64 - 1).leading_zeros()) }
}

/// torch `multi_row_sum` with 4 rows: four partial sums with a 4-level cascade (indexed loops
/// kept to mirror torch's code line by line).
#[allow(clippy::needless_range_loop)]
fn multi_row_sum<T: Copy + Default + std::ops::Add<Output = T>>(items: &[T]) -> [T; 4] {
    const LEVELS: usize = 4;
    let size = items.len() / 4;
    let level_power = (ceil_log2(size) / LEVELS as i64).max(4) as u32;
    let level_step = 1usize << level_power;
    let level_mask = level_step - 1;
    let mut acc = [[T::default(); 4]; LEVELS];
    let mut i = 0;
    while i + level_step <= size {
        for _ in 0..level_step {
            for k in 0..4 {
                acc[0][k] = acc[0][k] + items[i * 4 + k];
            }
            i += 1;
        }
        for j in 1..LEVELS {
            for k in 0..4 {
                acc[j][k] = acc[j][k] + acc[j - 1][k];
                acc[j - 1][k] = T::default();
            }
            if i & (level_mask << (j as u32 * level_power)) != 0 {
                break;
            }
        }
    }
    while i < size {
        for k in 0..4 {
            acc[0][k] = acc[0][k] + items[i * 4 + k];
        }
        i += 1;
    }
    for j in 1..LEVELS {
        for k in 0..4 {
            acc[0][k] = acc[0][k] + acc[j][k];
        }
    }
    acc[0]
}

/// torch `row_sum`: 4-way interleaved cascade, then the leftovers, then the 4 partials.
fn row_sum<T: Copy + Default + std::ops::Add<Output = T>>(items: &[T]) -> T {
    let ilp = items.len() / 4 * 4;
    let mut partial = multi_row_sum(&items[..ilp]);
    for &v in &items[ilp..] {
        partial[0] = partial[0] + v;
    }
    partial[0] + partial[1] + partial[2] + partial[3]
}

/// torch's float32 sum of a contiguous tensor on one CPU thread (`cascade_sum`, 8 lanes).
fn torch_sum_f32(x: &[f32]) -> f32 {
    if x.len() < 8 {
        return row_sum(x);
    }
    let vectors: Vec<Lanes> = x.chunks_exact(8).map(|c| Lanes(std::array::from_fn(|i| c[i]))).collect();
    let lanes = row_sum(&vectors);
    let mut acc = 0.0f32;
    for &v in &x[vectors.len() * 8..] {
        acc += v;
    }
    for v in lanes.0 {
        acc += v;
    }
    acc
}

/// The 65,536-entry table of bnb's native `quantize_blockwise` for `map`.
fn blockwise_lut(map: &[f32]) -> Vec<u8> {
    const LUT: usize = 65536;
    let mids: Vec<f32> = map.windows(2).map(|w| 0.5f32 * (w[0] + w[1])).collect();
    let mut lut = vec![0u8; LUT];
    let mut code = 0usize;
    for (i, slot) in lut.iter_mut().enumerate() {
        let val = -1.0f32 + (2.0f32 * i as f32) / (LUT - 1) as f32;
        while code < mids.len() && mids[code] < val {
            code += 1;
        }
        *slot = code as u8;
    }
    lut
}

fn dynamic_lut() -> &'static [u8] {
    static LUT: OnceLock<Vec<u8>> = OnceLock::new();
    LUT.get_or_init(|| blockwise_lut(&dynamic_map_signed()))
}

/// bnb native CPU `quantize_blockwise(values, dynamic map, blocksize)`: (codes, absmax per block).
fn quantize_blockwise_dynamic(values: &[f32], blocksize: usize) -> (Vec<u8>, Vec<f32>) {
    let lut = dynamic_lut();
    let mut codes = vec![0u8; values.len()];
    let mut absmax = Vec::with_capacity(values.len().div_ceil(blocksize));
    for (block, out) in values.chunks(blocksize).zip(codes.chunks_mut(blocksize)) {
        let am = abs_max(block);
        absmax.push(am);
        if am == 0.0 {
            continue; // codes stay 0, as bnb writes them
        }
        let inv = 1.0f32 / am;
        for (c, &v) in out.iter_mut().zip(block) {
            let v = (v * inv).clamp(-1.0, 1.0);
            let idx = ((v + 1.0) * 0.5 * 65535.0 + 0.5) as u16;
            *c = lut[usize::from(idx)];
        }
    }
    (codes, absmax)
}

impl Nf4Matrix {
    /// Quantises a row-major `[rows, cols]` float32 weight as bnb does. Fails on an empty or
    /// mis-sized matrix, an unsupported block size, or a non-finite value.
    pub fn quantize(values: &[f32], rows: usize, cols: usize, params: Nf4Params) -> Result<Self> {
        let n = rows.checked_mul(cols).ok_or_else(|| err(format!("shape [{rows}, {cols}] overflows")))?;
        if n == 0 {
            return Err(err(format!("cannot quantise an empty [{rows}, {cols}] matrix")));
        }
        if values.len() != n {
            return Err(err(format!("{} values given for a [{rows}, {cols}] matrix ({n} expected)", values.len())));
        }
        check_blocksize(params.blocksize)?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(err(format!(
                "weight element {i} (row {}, column {}) is {}; NF4 cannot encode non-finite values",
                i / cols,
                i % cols,
                values[i]
            )));
        }
        let bs = params.blocksize;
        let thresholds = nf4_thresholds();
        let mut packed = vec![0u8; n.div_ceil(2)];
        let mut absmax = Vec::with_capacity(n.div_ceil(bs));
        let mut scaled = vec![0.0f32; bs];
        let mut codes = vec![0u8; bs + 1];
        let full_blocks = n / bs;
        for (b, block) in values.chunks(bs).enumerate() {
            absmax.push(quantize_block(block, b < full_blocks, &thresholds, &mut scaled, &mut codes));
            let start = b * bs;
            let len = block.len();
            if len % 2 == 1 {
                codes[len] = 7; // bnb pads with a scaled 0.0 (only ever at the very end)
            }
            let bytes = &mut packed[start / 2..(start + len).div_ceil(2)];
            for (byte, pair) in bytes.iter_mut().zip(codes[..len.div_ceil(2) * 2].chunks_exact(2)) {
                *byte = (pair[0] << 4) | pair[1];
            }
        }
        let absmax = if params.double_quant { double_quantize(&absmax) } else { Absmax::Plain(absmax) };
        Ok(Nf4Matrix { rows, cols, blocksize: bs, packed, absmax, source_dtype: "float32".into() })
    }

    /// Number of absmax blocks, `ceil(rows * cols / blocksize)`.
    pub fn n_blocks(&self) -> usize {
        (self.rows * self.cols).div_ceil(self.blocksize)
    }

    /// The per-block absmax in float32, decoding double quantisation as bnb does
    /// (`map[q] * absmax2` rounded, then `+ offset` rounded).
    pub fn absmax_f32(&self) -> Vec<f32> {
        match &self.absmax {
            Absmax::Plain(a) => a.clone(),
            Absmax::Double { codes, absmax2, offset, map, blocksize2 } => codes
                .iter()
                .enumerate()
                .map(|(j, &q)| {
                    let scaled = map[usize::from(q)] * absmax2[j / blocksize2];
                    scaled + offset
                })
                .collect(),
        }
    }

    /// The row-major float32 weight, as bnb `dequantize_4bit` computes it
    /// (`NF4_CODEBOOK[code] * absmax[block]`).
    pub fn dequantize(&self) -> Vec<f32> {
        let absmax = self.absmax_f32();
        (0..self.rows * self.cols).map(|i| self.value(i, &absmax)).collect()
    }

    /// Rows `rows` dequantised, concatenated (an embedding look-up); `absmax` is
    /// [`Nf4Matrix::absmax_f32`].
    pub fn dequantize_rows(&self, rows: &[usize], absmax: &[f32]) -> Vec<f32> {
        rows.iter().flat_map(|&r| (r * self.cols..(r + 1) * self.cols).map(|i| self.value(i, absmax))).collect()
    }

    fn value(&self, i: usize, absmax: &[f32]) -> f32 {
        let byte = self.packed[i / 2];
        let code = if i.is_multiple_of(2) { byte >> 4 } else { byte & 0x0F };
        NF4_CODEBOOK[usize::from(code)] * absmax[i / self.blocksize]
    }
}

/// bnb's double quantisation of the absmax values.
fn double_quantize(absmax: &[f32]) -> Absmax {
    let offset = torch_sum_f32(absmax) / absmax.len() as f32;
    let centred: Vec<f32> = absmax.iter().map(|a| a - offset).collect();
    let (codes, absmax2) = quantize_blockwise_dynamic(&centred, NESTED_BLOCKSIZE);
    Absmax::Double { codes, absmax2, offset, map: dynamic_map_signed().to_vec(), blocksize2: NESTED_BLOCKSIZE }
}

pub(super) fn check_blocksize(blocksize: usize) -> Result<()> {
    if blocksize.is_power_of_two() && (32..=4096).contains(&blocksize) {
        Ok(())
    } else {
        Err(err(format!("block size {blocksize} is not a power of two in 32..=4096")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codebook_and_map_are_sorted_and_anchored() {
        assert!(NF4_CODEBOOK.windows(2).all(|w| w[0] < w[1]));
        let map = dynamic_map_signed();
        assert!(map.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!((map[127], map[255]), (0.0, 1.0));
    }

    #[test]
    fn value_on_a_midpoint_takes_the_lower_code() {
        let t = nf4_thresholds();
        let mut codes = [0u8; 4];
        codes_of(&[t[7], f32::from_bits(t[7].to_bits() + 1), -1.0, 1.0], &t, &mut codes);
        assert_eq!(codes, [7, 8, 0, 15]);
    }

    #[test]
    fn torch_sum_matches_known_orders() {
        // Below 8 values torch keeps 4 interleaved partials, adds the leftover to the first,
        // then sums the partials in order: partials [1e8 + 0.5, 1, -1e8, 1].
        let x = [1e8f32, 1.0, -1e8, 1.0, 0.5];
        let expect = ((1e8f32 + 0.5) + 1.0 + -1e8) + 1.0;
        assert_eq!(torch_sum_f32(&x), expect);
        let ones = vec![1.0f32; 100_001];
        assert_eq!(torch_sum_f32(&ones), 100_001.0);
    }

    #[test]
    fn odd_count_pads_with_code_seven_and_tail_block_has_its_own_absmax() {
        let values: Vec<f32> = (0..99).map(|i| (i as f32 - 40.0) / 7.0).collect();
        let m = Nf4Matrix::quantize(&values, 9, 11, Nf4Params { blocksize: 64, double_quant: false }).unwrap();
        assert_eq!(m.packed.len(), 50);
        assert_eq!(m.packed[49] & 0x0F, 7);
        let Absmax::Plain(a) = &m.absmax else { panic!("plain expected") };
        assert_eq!(a.len(), 2);
        assert_eq!(a[1], abs_max(&values[64..]));
        let d = m.dequantize();
        // Half the widest code-book gap (-1.0 .. -0.6962) times the block's absmax.
        for (i, (x, y)) in values.iter().zip(&d).enumerate() {
            assert!((x - y).abs() <= 0.153 * a[i / 64], "{x} vs {y}");
        }
    }

    #[test]
    fn zero_block_decodes_to_zero() {
        let m = Nf4Matrix::quantize(&[0.0; 128], 2, 64, Nf4Params::default()).unwrap();
        assert!(m.dequantize().iter().all(|&v| v == 0.0));
        assert!(m.packed.iter().all(|&b| b == 0x77));
    }
}
