//! Benchmarks live in `benches/`; this library holds what the benches and bench binaries share.

use std::path::PathBuf;

/// The reference data file `name`: `data/reference/<name>`, or `$MMBT_REFERENCE_DATA/<name>`
/// when that variable names another copy.
pub fn reference_data(name: &str) -> PathBuf {
    std::env::var_os("MMBT_REFERENCE_DATA")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/reference"), PathBuf::from)
        .join(name)
}

/// Deterministic pseudo-random values in `[-scale, scale)` (a sum of two uniforms, so roughly
/// bell-shaped), for weights and inputs that are the same on every run.
pub fn values(n: usize, seed: u64, scale: f32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let a = (s >> 40) as f32 / (1u64 << 24) as f32;
            let b = ((s >> 16) & 0xFF_FFFF) as f32 / (1u64 << 24) as f32;
            (a + b - 1.0) * scale
        })
        .collect()
}

/// One read pass over `buf`: each of `threads` threads sums its share with 32 independent lanes
/// (vectorised, not latency-bound), so the time is that of streaming the bytes from memory.
pub fn read_pass(buf: &[f32], threads: usize) -> f32 {
    let chunk = buf.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = buf.chunks(chunk).map(|c| s.spawn(move || lane_sum(c))).collect();
        handles.into_iter().map(|h| h.join().unwrap_or(0.0)).sum()
    })
}

fn lane_sum(chunk: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 32];
    let mut it = chunk.chunks_exact(32);
    for c in &mut it {
        for l in 0..32 {
            lanes[l] += c[l];
        }
    }
    lanes.iter().sum::<f32>() + it.remainder().iter().sum::<f32>()
}
