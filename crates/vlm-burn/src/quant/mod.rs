//! 4-bit NF4 weights as bitsandbytes (QLoRA) makes them: bit-exact quantisation in [`nf4`], the
//! checkpoint format both ways in [`bnb`], CPU matmul kernels on the packed codes in [`kernel`],
//! the matmul as a burn op in [`op`] (CubeCL kernels in `cube` with the `wgpu` feature), and a
//! matrix on a device in [`tensor`]. llama.cpp's Q4_0, Q4_1 and Q8_0 blocks are decoded and
//! multiplied as stored in [`ggml`], with their burn op and device matrix in [`ggml_op`]. The f32
//! GEMV that decode steps use for dense weights is in [`dense`].

pub mod bnb;
#[cfg(feature = "wgpu")]
mod cube;
pub mod dense;
pub mod ggml;
pub mod ggml_op;
pub mod kernel;
pub mod nf4;
pub mod op;
pub mod tensor;

pub use bnb::BnbParts;
pub use kernel::{Nf4View, kernel_name, nf4_matmul, nf4_matmul_grad_input, nf4_matmul_portable};
pub use nf4::{Absmax, NF4_CODEBOOK, Nf4Matrix, Nf4Params, dynamic_map_signed};
pub use tensor::Nf4Tensor;
