//! Training operations fused into one step each, with their backward passes written out: on
//! the CPU, burn's autodiff runs a chain of element-wise tensor operations (each a pass over
//! memory, each recorded and walked back) where one loop does. They run on flex in f32; the
//! layers fall back to the composed operations elsewhere.

pub mod attention;
pub mod cross_entropy;
mod gemm;

pub use attention::{causal_attention, causal_attention_available};
pub use cross_entropy::{cross_entropy_available, cross_entropy_sum};
