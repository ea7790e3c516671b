//! A bounds-checked front to the `gemm` crate's f32 product over strided views of slices, run
//! on the calling thread (the fused operations parallelise over heads and row blocks themselves).

/// A read-only `rows × cols` matrix inside a slice: element `(i, j)` is
/// `data[i · row_stride + j · col_stride]`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows × cols` matrix starting at `data[0]`, rows `row_stride` apart.
    pub(crate) fn rows(data: &'a [f32], rows: usize, cols: usize, row_stride: usize) -> Self {
        Self::strided(data, rows, cols, row_stride, 1)
    }

    /// The transpose of the row-major `cols × rows` matrix starting at `data[0]` whose rows are
    /// `row_stride` apart: a `rows × cols` view.
    pub(crate) fn transposed(data: &'a [f32], rows: usize, cols: usize, row_stride: usize) -> Self {
        Self::strided(data, rows, cols, 1, row_stride)
    }

    fn strided(data: &'a [f32], rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> Self {
        if rows > 0 && cols > 0 {
            let last = (rows - 1) * row_stride + (cols - 1) * col_stride;
            assert!(last < data.len(), "a {rows}×{cols} view reaches past its slice of {}", data.len());
        }
        MatRef { data, rows, cols, row_stride, col_stride }
    }
}

/// `dst = scale · a · b`, or `dst += scale · a · b` when `accumulate`; `dst` is row-major with
/// rows `dst_row_stride` apart.
#[allow(unsafe_code)]
pub(crate) fn gemm_into(
    dst: &mut [f32],
    dst_row_stride: usize,
    a: MatRef<'_>,
    b: MatRef<'_>,
    scale: f32,
    accumulate: bool,
) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert_eq!(k, b.rows, "inner dimensions differ");
    if m == 0 || n == 0 {
        return;
    }
    assert!((m - 1) * dst_row_stride + n <= dst.len(), "the {m}×{n} product does not fit its destination");
    if k == 0 {
        if !accumulate {
            dst.chunks_mut(dst_row_stride).take(m).for_each(|row| row[..n].fill(0.0));
        }
        return;
    }
    // SAFETY: every index gemm touches lies inside the slices: `MatRef::strided` checked the
    // last element of `a` and `b`, and the assertion above the last of `dst`; `dst` is borrowed
    // mutably, so it overlaps neither input.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_row_stride as isize,
            accumulate,
            a.data.as_ptr(),
            a.col_stride as isize,
            a.row_stride as isize,
            b.data.as_ptr(),
            b.col_stride as isize,
            b.row_stride as isize,
            1.0,
            scale,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        (0..m).flat_map(|i| (0..n).map(move |j| (0..k).map(|t| a[i * k + t] * b[t * n + j]).sum())).collect()
    }

    #[test]
    fn strided_products_match_the_naive_ones() {
        let (m, k, n) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let want = naive(&a, &b, m, k, n);
        let mut got = vec![0.0; m * 4];
        gemm_into(&mut got, 4, MatRef::rows(&a, m, k, k), MatRef::rows(&b, k, n, n), 1.0, false);
        for i in 0..m {
            for j in 0..n {
                assert!((got[i * 4 + j] - want[i * n + j]).abs() < 1e-5);
            }
        }
        // bᵀ stored row-major is read back through a transposed view; accumulation doubles.
        let b_t: Vec<f32> = (0..n).flat_map(|j| (0..k).map(|t| b[t * n + j]).collect::<Vec<_>>()).collect();
        let mut twice = vec![0.0; m * n];
        for _ in 0..2 {
            gemm_into(&mut twice, n, MatRef::rows(&a, m, k, k), MatRef::transposed(&b_t, k, n, k), 0.5, true);
        }
        for (g, w) in twice.iter().zip(&want) {
            assert!((g - w).abs() < 1e-5);
        }
    }
}
