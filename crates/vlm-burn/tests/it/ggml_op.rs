//! GGUF block weights inside burn: the op on flex, and its autodiff input gradient, against dense
//! matmuls on the decoded weights, for every block format and the GEMV, row-blocked and panel
//! paths.

use crate::common::max_abs_diff;

use burn::tensor::{Device, Distribution, Tensor, TensorData};
use vlm_burn::quant::ggml::{BLOCK, BlockFormat, GgmlMatrix};
use vlm_burn::quant::ggml_op::GgmlTensor;

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap()
}

/// Blocks with varied scales, minimums and codes.
fn blocks(format: BlockFormat, rows: usize, cols: usize) -> GgmlMatrix {
    let mut bytes = Vec::new();
    for b in 0..rows * cols / BLOCK {
        bytes.extend(half::f16::from_f32(0.001 * (b % 17) as f32 - 0.008).to_le_bytes());
        let header = if format == BlockFormat::Q4_1 {
            bytes.extend(half::f16::from_f32(-0.002 * (b % 5) as f32).to_le_bytes());
            4
        } else {
            2
        };
        bytes.extend((header..format.block_bytes()).map(|i| (b * 131 + i * 29) as u8));
    }
    GgmlMatrix::new(format, rows, cols, bytes).unwrap()
}

#[test]
fn the_op_and_its_input_gradient_equal_dense_matmuls_on_the_decoded_weights() {
    let device = Device::flex();
    for format in [BlockFormat::Q4_0, BlockFormat::Q4_1, BlockFormat::Q8_0] {
        for (rows, cols, m) in [(97, 64, 1), (64, 96, 3), (48, 128, 20)] {
            let matrix = blocks(format, rows, cols);
            let op = GgmlTensor::new(&matrix, &device);
            let dense = Tensor::<2>::from_data(TensorData::new(matrix.dequantize(), [rows, cols]), &device);
            let x = Tensor::<2>::random([m, cols], Distribution::Normal(0.0, 1.0), &device);
            let y = host(op.matmul_t(x.clone()));
            let err = max_abs_diff("forward", &y, &host(x.clone().matmul(dense.clone().transpose())));
            assert!(err < 1e-5, "{format:?} {rows}×{cols}, m = {m}: forward max |Δ| {err}");

            let c = Tensor::<2>::random([m, rows], Distribution::Normal(0.0, 1.0), &device);
            let xt = x.autodiff().require_grad();
            let grads = (op.matmul_t(xt.clone()) * c.clone().autodiff()).sum().backward();
            let gx = host(xt.grad(&grads).expect("x gets a gradient"));
            let err = max_abs_diff("grad_x", &gx, &host(c.matmul(dense)));
            assert!(err < 1e-5, "{format:?} {rows}×{cols}, m = {m}: grad_x max |Δ| {err}");
        }
    }
}
