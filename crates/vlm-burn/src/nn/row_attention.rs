//! Attention of one decode position on host vectors ([`attend_row`]).
//!
//! The query heads that share a key/value head are scored together, so every cached key and
//! value is read once per step rather than once per query head. Long caches are split into
//! ranges of positions, each scored on its own (its own maximum, sum and weighted values) and
//! merged afterwards, so that both threads get equal work whatever the number of key/value
//! heads. The loops are written once over 16-lane arrays and compiled for AVX-512 and AVX2
//! where the CPU has them (the exponential is [`super::vector_exp`]'s polynomial).

use std::ops::Range;

use rayon::prelude::*;

use super::kv_cache::KvRows;
use super::vector_exp::{LANES, exp_shifted, mul_add};

/// Scores read (query heads × cached positions × head width) above which a one-position
/// attention splits its work over threads.
const PARALLEL_ROW_WORK: usize = 1 << 16;

/// `softmax(q kᵀ · scale) v` on the host for the single query position of a decode step, over
/// every cached position (a causal query sees them all): `q` holds `heads` query heads of
/// `head_dim`, query head `h` reads key/value head `h / (heads / kv.heads)`; `out` receives the
/// `heads` results side by side (as [`merge_heads`](super::merge_heads) lays them out).
pub fn attend_row(q: &[f32], kv: KvRows<'_>, heads: usize, scale: f32, out: &mut [f32]) {
    let d = kv.head_dim;
    let groups = heads / kv.heads;
    let parallel = heads * kv.len * d >= PARALLEL_ROW_WORK;
    let parts =
        if parallel { (2 * rayon::current_num_threads()).div_ceil(kv.heads).clamp(1, kv.len.max(1)) } else { 1 };
    let units: Vec<(usize, Range<usize>)> = (0..kv.heads)
        .flat_map(|h| (0..parts).map(move |i| (h, kv.len * i / parts..kv.len * (i + 1) / parts)))
        .collect();
    let score = |(h, range): &(usize, Range<usize>)| {
        let base = h * kv.capacity * d;
        let (keys, values) = (&kv.keys[base..base + kv.len * d], &kv.values[base..base + kv.len * d]);
        let span = range.start * d..range.end * d;
        Partial::of(&q[h * groups * d..(h + 1) * groups * d], &keys[span.clone()], &values[span], d, scale)
    };
    let partials: Vec<Partial> =
        if parallel { units.par_iter().map(score).collect() } else { units.iter().map(score).collect() };
    for (h, ranges) in partials.chunks(parts).enumerate() {
        for g in 0..groups {
            let head = &mut out[(h * groups + g) * d..(h * groups + g + 1) * d];
            merge(ranges, g, d, head);
        }
    }
}

/// One range of positions scored for the query heads of one key/value head: per query head the
/// largest score, the sum of `exp(score − max)` and the values weighted by those terms.
struct Partial {
    max: Vec<f32>,
    sum: Vec<f32>,
    weighted: Vec<f32>,
}

impl Partial {
    /// `queries` holds the group's query heads side by side; `keys` and `values` the range's
    /// positions, `d` floats each.
    fn of(queries: &[f32], keys: &[f32], values: &[f32], d: usize, scale: f32) -> Partial {
        #[cfg(target_arch = "x86_64")]
        if let Some(partial) = simd::partial(queries, keys, values, d, scale) {
            return partial;
        }
        partial::<false>(queries, keys, values, d, scale)
    }
}

/// Query head `g`'s result from the partials of all ranges of its key/value head.
fn merge(ranges: &[Partial], g: usize, d: usize, out: &mut [f32]) {
    let max = ranges.iter().map(|p| p.max[g]).fold(f32::NEG_INFINITY, f32::max);
    out.fill(0.0);
    let mut total = 0.0;
    for p in ranges {
        let c = (p.max[g] - max).exp();
        total += c * p.sum[g];
        out.iter_mut().zip(&p.weighted[g * d..(g + 1) * d]).for_each(|(o, &w)| *o += c * w);
    }
    out.iter_mut().for_each(|o| *o /= total);
}

/// The body of [`Partial::of`]; `FUSED` uses fused multiply-adds (only where the CPU has them).
#[inline(always)]
fn partial<const FUSED: bool>(queries: &[f32], keys: &[f32], values: &[f32], d: usize, scale: f32) -> Partial {
    let groups = queries.len() / d;
    let n = keys.len() / d;
    let mut scores = vec![0.0f32; groups * n];
    for (p, k) in keys.chunks_exact(d).enumerate() {
        for (g, query) in queries.chunks_exact(d).enumerate() {
            scores[g * n + p] = dot::<FUSED>(query, k) * scale;
        }
    }
    let (mut max, mut sum) = (vec![0.0; groups], vec![0.0; groups]);
    for (g, s) in scores.chunks_exact_mut(n.max(1)).enumerate().take(groups) {
        max[g] = s.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        sum[g] = exp_shifted::<FUSED>(s, max[g]);
    }
    let mut weighted = vec![0.0f32; groups * d];
    for (p, v) in values.chunks_exact(d).enumerate() {
        for (g, acc) in weighted.chunks_exact_mut(d).enumerate() {
            let w = scores[g * n + p];
            acc.iter_mut().zip(v).for_each(|(a, &x)| *a = mul_add::<FUSED>(w, x, *a));
        }
    }
    Partial { max, sum, weighted }
}

/// `a · b` in 16 lanes.
#[inline(always)]
fn dot<const FUSED: bool>(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let (mut ca, mut cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..LANES {
            lanes[l] = mul_add::<FUSED>(x[l], y[l], lanes[l]);
        }
    }
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    lanes.iter().sum::<f32>() + tail
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod simd {
    //! [`super::partial`] compiled for the CPU's vector units, chosen when the CPU has them.

    use super::Partial;
    use super::partial as body;

    /// [`body`] for AVX-512 or AVX2 with FMA, or `None` when the CPU has neither.
    pub(super) fn partial(queries: &[f32], keys: &[f32], values: &[f32], d: usize, scale: f32) -> Option<Partial> {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for.
            return Some(unsafe { partial_avx512(queries, keys, values, d, scale) });
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: as above.
            return Some(unsafe { partial_avx2(queries, keys, values, d, scale) });
        }
        None
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    fn partial_avx512(queries: &[f32], keys: &[f32], values: &[f32], d: usize, scale: f32) -> Partial {
        body::<true>(queries, keys, values, d, scale)
    }

    #[target_feature(enable = "avx2,fma")]
    fn partial_avx2(queries: &[f32], keys: &[f32], values: &[f32], d: usize, scale: f32) -> Partial {
        body::<true>(queries, keys, values, d, scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{AttentionMask, LayerCache, attend, to_vec};
    use burn::tensor::{Device, Tensor, TensorData};

    fn ramp(n: usize, seed: f32) -> Vec<f32> {
        (0..n).map(|i| ((i as f32 + seed) * 0.731).sin()).collect()
    }

    /// The host path equals the tensor path, below and above the threshold that splits work.
    #[test]
    fn the_host_attention_is_the_tensor_attention() {
        let device = Device::flex();
        let (heads, kv_heads, d) = (6, 2, 16);
        for len in [0, 3, 700] {
            let mut cache = LayerCache::default();
            let keys = ramp(kv_heads * len * d, 1.0);
            let values = ramp(kv_heads * len * d, 2.0);
            let mut k_all = keys.clone();
            let mut v_all = values.clone();
            if len > 0 {
                let shape = [1, kv_heads, len, d];
                let k = Tensor::<4>::from_data(TensorData::new(keys, shape), &device);
                let v = Tensor::<4>::from_data(TensorData::new(values, shape), &device);
                cache.append(k, v);
            }
            let new_k = ramp(kv_heads * d, 3.0);
            let new_v = ramp(kv_heads * d, 4.0);
            let q = ramp(heads * d, 5.0);
            let rows = cache.append_row(&new_k, &new_v, kv_heads, d).unwrap();
            let mut got = vec![0.0; heads * d];
            attend_row(&q, rows, heads, 0.25, &mut got);

            // [kv_heads, len + 1, d] with the new position last in each head.
            let with_new = |old: &mut Vec<f32>, new: &[f32]| {
                let mut all = Vec::new();
                for h in 0..kv_heads {
                    all.extend_from_slice(&old[h * len * d..(h + 1) * len * d]);
                    all.extend_from_slice(&new[h * d..(h + 1) * d]);
                }
                *old = all;
            };
            with_new(&mut k_all, &new_k);
            with_new(&mut v_all, &new_v);
            let shape = [1, kv_heads, len + 1, d];
            let k = Tensor::<4>::from_data(TensorData::new(k_all, shape), &device);
            let v = Tensor::<4>::from_data(TensorData::new(v_all, shape), &device);
            let q = Tensor::<4>::from_data(TensorData::new(q, [1, heads, 1, d]), &device);
            let want = to_vec(attend(q, k, v, &AttentionMask::Causal, 0.25)).unwrap();
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-5, "len {len}: {g} vs {w}");
            }
        }
    }
}
