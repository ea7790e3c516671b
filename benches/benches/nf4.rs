//! NF4 matmul (`vlm_burn::quant::nf4_matmul`, AVX2+FMA where present) beside burn flex's f32
//! `x.matmul(w_t)` (weight stored `[out, in]` and viewed transposed, as `nn::Linear` does), for
//! GEMV (m = 1, decode) and GEMM (m = 64, 256 and 1,024: prefill and training) at the SmolLM2
//! shapes `[out, in]` =
//! 1536×576, 576×1536 and the 49152×576 head; the input-gradient product
//! (`nf4_matmul_grad_input`, `g · W`, beside flex's `g.matmul(w)`) at the two layer shapes; NF4
//! quantisation of the head; and the
//! machine's read bandwidth in the same run (a 1 GiB buffer summed on every core), so that the
//! GEMV throughputs can be read against it. Throughput is weight bytes read per call.

use std::hint::black_box;

use burn::tensor::{Device, Tensor, TensorData};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use mmbt_benches::{read_pass, values};
use vlm_burn::quant::{Nf4Matrix, Nf4Params, Nf4View, kernel_name, nf4_matmul, nf4_matmul_grad_input};

const SHAPES: [(usize, usize); 3] = [(1536, 576), (576, 1536), (49152, 576)];

fn matmul(c: &mut Criterion) {
    let device = Device::flex();
    let mut group = c.benchmark_group(format!("nf4_matmul_{}", kernel_name()));
    group.sample_size(20);
    for (rows, cols) in SHAPES {
        let w = values(rows * cols, rows as u64, 0.02);
        let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default()).expect("finite weights");
        let absmax = q.absmax_f32();
        let view = Nf4View::new(&q.packed, &absmax, rows, cols, q.blocksize).expect("consistent view");
        let w_t: Tensor<2> = Tensor::<2>::from_data(TensorData::new(w, [rows, cols]), &device).transpose();
        // The 49152-row head stops at m = 64: prefill and training need its logits for a few
        // rows only, and m = 1024 would take seconds a call.
        let ms: &[usize] = if rows > 4096 { &[1, 64] } else { &[1, 64, 256, 1024] };
        for &m in ms {
            let x = values(m * cols, 7, 1.0);
            let xt: Tensor<2> = Tensor::from_data(TensorData::new(x.clone(), [m, cols]), &device);
            let mut out = vec![0.0f32; m * rows];
            let shape = format!("{m}x{cols}·{cols}x{rows}");
            group.throughput(Throughput::Bytes((q.packed.len() + 4 * absmax.len()) as u64));
            group.bench_function(BenchmarkId::new("nf4", &shape), |b| {
                b.iter(|| {
                    nf4_matmul(view, &x, m, &mut out);
                    black_box(&out);
                })
            });
            group.throughput(Throughput::Bytes((rows * cols * 4) as u64));
            group.bench_function(BenchmarkId::new("f32_flex", &shape), |b| {
                b.iter(|| black_box(xt.clone().matmul(w_t.clone()).into_data()))
            });
        }
    }
    group.finish();
}

fn grad_input(c: &mut Criterion) {
    let device = Device::flex();
    let mut group = c.benchmark_group(format!("nf4_grad_input_{}", kernel_name()));
    group.sample_size(10);
    for (rows, cols) in &SHAPES[..2] {
        let (rows, cols) = (*rows, *cols);
        let w = values(rows * cols, rows as u64 + 1, 0.02);
        let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default()).expect("finite weights");
        let absmax = q.absmax_f32();
        let view = Nf4View::new(&q.packed, &absmax, rows, cols, q.blocksize).expect("consistent view");
        let wt: Tensor<2> = Tensor::<2>::from_data(TensorData::new(w, [rows, cols]), &device);
        for m in [64usize, 256, 1024] {
            let g = values(m * rows, 11, 1.0);
            let gt: Tensor<2> = Tensor::from_data(TensorData::new(g.clone(), [m, rows]), &device);
            let mut out = vec![0.0f32; m * cols];
            let shape = format!("{m}x{rows}·{rows}x{cols}");
            group.throughput(Throughput::Elements((2 * m * rows * cols) as u64));
            group.bench_function(BenchmarkId::new("nf4", &shape), |b| {
                b.iter(|| {
                    nf4_matmul_grad_input(view, &g, m, &mut out);
                    black_box(&out);
                })
            });
            group.bench_function(BenchmarkId::new("f32_flex", &shape), |b| {
                b.iter(|| black_box(gt.clone().matmul(wt.clone()).into_data()))
            });
        }
    }
    group.finish();
}

fn quantize(c: &mut Criterion) {
    let (rows, cols) = (49152, 576);
    let w = values(rows * cols, 3, 0.02);
    let mut group = c.benchmark_group("nf4_quantize");
    group.sample_size(10);
    group.throughput(Throughput::Elements((rows * cols) as u64));
    group.bench_function("49152x576_double_quant", |b| {
        b.iter(|| black_box(Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default()).expect("finite")))
    });
    group.finish();
}

fn bandwidth(c: &mut Criterion) {
    let buf = vec![1.0f32; (1 << 30) / 4];
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut group = c.benchmark_group("memory");
    group.sample_size(10);
    group.throughput(Throughput::Bytes((buf.len() * 4) as u64));
    group.bench_function(format!("read_1GiB_{threads}_threads"), |b| b.iter(|| read_pass(&buf, threads)));
    group.finish();
}

criterion_group!(benches, bandwidth, matmul, grad_input, quantize);
criterion_main!(benches);
