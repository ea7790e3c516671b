//! The f32 GEMV of a decode step beside the quantised ones: `y = W x` for a dense weight stored
//! `[rows, cols]` row-major (an `nn::Linear` weight, which keeps PyTorch's layout), rows split
//! over rayon's threads, four rows at a time sharing the loads of `x`, in AVX-512. As a burn
//! backend extension on flex only: its one caller is the one-row forward of a CPU decode step
//! (`nn::Linear::forward_row`), which uses it where [`dense_gemv_available`] says so and flex's
//! matmul elsewhere.

use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Dispatch, Flex, backend_extension};
use burn::tensor::{Bytes, DType, Shape, Tensor};

/// Backends with the dense GEMV.
#[backend_extension(Flex)]
pub trait DenseGemvOps: Backend {
    /// `x [1, cols] · w_t → [1, rows]` for `w_t [cols, rows]`, the transposed view of a row-major
    /// `[rows, cols]` matrix.
    fn dense_gemv(x: FloatTensor<Self>, w_t: FloatTensor<Self>) -> FloatTensor<Self>;
}

impl DenseGemvOps for Flex {
    fn dense_gemv(x: FlexTensor, w_t: FlexTensor) -> FlexTensor {
        let dims = w_t.layout().shape().dims::<2>();
        let (cols, rows) = (dims[0], dims[1]);
        // A transposed view of a row-major matrix has strides [1, cols]; anything else is copied
        // into that layout first (never the case for nn::Linear's weights).
        let w = if w_t.layout().strides() == [1, cols as isize] { w_t } else { w_t.transpose(0, 1).to_contiguous() };
        let start = w.layout().start_offset();
        let weights = &w.storage::<f32>()[start..start + rows * cols];
        let x = x.to_contiguous();
        let mut out = vec![0f32; rows];
        dense_gemv(weights, rows, cols, x.as_slice::<f32>().expect("a contiguous f32 tensor"), &mut out);
        FlexTensor::new(Bytes::from_elems(out), Layout::contiguous(Shape::new([1, rows])), DType::F32)
    }
}

/// Whether this CPU runs [`dense_gemv`] (AVX-512F with FMA).
pub fn dense_gemv_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return avx512::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// `x [1, cols] · w_t [cols, rows]` on flex through [`DenseGemvOps`] (the caller checks
/// [`dense_gemv_available`] and that the tensors live on plain flex).
pub fn dense_gemv_tensor(x: Tensor<2>, w_t: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as DenseGemvOps>::dense_gemv(x.into_dispatch(), w_t.into_dispatch()))
}

/// `out[r] = Σ_c w[r·cols + c] · x[c]`, the rows split over rayon's threads.
///
/// # Panics
/// If the slices are not `[rows·cols]`, `[cols]` and `[rows]`, or the CPU lacks AVX-512F
/// ([`dense_gemv_available`]).
pub fn dense_gemv(w: &[f32], rows: usize, cols: usize, x: &[f32], out: &mut [f32]) {
    assert_eq!((w.len(), x.len(), out.len()), (rows * cols, cols, rows), "dense GEMV shapes");
    assert!(dense_gemv_available(), "the dense GEMV needs AVX-512F and FMA");
    #[cfg(target_arch = "x86_64")]
    super::kernel::drive_rows(rows, 1, out, |r0, r1, tile| avx512::gemv_rows(&w[r0 * cols..r1 * cols], cols, x, tile));
}

// Unsafe only for the intrinsics: each load reads within a slice whose length is checked, and
// every entry point checks the CPU's features first.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx512 {
    use std::arch::x86_64::*;

    pub(super) fn available() -> bool {
        is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma")
    }

    /// `out[r] = w_r · x` for the rows of `w` (`out.len()` rows of `cols`).
    pub(super) fn gemv_rows(w: &[f32], cols: usize, x: &[f32], out: &mut [f32]) {
        assert!(available(), "checked by dense_gemv");
        // SAFETY: the CPU has AVX-512F and FMA (checked above).
        unsafe { gemv_rows_avx512(w, cols, x, out) }
    }

    #[target_feature(enable = "avx512f,fma")]
    fn gemv_rows_avx512(w: &[f32], cols: usize, x: &[f32], out: &mut [f32]) {
        let mut rows = w.chunks_exact(cols);
        let mut outs = out.chunks_exact_mut(4);
        for out4 in &mut outs {
            let r: [&[f32]; 4] = std::array::from_fn(|_| rows.next().expect("four rows per four outputs"));
            out4.copy_from_slice(&dots(r, x));
        }
        for (o, row) in outs.into_remainder().iter_mut().zip(rows) {
            *o = dots([row], x)[0];
        }
    }

    /// `rows[i] · x` for `N` rows of `x.len()` values, sharing each load of `x`.
    #[target_feature(enable = "avx512f,fma")]
    fn dots<const N: usize>(rows: [&[f32]; N], x: &[f32]) -> [f32; N] {
        let whole = x.len() / 16 * 16;
        let mut acc = [_mm512_setzero_ps(); N];
        for c in (0..whole).step_by(16) {
            // SAFETY: `c + 16 <= whole <= x.len()`, which is every row's length too.
            let xv = unsafe { _mm512_loadu_ps(x.as_ptr().add(c)) };
            for (a, row) in acc.iter_mut().zip(&rows) {
                // SAFETY: as above.
                *a = _mm512_fmadd_ps(unsafe { _mm512_loadu_ps(row.as_ptr().add(c)) }, xv, *a);
            }
        }
        // A loop, not `array::from_fn`: its closure could not be inlined through `from_fn`, which
        // lacks the target features.
        let mut sums = [0.0; N];
        for ((sum, a), row) in sums.iter_mut().zip(acc).zip(rows) {
            *sum = _mm512_reduce_add_ps(a) + tail(&row[whole..], &x[whole..]);
        }
        sums
    }

    fn tail(w: &[f32], x: &[f32]) -> f32 {
        w.iter().zip(x).map(|(a, b)| a * b).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};
    use rand::{Rng, SeedableRng};

    /// Row counts that leave 0–3 rows past the last group of four, widths with and without a tail.
    #[test]
    fn the_gemv_equals_the_f64_product_and_flex_matmul() {
        if !dense_gemv_available() {
            eprintln!("skipped: the CPU lacks AVX-512F");
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let device = Device::flex();
        for (rows, cols) in [(1, 16), (7, 576), (66, 37), (1536, 576)] {
            let w: Vec<f32> = (0..rows * cols).map(|_| rng.random_range(-1.0..1.0)).collect();
            let x: Vec<f32> = (0..cols).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut got = vec![0.0; rows];
            dense_gemv(&w, rows, cols, &x, &mut got);
            for (r, g) in got.iter().enumerate() {
                let exact: f64 = (0..cols).map(|c| f64::from(w[r * cols + c]) * f64::from(x[c])).sum();
                assert!((f64::from(*g) - exact).abs() < 1e-4, "{rows}x{cols} row {r}: {g} vs {exact}");
            }
            let w_t = Tensor::<2>::from_data(TensorData::new(w, [rows, cols]), &device).transpose();
            let x = Tensor::<2>::from_data(TensorData::new(x, [1, cols]), &device);
            let via_op = crate::nn::to_vec(dense_gemv_tensor(x, w_t)).unwrap();
            assert_eq!(via_op, got, "{rows}x{cols}: the op runs the kernel");
        }
    }
}
