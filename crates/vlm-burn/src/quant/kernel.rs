//! CPU matmul kernels on packed NF4 weights (bnb layout, see [`super::nf4`]), on borrowed data.
//!
//! * [`nf4_matmul`]: `out[m×rows] = x[m×cols] · Wᵀ`. For `m < 8` (decode) a GEMV walks each weight
//!   row once, decoding 8 codes at a time and feeding up to 4 rows of `x`; block scales are applied
//!   once per block. For `8 ≤ m <` [`PANEL_MIN_M`] a GEMM dequantises 4 weight rows at a time into a
//!   small buffer and reuses it for every row of `x` (4 weight rows × 2 rows of `x` per register
//!   tile). From [`PANEL_MIN_M`] rows on (prefill, training) each task dequantises a panel of
//!   [`PANEL_ROWS`] weight rows into f32 and hands it to the `gemm` crate's f32 kernel (the one
//!   burn's flex backend runs), so the product runs at f32 GEMM speed plus one decode of `W`.
//! * [`nf4_matmul_grad_input`]: `out[m×cols] = g[m×rows] · W`, the input gradient of a frozen layer,
//!   by the same panels from [`PANEL_MIN_M`] rows on (accumulated panel by panel).
//!
//! Both split the work over rayon's pool. The AVX2+FMA path (chosen at run time with
//! `is_x86_feature_detected!`) takes the fast route when every row holds whole blocks
//! (`cols % blocksize == 0`, `blocksize % 32 == 0`): the GEMV decodes 32 codes at a time with
//! `vpshufb` look-ups into the 4 byte planes of the code book (x permuted once per call to the
//! decoder's element order), the GEMM dequantises with two `permutevar8x32` look-ups and a blend
//! per 8 codes. Where the CPU has AVX-512F the GEMV instead looks 16 codes up at once in the
//! whole code book, held in one register (see the `avx512` module). Other shapes (blocks
//! straddling rows, rows starting on a low nibble) decode rows element by element. [`nf4_matmul_portable`] is the plain-Rust reference of the same
//! contract, used on other CPUs and by the tests.

use rayon::prelude::*;

use super::nf4::NF4_CODEBOOK;
use crate::error::{Result, VlmError};

/// A borrowed NF4 matrix: packed codes plus the decoded (float32) absmax of every block.
#[derive(Clone, Copy, Debug)]
pub struct Nf4View<'a> {
    /// `(rows * cols + 1) / 2` bytes, element `2k` in the high nibble of byte `k`.
    pub packed: &'a [u8],
    /// One absmax per block of `blocksize` consecutive elements of the flattened matrix.
    pub absmax: &'a [f32],
    /// Output features.
    pub rows: usize,
    /// Input features.
    pub cols: usize,
    /// Elements per absmax block.
    pub blocksize: usize,
}

impl<'a> Nf4View<'a> {
    /// A view whose sizes are checked (the kernels panic on inconsistent views).
    pub fn new(packed: &'a [u8], absmax: &'a [f32], rows: usize, cols: usize, blocksize: usize) -> Result<Self> {
        let view = Nf4View { packed, absmax, rows, cols, blocksize };
        view.check().map_err(VlmError::Quant)?;
        Ok(view)
    }

    fn check(&self) -> std::result::Result<(), String> {
        let n = self.rows.checked_mul(self.cols).ok_or("shape overflows")?;
        if self.blocksize == 0 {
            return Err("block size 0".into());
        }
        if self.packed.len() < n.div_ceil(2) {
            return Err(format!("{} packed bytes for {n} weights", self.packed.len()));
        }
        if self.absmax.len() < n.div_ceil(self.blocksize) {
            return Err(format!("{} absmax values for {} blocks", self.absmax.len(), n.div_ceil(self.blocksize)));
        }
        Ok(())
    }

    /// Whether every row holds whole blocks of a multiple of 32 codes (the fast AVX2 layout).
    fn rows_are_blocks(&self) -> bool {
        self.blocksize.is_multiple_of(32) && self.cols.is_multiple_of(self.blocksize)
    }
}

fn check_args(w: &Nf4View, a: &[f32], a_cols: usize, m: usize, out: &[f32], out_cols: usize) {
    if let Err(e) = w.check() {
        panic!("inconsistent Nf4View: {e}");
    }
    assert_eq!(a.len(), m * a_cols, "input must be [m, {a_cols}] with m = {m}");
    assert_eq!(out.len(), m * out_cols, "output must be [m, {out_cols}] with m = {m}");
}

/// Which implementation [`nf4_matmul`] runs on this CPU: `"avx512f"` (the GEMV; AVX2 for the
/// rest), `"avx2+fma"` or `"portable"`.
pub fn kernel_name() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() && avx512::available() {
        return "avx512f";
    }
    if has_avx2() { "avx2+fma" } else { "portable" }
}

#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
}

#[cfg(not(target_arch = "x86_64"))]
fn has_avx2() -> bool {
    false
}

/// Decodes elements `start..start + out.len()` of the flattened matrix (any alignment).
fn decode_range(w: &Nf4View, start: usize, out: &mut [f32]) {
    let end = start + out.len();
    let mut i = start;
    let mut k = 0;
    while i < end {
        let block = i / w.blocksize;
        let seg_end = ((block + 1) * w.blocksize).min(end);
        let scale = w.absmax[block];
        for e in i..seg_end {
            let byte = w.packed[e >> 1];
            let code = if e & 1 == 0 { byte >> 4 } else { byte & 0x0F };
            out[k] = NF4_CODEBOOK[usize::from(code)] * scale;
            k += 1;
        }
        i = seg_end;
    }
}

/// Rows of `x` (or of the output gradient) from which the kernels dequantise panels of `W` and run
/// an f32 GEMM on them: below it the weight is decoded in registers as it streams.
pub const PANEL_MIN_M: usize = 16;
/// Weight rows dequantised into one f32 panel (64 × 576 columns: 147 KB, inside L2).
pub const PANEL_ROWS: usize = 64;
/// Weight rows per panel of the input-gradient product, which accumulates into the whole output
/// once per panel, so its panels are larger.
const GRAD_PANEL_ROWS: usize = 256;

/// Dequantises weight rows `r0..r1` into `out` (`(r1 - r0) × cols`, row-major).
fn dequant_rows(w: &Nf4View, r0: usize, r1: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        avx2::dequant_rows(w, r0, r1, out);
        return;
    }
    decode_range(w, r0 * w.cols, out);
}

/// A pointer that tasks writing disjoint parts of one buffer share.
#[derive(Clone, Copy)]
struct SharedOut(*mut f32);
// SAFETY: every user writes a part of the buffer no other task touches (see the call sites).
#[allow(unsafe_code)]
unsafe impl Send for SharedOut {}
#[allow(unsafe_code)]
unsafe impl Sync for SharedOut {}

/// `out[m×rows] = x[m×cols] · Wᵀ` by f32 panels: each rayon task has `dequant(r0, r1, panel)`
/// write [`PANEL_ROWS`] rows of the `rows × cols` matrix `W` and runs `gemm` for those columns of
/// `out`. Any packed format serves, through its `dequant`.
#[allow(unsafe_code)]
pub(super) fn panel_matmul(
    rows: usize,
    cols: usize,
    dequant: impl Fn(usize, usize, &mut [f32]) + Sync,
    x: &[f32],
    m: usize,
    out: &mut [f32],
) {
    assert!(x.len() == m * cols && out.len() == m * rows, "panel_matmul needs x [m, cols] and out [m, rows]");
    let shared = SharedOut(out.as_mut_ptr());
    (0..rows.div_ceil(PANEL_ROWS)).into_par_iter().for_each_init(
        || vec![0.0f32; PANEL_ROWS * cols],
        |buf, p| {
            let (r0, r1) = (p * PANEL_ROWS, ((p + 1) * PANEL_ROWS).min(rows));
            let panel = &mut buf[..(r1 - r0) * cols];
            dequant(r0, r1, panel);
            let out = shared;
            // SAFETY: `out` is `m × rows` (checked by the caller) and this task writes only its
            // columns `r0..r1` of every row, which no other task writes; `x` is `m × cols` and the
            // panel `(r1 - r0) × cols`, read through strides within those bounds.
            unsafe {
                gemm::gemm(
                    m,
                    r1 - r0,
                    cols,
                    out.0.add(r0),
                    1,
                    rows as isize,
                    false,
                    x.as_ptr(),
                    1,
                    cols as isize,
                    panel.as_ptr(),
                    cols as isize,
                    1,
                    0.0,
                    1.0,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        },
    );
}

/// `out[m×cols] = g[m×rows] · W` by f32 panels of [`GRAD_PANEL_ROWS`] rows, each written once by
/// `dequant(r0, r1, panel)` and accumulated into `out` by `gemm` on rayon's pool.
#[allow(unsafe_code)]
pub(super) fn panel_matmul_grad_input(
    rows: usize,
    cols: usize,
    dequant: impl Fn(usize, usize, &mut [f32]),
    g: &[f32],
    m: usize,
    out: &mut [f32],
) {
    assert!(
        g.len() == m * rows && out.len() == m * cols,
        "panel_matmul_grad_input needs g [m, rows] and out [m, cols]"
    );
    let mut panel = vec![0.0f32; GRAD_PANEL_ROWS.min(rows) * cols];
    for r0 in (0..rows).step_by(GRAD_PANEL_ROWS) {
        let r1 = (r0 + GRAD_PANEL_ROWS).min(rows);
        let panel = &mut panel[..(r1 - r0) * cols];
        dequant(r0, r1, panel);
        // SAFETY: `out` is `m × cols` and `g` is `m × rows` (checked by the caller); the lhs is
        // `g`'s columns `r0..r1` and the rhs the panel, `(r1 - r0) × cols`, all within bounds.
        unsafe {
            gemm::gemm(
                m,
                cols,
                r1 - r0,
                out.as_mut_ptr(),
                1,
                cols as isize,
                r0 > 0,
                g.as_ptr().add(r0),
                1,
                rows as isize,
                panel.as_ptr(),
                1,
                cols as isize,
                1.0,
                1.0,
                false,
                false,
                false,
                gemm::Parallelism::Rayon(0),
            );
        }
    }
}

/// Rows of weight per rayon task: enough tasks to balance, a multiple of the 4-row tile.
fn rows_per_task(rows: usize) -> usize {
    let tasks = 8 * rayon::current_num_threads().max(1);
    rows.div_ceil(tasks).div_ceil(4).max(1) * 4
}

/// Runs `kernel(r0, r1, tile)` over row ranges in parallel, where `tile` is `[(r1 - r0), m]`
/// (row-major, one column per row of `x`), and scatters the tiles into `out[m × rows]`.
pub(super) fn drive_rows(rows: usize, m: usize, out: &mut [f32], kernel: impl Fn(usize, usize, &mut [f32]) + Sync) {
    let chunk = rows_per_task(rows);
    if m == 1 {
        out.par_chunks_mut(chunk).enumerate().for_each(|(c, tile)| {
            let r0 = c * chunk;
            kernel(r0, r0 + tile.len(), tile);
        });
        return;
    }
    let mut tmp = vec![0.0f32; rows * m];
    tmp.par_chunks_mut(chunk * m).enumerate().for_each(|(c, tile)| {
        let r0 = c * chunk;
        kernel(r0, r0 + tile.len() / m, tile);
    });
    for (r, vals) in tmp.chunks_exact(m).enumerate() {
        for (j, &v) in vals.iter().enumerate() {
            out[j * rows + r] = v;
        }
    }
}

/// f32 dot product with 8 lanes (vectorisable, same order everywhere).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..8 {
            lanes[l] += x[l] * y[l];
        }
    }
    let mut s: f32 = lanes.iter().sum();
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += x * y;
    }
    s
}

/// `out[m×rows] = x[m×cols] · Wᵀ` in plain Rust (no SIMD intrinsics): each weight row is
/// dequantised once and dotted with every row of `x`.
///
/// # Panics
/// If the view is inconsistent or `x`/`out` are not `[m, cols]`/`[m, rows]`.
pub fn nf4_matmul_portable(w: Nf4View, x: &[f32], m: usize, out: &mut [f32]) {
    check_args(&w, x, w.cols, m, out, w.rows);
    if m == 0 || w.rows == 0 {
        return;
    }
    drive_rows(w.rows, m, out, |r0, r1, tile| {
        let mut buf = vec![0.0f32; w.cols];
        for r in r0..r1 {
            decode_range(&w, r * w.cols, &mut buf);
            for j in 0..m {
                tile[(r - r0) * m + j] = dot(&x[j * w.cols..(j + 1) * w.cols], &buf);
            }
        }
    });
}

/// `out[m×rows] = x[m×cols] · Wᵀ`: f32 panels and `gemm` from [`PANEL_MIN_M`] rows on (on every
/// CPU, as the input gradient); below it the GEMV path for `m < 8` and the row-blocked GEMM
/// otherwise, rayon over output rows in both, AVX2+FMA where the CPU has it and
/// [`nf4_matmul_portable`] elsewhere.
///
/// # Panics
/// If the view is inconsistent or `x`/`out` are not `[m, cols]`/`[m, rows]`.
pub fn nf4_matmul(w: Nf4View, x: &[f32], m: usize, out: &mut [f32]) {
    if m >= PANEL_MIN_M {
        check_args(&w, x, w.cols, m, out, w.rows);
        if w.rows > 0 {
            panel_matmul(w.rows, w.cols, |r0, r1, panel| dequant_rows(&w, r0, r1, panel), x, m, out);
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        check_args(&w, x, w.cols, m, out, w.rows);
        if m == 0 || w.rows == 0 {
            return;
        }
        if m < 8 && w.rows_are_blocks() {
            if avx512::available() {
                let xp = avx512::permute_x(x);
                drive_rows(w.rows, m, out, |r0, r1, tile| avx512::gemv_rows(&w, &xp, m, r0, r1, tile));
            } else {
                let xp = avx2::permute_x(x);
                drive_rows(w.rows, m, out, |r0, r1, tile| avx2::gemv_rows(&w, &xp, m, r0, r1, tile));
            }
        } else {
            drive_rows(w.rows, m, out, |r0, r1, tile| avx2::gemm_rows(&w, x, m, r0, r1, tile));
        }
        return;
    }
    nf4_matmul_portable(w, x, m, out);
}

/// `out[m×cols] = g[m×rows] · W` (the input gradient of the frozen layer `x · Wᵀ`). Splits the
/// columns over rayon's pool; each task decodes its slice of every weight row once.
///
/// # Panics
/// If the view is inconsistent or `g`/`out` are not `[m, rows]`/`[m, cols]`.
pub fn nf4_matmul_grad_input(w: Nf4View, g: &[f32], m: usize, out: &mut [f32]) {
    check_args(&w, g, w.rows, m, out, w.cols);
    if m == 0 || w.cols == 0 {
        return;
    }
    if w.rows == 0 {
        out.fill(0.0);
        return;
    }
    if m >= PANEL_MIN_M {
        panel_matmul_grad_input(w.rows, w.cols, |r0, r1, panel| dequant_rows(&w, r0, r1, panel), g, m, out);
        return;
    }
    let tasks = 4 * rayon::current_num_threads().max(1);
    let width = w.cols.div_ceil(tasks).div_ceil(64).max(1) * 64;
    let ranges: Vec<(usize, usize)> =
        (0..w.cols.div_ceil(width)).map(|t| (t * width, ((t + 1) * width).min(w.cols))).collect();
    let parts: Vec<Vec<f32>> = ranges
        .par_iter()
        .map(|&(c0, c1)| {
            let len = c1 - c0;
            let mut local = vec![0.0f32; m * len];
            let mut buf = vec![0.0f32; len];
            for r in 0..w.rows {
                decode_range(&w, r * w.cols + c0, &mut buf);
                for j in 0..m {
                    let s = g[j * w.rows + r];
                    if s != 0.0 {
                        for (o, &v) in local[j * len..(j + 1) * len].iter_mut().zip(&buf) {
                            *o += s * v;
                        }
                    }
                }
            }
            local
        })
        .collect();
    for (&(c0, c1), local) in ranges.iter().zip(&parts) {
        let len = c1 - c0;
        for j in 0..m {
            out[j * w.cols + c0..j * w.cols + c1].copy_from_slice(&local[j * len..(j + 1) * len]);
        }
    }
}

/// Same contract as [`nf4_matmul_grad_input`] in plain Rust, one weight row at a time: the
/// reference the tests hold the panel path to.
pub fn nf4_matmul_grad_input_portable(w: Nf4View, g: &[f32], m: usize, out: &mut [f32]) {
    check_args(&w, g, w.rows, m, out, w.cols);
    out.fill(0.0);
    let mut row = vec![0.0f32; w.cols];
    for r in 0..w.rows {
        decode_range(&w, r * w.cols, &mut row);
        for j in 0..m {
            let s = g[j * w.rows + r];
            for (o, &v) in out[j * w.cols..(j + 1) * w.cols].iter_mut().zip(&row) {
                *o += s * v;
            }
        }
    }
}

/// The entry point of a SIMD module's NF4 GEMV, whose `gemv_rows_m::<M>` multiplies by `M ≤ 4`
/// rows of `x` at once: the rows of `x` in groups of at most 4, once `$available` says the CPU has
/// the module's features.
#[cfg(target_arch = "x86_64")]
macro_rules! nf4_gemv_rows {
    ($available:expr) => {
        /// GEMV tile: rows `r0..r1` of `W` against the `m < 8` rows of `xp` (`x` through
        /// [`permute_x`]), written to `tile[(r - r0) * m + j]`. Needs `w.rows_are_blocks()`.
        pub(super) fn gemv_rows(w: &Nf4View, xp: &[f32], m: usize, r0: usize, r1: usize, tile: &mut [f32]) {
            assert!(w.rows_are_blocks() && m < 8 && xp.len() == m * w.cols && r1 <= w.rows);
            assert!($available, "the CPU lacks the features of this GEMV");
            let mut j0 = 0;
            while j0 < m {
                let take = (m - j0).min(4);
                // SAFETY: the CPU has the features `gemv_rows_m` is compiled for (checked above).
                unsafe {
                    match take {
                        4 => gemv_rows_m::<4>(w, xp, m, j0, r0, r1, tile),
                        3 => gemv_rows_m::<3>(w, xp, m, j0, r0, r1, tile),
                        2 => gemv_rows_m::<2>(w, xp, m, j0, r0, r1, tile),
                        _ => gemv_rows_m::<1>(w, xp, m, j0, r0, r1, tile),
                    }
                }
                j0 += take;
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2 {
    //! The AVX2+FMA kernels. Every entry point is only reached after `has_avx2()` returned true,
    //! which is what makes calling the `#[target_feature]` functions sound.

    use std::arch::x86_64::*;

    use super::{NF4_CODEBOOK, Nf4View, decode_range};

    /// Look-up tables and shift pattern for decoding 8 codes (4 bytes, high nibble first).
    #[derive(Clone, Copy)]
    struct Decoder {
        lo: __m256,
        hi: __m256,
        shifts: __m256i,
    }

    impl Decoder {
        #[target_feature(enable = "avx2,fma")]
        fn new() -> Self {
            // SAFETY: NF4_CODEBOOK has 16 f32s; both unaligned loads read 8 of them in bounds.
            let (lo, hi) =
                unsafe { (_mm256_loadu_ps(NF4_CODEBOOK.as_ptr()), _mm256_loadu_ps(NF4_CODEBOOK.as_ptr().add(8))) };
            Decoder {
                lo,
                hi,
                // byte k holds elements 2k (bits 4..8) and 2k + 1 (bits 0..4).
                shifts: _mm256_setr_epi32(4, 0, 12, 8, 20, 16, 28, 24),
            }
        }

        /// The code-book values of the 8 codes in `word` (4 packed bytes, little endian).
        #[target_feature(enable = "avx2,fma")]
        fn decode(&self, word: u32) -> __m256 {
            // vpermps reads only the low 3 bits of each index: no mask needed for the look-ups.
            let idx = _mm256_srlv_epi32(_mm256_set1_epi32(word as i32), self.shifts);
            let lo = _mm256_permutevar8x32_ps(self.lo, idx);
            let hi = _mm256_permutevar8x32_ps(self.hi, idx);
            // bit 3 of the code selects the upper half: move it to the sign bit for blendv.
            _mm256_blendv_ps(lo, hi, _mm256_castsi256_ps(_mm256_slli_epi32(idx, 28)))
        }
    }

    #[target_feature(enable = "avx2,fma")]
    fn hsum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
        _mm_cvtss_f32(s)
    }

    fn word(bytes: &[u8], at: usize) -> u32 {
        u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
    }

    /// The order in which [`ByteDecoder::decode32`] produces each group of 8 elements.
    const GROUP_ORDER: [usize; 8] = [0, 2, 4, 6, 1, 3, 5, 7];

    /// `x` with every group of 8 elements in [`GROUP_ORDER`], so that the GEMV can multiply the
    /// decoder's output as it comes (the caller guarantees `cols % 8 == 0`).
    pub(super) fn permute_x(x: &[f32]) -> Vec<f32> {
        x.chunks_exact(8).flat_map(|g| GROUP_ORDER.map(|i| g[i])).collect()
    }

    /// Decodes 32 codes (16 bytes) at once: each code indexes 4 byte-plane tables with `vpshufb`
    /// (ports 1 and 5 on recent cores, unlike `vpermps`), and two rounds of unpacks assemble
    /// the float32 values, each group of 8 in [`GROUP_ORDER`].
    #[derive(Clone, Copy)]
    struct ByteDecoder {
        planes: [__m256i; 4],
        shifts: __m256i,
        low_nibble: __m256i,
    }

    impl ByteDecoder {
        #[target_feature(enable = "avx2,fma")]
        fn new() -> Self {
            let planes = std::array::from_fn(|p| {
                let table: [u8; 32] = std::array::from_fn(|i| (NF4_CODEBOOK[i % 16].to_bits() >> (8 * p)) as u8);
                // SAFETY: `table` is 32 bytes, one unaligned 256-bit load.
                unsafe { _mm256_loadu_si256(table.as_ptr().cast()) }
            });
            ByteDecoder {
                planes,
                // The low 128-bit lane takes the high nibbles (even elements), the upper the low ones.
                shifts: _mm256_setr_epi32(4, 4, 4, 4, 0, 0, 0, 0),
                low_nibble: _mm256_set1_epi8(0x0F),
            }
        }

        /// The values of elements `0..32` of the 16 bytes, as 4 vectors of 8: vector `q` holds
        /// elements `8q + GROUP_ORDER[i]`.
        #[target_feature(enable = "avx2,fma")]
        fn decode32(&self, bytes: &[u8; 16]) -> [__m256; 4] {
            // SAFETY: `bytes` is 16 bytes, one unaligned 128-bit load.
            let v = unsafe { _mm256_broadcastsi128_si256(_mm_loadu_si128(bytes.as_ptr().cast())) };
            let codes = _mm256_and_si256(_mm256_srlv_epi32(v, self.shifts), self.low_nibble);
            // Not `array::from_fn`: its closure could not be inlined through `from_fn`, which lacks
            // the target features.
            let p = &self.planes;
            let b = [
                _mm256_shuffle_epi8(p[0], codes),
                _mm256_shuffle_epi8(p[1], codes),
                _mm256_shuffle_epi8(p[2], codes),
                _mm256_shuffle_epi8(p[3], codes),
            ];
            let lo01 = _mm256_unpacklo_epi8(b[0], b[1]);
            let hi01 = _mm256_unpackhi_epi8(b[0], b[1]);
            let lo23 = _mm256_unpacklo_epi8(b[2], b[3]);
            let hi23 = _mm256_unpackhi_epi8(b[2], b[3]);
            [
                _mm256_castsi256_ps(_mm256_unpacklo_epi16(lo01, lo23)),
                _mm256_castsi256_ps(_mm256_unpackhi_epi16(lo01, lo23)),
                _mm256_castsi256_ps(_mm256_unpacklo_epi16(hi01, hi23)),
                _mm256_castsi256_ps(_mm256_unpackhi_epi16(hi01, hi23)),
            ]
        }
    }

    nf4_gemv_rows!(super::has_avx2());

    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    fn gemv_rows_m<const M: usize>(
        w: &Nf4View,
        xp: &[f32],
        m: usize,
        j0: usize,
        r0: usize,
        r1: usize,
        tile: &mut [f32],
    ) {
        let cols = w.cols;
        let bs = w.blocksize;
        let blocks_per_row = cols / bs;
        let dec = ByteDecoder::new();
        let xs: [&[f32]; M] = std::array::from_fn(|j| &xp[(j0 + j) * cols..(j0 + j + 1) * cols]);
        for r in r0..r1 {
            let row = &w.packed[r * cols / 2..(r + 1) * cols / 2];
            let scales = &w.absmax[r * blocks_per_row..(r + 1) * blocks_per_row];
            let mut total = [_mm256_setzero_ps(); M];
            for (b, (bytes, &scale)) in row.chunks_exact(bs / 2).zip(scales).enumerate() {
                let mut acc = [[_mm256_setzero_ps(); 4]; M];
                for (g, chunk) in bytes.chunks_exact(16).enumerate() {
                    let chunk: &[u8; 16] = chunk.try_into().unwrap_or(&[0; 16]);
                    let d = dec.decode32(chunk);
                    let off = b * bs + g * 32;
                    for j in 0..M {
                        for q in 0..4 {
                            // SAFETY: rows hold whole blocks of a multiple of 32, so
                            // off + 8q + 8 <= b * bs + bs <= cols = xs[j].len().
                            let xv = unsafe { _mm256_loadu_ps(xs[j].as_ptr().add(off + 8 * q)) };
                            acc[j][q] = _mm256_fmadd_ps(d[q], xv, acc[j][q]);
                        }
                    }
                }
                let s = _mm256_set1_ps(scale);
                for j in 0..M {
                    let sum = _mm256_add_ps(_mm256_add_ps(acc[j][0], acc[j][1]), _mm256_add_ps(acc[j][2], acc[j][3]));
                    total[j] = _mm256_fmadd_ps(sum, s, total[j]);
                }
            }
            for j in 0..M {
                tile[(r - r0) * m + j0 + j] = hsum(total[j]);
            }
        }
    }

    /// GEMM tile: dequantise 4 weight rows at a time into a buffer, then 4×2 register tiles
    /// over the rows of `x`. Any shape (rows decoded element-wise unless `rows_are_blocks`).
    pub(super) fn gemm_rows(w: &Nf4View, x: &[f32], m: usize, r0: usize, r1: usize, tile: &mut [f32]) {
        // SAFETY: the caller checked AVX2+FMA (`has_avx2`); slices are checked inside.
        unsafe { gemm_rows_impl(w, x, m, r0, r1, tile) }
    }

    /// Dequantises weight rows `r0..r1` into `out` (`(r1 - r0) × cols`).
    pub(super) fn dequant_rows(w: &Nf4View, r0: usize, r1: usize, out: &mut [f32]) {
        if !w.rows_are_blocks() {
            decode_range(w, r0 * w.cols, out);
            return;
        }
        // SAFETY: the caller checked AVX2+FMA (`has_avx2`); slices are checked inside.
        unsafe {
            let dec = Decoder::new();
            for (i, row) in out.chunks_exact_mut(w.cols).enumerate().take(r1 - r0) {
                dequant_row(w, &dec, r0 + i, row);
            }
        }
    }

    #[target_feature(enable = "avx2,fma")]
    fn dequant_row(w: &Nf4View, dec: &Decoder, r: usize, out: &mut [f32]) {
        let cols = w.cols;
        if !w.rows_are_blocks() {
            decode_range(w, r * cols, out);
            return;
        }
        let bs = w.blocksize;
        let blocks_per_row = cols / bs;
        let row = &w.packed[r * cols / 2..(r + 1) * cols / 2];
        for b in 0..blocks_per_row {
            let s = _mm256_set1_ps(w.absmax[r * blocks_per_row + b]);
            for k in (0..bs).step_by(8) {
                let v = _mm256_mul_ps(dec.decode(word(row, (b * bs + k) / 2)), s);
                let dst = &mut out[b * bs + k..b * bs + k + 8];
                // SAFETY: `dst` has 8 elements.
                unsafe { _mm256_storeu_ps(dst.as_mut_ptr(), v) };
            }
        }
    }

    #[target_feature(enable = "avx2,fma")]
    fn gemm_rows_impl(w: &Nf4View, x: &[f32], m: usize, r0: usize, r1: usize, tile: &mut [f32]) {
        let cols = w.cols;
        let vec_cols = cols / 8 * 8;
        let dec = Decoder::new();
        let mut buf = vec![0.0f32; 4 * cols];
        let mut r = r0;
        while r < r1 {
            let nr = (r1 - r).min(4);
            for i in 0..4 {
                let dst = &mut buf[i * cols..(i + 1) * cols];
                if i < nr {
                    dequant_row(w, &dec, r + i, dst);
                } else {
                    dst.fill(0.0);
                }
            }
            let wr: [&[f32]; 4] = std::array::from_fn(|i| &buf[i * cols..(i + 1) * cols]);
            let mut j = 0;
            while j < m {
                let two = j + 1 < m;
                let xa = &x[j * cols..(j + 1) * cols];
                let xb = if two { &x[(j + 1) * cols..(j + 2) * cols] } else { xa };
                let mut acc = [[_mm256_setzero_ps(); 4]; 2];
                let mut k = 0;
                while k < vec_cols {
                    // SAFETY: k + 8 <= vec_cols <= cols = len of xa, xb and every wr[i].
                    unsafe {
                        let va = _mm256_loadu_ps(xa.as_ptr().add(k));
                        let vb = _mm256_loadu_ps(xb.as_ptr().add(k));
                        for i in 0..4 {
                            let wv = _mm256_loadu_ps(wr[i].as_ptr().add(k));
                            acc[0][i] = _mm256_fmadd_ps(wv, va, acc[0][i]);
                            acc[1][i] = _mm256_fmadd_ps(wv, vb, acc[1][i]);
                        }
                    }
                    k += 8;
                }
                for i in 0..nr {
                    let tail = |xs: &[f32]| -> f32 { (vec_cols..cols).map(|c| wr[i][c] * xs[c]).sum() };
                    tile[(r - r0 + i) * m + j] = hsum(acc[0][i]) + tail(xa);
                    if two {
                        tile[(r - r0 + i) * m + j + 1] = hsum(acc[1][i]) + tail(xb);
                    }
                }
                j += if two { 2 } else { 1 };
            }
            r += nr;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx512 {
    //! The AVX-512 GEMV. 32 codes (16 bytes) are widened to 16 lanes once; the high nibbles
    //! (even elements) and the low ones (odd elements) each index the whole 16-entry code book,
    //! held in one register, with one `vpermps` (which reads only the low 4 bits of an index, so
    //! the low nibbles need no mask). `x` is permuted once per call so that each group of 32
    //! holds its even elements, then its odd ones. Every entry point checks the CPU first.

    use std::arch::x86_64::*;

    use super::{NF4_CODEBOOK, Nf4View};

    pub(super) fn available() -> bool {
        is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    /// `x` with every group of 32 elements as its 16 even elements, then its 16 odd ones (the
    /// caller guarantees `cols % 32 == 0`).
    pub(super) fn permute_x(x: &[f32]) -> Vec<f32> {
        x.chunks_exact(32).flat_map(|g| (0..32).map(move |i| g[if i < 16 { 2 * i } else { 2 * i - 31 }])).collect()
    }

    nf4_gemv_rows!(available());

    /// How far ahead of the block being multiplied a row's codes are prefetched, in bytes.
    const PREFETCH_AHEAD: usize = 1024;

    /// Rows `r0..r1` against `M` rows of `x`: two weight rows at a time where `M` is small (their
    /// independent sums keep both FMA pipes busy; one row alone waits on its own additions).
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    fn gemv_rows_m<const M: usize>(
        w: &Nf4View,
        xp: &[f32],
        m: usize,
        j0: usize,
        r0: usize,
        r1: usize,
        tile: &mut [f32],
    ) {
        let paired = if M <= 2 { r0 + (r1 - r0) / 2 * 2 } else { r0 };
        gemv_row_groups::<M, 2>(w, xp, m, j0, r0, paired, tile);
        gemv_row_groups::<M, 1>(w, xp, m, j0, paired, r1, &mut tile[(paired - r0) * m..]);
    }

    /// Rows `r0..r1` (a multiple of `R` of them, `tile` starting at row `r0`), `R` at a time,
    /// against `M` rows of `x`. Each (row, x row) pair keeps two partial sums, one for the even
    /// and one for the odd elements, scaled per block.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    fn gemv_row_groups<const M: usize, const R: usize>(
        w: &Nf4View,
        xp: &[f32],
        m: usize,
        j0: usize,
        r0: usize,
        r1: usize,
        tile: &mut [f32],
    ) {
        let (cols, bs) = (w.cols, w.blocksize);
        let blocks_per_row = cols / bs;
        // SAFETY: NF4_CODEBOOK holds 16 f32s, one unaligned 512-bit load.
        let book = unsafe { _mm512_loadu_ps(NF4_CODEBOOK.as_ptr()) };
        let xs: [&[f32]; M] = std::array::from_fn(|j| &xp[(j0 + j) * cols..(j0 + j + 1) * cols]);
        for r in (r0..r1).step_by(R) {
            let rows = &w.packed[r * cols / 2..(r + R) * cols / 2];
            let scales = &w.absmax[r * blocks_per_row..(r + R) * blocks_per_row];
            let mut total = [[[_mm512_setzero_ps(); 2]; M]; R];
            for b in 0..blocks_per_row {
                for i in 0..R {
                    // Ask for the codes PREFETCH_AHEAD bytes on while this block is multiplied.
                    let ahead = rows.as_ptr().wrapping_add(i * cols / 2 + b * bs / 2 + PREFETCH_AHEAD);
                    _mm_prefetch::<_MM_HINT_T0>(ahead.cast());
                }
                let mut acc = [[[_mm512_setzero_ps(); 2]; M]; R];
                for g in 0..bs / 32 {
                    let off = b * bs + g * 32;
                    // A loop, not `array::from_fn`: its closure could not be inlined through
                    // `from_fn`, which lacks the target features.
                    let mut xv = [[_mm512_setzero_ps(); 2]; M];
                    for (v, x) in xv.iter_mut().zip(&xs) {
                        // SAFETY: rows hold whole blocks of a multiple of 32 codes, so
                        // off + 32 <= cols = x.len(); each load reads 16 floats.
                        *v = unsafe {
                            let p = x.as_ptr().add(off);
                            [_mm512_loadu_ps(p), _mm512_loadu_ps(p.add(16))]
                        };
                    }
                    for (i, row_acc) in acc.iter_mut().enumerate() {
                        // SAFETY: off / 2 + 16 <= cols / 2, so the 16 bytes lie in row i of
                        // `rows` (R rows of cols / 2 bytes); one unaligned 128-bit load.
                        let bytes = unsafe { _mm_loadu_si128(rows.as_ptr().add(i * cols / 2 + off / 2).cast()) };
                        let wide = _mm512_cvtepu8_epi32(bytes);
                        // vpermps reads only the low 4 bits of an index: the odd (low) nibbles
                        // need no mask.
                        let even = _mm512_permutexvar_ps(_mm512_srli_epi32::<4>(wide), book);
                        let odd = _mm512_permutexvar_ps(wide, book);
                        for (a, x) in row_acc.iter_mut().zip(&xv) {
                            a[0] = _mm512_fmadd_ps(even, x[0], a[0]);
                            a[1] = _mm512_fmadd_ps(odd, x[1], a[1]);
                        }
                    }
                }
                for (i, (row_total, row_acc)) in total.iter_mut().zip(&acc).enumerate() {
                    let s = _mm512_set1_ps(scales[i * blocks_per_row + b]);
                    for (t, a) in row_total.iter_mut().zip(row_acc) {
                        t[0] = _mm512_fmadd_ps(a[0], s, t[0]);
                        t[1] = _mm512_fmadd_ps(a[1], s, t[1]);
                    }
                }
            }
            for (i, row_total) in total.iter().enumerate() {
                for (j, t) in row_total.iter().enumerate() {
                    tile[(r + i - r0) * m + j0 + j] = _mm512_reduce_add_ps(_mm512_add_ps(t[0], t[1]));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decode_range_handles_odd_starts_and_straddling_blocks() {
        // 3 × 5 matrix, blocks of 4: row 1 starts on a low nibble, blocks straddle rows.
        let codes: Vec<u8> = (0..15u8).collect();
        let mut packed: Vec<u8> = codes.chunks(2).map(|p| (p[0] << 4) | p.get(1).copied().unwrap_or(7)).collect();
        packed.truncate(8);
        let absmax = [1.0, 2.0, 3.0, 4.0];
        let w = Nf4View::new(&packed, &absmax, 3, 5, 4).unwrap();
        let mut row = [0.0f32; 5];
        decode_range(&w, 5, &mut row);
        let expect: Vec<f32> = (5..10).map(|i| NF4_CODEBOOK[i] * absmax[i / 4]).collect();
        assert_eq!(row.to_vec(), expect);
    }

    /// A deterministic `rows × cols` NF4 matrix (blocks of 64) and its view's parts.
    fn matrix(rows: usize, cols: usize) -> (Vec<u8>, Vec<f32>) {
        let packed = (0..(rows * cols).div_ceil(2)).map(|i| (i * 37 % 251) as u8).collect();
        let absmax = (0..(rows * cols).div_ceil(64)).map(|b| 0.5 + (b % 7) as f32 * 0.25).collect();
        (packed, absmax)
    }

    fn assert_close(got: &[f32], want: &[f32]) {
        let scale = want.iter().fold(0.0f32, |a, v| a.max(v.abs())).max(1.0);
        let worst = got.iter().zip(want).fold(0.0f32, |a, (g, w)| a.max((g - w).abs()));
        assert!(worst <= 1e-5 * scale, "max |Δ| {worst} at scale {scale}");
    }

    #[test]
    fn panel_gemm_and_its_input_gradient_equal_the_portable_kernels() {
        // Whole-block rows (the AVX2 decoder) and rows that straddle blocks; panels with a short
        // last one; m just at and past the panel threshold.
        for (rows, cols) in [(150, 128), (70, 100), (300, 64)] {
            let (packed, absmax) = matrix(rows, cols);
            let w = Nf4View::new(&packed, &absmax, rows, cols, 64).unwrap();
            for m in [PANEL_MIN_M, 37] {
                let x: Vec<f32> = (0..m * cols).map(|i| ((i * 13 % 17) as f32 - 8.0) / 8.0).collect();
                let (mut got, mut want) = (vec![0.0; m * rows], vec![0.0; m * rows]);
                nf4_matmul(w, &x, m, &mut got);
                nf4_matmul_portable(w, &x, m, &mut want);
                assert_close(&got, &want);
                let g: Vec<f32> = (0..m * rows).map(|i| ((i * 7 % 11) as f32 - 5.0) / 5.0).collect();
                let (mut got, mut want) = (vec![f32::NAN; m * cols], vec![0.0; m * cols]);
                nf4_matmul_grad_input(w, &g, m, &mut got);
                nf4_matmul_grad_input_portable(w, &g, m, &mut want);
                assert_close(&got, &want);
            }
        }
    }

    #[test]
    fn both_simd_gemvs_equal_the_portable_one() {
        // Blocks of 64 and 32 (one and two 32-code groups a block), 1 to 7 rows of x.
        for (rows, cols, blocksize) in [(9, 128, 64), (5, 96, 32)] {
            let (packed, _) = matrix(rows, cols);
            let absmax: Vec<f32> = (0..rows * cols / blocksize).map(|b| 0.5 + (b % 5) as f32 * 0.3).collect();
            let w = Nf4View::new(&packed, &absmax, rows, cols, blocksize).unwrap();
            for m in 1..8 {
                let x: Vec<f32> = (0..m * cols).map(|i| ((i * 29 % 23) as f32 - 11.0) / 8.0).collect();
                let mut want = vec![0.0; m * rows];
                nf4_matmul_portable(w, &x, m, &mut want);
                #[cfg(target_arch = "x86_64")]
                {
                    let mut got = vec![f32::NAN; m * rows];
                    if has_avx2() {
                        let xp = avx2::permute_x(&x);
                        drive_rows(rows, m, &mut got, |r0, r1, t| avx2::gemv_rows(&w, &xp, m, r0, r1, t));
                        assert_close(&got, &want);
                    }
                    if has_avx2() && avx512::available() {
                        let xp = avx512::permute_x(&x);
                        drive_rows(rows, m, &mut got, |r0, r1, t| avx512::gemv_rows(&w, &xp, m, r0, r1, t));
                        assert_close(&got, &want);
                    }
                }
            }
        }
    }

    #[test]
    fn view_rejects_short_buffers() {
        assert!(Nf4View::new(&[0; 3], &[1.0], 2, 4, 64).is_err());
        assert!(Nf4View::new(&[0; 4], &[], 2, 4, 64).is_err());
        assert!(Nf4View::new(&[0; 4], &[1.0], 2, 4, 0).is_err());
    }
}
