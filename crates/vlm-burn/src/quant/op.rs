//! NF4 matmul as a burn backend extension: `y = x · dequant(W)ᵀ` without ever materialising
//! the float weight. The flex implementation runs the CPU kernels of [`super::kernel`]
//! directly on flex's storage (no copies of the packed weight); with the `wgpu` feature the
//! CubeCL kernels of `super::cube` serve every cubecl runtime, fused or not; the autodiff
//! implementation gives the input gradient `g · dequant(W)` (the base stays frozen, so the
//! weight has none). The packed codes travel as little-endian u32 words (see [`super::tensor`]).

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{Autodiff, Backend, Flex, backend_extension};
use burn::tensor::{Bytes, DType, Shape};

use super::kernel::{Nf4View, nf4_matmul, nf4_matmul_grad_input};

/// The shape of a packed NF4 matrix, passed beside its tensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nf4Shape {
    /// Output features.
    pub rows: usize,
    /// Input features.
    pub cols: usize,
    /// Elements per absmax block.
    pub blocksize: usize,
}

// The flex kernels read the u32 words as the bnb byte stream.
const _: () = assert!(cfg!(target_endian = "little"), "NF4 words are read as little-endian bytes");

/// Backends that multiply by packed NF4 weights.
#[backend_extension(Flex, Autodiff, Cube: cfg(feature = "wgpu"), Fusion: cfg(feature = "wgpu"))]
pub trait Nf4Ops: Backend {
    /// `x [m, cols] · dequant(W)ᵀ → [m, rows]`; `packed` holds the bnb-order codes as
    /// little-endian u32 words, `absmax` the decoded f32 scale of every block.
    #[fusion(dtype = x, shape = output_shape(x, rows))]
    fn nf4_matmul(
        x: FloatTensor<Self>,
        packed: IntTensor<Self>,
        absmax: FloatTensor<Self>,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> FloatTensor<Self>;

    /// `g [m, rows] · dequant(W) → [m, cols]`, the input gradient.
    #[fusion(dtype = g, shape = output_shape(g, cols))]
    fn nf4_matmul_grad(
        g: FloatTensor<Self>,
        packed: IntTensor<Self>,
        absmax: FloatTensor<Self>,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> FloatTensor<Self>;
}

/// `[m, _]` becomes `[m, n]`.
#[cfg_attr(not(feature = "wgpu"), allow(dead_code))]
fn output_shape(input: &Shape, n: &usize) -> Shape {
    Shape::new([input.dims::<2>()[0], *n])
}

/// Runs a kernel over flex tensors: `a` is `[m, a_cols]`, the result `[m, out_cols]`.
fn run_flex(a: FlexTensor, packed: &FlexTensor, absmax: &FlexTensor, shape: Nf4Shape, transpose: bool) -> FlexTensor {
    let (a_cols, out_cols) = if transpose { (shape.rows, shape.cols) } else { (shape.cols, shape.rows) };
    let a = a.to_contiguous();
    let values: &[f32] = a.storage::<f32>();
    let m = values.len() / a_cols;
    let view = Nf4View {
        packed: bytemuck::cast_slice(packed.storage::<u32>()),
        absmax: absmax.storage::<f32>(),
        rows: shape.rows,
        cols: shape.cols,
        blocksize: shape.blocksize,
    };
    let mut out = vec![0f32; m * out_cols];
    if transpose {
        nf4_matmul_grad_input(view, values, m, &mut out);
    } else {
        nf4_matmul(view, values, m, &mut out);
    }
    FlexTensor::new(Bytes::from_elems(out), Layout::contiguous(Shape::new([m, out_cols])), DType::F32)
}

impl Nf4Ops for Flex {
    fn nf4_matmul(
        x: FlexTensor,
        packed: FlexTensor,
        absmax: FlexTensor,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> FlexTensor {
        run_flex(x, &packed, &absmax, Nf4Shape { rows, cols, blocksize }, false)
    }

    fn nf4_matmul_grad(
        g: FlexTensor,
        packed: FlexTensor,
        absmax: FlexTensor,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> FlexTensor {
        run_flex(g, &packed, &absmax, Nf4Shape { rows, cols, blocksize }, true)
    }
}

#[derive(Debug)]
struct Nf4Backward;

impl<B: Nf4Ops> Backward<B, 1> for Nf4Backward {
    type State = (IntTensor<B>, FloatTensor<B>, Nf4Shape);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let (packed, absmax, s) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| {
            B::nf4_matmul_grad(grad, packed, absmax, s.rows, s.cols, s.blocksize)
        });
    }
}

impl<B: Nf4Ops, C: CheckpointStrategy> Nf4Ops for Autodiff<B, C> {
    fn nf4_matmul(
        x: FloatTensor<Self>,
        packed: IntTensor<Self>,
        absmax: FloatTensor<Self>,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> FloatTensor<Self> {
        let absmax = absmax.into_primitive();
        let shape = Nf4Shape { rows, cols, blocksize };
        match Nf4Backward.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let out = B::nf4_matmul(x.primitive().clone(), packed.clone(), absmax.clone(), rows, cols, blocksize);
                prep.finish((packed, absmax, shape), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::nf4_matmul(x.into_primitive(), packed, absmax, rows, cols, blocksize))
            }
        }
    }

    fn nf4_matmul_grad(
        g: FloatTensor<Self>,
        packed: IntTensor<Self>,
        absmax: FloatTensor<Self>,
        rows: usize,
        cols: usize,
        blocksize: usize,
    ) -> FloatTensor<Self> {
        let absmax = absmax.into_primitive();
        let out = B::nf4_matmul_grad(g.into_primitive(), packed, absmax, rows, cols, blocksize);
        <Self as burn::backend::AutodiffBackend>::from_inner(out)
    }
}
