//! Benchmarks live in `benches/`; this library holds what the benches and bench binaries share.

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
