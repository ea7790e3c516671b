//! CubeCL kernels for the NF4 op (`wgpu` feature): one unit per output element, each decoding
//! its weights straight from the packed u32 words. Written for correctness on every cubecl
//! runtime (llvmpipe included) rather than tuned for one GPU.

use burn::backend::TensorMetadata;
use burn::backend::cubecl::dtype_to_storage_type;
use burn::backend::ops::FloatTensorOps;
use burn::tensor::{DType, Shape, TensorData};
use burn_cubecl::CubeBackend;
use burn_cubecl::kernel::into_contiguous;
use burn_cubecl::ops::numeric::empty_device_dtype;
use burn_cubecl::tensor::CubeTensor;
use cubecl::prelude::*;

use super::nf4::NF4_CODEBOOK;
use super::op::{Nf4Ops, Nf4Shape};

/// Units per cube along the output columns.
const UNITS: u32 = 64;

/// The dequantised weight at flat index `e` (row-major `[rows, cols]`): element `2k` is the high
/// nibble of byte `k`, and byte `k` sits at bits `8·(k mod 4)` of word `k / 4`.
#[cube]
fn weight_at<F: Float>(
    packed: &Tensor<u32>,
    absmax: &Tensor<F>,
    codebook: &Tensor<F>,
    e: usize,
    blocksize: usize,
) -> F {
    let word = packed[e / 8];
    let shift = ((e / 2) % 4) * 8 + (1 - e % 2) * 4;
    let code = (word >> (shift as u32)) & 15u32;
    codebook[code as usize] * absmax[e / blocksize]
}

/// `out[i, j] = Σ_k a[i, k] · W(j·stride_out + k·stride_in)` over the flat weight index; unit
/// (j, i). The forward product walks a weight row (`stride_out = cols`, `stride_in = 1`), the
/// input gradient a weight column (`stride_out = 1`, `stride_in = cols`).
#[cube(launch)]
fn nf4_product_kernel<F: Float>(
    a: &Tensor<F>,
    packed: &Tensor<u32>,
    absmax: &Tensor<F>,
    codebook: &Tensor<F>,
    out: &mut Tensor<F>,
    n_out: usize,
    n_in: usize,
    stride_out: usize,
    stride_in: usize,
    blocksize: usize,
    #[define(F)] _dtype: ElemType,
) {
    let j = ABSOLUTE_POS_X as usize;
    let i = ABSOLUTE_POS_Y as usize;
    if j >= n_out {
        terminate!();
    }
    let mut acc = F::new(0.0);
    for k in 0..n_in {
        acc += a[i * n_in + k] * weight_at::<F>(packed, absmax, codebook, j * stride_out + k * stride_in, blocksize);
    }
    out[i * n_out + j] = acc;
}

/// Launches the forward (`transpose = false`, `a = x [m, cols]`) or the input-gradient product
/// (`a = g [m, rows]`).
fn run_cube(a: CubeTensor, packed: CubeTensor, absmax: CubeTensor, shape: Nf4Shape, transpose: bool) -> CubeTensor {
    assert_eq!(packed.dtype, DType::U32, "NF4 codes travel as u32 words");
    let dtype = a.dtype;
    assert_eq!(absmax.dtype, dtype, "NF4 absmax and activations share a float dtype");
    let a = into_contiguous(a);
    let packed = into_contiguous(packed);
    let absmax = into_contiguous(absmax);
    let m = a.shape().dims::<2>()[0];
    let (n_out, n_in, stride_out, stride_in) =
        if transpose { (shape.cols, shape.rows, 1, shape.cols) } else { (shape.rows, shape.cols, shape.cols, 1) };
    let client = a.client.clone();
    let device = a.device.clone();
    let codebook =
        CubeBackend::float_from_data(TensorData::new(NF4_CODEBOOK.to_vec(), [16]).convert_dtype(dtype), &device);
    let out = empty_device_dtype(client.clone(), device, Shape::new([m, n_out]), dtype);
    if m == 0 || n_out == 0 {
        return out;
    }
    nf4_product_kernel::launch(
        &client,
        CubeCount::Static((n_out as u32).div_ceil(UNITS), m as u32, 1),
        CubeDim::new_2d(UNITS, 1),
        a.into_tensor_arg(),
        packed.into_tensor_arg(),
        absmax.into_tensor_arg(),
        codebook.into_tensor_arg(),
        out.clone().into_tensor_arg(),
        n_out,
        n_in,
        stride_out,
        stride_in,
        shape.blocksize,
        dtype_to_storage_type(dtype),
    );
    out
}

impl Nf4Ops for CubeBackend {
    fn nf4_matmul(
        x: CubeTensor,
        packed: CubeTensor,
        absmax: CubeTensor,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> CubeTensor {
        run_cube(x, packed, absmax, Nf4Shape { rows, cols, blocksize }, false)
    }

    fn nf4_matmul_grad(
        g: CubeTensor,
        packed: CubeTensor,
        absmax: CubeTensor,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> CubeTensor {
        run_cube(g, packed, absmax, Nf4Shape { rows, cols, blocksize }, true)
    }
}
