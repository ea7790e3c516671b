//! Command-line arguments.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};

/// Generate a behaviour tree with a local VLM (SmolVLM2, Gemma-3, Qwen2.5-VL, or a text-only
/// Llama such as SmolLM2 from GGUF): the student prompt of the paper's training records is built
/// from the instruction and the allowed actions (or a benchmark task's own prompt with --task),
/// the answer is generated under the grammar constraint, its scene analysis and tree extracted,
/// and the tree verified: validated as BehaviorTree.CPP 4.8.2 would load it and, when the scene's
/// symbolic state is known (--task, --scene), dry-run in bddl-sim under strict rules.
///
/// With --samples N, N candidates are drawn (candidate i with seed+i) and the first that passes
/// is kept, else the best (BT.CPP-valid > conformant > dry run loads > completes > fewer failed
/// steps); --repair asks once more with the problems listed.
///
/// `bt-gen serve` runs an OpenAI-compatible HTTP server instead.
///
/// Exit status: 0 when the chosen tree passes verification, 1 when it does not, 2 on errors.
#[derive(Debug, Parser)]
#[command(name = "bt-gen", version, subcommand_negates_reqs = true, args_conflicts_with_subcommands = true)]
pub struct Args {
    /// `serve`, or nothing to generate once.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Generation options.
    #[command(flatten)]
    pub generate: GenerateArgs,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Serve the model over HTTP: POST /v1/chat/completions (OpenAI-compatible, streaming with
    /// `stream: true`), POST /v1/bt (a verified tree), GET /v1/models.
    Serve(ServeArgs),
}

/// `bt-gen serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// A Hugging Face model directory or a .gguf file.
    #[arg(long, env = "MMBT_MODEL")]
    pub model: PathBuf,
    /// Adapter and quantisation.
    #[command(flatten)]
    pub weights: WeightArgs,
    /// Address to listen on (port 0: any free port; the address is printed).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// Allow a bind address outside loopback (anyone who can reach it can use the model).
    #[arg(long)]
    pub allow_remote: bool,
    /// Largest request body, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 16)]
    pub max_body_mib: usize,
    /// Seconds one request may take, queueing included.
    #[arg(long, value_name = "S", default_value_t = 600)]
    pub timeout_s: u64,
    /// Requests that may wait for the model; more get 503.
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub queue: usize,
}

/// A benchmark prompt condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PromptArg {
    /// Chain of thought (with the task's workflow hint).
    Cot,
    /// Zero-shot.
    Zs,
}

/// One generation.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// A Hugging Face model directory (config.json, safetensors, tokenizer.json) or a .gguf file.
    #[arg(long, env = "MMBT_MODEL")]
    pub model: Option<PathBuf>,
    /// Adapter and quantisation.
    #[command(flatten)]
    pub weights: WeightArgs,
    /// The scene image (PNG or JPEG); for VLMs, absent for text-only models.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// The task, e.g. "put the teapot on the stove".
    #[arg(long, required_unless_present = "task", conflicts_with = "task")]
    pub instruction: Option<String>,
    /// Allowed Action primitives, comma-separated, in prompt order (e.g. NAVIGATE_TO,GRASP,RELEASE).
    #[arg(long, value_delimiter = ',', required_unless_present_any = ["raw", "task"], conflicts_with = "task")]
    pub actions: Vec<String>,
    /// Allowed Condition primitives, comma-separated (adds an "Allowed Conditions" line).
    #[arg(long, value_delimiter = ',', conflicts_with = "task")]
    pub conditions: Vec<String>,
    /// Objects in the scene, comma-separated: the constraint and the check allow only these.
    #[arg(long, value_delimiter = ',', conflicts_with = "task")]
    pub objects: Vec<String>,
    /// A benchmark task (id, activity or number, e.g. 01_picking_up_trash): its prompt, rooms,
    /// allowed actions and objects, and its symbolic scene for the dry run.
    #[arg(long, value_name = "NAME")]
    pub task: Option<String>,
    /// Which of the task's prompts (with --task).
    #[arg(long, value_enum, default_value_t = PromptArg::Cot, requires = "task")]
    pub prompt: PromptArg,
    /// A scene description (JSON: {"problem": BDDL problem text, "aliases": {name: instance}})
    /// to dry-run candidates in under strict rules.
    #[arg(long, value_name = "FILE", conflicts_with = "task")]
    pub scene: Option<PathBuf>,
    /// Candidates to draw; the first that passes verification is kept, else the best.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub samples: usize,
    /// When no candidate passes, ask once more with the validation and dry-run problems.
    #[arg(long)]
    pub repair: bool,
    /// Most tokens to generate per candidate.
    #[arg(long, default_value_t = 768)]
    pub max_new_tokens: usize,
    /// Sampling temperature; default greedy for one sample and 0.7 for several (0: greedy).
    #[arg(long)]
    pub temperature: Option<f32>,
    /// Nucleus mass for sampling.
    #[arg(long, default_value_t = 0.9)]
    pub top_p: f32,
    /// RNG seed of candidate 0 (candidate i uses seed+i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Constrain every token to the answer format (scene analysis, `Plan:`, a tree of allowed
    /// actions on listed objects); the default.
    #[arg(long, overrides_with = "no_constrain")]
    pub constrain: bool,
    /// Let the model write freely.
    #[arg(long)]
    pub no_constrain: bool,
    /// Send the instruction alone as the user message through the chat template (no student
    /// prompt, no constraint), to compare a model with a reference implementation.
    #[arg(long, conflicts_with = "task")]
    pub raw: bool,
    /// Print one JSON object: the chosen candidate (scene_analysis, xml, raw, validation), why
    /// it was chosen, and every candidate's verdict.
    #[arg(long)]
    pub json: bool,
    /// Stream the answers to stderr as they are generated.
    #[arg(long, short)]
    pub verbose: bool,
}

/// How the model's weights are loaded.
#[derive(Debug, Clone, clap::Args)]
pub struct WeightArgs {
    /// A PEFT LoRA adapter directory (adapter_config.json + adapter_model.safetensors), e.g. one
    /// written by bt-train.
    #[arg(long, value_name = "DIR")]
    pub adapter: Option<PathBuf>,
    /// Fold the adapter into the base weights at load instead of applying it beside them.
    #[arg(long, requires = "adapter")]
    pub merge_adapter: bool,
    /// Quantise the linear layers to 4-bit NF4 at load (bitsandbytes' format; about 7× less
    /// weight memory and faster decoding on CPU). Checkpoints already in NF4 load as they are.
    #[arg(long)]
    pub nf4: bool,
    /// Where the model runs: `cpu` (burn's flex backend) or `wgpu` (the GPU wgpu picks, or
    /// Mesa's llvmpipe; `CUBECL_WGPU_DEFAULT_DEVICE` chooses another). `wgpu` needs a build
    /// with `--features wgpu`.
    #[arg(long, value_enum, default_value_t = DeviceArg::Cpu)]
    pub device: DeviceArg,
}

/// A `--device` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DeviceArg {
    /// The CPU (flex).
    Cpu,
    /// burn's wgpu backend.
    Wgpu,
}

impl WeightArgs {
    /// The burn device for `--device`.
    pub fn device(&self) -> anyhow::Result<burn::tensor::Device> {
        match self.device {
            DeviceArg::Cpu => Ok(burn::tensor::Device::flex()),
            #[cfg(feature = "wgpu")]
            DeviceArg::Wgpu => Ok(burn::tensor::Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(not(feature = "wgpu"))]
            DeviceArg::Wgpu => {
                anyhow::bail!("--device wgpu: this bt-gen was built without wgpu; rebuild with `--features wgpu`")
            }
        }
    }

    /// The loader's options.
    pub fn load_options(&self) -> vlm_burn::checkpoint::LoadOptions {
        vlm_burn::checkpoint::LoadOptions {
            adapter: self.adapter.clone(),
            merge_adapter: self.merge_adapter,
            quantize: self.nf4.then(vlm_burn::quant::Nf4Params::default),
            ..Default::default()
        }
    }
}
