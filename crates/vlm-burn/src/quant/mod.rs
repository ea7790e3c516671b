//! 4-bit NF4 weights as bitsandbytes (QLoRA) makes them: bit-exact quantisation and
//! (de)serialisation in [`nf4`], CPU matmul kernels on the packed codes in [`kernel`].

pub mod checkpoint;
pub mod kernel;
pub mod nf4;
pub mod op;

pub use kernel::{Nf4View, kernel_name, nf4_matmul, nf4_matmul_grad_input, nf4_matmul_portable};
pub use nf4::{Absmax, BnbParts, NF4_CODEBOOK, Nf4Matrix, Nf4Params, dynamic_map_signed};
