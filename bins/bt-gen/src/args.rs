//! Command-line arguments.

use std::path::PathBuf;

use clap::Parser;

/// Generate a behaviour tree with a local VLM (SmolVLM2, or a text-only Llama such as SmolLM2
/// from GGUF): the student prompt of the paper's training records is built from the
/// instruction and the allowed actions, the answer's scene analysis and tree are extracted and
/// the tree is validated as BehaviorTree.CPP 4.8.2 would load it.
///
/// Exit status: 0 when the tree loads and conforms, 1 when it does not, 2 on errors.
#[derive(Debug, Parser)]
#[command(name = "bt-gen", version)]
pub struct Args {
    /// A Hugging Face model directory (config.json, safetensors, tokenizer.json) or a .gguf file.
    #[arg(long, env = "MMBT_MODEL")]
    pub model: PathBuf,
    /// The scene image (PNG or JPEG); required by the prompt format of the VLMs, absent for
    /// text-only models.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// The task, e.g. "put the teapot on the stove".
    #[arg(long)]
    pub instruction: String,
    /// Allowed Action primitives, comma-separated, in prompt order (e.g. NAVIGATE_TO,GRASP,RELEASE).
    #[arg(long, value_delimiter = ',', required_unless_present = "raw")]
    pub actions: Vec<String>,
    /// Allowed Condition primitives, comma-separated (adds an "Allowed Conditions" line).
    #[arg(long, value_delimiter = ',')]
    pub conditions: Vec<String>,
    /// Objects in the scene, comma-separated: `obj` values outside this list are reported.
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<String>,
    /// Most tokens to generate.
    #[arg(long, default_value_t = 768)]
    pub max_new_tokens: usize,
    /// Sampling temperature; greedy decoding when absent.
    #[arg(long)]
    pub temperature: Option<f32>,
    /// Nucleus mass for sampling.
    #[arg(long, default_value_t = 0.9)]
    pub top_p: f32,
    /// RNG seed for sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Let the model write freely instead of constraining every token to the answer format
    /// (scene analysis, `Plan:`, a tree of allowed actions on listed objects).
    #[arg(long)]
    pub no_constrain: bool,
    /// Send the instruction alone as the user message through the chat template (no student
    /// prompt), to compare a model with a reference implementation.
    #[arg(long)]
    pub raw: bool,
    /// Print one JSON object: scene_analysis, xml, raw, token_ids, timings, validation.
    #[arg(long)]
    pub json: bool,
    /// Stream the answer to stderr as it is generated.
    #[arg(long, short)]
    pub verbose: bool,
}
