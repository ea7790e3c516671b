//! `bt-bench-nf4`: in one run, the machine's read bandwidth, the NF4 GEMV, the GEMVs on GGUF's
//! Q4_1 and Q8_0 blocks, burn flex's f32 GEMV and mmbt's own (where the CPU has AVX-512) on one
//! matrix (by default the 576-in × 49152-out SmolLM2 output head), each as weight bytes read per
//! GEMV over the median time; mmbt's f32 GEMV and the bandwidth also with the matrix and the
//! buffer on transparent huge pages, as a loaded model's dense weights are, in alternate calls
//! with the small-page copies. With `--layers N`, also one decode step's products: N layers of
//! SmolLM2-135M's shapes and the head, one product after another from memory (as decode streams
//! them), in NF4 and in f32, both on huge pages. Run in release on a quiet machine:
//! `cargo run --release -p mmbt-benches --bin bt-bench-nf4 -- --json`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use anyhow::{Result, ensure};
use burn::tensor::{Device, Tensor, TensorData};
use clap::Parser;
use mmbt_benches::{read_pass, values};
use vlm_burn::loading::huge_pages::onto_huge_pages;
use vlm_burn::quant::dense::{dense_gemv, dense_gemv_available};
use vlm_burn::quant::ggml::{BLOCK, BlockFormat, GgmlMatrix, ggml_matmul};
use vlm_burn::quant::{Nf4Matrix, Nf4Params, Nf4View, kernel_name, nf4_matmul};

/// Compare the NF4 GEMV with the f32 GEMV and the memory bandwidth.
#[derive(Debug, Parser)]
struct Args {
    /// Output features of the matrix (rows of the `[out, in]` weight).
    #[arg(long, default_value_t = HEAD_SHAPE.0)]
    out_features: usize,
    /// Input features.
    #[arg(long, default_value_t = HEAD_SHAPE.1)]
    in_features: usize,
    /// Timed GEMVs per path (the median is reported), after 5 warm-up calls.
    #[arg(long, default_value_t = 51)]
    runs: usize,
    /// Buffer size of the bandwidth measurement, MiB (well above the last-level cache).
    #[arg(long, default_value_t = 1024)]
    bandwidth_mib: usize,
    /// Threads of the bandwidth measurement (default: all cores, as rayon's pool for the NF4
    /// kernel and flex use; set `RAYON_NUM_THREADS` to change the NF4 kernel's).
    #[arg(long)]
    threads: Option<usize>,
    /// Also time one decode step's products: this many layers of SmolLM2-135M's matrices
    /// (q/k/v, o, gate/up, down) and its output head, each product after the one before, the
    /// whole set (≈ 2 MB of NF4 and 14 MB of f32 a layer) far above the last-level cache for the
    /// model's 30 layers, so each product reads its weight from memory as a decode step does.
    #[arg(long)]
    layers: Option<usize>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// SmolLM2-135M's products of one layer in a decode step, `[out, in]`: the fused q/k/v, the
/// attention output, the fused gate/up and the down projection.
const LAYER_SHAPES: [(usize, usize); 4] = [(960, 576), (576, 576), (3072, 576), (576, 1536)];
/// SmolLM2-135M's output head, `[out, in]`.
const HEAD_SHAPE: (usize, usize) = (49152, 576);

/// Median times of one pass over a decode step's products (`--layers`), in NF4 and in f32 (the
/// latter only where mmbt's f32 GEMV runs), and the weight bytes each pass reads.
struct StepPass {
    nf4: Duration,
    nf4_bytes: usize,
    dense: Option<(Duration, usize)>,
}

fn step_pass(layers: usize, runs: usize) -> Result<StepPass> {
    let shapes: Vec<(usize, usize)> =
        (0..layers).flat_map(|_| LAYER_SHAPES).chain(std::iter::once(HEAD_SHAPE)).collect();
    let dense_available = dense_gemv_available();
    // Every matrix's codes and absmax side by side in one huge-page mapping, and every f32
    // matrix in another, as a loaded model keeps its weights.
    let (mut nf4_parts, mut dense_parts, mut blocksizes) = (Vec::new(), Vec::new(), Vec::new());
    for (i, &(rows, cols)) in shapes.iter().enumerate() {
        let w = values(rows * cols, 10 + i as u64, 0.02);
        let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default())?;
        let absmax = q.absmax_f32();
        let packed_len = q.packed.len();
        nf4_parts.push(TensorData::new(q.packed, [packed_len]));
        nf4_parts.push(TensorData::new(absmax.clone(), [absmax.len()]));
        blocksizes.push(q.blocksize);
        if dense_available {
            dense_parts.push(TensorData::new(w, [rows * cols]));
        }
    }
    let nf4_parts = onto_huge_pages(nf4_parts);
    let dense_parts = onto_huge_pages(dense_parts);
    let views = nf4_parts
        .chunks_exact(2)
        .zip(shapes.iter().zip(&blocksizes))
        .map(|(parts, (&(rows, cols), &blocksize))| {
            let packed = parts[0].as_slice::<u8>().map_err(|e| anyhow::anyhow!("{e:?}"))?;
            Ok(Nf4View::new(packed, as_f32(&parts[1])?, rows, cols, blocksize)?)
        })
        .collect::<Result<Vec<_>>>()?;
    let nf4_bytes = views.iter().map(|v| v.packed.len() + 4 * v.absmax.len()).sum();
    let xs: Vec<Vec<f32>> = shapes.iter().map(|&(_, cols)| values(cols, 2, 1.0)).collect();
    let mut outs: Vec<Vec<f32>> = shapes.iter().map(|&(rows, _)| vec![0.0f32; rows]).collect();
    let nf4_time = time(runs, || {
        for ((view, x), out) in views.iter().zip(&xs).zip(outs.iter_mut()) {
            nf4_matmul(*view, x, 1, out);
        }
        black_box(&outs);
    });
    let dense = if dense_available {
        let weights = dense_parts.iter().map(as_f32).collect::<Result<Vec<_>>>()?;
        let bytes = weights.iter().map(|w| 4 * w.len()).sum();
        let t = time(runs, || {
            for ((w, &(rows, cols)), (x, out)) in weights.iter().zip(&shapes).zip(xs.iter().zip(outs.iter_mut())) {
                dense_gemv(w, rows, cols, x, out);
            }
            black_box(&outs);
        });
        Some((t, bytes))
    } else {
        None
    };
    Ok(StepPass { nf4: nf4_time, nf4_bytes, dense })
}

fn median(mut samples: Vec<Duration>) -> Duration {
    samples.sort();
    samples[samples.len() / 2]
}

fn time(runs: usize, mut f: impl FnMut() + Send) -> Duration {
    // On one of rayon's workers, as a decode step runs: the kernels' parallel loops then start
    // without handing work over from a thread outside the pool.
    rayon::scope(|_| {
        for _ in 0..5 {
            f();
        }
        median(
            (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    f();
                    t.elapsed()
                })
                .collect(),
        )
    })
}

/// Median times of `f` and `g`, called in turn (each pair on the same stretch of the host), after
/// 5 warm-up calls of each.
fn time_alternately(runs: usize, mut f: impl FnMut() + Send, mut g: impl FnMut() + Send) -> (Duration, Duration) {
    rayon::scope(|_| {
        for _ in 0..5 {
            f();
            g();
        }
        let (mut tf, mut tg) = (Vec::with_capacity(runs), Vec::with_capacity(runs));
        for _ in 0..runs {
            let t = Instant::now();
            f();
            tf.push(t.elapsed());
            let t = Instant::now();
            g();
            tg.push(t.elapsed());
        }
        (median(tf), median(tg))
    })
}

/// `values` moved onto transparent huge pages (where the system gives them); read them with
/// `as_slice`.
fn on_huge_pages(values: Vec<f32>) -> TensorData {
    let n = values.len();
    onto_huge_pages(vec![TensorData::new(values, [n])]).remove(0)
}

fn as_f32(data: &TensorData) -> Result<&[f32]> {
    data.as_slice::<f32>().map_err(|e| anyhow::anyhow!("{e:?}"))
}

/// A `rows × cols` matrix of `format` blocks with small scales and varied codes (the GEMV's speed
/// does not depend on the values).
fn blocks(format: BlockFormat, rows: usize, cols: usize) -> Result<GgmlMatrix> {
    // f16 0.01 and −0.5, little endian.
    let (d, min) = ([0x1F, 0x21], [0x00, 0xB8]);
    let mut bytes = Vec::with_capacity(rows * cols / BLOCK * format.block_bytes());
    for b in 0..rows * cols / BLOCK {
        bytes.extend(d);
        let header = if format == BlockFormat::Q4_1 { 4 } else { 2 };
        if header == 4 {
            bytes.extend(min);
        }
        bytes.extend((header..format.block_bytes()).map(|i| (b * 31 + i * 7) as u8));
    }
    Ok(GgmlMatrix::new(format, rows, cols, bytes)?)
}

/// Read bandwidth, bytes/s, of a buffer on small pages and of one on huge pages (in alternate
/// passes): every core sums its share of the buffer.
fn read_bandwidth(mib: usize, threads: usize, runs: usize) -> Result<(f64, f64)> {
    let buf = vec![1.0f32; mib * (1 << 20) / 4];
    let huge = on_huge_pages(buf.clone());
    let huge = as_f32(&huge)?;
    let (small, large) = time_alternately(
        runs,
        || {
            black_box(read_pass(&buf, threads));
        },
        || {
            black_box(read_pass(huge, threads));
        },
    );
    let bytes = (buf.len() * 4) as f64;
    Ok((bytes / small.as_secs_f64(), bytes / large.as_secs_f64()))
}

fn main() -> Result<()> {
    let args = Args::parse();
    ensure!(args.runs > 0 && args.out_features > 0 && args.in_features > 0, "sizes and runs must be positive");
    let (rows, cols) = (args.out_features, args.in_features);
    let w = values(rows * cols, 1, 0.02);
    let x = values(cols, 2, 1.0);

    let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default())?;
    let absmax = q.absmax_f32();
    let view = Nf4View::new(&q.packed, &absmax, rows, cols, q.blocksize)?;
    let nf4_bytes = q.packed.len() + 4 * absmax.len();
    let mut out = vec![0.0f32; rows];
    let nf4 = time(args.runs, || {
        nf4_matmul(view, &x, 1, &mut out);
        black_box(&out);
    });

    let mut block_gemv = |format: BlockFormat| -> Result<(usize, Duration)> {
        let m = blocks(format, rows, cols)?;
        let t = time(args.runs, || {
            ggml_matmul(m.view(), &x, 1, &mut out);
            black_box(&out);
        });
        Ok((m.bytes.len(), t))
    };
    let (q4_1_bytes, q4_1) = block_gemv(BlockFormat::Q4_1)?;
    let (q8_0_bytes, q8_0) = block_gemv(BlockFormat::Q8_0)?;

    // mmbt's own f32 GEMV (decode steps' dense products), where the CPU runs it: the matrix on
    // small pages and on huge pages, in alternate calls.
    let w_huge = on_huge_pages(w.clone());
    let dense = if dense_gemv_available() {
        let w_huge = as_f32(&w_huge)?;
        let mut out_huge = vec![0.0f32; rows];
        Some(time_alternately(
            args.runs,
            || {
                dense_gemv(&w, rows, cols, &x, &mut out);
                black_box(&out);
            },
            || {
                dense_gemv(w_huge, rows, cols, &x, &mut out_huge);
                black_box(&out_huge);
            },
        ))
    } else {
        None
    };
    drop(w_huge);

    let device = Device::flex();
    let w_t: Tensor<2> = Tensor::<2>::from_data(TensorData::new(w, [rows, cols]), &device).transpose();
    let xt: Tensor<2> = Tensor::from_data(TensorData::new(x, [1, cols]), &device);
    let f32_bytes = rows * cols * 4;
    let f32_time = time(args.runs, || {
        black_box(xt.clone().matmul(w_t.clone()).into_data());
    });

    // The f32 GEMM rate flex reaches (the `gemm` crate on every thread): a prefill's FLOP bound.
    let (n, gemm_runs) = (1024, 5);
    let a: Tensor<2> = Tensor::from_data(TensorData::new(values(n * n, 3, 1.0), [n, n]), &device);
    let b: Tensor<2> = Tensor::from_data(TensorData::new(values(n * n, 4, 1.0), [n, n]), &device);
    let gemm = time(gemm_runs, || {
        black_box(a.clone().matmul(b.clone()).into_data());
    });
    let gemm_gflops = 2.0 * (n * n * n) as f64 / gemm.as_secs_f64() / 1e9;

    let step = args.layers.map(|layers| step_pass(layers, args.runs)).transpose()?;

    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let (mem_bw, mem_bw_huge) = read_bandwidth(args.bandwidth_mib.max(1), threads, 9)?;
    let gbs = |bytes: usize, t: Duration| bytes as f64 / t.as_secs_f64() / 1e9;
    let value = serde_json::json!({
        "shape_out_in": [rows, cols],
        "kernel": kernel_name(),
        "bandwidth_threads": threads,
        "mem_bw_gbs": mem_bw / 1e9,
        "nf4_gemv_ms": nf4.as_secs_f64() * 1e3,
        "nf4_gemv_gbs": gbs(nf4_bytes, nf4),
        "nf4_vs_mem_bw": gbs(nf4_bytes, nf4) / (mem_bw / 1e9),
        "q4_1_gemv_ms": q4_1.as_secs_f64() * 1e3,
        "q4_1_vs_mem_bw": gbs(q4_1_bytes, q4_1) / (mem_bw / 1e9),
        "q8_0_gemv_ms": q8_0.as_secs_f64() * 1e3,
        "q8_0_vs_mem_bw": gbs(q8_0_bytes, q8_0) / (mem_bw / 1e9),
        "f32_gemv_ms": f32_time.as_secs_f64() * 1e3,
        "f32_gemv_gbs": gbs(f32_bytes, f32_time),
        "dense_gemv_ms": dense.map(|(t, _)| t.as_secs_f64() * 1e3),
        "dense_gemv_gbs": dense.map(|(t, _)| gbs(f32_bytes, t)),
        "dense_vs_mem_bw": dense.map(|(t, _)| gbs(f32_bytes, t) / (mem_bw / 1e9)),
        "mem_bw_huge_gbs": mem_bw_huge / 1e9,
        "dense_huge_gemv_ms": dense.map(|(_, t)| t.as_secs_f64() * 1e3),
        "dense_huge_gemv_gbs": dense.map(|(_, t)| gbs(f32_bytes, t)),
        "dense_huge_vs_mem_bw_huge": dense.map(|(_, t)| gbs(f32_bytes, t) / (mem_bw_huge / 1e9)),
        "nf4_vs_f32": f32_time.as_secs_f64() / nf4.as_secs_f64(),
        "f32_gemm_gflops": gemm_gflops,
        "step_layers": args.layers,
        "step_nf4_ms": step.as_ref().map(|p| p.nf4.as_secs_f64() * 1e3),
        "step_nf4_gbs": step.as_ref().map(|p| gbs(p.nf4_bytes, p.nf4)),
        "step_nf4_vs_mem_bw_huge": step.as_ref().map(|p| gbs(p.nf4_bytes, p.nf4) / (mem_bw_huge / 1e9)),
        "step_dense_ms": step.as_ref().and_then(|p| p.dense).map(|(t, _)| t.as_secs_f64() * 1e3),
        "step_dense_gbs": step.as_ref().and_then(|p| p.dense).map(|(t, bytes)| gbs(bytes, t)),
        "step_dense_vs_mem_bw_huge": step.as_ref().and_then(|p| p.dense).map(|(t, bytes)| gbs(bytes, t) / (mem_bw_huge / 1e9)),
    });
    if args.json {
        println!("{value}");
    } else {
        println!("NF4 GEMV {rows}x{cols} ({}), median of {} runs", kernel_name(), args.runs);
        println!("  memory read bandwidth  {:8.2} GB/s", mem_bw / 1e9);
        println!(
            "  nf4 GEMV   {:8.3} ms  {:8.2} GB/s ({:.0}% of bandwidth)",
            nf4.as_secs_f64() * 1e3,
            gbs(nf4_bytes, nf4),
            100.0 * gbs(nf4_bytes, nf4) / (mem_bw / 1e9)
        );
        for (name, bytes, t) in [("q4_1", q4_1_bytes, q4_1), ("q8_0", q8_0_bytes, q8_0)] {
            println!(
                "  {name} GEMV  {:8.3} ms  {:8.2} GB/s ({:.0}% of bandwidth)",
                t.as_secs_f64() * 1e3,
                gbs(bytes, t),
                100.0 * gbs(bytes, t) / (mem_bw / 1e9)
            );
        }
        println!(
            "  f32 GEMV   {:8.3} ms  {:8.2} GB/s (flex matmul)",
            f32_time.as_secs_f64() * 1e3,
            gbs(f32_bytes, f32_time)
        );
        if let Some((t, t_huge)) = dense {
            println!(
                "  f32 GEMV   {:8.3} ms  {:8.2} GB/s ({:.0}% of bandwidth; mmbt's dense GEMV)",
                t.as_secs_f64() * 1e3,
                gbs(f32_bytes, t),
                100.0 * gbs(f32_bytes, t) / (mem_bw / 1e9)
            );
            println!(
                "  f32 GEMV   {:8.3} ms  {:8.2} GB/s ({:.0}% of the {:.2} GB/s huge-page bandwidth; on huge pages)",
                t_huge.as_secs_f64() * 1e3,
                gbs(f32_bytes, t_huge),
                100.0 * gbs(f32_bytes, t_huge) / (mem_bw_huge / 1e9),
                mem_bw_huge / 1e9
            );
        }
        println!("  nf4 speed-up over f32: {:.2}x", f32_time.as_secs_f64() / nf4.as_secs_f64());
        println!("  f32 GEMM {n}x{n}x{n} (flex): {gemm_gflops:.1} GFLOP/s");
        if let (Some(layers), Some(step)) = (args.layers, &step) {
            let rows = std::iter::once(("nf4", step.nf4_bytes, step.nf4)).chain(step.dense.map(|(t, b)| ("f32", b, t)));
            for (name, bytes, t) in rows {
                println!(
                    "  {name} step, {layers} layers + head: {:8.3} ms  {:8.2} GB/s ({:.0}% of the huge-page bandwidth)",
                    t.as_secs_f64() * 1e3,
                    gbs(bytes, t),
                    100.0 * gbs(bytes, t) / (mem_bw_huge / 1e9)
                );
            }
        }
    }
    Ok(())
}
