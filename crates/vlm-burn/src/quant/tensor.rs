//! An NF4 matrix on a device, ready for [`super::op`]: the packed codes as little-endian u32
//! words (a dtype every backend stores; WGSL has no byte type), the f32 absmax of every block and
//! the matrix shape.

use burn::backend::Dispatch;
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::tensor::{DType, Device, Int, Tensor, TensorData};

use super::nf4::{Absmax, Nf4Matrix};
use super::op::{Nf4Ops, Nf4Shape};

/// [`Nf4Ops::nf4_matmul`] or [`Nf4Ops::nf4_matmul_grad`] on the dispatch backend.
type Nf4Product =
    fn(FloatTensor<Dispatch>, IntTensor<Dispatch>, FloatTensor<Dispatch>, usize, usize, usize) -> FloatTensor<Dispatch>;

/// A packed NF4 weight `[rows, cols]` living on a device.
#[derive(Debug, Clone)]
pub struct Nf4Tensor {
    packed: Tensor<1, Int>,
    absmax: Tensor<1>,
    shape: Nf4Shape,
}

impl Nf4Tensor {
    /// Uploads a quantised matrix to `device`.
    pub fn new(m: &Nf4Matrix, device: &Device) -> Self {
        let words = pack_words(&m.packed);
        let n = words.len();
        let packed = Tensor::<1, Int>::from_data(TensorData::new(words, [n]), (device, DType::U32));
        let absmax = m.absmax_f32();
        let n = absmax.len();
        let absmax = Tensor::<1>::from_data(TensorData::new(absmax, [n]), device);
        Nf4Tensor { packed, absmax, shape: Nf4Shape { rows: m.rows, cols: m.cols, blocksize: m.blocksize } }
    }

    /// Rows (output features), columns (input features) and block size.
    pub fn shape(&self) -> Nf4Shape {
        self.shape
    }

    /// The device holding the weight.
    pub fn device(&self) -> Device {
        self.absmax.device()
    }

    /// `x [m, cols] · dequant(W)ᵀ → [m, rows]`, differentiable in `x`.
    pub fn matmul_t(&self, x: Tensor<2>) -> Tensor<2> {
        self.product(x, <Dispatch as Nf4Ops>::nf4_matmul)
    }

    /// `g [m, rows] · dequant(W) → [m, cols]` (the input gradient of [`Self::matmul_t`]).
    pub fn matmul(&self, g: Tensor<2>) -> Tensor<2> {
        self.product(g, <Dispatch as Nf4Ops>::nf4_matmul_grad)
    }

    fn product(&self, a: Tensor<2>, op: Nf4Product) -> Tensor<2> {
        let Nf4Shape { rows, cols, blocksize } = self.shape;
        Tensor::from_dispatch(op(
            a.into_dispatch(),
            self.packed.clone().into_dispatch(),
            self.absmax.clone().into_dispatch(),
            rows,
            cols,
            blocksize,
        ))
    }

    /// Bytes the packed words and the absmax take.
    pub fn bytes(&self) -> usize {
        4 * (self.packed.shape().num_elements() + self.absmax.shape().num_elements())
    }

    /// The packed words and the absmax as host data, to move them (see [`Self::with_data`]).
    pub fn data(&self) -> [TensorData; 2] {
        [self.packed.clone().into_data(), self.absmax.clone().into_data()]
    }

    /// The same matrix with its packed words and absmax replaced by `data` (as [`Self::data`]
    /// gave them, now stored elsewhere), on the device it lives on.
    pub fn with_data(&self, [packed, absmax]: [TensorData; 2]) -> Self {
        let device = self.device();
        Nf4Tensor {
            packed: Tensor::<1, Int>::from_data(packed, (&device, DType::U32)),
            absmax: Tensor::<1>::from_data(absmax, &device),
            shape: self.shape,
        }
    }

    /// The matrix, read back to the host (absmax as plain f32).
    pub fn to_matrix(&self) -> Nf4Matrix {
        let packed = self.packed_bytes();
        let scales: Vec<f32> = self.absmax.clone().into_data().convert::<f32>().try_into_vec().expect("f32 scales");
        Nf4Matrix {
            rows: self.shape.rows,
            cols: self.shape.cols,
            blocksize: self.shape.blocksize,
            packed,
            absmax: Absmax::Plain(scales),
            source_dtype: "float32".into(),
        }
    }

    /// The packed codes, read back to the host as the bnb byte stream.
    fn packed_bytes(&self) -> Vec<u8> {
        let words: Vec<u32> = self.packed.clone().into_data().convert::<u32>().try_into_vec().expect("u32 words");
        let mut bytes = unpack_words(&words);
        bytes.truncate((self.shape.rows * self.shape.cols).div_ceil(2));
        bytes
    }

    /// The matrices stacked along the rows, when that keeps the packing as is: equal columns
    /// and block size, and every part holding whole blocks and whole bytes. `None` otherwise.
    pub fn stack_rows(parts: &[Nf4Tensor]) -> Option<Nf4Tensor> {
        let first = parts.first()?.shape;
        let aligned = parts.iter().all(|p| {
            let n = p.shape.rows * p.shape.cols;
            p.shape.cols == first.cols
                && p.shape.blocksize == first.blocksize
                && n % p.shape.blocksize == 0
                && n % 2 == 0
        });
        if !aligned {
            return None;
        }
        // Joined on the host: the parts' words need not end on a word boundary.
        let device = parts[0].absmax.device();
        let mut bytes = Vec::new();
        for p in parts {
            bytes.extend(p.packed_bytes());
        }
        let words = pack_words(&bytes);
        let n = words.len();
        let packed = Tensor::<1, Int>::from_data(TensorData::new(words, [n]), (&device, DType::U32));
        let absmax = Tensor::cat(parts.iter().map(|p| p.absmax.clone()).collect(), 0);
        let rows = parts.iter().map(|p| p.shape.rows).sum();
        Some(Nf4Tensor { packed, absmax, shape: Nf4Shape { rows, ..first } })
    }
}

/// Bytes as little-endian u32 words, the last one zero-padded.
pub(super) fn pack_words(bytes: &[u8]) -> Vec<u32> {
    bytes
        .chunks(4)
        .map(|c| {
            let mut word = [0u8; 4];
            word[..c.len()].copy_from_slice(c);
            u32::from_le_bytes(word)
        })
        .collect()
}

/// The bytes of little-endian u32 words.
pub(super) fn unpack_words(words: &[u32]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_keep_byte_order_and_pad_the_tail() {
        let bytes = [1u8, 2, 3, 4, 5, 6];
        let words = pack_words(&bytes);
        assert_eq!(words, vec![0x0403_0201, 0x0000_0605]);
        assert_eq!(&unpack_words(&words)[..6], &bytes);
    }
}
