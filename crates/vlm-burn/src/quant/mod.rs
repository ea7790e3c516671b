//! 4-bit NF4 weights as bitsandbytes (QLoRA) makes them: bit-exact quantisation and
//! (de)serialisation in [`nf4`], CPU matmul kernels on the packed codes in [`kernel`].

pub mod kernel;
pub mod checkpoint;
pub mod nf4;
pub mod op;

pub use kernel::{kernel_name, nf4_matmul, nf4_matmul_grad_input, nf4_matmul_portable, Nf4View};
pub use nf4::{dynamic_map_signed, Absmax, BnbParts, Nf4Matrix, Nf4Params, NF4_CODEBOOK};
