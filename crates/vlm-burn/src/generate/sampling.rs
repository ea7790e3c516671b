//! Choosing the next token from logits: greedy, or seeded sampling with temperature, top-k,
//! nucleus (top-p) and min-p filters, applied in transformers' order (temperature, top-k, top-p,
//! min-p).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How the next token is chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum Sampling {
    /// The highest logit (ties: the lowest id, as `torch.argmax`).
    Greedy,
    /// Sample from `softmax(logits / temperature)` after the filters.
    Sample(SampleParams),
}

/// The parameters of [`Sampling::Sample`].
#[derive(Debug, Clone, PartialEq)]
pub struct SampleParams {
    /// Softmax temperature (> 0; 0 or less is greedy).
    pub temperature: f32,
    /// Keep only the `top_k` most likely tokens; 0 keeps all.
    pub top_k: usize,
    /// Keep the smallest set of tokens whose probability reaches `top_p`, in (0, 1].
    pub top_p: f32,
    /// Drop tokens less likely than `min_p` times the most likely one; 0 keeps all.
    pub min_p: f32,
    /// RNG seed: the same seed gives the same tokens.
    pub seed: u64,
}

impl SampleParams {
    /// Temperature and nucleus sampling only (no top-k, no min-p).
    pub fn top_p(temperature: f32, top_p: f32, seed: u64) -> Self {
        SampleParams { temperature, top_k: 0, top_p, min_p: 0.0, seed }
    }

    /// Checks the settings a request may give: `temperature` (when given) finite and at least 0,
    /// which is greedy; `top_p` in (0, 1]; `min_p` in [0, 1). NaN is refused everywhere.
    pub fn check_ranges(temperature: Option<f32>, top_p: f32, min_p: f32) -> Result<(), SamplingRangeError> {
        let out_of_range = |field, range, value| Err(SamplingRangeError { field, range, value });
        if let Some(t) = temperature
            && !(t.is_finite() && t >= 0.0)
        {
            return out_of_range("temperature", "0 (greedy) or more", t);
        }
        if !(top_p > 0.0 && top_p <= 1.0) {
            return out_of_range("top_p", "in (0, 1]", top_p);
        }
        if !(0.0..1.0).contains(&min_p) {
            return out_of_range("min_p", "in [0, 1)", min_p);
        }
        Ok(())
    }
}

/// A sampling setting outside its range ([`SampleParams::check_ranges`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} must be {range}, not {value}")]
pub struct SamplingRangeError {
    /// The setting, as requests name it (`temperature`, `top_p`, `min_p`).
    pub field: &'static str,
    /// Its range, in words.
    pub range: &'static str,
    /// The value given.
    pub value: f32,
}

/// Stateful sampler for one generation.
#[derive(Debug, Clone)]
pub struct Sampler {
    method: Sampling,
    rng: ChaCha8Rng,
}

impl Sampler {
    /// A sampler for `method`.
    pub fn new(method: Sampling) -> Self {
        let seed = if let Sampling::Sample(p) = &method { p.seed } else { 0 };
        Sampler { method, rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// Picks a token; `-inf` logits are never picked unless all are.
    pub fn sample(&mut self, logits: &[f32]) -> u32 {
        let Sampling::Sample(params) = &self.method else {
            return argmax(logits);
        };
        if params.temperature <= 0.0 {
            return argmax(logits);
        }
        let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        if !max.is_finite() {
            return argmax(logits);
        }
        let mut probs: Vec<(u32, f32)> = logits
            .iter()
            .enumerate()
            .filter(|(_, l)| l.is_finite())
            .map(|(i, &l)| (i as u32, ((l - max) / params.temperature).exp()))
            .collect();
        probs.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        if params.top_k > 0 {
            probs.truncate(params.top_k);
        }
        let total: f32 = probs.iter().map(|p| p.1).sum();
        let mut kept = 0.0;
        let mut cut = probs.len();
        for (i, p) in probs.iter().enumerate() {
            kept += p.1 / total;
            if kept >= params.top_p {
                cut = i + 1;
                break;
            }
        }
        probs.truncate(cut);
        if params.min_p > 0.0 {
            // The most likely token has weight 1 (its logit is the maximum): the threshold is min_p.
            let floor = params.min_p * probs[0].1;
            probs.retain(|p| p.1 >= floor);
        }
        let mass: f32 = probs.iter().map(|p| p.1).sum();
        let mut r = self.rng.random::<f32>() * mass;
        for &(id, p) in &probs {
            if r < p {
                return id;
            }
            r -= p;
        }
        probs.last().map_or(0, |p| p.0)
    }
}

/// Index of the largest value (first on ties).
pub fn argmax(values: &[f32]) -> u32 {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    best as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_takes_the_first_maximum() {
        assert_eq!(argmax(&[0.0, 3.0, 3.0, -1.0]), 1);
        assert_eq!(Sampler::new(Sampling::Greedy).sample(&[f32::NEG_INFINITY, 0.5]), 1);
    }

    #[test]
    fn top_p_is_seeded_and_stays_in_the_nucleus() {
        // Probabilities ≈ [0.64, 0.24, 0.09, 0.03]: top_p 0.8 keeps ids 0 and 1 only.
        let logits = [2.0, 1.0, 0.0, -1.0];
        let method = Sampling::Sample(SampleParams::top_p(1.0, 0.8, 7));
        let draws = |m: &Sampling| {
            let mut s = Sampler::new(m.clone());
            (0..200).map(|_| s.sample(&logits)).collect::<Vec<_>>()
        };
        let a = draws(&method);
        assert_eq!(a, draws(&method));
        assert!(a.iter().all(|&t| t < 2));
        assert!(a.contains(&0) && a.contains(&1));
        let other = draws(&Sampling::Sample(SampleParams::top_p(1.0, 0.8, 8)));
        assert_ne!(a, other);
    }

    #[test]
    fn masked_tokens_are_never_sampled() {
        let logits = [f32::NEG_INFINITY, 0.0, f32::NEG_INFINITY, 0.0];
        let mut s = Sampler::new(Sampling::Sample(SampleParams::top_p(1.5, 1.0, 1)));
        assert!((0..100).map(|_| s.sample(&logits)).all(|t| t == 1 || t == 3));
    }

    /// Draws 400 tokens from probabilities ≈ [0.64, 0.24, 0.09, 0.03] under `params`.
    fn drawn(params: SampleParams) -> std::collections::BTreeSet<u32> {
        let mut s = Sampler::new(Sampling::Sample(params));
        (0..400).map(|_| s.sample(&[2.0, 1.0, 0.0, -1.0])).collect()
    }

    #[test]
    fn top_k_keeps_the_k_most_likely() {
        let all = SampleParams::top_p(1.0, 1.0, 3);
        assert_eq!(drawn(all.clone()), [0, 1, 2, 3].into());
        assert_eq!(drawn(SampleParams { top_k: 2, ..all.clone() }), [0, 1].into());
        assert_eq!(drawn(SampleParams { top_k: 1, ..all }), [0].into());
    }

    #[test]
    fn min_p_drops_tokens_below_a_share_of_the_best() {
        // Relative to the best token the weights are 1, e^-1 ≈ 0.37, e^-2 ≈ 0.14, e^-3 ≈ 0.05.
        let all = SampleParams::top_p(1.0, 1.0, 5);
        assert_eq!(drawn(SampleParams { min_p: 0.1, ..all.clone() }), [0, 1, 2].into());
        assert_eq!(drawn(SampleParams { min_p: 0.3, ..all.clone() }), [0, 1].into());
        // Temperature flattens the distribution before the threshold: at T = 2 the third token
        // has weight e^-1 ≈ 0.37 and survives min_p 0.3.
        assert_eq!(drawn(SampleParams { min_p: 0.3, temperature: 2.0, ..all }), [0, 1, 2].into());
    }
}
