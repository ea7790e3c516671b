//! Choosing the next token from logits: greedy, or seeded temperature + nucleus (top-p).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How the next token is chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum Sampling {
    /// The highest logit (ties: the lowest id, as `torch.argmax`).
    Greedy,
    /// Sample from `softmax(logits / temperature)` restricted to the smallest set of tokens
    /// whose probability reaches `top_p`.
    TopP {
        /// Softmax temperature (> 0).
        temperature: f32,
        /// Nucleus mass in (0, 1].
        top_p: f32,
        /// RNG seed: the same seed gives the same tokens.
        seed: u64,
    },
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
        let seed = if let Sampling::TopP { seed, .. } = method { seed } else { 0 };
        Sampler { method, rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// Picks a token; `-inf` logits are never picked unless all are.
    pub fn sample(&mut self, logits: &[f32]) -> u32 {
        match self.method {
            Sampling::Greedy => argmax(logits),
            Sampling::TopP { temperature, top_p, .. } => {
                if temperature <= 0.0 {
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
                    .map(|(i, &l)| (i as u32, ((l - max) / temperature).exp()))
                    .collect();
                probs.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
                let total: f32 = probs.iter().map(|p| p.1).sum();
                let mut kept = 0.0;
                let mut cut = probs.len();
                for (i, p) in probs.iter().enumerate() {
                    kept += p.1 / total;
                    if kept >= top_p {
                        cut = i + 1;
                        break;
                    }
                }
                probs.truncate(cut);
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
        let method = Sampling::TopP { temperature: 1.0, top_p: 0.8, seed: 7 };
        let draws = |m: &Sampling| {
            let mut s = Sampler::new(m.clone());
            (0..200).map(|_| s.sample(&logits)).collect::<Vec<_>>()
        };
        let a = draws(&method);
        assert_eq!(a, draws(&method));
        assert!(a.iter().all(|&t| t < 2));
        assert!(a.contains(&0) && a.contains(&1));
        let other = draws(&Sampling::TopP { temperature: 1.0, top_p: 0.8, seed: 8 });
        assert_ne!(a, other);
    }

    #[test]
    fn masked_tokens_are_never_sampled() {
        let logits = [f32::NEG_INFINITY, 0.0, f32::NEG_INFINITY, 0.0];
        let mut s = Sampler::new(Sampling::TopP { temperature: 1.5, top_p: 1.0, seed: 1 });
        assert!((0..100).map(|_| s.sample(&logits)).all(|t| t == 1 || t == 3));
    }
}
