//! How the model generates: token budget, sampling, constraint, candidates and repair.

/// Decoding options.
#[derive(Debug, Clone, clap::Args)]
pub struct DecodeArgs {
    /// Most tokens to generate per candidate, a hard cap (a constrained answer that reaches it
    /// is completed inside it when the shortest complete answer fits).
    #[arg(long, value_name = "N", default_value_t = 768)]
    pub max_new_tokens: usize,
    /// Sampling temperature; default greedy for one sample and 0.7 for several (0: greedy).
    #[arg(long, allow_negative_numbers = true)]
    pub temperature: Option<f32>,
    /// Nucleus mass for sampling, in (0, 1].
    #[arg(long, default_value_t = 0.9)]
    pub top_p: f32,
    /// Keep only the k most likely tokens when sampling (0: all).
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub top_k: usize,
    /// Drop tokens less likely than this share of the most likely one when sampling, in [0, 1).
    #[arg(long, default_value_t = 0.0)]
    pub min_p: f32,
    /// RNG seed of candidate 0 (candidate i uses seed+i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Candidates to draw; the first that passes verification is kept, else the best.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub samples: usize,
    /// When no candidate passes, ask once more with the validation and dry-run problems.
    #[arg(long)]
    pub repair: bool,
    /// Constrain every token to the answer format (scene analysis, `Plan:`, a tree of allowed
    /// actions on listed objects); the default.
    #[arg(long, overrides_with = "no_constrain")]
    pub constrain: bool,
    /// Let the model write freely.
    #[arg(long)]
    pub no_constrain: bool,
}

impl DecodeArgs {
    /// Whether decoding is grammar-constrained (`--constrain` unless `--no-constrain`).
    pub fn constrained(&self) -> bool {
        !self.no_constrain
    }
}

#[cfg(feature = "model")]
impl DecodeArgs {
    /// The planner's settings for these flags.
    pub fn settings(&self) -> bt_plan::planner::Settings {
        bt_plan::planner::Settings {
            samples: self.samples,
            repair: self.repair,
            constrain: self.constrained(),
            max_new_tokens: self.max_new_tokens,
            temperature: self.temperature,
            top_k: self.top_k,
            top_p: self.top_p,
            min_p: self.min_p,
            seed: self.seed,
        }
    }
}
