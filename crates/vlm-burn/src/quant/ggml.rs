//! llama.cpp's quantised block formats (Q4_0, Q4_1, Q8_0), decoded and multiplied as stored.
//!
//! A row of a `[rows, cols]` weight is `cols / 32` blocks of 32 consecutive weights; each block
//! holds an f16 scale `d` (Q4_1 also an f16 minimum `m`) and the codes. A block's weights are
//! `d·(q − 8)` (Q4_0, 4-bit `q`), `d·q + m` (Q4_1) and `d·q` (Q8_0, signed 8-bit `q`); 4-bit
//! codes come two to a byte, weight `j` in the low nibble of byte `j` and weight `j + 16` in its
//! high nibble. docs/formats.md has the byte layout.
//!
//! Decoding gives exactly the f32 weights a dense load of the file would hold, so
//! [`ggml_matmul`] computes the same product as an f32 GEMM of the decoded matrix (up to the
//! order of the sums) while reading 4–7× fewer bytes. Every block's weights are `d·q + c` for a
//! per-block constant `c` (`−8d`, `m` or 0), so a row's dot product with `x` is
//! `Σ_blocks d·(q·x) + c·Σx`: the GEMV sums `x` over each block once per call and never forms the
//! weights. From [`PANEL_MIN_M`] rows of `x` on (prefill), and for the input gradient, panels of
//! rows are decoded to f32 and handed to the `gemm` crate (see [`super::kernel`]).

use super::kernel::{PANEL_MIN_M, drive_rows, panel_matmul, panel_matmul_grad_input};
use crate::error::{Result, VlmError};

/// Weights per block in every format here.
pub const BLOCK: usize = 32;

/// A quantised block format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockFormat {
    /// 18-byte blocks: f16 `d`, 16 bytes of 4-bit codes; weight = `d·(q − 8)`.
    Q4_0,
    /// 20-byte blocks: f16 `d`, f16 `m`, 16 bytes of 4-bit codes; weight = `d·q + m`.
    Q4_1,
    /// 34-byte blocks: f16 `d`, 32 signed bytes; weight = `d·q`.
    Q8_0,
}

impl BlockFormat {
    /// Bytes per block of [`BLOCK`] weights.
    pub const fn block_bytes(self) -> usize {
        match self {
            BlockFormat::Q4_0 => 18,
            BlockFormat::Q4_1 => 20,
            BlockFormat::Q8_0 => 34,
        }
    }

    /// Bytes of a `rows × cols` matrix (`cols` a multiple of 32); `None` when that overflows.
    pub fn matrix_bytes(self, rows: usize, cols: usize) -> Option<usize> {
        (rows.checked_mul(cols)? / BLOCK).checked_mul(self.block_bytes())
    }

    /// A small number that names the format across the burn op boundary.
    pub(crate) const fn code(self) -> usize {
        match self {
            BlockFormat::Q4_0 => 0,
            BlockFormat::Q4_1 => 1,
            BlockFormat::Q8_0 => 2,
        }
    }

    /// The format [`Self::code`] names.
    pub(crate) fn from_code(code: usize) -> Option<Self> {
        [BlockFormat::Q4_0, BlockFormat::Q4_1, BlockFormat::Q8_0].into_iter().find(|f| f.code() == code)
    }

    /// `(d, c)` of a block: its weights are `d·q + c`.
    #[inline(always)]
    fn scales(self, block: &[u8]) -> (f32, f32) {
        self.scales_by(block, f16_at)
    }

    /// [`Self::scales`], reading the f16 at each byte offset with `f16`.
    #[inline(always)]
    fn scales_by(self, block: &[u8], f16: impl Fn(&[u8], usize) -> f32) -> (f32, f32) {
        let d = f16(block, 0);
        match self {
            BlockFormat::Q4_0 => (d, -8.0 * d),
            BlockFormat::Q4_1 => (d, f16(block, 2)),
            BlockFormat::Q8_0 => (d, 0.0),
        }
    }

    /// The block's codes `q`, in weight order.
    #[inline(always)]
    fn codes(self, block: &[u8], q: &mut [f32; BLOCK]) {
        match self {
            BlockFormat::Q4_0 => nibbles(&block[2..18], q),
            BlockFormat::Q4_1 => nibbles(&block[4..20], q),
            BlockFormat::Q8_0 => {
                for (q, &b) in q.iter_mut().zip(&block[2..34]) {
                    *q = f32::from(b as i8);
                }
            }
        }
    }

    /// Decodes one block into its 32 weights.
    #[inline(always)]
    fn decode_block(self, block: &[u8], out: &mut [f32]) {
        let (d, c) = self.scales(block);
        let mut q = [0.0f32; BLOCK];
        self.codes(block, &mut q);
        for (o, q) in out.iter_mut().zip(q) {
            *o = d * q + c;
        }
    }

    /// Decodes whole blocks to f32.
    pub fn dequantize(self, bytes: &[u8]) -> Vec<f32> {
        let mut out = vec![0.0f32; bytes.len() / self.block_bytes() * BLOCK];
        for (block, dst) in bytes.chunks_exact(self.block_bytes()).zip(out.chunks_exact_mut(BLOCK)) {
            self.decode_block(block, dst);
        }
        out
    }
}

#[inline(always)]
fn f16_at(b: &[u8], i: usize) -> f32 {
    half::f16::from_le_bytes([b[i], b[i + 1]]).to_f32()
}

#[inline(always)]
fn nibbles(bytes: &[u8], q: &mut [f32; BLOCK]) {
    let (lo, hi) = q.split_at_mut(BLOCK / 2);
    for ((l, h), &b) in lo.iter_mut().zip(hi).zip(bytes) {
        *l = f32::from(b & 0x0F);
        *h = f32::from(b >> 4);
    }
}

/// A `[rows, cols]` weight in a block format, rows in order, each `cols / 32` whole blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct GgmlMatrix {
    /// The block format.
    pub format: BlockFormat,
    /// Output features.
    pub rows: usize,
    /// Input features (a multiple of 32).
    pub cols: usize,
    /// `rows · cols / 32` blocks.
    pub bytes: Vec<u8>,
}

impl GgmlMatrix {
    /// A matrix whose sizes are checked.
    pub fn new(format: BlockFormat, rows: usize, cols: usize, bytes: Vec<u8>) -> Result<Self> {
        GgmlView::new(format, &bytes, rows, cols)?;
        Ok(GgmlMatrix { format, rows, cols, bytes })
    }

    /// A borrowed view.
    pub fn view(&self) -> GgmlView<'_> {
        GgmlView { format: self.format, bytes: &self.bytes, rows: self.rows, cols: self.cols }
    }

    /// The whole matrix as f32, row-major.
    pub fn dequantize(&self) -> Vec<f32> {
        self.format.dequantize(&self.bytes)
    }

    /// Rows `ids`, decoded, one after another (an embedding look-up).
    pub fn dequantize_rows(&self, ids: &[usize]) -> Vec<f32> {
        let view = self.view();
        let mut out = vec![0.0f32; ids.len() * self.cols];
        for (&r, dst) in ids.iter().zip(out.chunks_exact_mut(self.cols)) {
            view.decode_rows(r, r + 1, dst);
        }
        out
    }

    /// The matrices stacked along the rows, when they share format and width.
    pub fn stack_rows(parts: &[&GgmlMatrix]) -> Option<GgmlMatrix> {
        let first = parts.first()?;
        if parts.iter().any(|p| p.format != first.format || p.cols != first.cols) {
            return None;
        }
        let bytes = parts.iter().flat_map(|p| p.bytes.iter().copied()).collect();
        Some(GgmlMatrix { rows: parts.iter().map(|p| p.rows).sum(), bytes, ..**first })
    }
}

/// A borrowed [`GgmlMatrix`].
#[derive(Debug, Clone, Copy)]
pub struct GgmlView<'a> {
    /// The block format.
    pub format: BlockFormat,
    /// `rows · cols / 32` blocks.
    pub bytes: &'a [u8],
    /// Output features.
    pub rows: usize,
    /// Input features (a multiple of 32).
    pub cols: usize,
}

impl<'a> GgmlView<'a> {
    /// A view whose sizes are checked (the kernels panic on inconsistent views).
    pub fn new(format: BlockFormat, bytes: &'a [u8], rows: usize, cols: usize) -> Result<Self> {
        let view = GgmlView { format, bytes, rows, cols };
        view.check().map_err(VlmError::Quant)?;
        Ok(view)
    }

    fn check(&self) -> std::result::Result<(), String> {
        if !self.cols.is_multiple_of(BLOCK) {
            return Err(format!("{} columns is not a whole number of {BLOCK}-weight blocks", self.cols));
        }
        let need = self.format.matrix_bytes(self.rows, self.cols).ok_or("shape overflows")?;
        if self.bytes.len() < need {
            return Err(format!(
                "{} bytes for a {}×{} {:?} matrix ({need} needed)",
                self.bytes.len(),
                self.rows,
                self.cols,
                self.format
            ));
        }
        Ok(())
    }

    fn row_bytes(&self) -> usize {
        self.cols / BLOCK * self.format.block_bytes()
    }

    /// Decodes rows `r0..r1` into `out` (`(r1 − r0) × cols`).
    fn decode_rows(&self, r0: usize, r1: usize, out: &mut [f32]) {
        let rb = self.row_bytes();
        let bytes = &self.bytes[r0 * rb..r1 * rb];
        for (block, dst) in bytes.chunks_exact(self.format.block_bytes()).zip(out.chunks_exact_mut(BLOCK)) {
            self.format.decode_block(block, dst);
        }
    }
}

fn check_args(w: &GgmlView, a: &[f32], a_cols: usize, m: usize, out: &[f32], out_cols: usize) {
    if let Err(e) = w.check() {
        panic!("inconsistent GgmlView: {e}");
    }
    assert_eq!(a.len(), m * a_cols, "input must be [m, {a_cols}] with m = {m}");
    assert_eq!(out.len(), m * out_cols, "output must be [m, {out_cols}] with m = {m}");
}

/// The sum of each 32-wide block of each row of `x` (`[m, cols]` → `[m, cols / 32]`).
fn block_sums(x: &[f32]) -> Vec<f32> {
    x.chunks_exact(BLOCK).map(|b| b.iter().sum()).collect()
}

/// `out[m×rows] = x[m×cols] · Wᵀ` for `W` in a block format: the GEMV below [`PANEL_MIN_M`] rows
/// of `x` (rayon over output rows, AVX-512 or AVX2 code where the CPU has it), f32 panels and
/// `gemm` from there on.
///
/// # Panics
/// If the view is inconsistent or `x`/`out` are not `[m, cols]`/`[m, rows]`.
pub fn ggml_matmul(w: GgmlView, x: &[f32], m: usize, out: &mut [f32]) {
    check_args(&w, x, w.cols, m, out, w.rows);
    if m == 0 || w.rows == 0 {
        return;
    }
    if w.cols == 0 {
        out.fill(0.0);
        return;
    }
    if m >= PANEL_MIN_M {
        panel_matmul(w.rows, w.cols, |r0, r1, panel| w.decode_rows(r0, r1, panel), x, m, out);
        return;
    }
    let sums = block_sums(x);
    drive_rows(w.rows, m, out, |r0, r1, tile| gemv_rows(&w, x, &sums, m, r0, r1, tile));
}

/// `out[m×cols] = g[m×rows] · W`, the input gradient of the frozen layer `x · Wᵀ`, by f32 panels.
///
/// # Panics
/// If the view is inconsistent or `g`/`out` are not `[m, rows]`/`[m, cols]`.
pub fn ggml_matmul_grad_input(w: GgmlView, g: &[f32], m: usize, out: &mut [f32]) {
    check_args(&w, g, w.rows, m, out, w.cols);
    if w.rows == 0 {
        out.fill(0.0);
        return;
    }
    if m > 0 && w.cols > 0 {
        panel_matmul_grad_input(w.rows, w.cols, |r0, r1, panel| w.decode_rows(r0, r1, panel), g, m, out);
    }
}

/// Rows `r0..r1` of the product into `tile` (`[(r1 − r0), m]`), with AVX-512 or AVX2 where the
/// CPU has it.
fn gemv_rows(w: &GgmlView, x: &[f32], sums: &[f32], m: usize, r0: usize, r1: usize, tile: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if avx512::available() {
        avx512::gemv_rows(w, x, sums, m, r0, r1, tile);
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if avx2::available() {
        avx2::gemv_rows(w, x, sums, m, r0, r1, tile);
        return;
    }
    gemv_rows_portable(w, x, sums, m, r0, r1, tile);
}

/// Each weight row's blocks are read once; per block, `d·(q·x) + c·Σx` for every row of `x`.
fn gemv_rows_portable(w: &GgmlView, x: &[f32], sums: &[f32], m: usize, r0: usize, r1: usize, tile: &mut [f32]) {
    let (format, bb, blocks) = (w.format, w.format.block_bytes(), w.cols / BLOCK);
    let mut q = [0.0f32; BLOCK];
    for r in r0..r1 {
        let row = &w.bytes[r * blocks * bb..(r + 1) * blocks * bb];
        let acc = &mut tile[(r - r0) * m..(r - r0 + 1) * m];
        acc.fill(0.0);
        for (b, block) in row.chunks_exact(bb).enumerate() {
            let (d, c) = format.scales(block);
            format.codes(block, &mut q);
            for (j, acc) in acc.iter_mut().enumerate() {
                let xb: &[f32; BLOCK] = x[j * w.cols + b * BLOCK..][..BLOCK].try_into().expect("a block");
                *acc += d * dot32(&q, xb) + c * sums[j * blocks + b];
            }
        }
    }
}

/// A 32-element dot product in 8 lanes.
#[inline(always)]
fn dot32(a: &[f32; BLOCK], b: &[f32; BLOCK]) -> f32 {
    let mut lanes = [0.0f32; 8];
    for k in 0..BLOCK / 8 {
        for l in 0..8 {
            lanes[l] += a[k * 8 + l] * b[k * 8 + l];
        }
    }
    lanes.iter().sum()
}

/// The row loops of a SIMD GEMV, for one vector width: `$v` vectors made by `$zero`/`$set1`,
/// multiplied by `$fmadd` and summed by `$reduce`, all in `#[target_feature(enable = $features)]`
/// code. The module that invokes it supplies `available()` and the block helpers `codes`,
/// `load_block` and `block_dot`. One weight row at a time with an accumulator per row of
/// `x`, or, with one row of `x`, two weight rows streamed side by side (the `x` loads are shared
/// and the two accumulator chains overlap).
#[cfg(target_arch = "x86_64")]
macro_rules! gemv_loops {
    ($features:literal, $v:ty, $zero:ident, $set1:ident, $fmadd:ident, $reduce:ident) => {
        /// Most rows of `x` the GEMV is called with (below the panel threshold).
        const MAX_M: usize = super::PANEL_MIN_M;

        /// Rows `r0..r1` of the product into `tile` (`[(r1 − r0), m]`).
        pub(super) fn gemv_rows(
            w: &GgmlView,
            x: &[f32],
            sums: &[f32],
            m: usize,
            r0: usize,
            r1: usize,
            tile: &mut [f32],
        ) {
            assert!(m <= MAX_M && x.len() >= m * w.cols && tile.len() >= (r1 - r0) * m && r1 <= w.rows);
            assert!(available(), concat!("this GEMV needs ", $features));
            // SAFETY: the CPU has the features `rows` is compiled for (checked above).
            unsafe {
                match w.format {
                    BlockFormat::Q4_0 => rows::<0>(w, x, sums, m, r0, r1, tile),
                    BlockFormat::Q4_1 => rows::<1>(w, x, sums, m, r0, r1, tile),
                    BlockFormat::Q8_0 => rows::<2>(w, x, sums, m, r0, r1, tile),
                }
            }
        }

        /// `F` is [`BlockFormat::code`], so that each format gets its own copy of the loops.
        #[target_feature(enable = $features)]
        fn rows<const F: usize>(
            w: &GgmlView,
            x: &[f32],
            sums: &[f32],
            m: usize,
            r0: usize,
            r1: usize,
            tile: &mut [f32],
        ) {
            let format = BlockFormat::from_code(F).expect("a format code");
            let (bb, blocks) = (format.block_bytes(), w.cols / BLOCK);
            let row_bytes = blocks * bb;
            if m == 1 {
                let rows = &w.bytes[r0 * row_bytes..r1 * row_bytes];
                let mut pairs = rows.chunks_exact(2 * row_bytes);
                let mut outs = tile[..r1 - r0].chunks_exact_mut(2);
                for (pair, out) in (&mut pairs).zip(&mut outs) {
                    let (a, b) = pair.split_at(row_bytes);
                    (out[0], out[1]) = two_rows_dot(format, a, b, &x[..w.cols], &sums[..blocks]);
                }
                if let [last] = outs.into_remainder() {
                    let row = pairs.remainder();
                    *last = two_rows_dot(format, row, row, &x[..w.cols], &sums[..blocks]).0;
                }
                return;
            }
            for r in r0..r1 {
                let row = &w.bytes[r * row_bytes..(r + 1) * row_bytes];
                let out = &mut tile[(r - r0) * m..(r - r0 + 1) * m];
                let mut acc: [$v; MAX_M] = [$zero(); MAX_M];
                let mut offsets = [0.0f32; MAX_M];
                for (b, block) in row.chunks_exact(bb).enumerate() {
                    let (d, c) = format.scales_by(block, |b, i| f16(b, i));
                    let q = codes(format, block);
                    let dv = $set1(d);
                    for j in 0..m {
                        let xv = load_block(&x[j * w.cols + b * BLOCK..][..BLOCK]);
                        acc[j] = $fmadd(dv, block_dot(&q, &xv), acc[j]);
                        offsets[j] += c * sums[j * blocks + b];
                    }
                }
                for j in 0..m {
                    out[j] = $reduce(acc[j]) + offsets[j];
                }
            }
        }

        /// The f16 at byte `i` of `b`, as f32 (F16C).
        #[inline]
        #[target_feature(enable = $features)]
        fn f16(b: &[u8], i: usize) -> f32 {
            let bits = u16::from_le_bytes([b[i], b[i + 1]]);
            _mm_cvtss_f32(_mm_cvtph_ps(_mm_cvtsi32_si128(i32::from(bits))))
        }

        /// Two weight rows dotted with one row of `x`.
        #[inline]
        #[target_feature(enable = $features)]
        fn two_rows_dot(format: BlockFormat, a: &[u8], b: &[u8], x: &[f32], sums: &[f32]) -> (f32, f32) {
            let bb = format.block_bytes();
            let (mut acc_a, mut acc_b) = ($zero(), $zero());
            let (mut offset_a, mut offset_b) = (0.0f32, 0.0f32);
            for (((block_a, block_b), xb), &sum) in
                a.chunks_exact(bb).zip(b.chunks_exact(bb)).zip(x.chunks_exact(BLOCK)).zip(sums)
            {
                let xv = load_block(xb);
                let (da, ca) = format.scales_by(block_a, |b, i| f16(b, i));
                let (db, cb) = format.scales_by(block_b, |b, i| f16(b, i));
                acc_a = $fmadd($set1(da), block_dot(&codes(format, block_a), &xv), acc_a);
                acc_b = $fmadd($set1(db), block_dot(&codes(format, block_b), &xv), acc_b);
                offset_a += ca * sum;
                offset_b += cb * sum;
            }
            ($reduce(acc_a) + offset_a, $reduce(acc_b) + offset_b)
        }
    };
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2 {
    //! The AVX2 GEMV: a block's codes become four 8-lane f32 vectors (bytes widened with
    //! `vpmovzxbd`/`vpmovsxbd`) and are multiplied into 8-lane accumulators kept in registers:
    //! two weight rows at a time against one row of `x`, or one accumulator per row of `x` when
    //! there are several. The f16 scales are converted with F16C. Every entry point checks the
    //! CPU first.

    use std::arch::x86_64::*;

    use super::{BLOCK, BlockFormat, GgmlView};

    pub(super) fn available() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") && is_x86_feature_detected!("f16c")
    }

    gemv_loops!("avx2,fma,f16c", __m256, _mm256_setzero_ps, _mm256_set1_ps, _mm256_fmadd_ps, hsum);

    /// The 8 lane sums of `q · x` over one block.
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    fn block_dot(q: &[__m256; 4], x: &[__m256; 4]) -> __m256 {
        let lo = _mm256_fmadd_ps(q[1], x[1], _mm256_mul_ps(q[0], x[0]));
        let hi = _mm256_fmadd_ps(q[3], x[3], _mm256_mul_ps(q[2], x[2]));
        _mm256_add_ps(lo, hi)
    }

    /// A block of 32 floats as four vectors.
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    fn load_block(x: &[f32]) -> [__m256; 4] {
        let x: &[f32; BLOCK] = x.try_into().expect("a block of x");
        let xp = x.as_ptr();
        // SAFETY: `x` holds 32 floats; each load reads 8 of them.
        unsafe {
            [_mm256_loadu_ps(xp), _mm256_loadu_ps(xp.add(8)), _mm256_loadu_ps(xp.add(16)), _mm256_loadu_ps(xp.add(24))]
        }
    }

    /// A block's 32 codes as f32, in weight order.
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    fn codes(format: BlockFormat, block: &[u8]) -> [__m256; 4] {
        match format {
            BlockFormat::Q4_0 | BlockFormat::Q4_1 => {
                let start = if format == BlockFormat::Q4_1 { 4 } else { 2 };
                let bytes: &[u8; 16] = block[start..start + 16].try_into().expect("16 code bytes");
                // SAFETY: `bytes` is 16 bytes, one unaligned 128-bit load.
                let v = unsafe { _mm_loadu_si128(bytes.as_ptr().cast()) };
                let mask = _mm_set1_epi8(0x0F);
                let lo = _mm_and_si128(v, mask);
                let hi = _mm_and_si128(_mm_srli_epi16(v, 4), mask);
                [
                    _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(lo)),
                    _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_srli_si128(lo, 8))),
                    _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(hi)),
                    _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_srli_si128(hi, 8))),
                ]
            }
            BlockFormat::Q8_0 => {
                let bytes: &[u8; 32] = block[2..34].try_into().expect("32 code bytes");
                let p = bytes.as_ptr();
                // SAFETY: each load reads 8 of the 32 bytes.
                let (a, b, c, d) = unsafe {
                    (
                        _mm_loadl_epi64(p.cast()),
                        _mm_loadl_epi64(p.add(8).cast()),
                        _mm_loadl_epi64(p.add(16).cast()),
                        _mm_loadl_epi64(p.add(24).cast()),
                    )
                };
                [
                    _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(a)),
                    _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(b)),
                    _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(c)),
                    _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(d)),
                ]
            }
        }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    fn hsum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps(s, s, 1)))
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx512 {
    //! The AVX-512 GEMV, the AVX2 one 16 lanes wide: a 4-bit block's 16 code bytes are widened
    //! to 16 lanes once (`vpmovzxbd`), their low nibbles being weights 0–15 and their high ones
    //! weights 16–31; signed 8-bit codes are widened 16 at a time (`vpmovsxbd`). Every entry
    //! point checks the CPU first.

    use std::arch::x86_64::*;

    use super::{BLOCK, BlockFormat, GgmlView};

    pub(super) fn available() -> bool {
        is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma")
            && is_x86_feature_detected!("f16c")
    }

    gemv_loops!(
        "avx512f,avx2,fma,f16c",
        __m512,
        _mm512_setzero_ps,
        _mm512_set1_ps,
        _mm512_fmadd_ps,
        _mm512_reduce_add_ps
    );

    /// The 16 lane sums of `q · x` over one block.
    #[inline]
    #[target_feature(enable = "avx512f,avx2,fma,f16c")]
    fn block_dot(q: &[__m512; 2], x: &[__m512; 2]) -> __m512 {
        _mm512_fmadd_ps(q[1], x[1], _mm512_mul_ps(q[0], x[0]))
    }

    /// A block of 32 floats as two vectors.
    #[inline]
    #[target_feature(enable = "avx512f,avx2,fma,f16c")]
    fn load_block(x: &[f32]) -> [__m512; 2] {
        let x: &[f32; BLOCK] = x.try_into().expect("a block of x");
        let xp = x.as_ptr();
        // SAFETY: `x` holds 32 floats; each load reads 16 of them.
        unsafe { [_mm512_loadu_ps(xp), _mm512_loadu_ps(xp.add(16))] }
    }

    /// A block's 32 codes as f32, in weight order: weights 0–15, then 16–31.
    #[inline]
    #[target_feature(enable = "avx512f,avx2,fma,f16c")]
    fn codes(format: BlockFormat, block: &[u8]) -> [__m512; 2] {
        match format {
            BlockFormat::Q4_0 | BlockFormat::Q4_1 => {
                let start = if format == BlockFormat::Q4_1 { 4 } else { 2 };
                let bytes: &[u8; 16] = block[start..start + 16].try_into().expect("16 code bytes");
                // SAFETY: one unaligned 128-bit load of the 16 bytes.
                let wide = _mm512_cvtepu8_epi32(unsafe { _mm_loadu_si128(bytes.as_ptr().cast()) });
                let low = _mm512_and_si512(wide, _mm512_set1_epi32(0x0F));
                [_mm512_cvtepi32_ps(low), _mm512_cvtepi32_ps(_mm512_srli_epi32::<4>(wide))]
            }
            BlockFormat::Q8_0 => {
                let bytes: &[u8; 32] = block[2..34].try_into().expect("32 code bytes");
                let p = bytes.as_ptr();
                // SAFETY: each load reads 16 of the 32 bytes.
                let (a, b) = unsafe { (_mm_loadu_si128(p.cast()), _mm_loadu_si128(p.add(16).cast())) };
                [_mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(a)), _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(b))]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A matrix of random blocks (every code and scale sign).
    fn matrix(format: BlockFormat, rows: usize, cols: usize, seed: u64) -> GgmlMatrix {
        let mut state = seed;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let n = rows * cols / BLOCK;
        let mut bytes = Vec::with_capacity(n * format.block_bytes());
        for _ in 0..n {
            let d = half::f16::from_f32((next() % 1000) as f32 / 20000.0 - 0.02);
            bytes.extend(d.to_le_bytes());
            let mut header = 2;
            if format == BlockFormat::Q4_1 {
                bytes.extend(half::f16::from_f32(-((next() % 100) as f32) / 1000.0).to_le_bytes());
                header = 4;
            }
            bytes.extend((header..format.block_bytes()).map(|_| next() as u8));
        }
        GgmlMatrix::new(format, rows, cols, bytes).unwrap()
    }

    fn dense_product(w: &GgmlMatrix, x: &[f32], m: usize) -> Vec<f32> {
        let dense = w.dequantize();
        let mut out = vec![0.0f32; m * w.rows];
        for j in 0..m {
            for r in 0..w.rows {
                let row = &dense[r * w.cols..(r + 1) * w.cols];
                out[j * w.rows + r] =
                    row.iter().zip(&x[j * w.cols..]).map(|(a, b)| f64::from(a * b)).sum::<f64>() as f32;
            }
        }
        out
    }

    fn assert_close(got: &[f32], want: &[f32]) {
        assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() <= 1e-4 * (1.0 + w.abs()), "element {i}: {g} vs {w}");
        }
    }

    #[test]
    fn q4_0_blocks_decode_as_llama_cpp_defines_them() {
        // Q4_1 and Q8_0 are checked through the GGUF reader (`loading::gguf`). Q4_0: d = 2,
        // weight = 2·(q − 8); byte 0x8F holds q = 15 (weight j) and q = 8 (weight j + 16).
        let mut block = half::f16::from_f32(2.0).to_le_bytes().to_vec();
        block.extend([0x8F; 16]);
        let w = BlockFormat::Q4_0.dequantize(&block);
        assert_eq!((w[0], w[15], w[16], w[31]), (14.0, 14.0, 0.0, 0.0));
    }

    #[test]
    fn the_portable_gemv_agrees_with_the_fast_one() {
        for format in [BlockFormat::Q4_0, BlockFormat::Q4_1, BlockFormat::Q8_0] {
            // An odd number of rows: the single-row GEMV pairs rows and has one left over.
            let w = matrix(format, 9, 64, 5);
            for m in [1, 2] {
                let x: Vec<f32> = (0..m * w.cols).map(|i| (i % 7) as f32 - 3.0).collect();
                let sums = block_sums(&x);
                let (mut fast, mut portable) = (vec![0.0f32; w.rows * m], vec![0.0f32; w.rows * m]);
                gemv_rows_portable(&w.view(), &x, &sums, m, 0, w.rows, &mut portable);
                #[cfg(target_arch = "x86_64")]
                if avx2::available() {
                    avx2::gemv_rows(&w.view(), &x, &sums, m, 0, w.rows, &mut fast);
                    assert_close(&fast, &portable);
                }
                #[cfg(target_arch = "x86_64")]
                if avx512::available() {
                    avx512::gemv_rows(&w.view(), &x, &sums, m, 0, w.rows, &mut fast);
                    assert_close(&fast, &portable);
                }
            }
        }
    }

    #[test]
    fn products_equal_the_dense_product_of_the_decoded_weights() {
        for format in [BlockFormat::Q4_0, BlockFormat::Q4_1, BlockFormat::Q8_0] {
            let w = matrix(format, 70, 96, format.code() as u64 + 1);
            for m in [1, 3, PANEL_MIN_M, 21] {
                let x: Vec<f32> = (0..m * w.cols).map(|i| ((i * 37 % 101) as f32 - 50.0) / 25.0).collect();
                let mut out = vec![f32::NAN; m * w.rows];
                ggml_matmul(w.view(), &x, m, &mut out);
                assert_close(&out, &dense_product(&w, &x, m));
            }
        }
    }

    #[test]
    fn the_input_gradient_is_g_times_the_decoded_weights() {
        let w = matrix(BlockFormat::Q4_1, 40, 64, 9);
        let dense = w.dequantize();
        for m in [1, 5, 17] {
            let g: Vec<f32> = (0..m * w.rows).map(|i| ((i * 13 % 29) as f32 - 14.0) / 7.0).collect();
            let mut out = vec![f32::NAN; m * w.cols];
            ggml_matmul_grad_input(w.view(), &g, m, &mut out);
            let mut want = vec![0.0f32; m * w.cols];
            for j in 0..m {
                for r in 0..w.rows {
                    for c in 0..w.cols {
                        want[j * w.cols + c] += g[j * w.rows + r] * dense[r * w.cols + c];
                    }
                }
            }
            assert_close(&out, &want);
        }
    }

    #[test]
    fn stacking_and_lookup_keep_rows_and_bad_views_are_refused() {
        let (a, b) = (matrix(BlockFormat::Q8_0, 3, 64, 1), matrix(BlockFormat::Q8_0, 2, 64, 2));
        let stacked = GgmlMatrix::stack_rows(&[&a, &b]).unwrap();
        assert_eq!(stacked.rows, 5);
        assert_eq!(stacked.dequantize_rows(&[4, 0]), [b.dequantize_rows(&[1]), a.dequantize_rows(&[0])].concat());
        assert!(GgmlMatrix::stack_rows(&[&a, &matrix(BlockFormat::Q4_1, 1, 64, 3)]).is_none());
        assert!(GgmlView::new(BlockFormat::Q4_1, &[0; 39], 2, 32).is_err());
        assert!(GgmlView::new(BlockFormat::Q4_1, &[0; 40], 1, 40).is_err());
        assert!(GgmlView::new(BlockFormat::Q4_1, &[0; 40], 2, 32).is_ok());
    }

    #[test]
    fn a_matrix_without_columns_multiplies_to_zeros() {
        // Found by the gguf_header fuzz target: a GGUF tensor of shape [0, 3] in Q4_1.
        let w = GgmlMatrix::new(BlockFormat::Q4_1, 3, 0, Vec::new()).unwrap();
        for m in [1, 2, PANEL_MIN_M] {
            let mut out = vec![f32::NAN; 3 * m];
            ggml_matmul(w.view(), &[], m, &mut out);
            assert_eq!(out, vec![0.0; 3 * m]);
        }
    }
}
