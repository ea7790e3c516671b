//! The block-format product of [`super::ggml`] as a burn backend extension, and a block-format
//! matrix on a device. Only flex (and autodiff over it) runs it: [`crate::loading::Weights`]
//! keeps weights in blocks only on the CPU. The blocks travel as little-endian u32 words, as the
//! NF4 codes do (see [`super::tensor`]).

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{Autodiff, Backend, Flex, backend_extension};
use burn::tensor::{Bytes, DType, Device, Int, Shape, Tensor, TensorData};

use super::ggml::{BlockFormat, GgmlMatrix, GgmlView, ggml_matmul, ggml_matmul_grad_input};
use super::tensor::{pack_words, unpack_words};

/// Backends that multiply by weights in a block format.
#[backend_extension(Flex, Autodiff)]
pub trait GgmlOps: Backend {
    /// `x [m, cols] · Wᵀ → [m, rows]`; `blocks` holds the matrix's blocks as little-endian u32
    /// words, `format` is [`BlockFormat`]'s code.
    fn ggml_matmul(
        x: FloatTensor<Self>,
        blocks: IntTensor<Self>,
        format: usize,
        rows: usize,
        cols: usize,
    ) -> FloatTensor<Self>;

    /// `g [m, rows] · W → [m, cols]`, the input gradient.
    fn ggml_matmul_grad(
        g: FloatTensor<Self>,
        blocks: IntTensor<Self>,
        format: usize,
        rows: usize,
        cols: usize,
    ) -> FloatTensor<Self>;
}

/// The shape and format of a block matrix, passed beside its words.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct BlockShape {
    format: BlockFormat,
    rows: usize,
    cols: usize,
}

impl BlockShape {
    fn of(format: usize, rows: usize, cols: usize) -> Self {
        let format = BlockFormat::from_code(format).expect("a code made by BlockFormat::code");
        BlockShape { format, rows, cols }
    }
}

fn run_flex(a: FlexTensor, blocks: &FlexTensor, shape: BlockShape, transpose: bool) -> FlexTensor {
    let (a_cols, out_cols) = if transpose { (shape.rows, shape.cols) } else { (shape.cols, shape.rows) };
    let a = a.to_contiguous();
    let values: &[f32] = a.storage::<f32>();
    let m = values.len() / a_cols;
    let view = GgmlView {
        format: shape.format,
        bytes: bytemuck::cast_slice(blocks.storage::<u32>()),
        rows: shape.rows,
        cols: shape.cols,
    };
    let mut out = vec![0f32; m * out_cols];
    if transpose {
        ggml_matmul_grad_input(view, values, m, &mut out);
    } else {
        ggml_matmul(view, values, m, &mut out);
    }
    FlexTensor::new(Bytes::from_elems(out), Layout::contiguous(Shape::new([m, out_cols])), DType::F32)
}

impl GgmlOps for Flex {
    fn ggml_matmul(x: FlexTensor, blocks: FlexTensor, format: usize, rows: usize, cols: usize) -> FlexTensor {
        run_flex(x, &blocks, BlockShape::of(format, rows, cols), false)
    }

    fn ggml_matmul_grad(g: FlexTensor, blocks: FlexTensor, format: usize, rows: usize, cols: usize) -> FlexTensor {
        run_flex(g, &blocks, BlockShape::of(format, rows, cols), true)
    }
}

#[derive(Debug)]
struct GgmlBackward;

impl<B: GgmlOps> Backward<B, 1> for GgmlBackward {
    type State = (IntTensor<B>, usize, usize, usize);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let (blocks, format, rows, cols) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| B::ggml_matmul_grad(grad, blocks, format, rows, cols));
    }
}

impl<B: GgmlOps, C: CheckpointStrategy> GgmlOps for Autodiff<B, C> {
    fn ggml_matmul(
        x: FloatTensor<Self>,
        blocks: IntTensor<Self>,
        format: usize,
        rows: usize,
        cols: usize,
    ) -> FloatTensor<Self> {
        match GgmlBackward.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let out = B::ggml_matmul(x.primitive().clone(), blocks.clone(), format, rows, cols);
                prep.finish((blocks, format, rows, cols), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::ggml_matmul(x.into_primitive(), blocks, format, rows, cols)),
        }
    }

    fn ggml_matmul_grad(
        g: FloatTensor<Self>,
        blocks: IntTensor<Self>,
        format: usize,
        rows: usize,
        cols: usize,
    ) -> FloatTensor<Self> {
        let out = B::ggml_matmul_grad(g.into_primitive(), blocks, format, rows, cols);
        <Self as burn::backend::AutodiffBackend>::from_inner(out)
    }
}

/// A block-format weight `[rows, cols]` on a (CPU) device.
#[derive(Debug, Clone)]
pub struct GgmlTensor {
    words: Tensor<1, Int>,
    format: BlockFormat,
    rows: usize,
    cols: usize,
}

impl GgmlTensor {
    /// Uploads `m` to `device`.
    pub fn new(m: &GgmlMatrix, device: &Device) -> Self {
        let words = pack_words(&m.bytes);
        let n = words.len();
        let words = Tensor::<1, Int>::from_data(TensorData::new(words, [n]), (device, DType::U32));
        GgmlTensor { words, format: m.format, rows: m.rows, cols: m.cols }
    }

    /// Output features.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The device holding the weight.
    pub fn device(&self) -> Device {
        self.words.device()
    }

    /// `x [m, cols] · Wᵀ → [m, rows]`, differentiable in `x`.
    pub fn matmul_t(&self, x: Tensor<2>) -> Tensor<2> {
        let words = self.words.clone().into_dispatch();
        Tensor::from_dispatch(<burn::backend::Dispatch as GgmlOps>::ggml_matmul(
            x.into_dispatch(),
            words,
            self.format.code(),
            self.rows,
            self.cols,
        ))
    }

    /// The matrix, read back to the host.
    pub fn to_matrix(&self) -> GgmlMatrix {
        let words: Vec<u32> = self.words.clone().into_data().convert::<u32>().try_into_vec().expect("u32 words");
        let mut bytes = unpack_words(&words);
        bytes.truncate(self.format.matrix_bytes(self.rows, self.cols).expect("checked when the matrix was made"));
        GgmlMatrix { format: self.format, rows: self.rows, cols: self.cols, bytes }
    }
}
