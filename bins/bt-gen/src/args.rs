//! Command-line arguments.

use std::net::SocketAddr;
use std::path::PathBuf;

use bt_cli::{DecodeArgs, ModelArgs};
use bt_judge::Prompting;
use clap::{Parser, Subcommand};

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
    /// The model, adapter, quantisation and device.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Address to listen on (port 0: any free port; the address is printed).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// Allow a bind address outside loopback (anyone who can reach it can use the model), and
    /// answer any Host header; without it only loopback names (localhost, 127.0.0.1, [::1]) are
    /// answered, so a web page cannot reach the server by DNS rebinding.
    #[arg(long)]
    pub allow_remote: bool,
    /// A web origin (`http://localhost:3000`, or `*` for any) whose pages may call the API (CORS);
    /// repeat for more. The server's own playground needs none.
    #[arg(long = "allow-origin", value_name = "ORIGIN")]
    pub allow_origins: Vec<String>,
    /// Largest request body, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 16)]
    pub max_body_mib: usize,
    /// Seconds one request may take, queueing included.
    #[arg(long, value_name = "S", default_value_t = 600)]
    pub timeout_s: u64,
    /// Requests that may wait for the model; more get 503.
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub queue: usize,
    /// Seconds a client has to send its request headers, and then its body.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub read_timeout_s: f64,
    /// Connections served at once; more wait until one ends.
    #[arg(long, value_name = "N", default_value_t = 256)]
    pub max_connections: usize,
    /// Largest prompt text of one request, in KiB.
    #[arg(long, value_name = "KIB", default_value_t = 64)]
    pub max_prompt_kib: usize,
    /// Largest image of one request, in megapixels.
    #[arg(long, value_name = "MPX", default_value_t = 16.0)]
    pub max_image_mpx: f64,
}

/// One generation, or one per line of --jsonl.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// The model, adapter, quantisation and device.
    #[command(flatten)]
    pub model: ModelArgs,
    /// The scene image (PNG or JPEG); for VLMs, absent for text-only models.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// The task, e.g. "put the teapot on the stove".
    #[arg(long, required_unless_present_any = ["task", "jsonl"], conflicts_with_all = ["task", "jsonl"])]
    pub instruction: Option<String>,
    /// Allowed Action primitives, comma-separated, in prompt order (e.g. NAVIGATE_TO,GRASP,RELEASE).
    #[arg(long, value_delimiter = ',', required_unless_present_any = ["raw", "task", "jsonl"], conflicts_with_all = ["task", "jsonl"])]
    pub actions: Vec<String>,
    /// Allowed Condition primitives, comma-separated (adds an "Allowed Conditions" line).
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["task", "jsonl"])]
    pub conditions: Vec<String>,
    /// Objects in the scene, comma-separated: the constraint and the check allow only these.
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["task", "jsonl"])]
    pub objects: Vec<String>,
    /// A benchmark task (id, activity or number, e.g. 01_picking_up_trash): its prompt, rooms,
    /// allowed actions and objects, and its symbolic scene for the dry run.
    #[arg(long, value_name = "NAME", conflicts_with = "jsonl")]
    pub task: Option<String>,
    /// Which of the task's prompts (with --task).
    #[arg(long, value_enum, default_value_t = Prompting::Cot, requires = "task")]
    pub prompt: Prompting,
    /// A scene description (JSON: {"problem": BDDL problem text, "aliases": {name: instance}})
    /// to dry-run candidates in under strict rules.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["task", "jsonl"])]
    pub scene: Option<PathBuf>,
    /// Batch mode: one request per line, the model loaded once. A line is {"id",
    /// "student_prompt"} (an episode prompt as the paper's records write it: `Instruction:`,
    /// `Allowed Actions: [...]`, optional conditions and constraints; `bt-data paper-splits`
    /// writes such files), {"id", "instruction", "actions", "conditions", "objects"}, or {"id",
    /// "task", "prompting": "cot"|"zs"}. Answers ({"id", "output", "seconds", ...}, what
    /// `bt-eval offline --pred` reads) go to --out, one line each, in input order; a rerun
    /// skips the ids --out already holds.
    #[arg(long, value_name = "PROMPTS", requires = "out")]
    pub jsonl: Option<PathBuf>,
    /// With --jsonl: the answers file (appended to; created if needed).
    #[arg(long, value_name = "FILE", requires = "jsonl")]
    pub out: Option<PathBuf>,
    /// Decoding options.
    #[command(flatten)]
    pub decode: DecodeArgs,
    /// Send the instruction alone as the user message through the chat template (no student
    /// prompt, no constraint), to compare a model with a reference implementation.
    #[arg(long, conflicts_with_all = ["task", "jsonl"])]
    pub raw: bool,
    /// Print one JSON object: the chosen candidate (scene_analysis, xml, raw, validation), why
    /// it was chosen, and every candidate's verdict.
    #[arg(long)]
    pub json: bool,
    /// Also write the chosen tree as a Groot2-ready file (`BTCPP_format="4"` and a
    /// `<TreeNodesModel>` declaring the primitives it uses with their ports).
    #[arg(long, value_name = "FILE", conflicts_with = "jsonl")]
    pub groot: Option<PathBuf>,
    /// Stream the answers to stderr as they are generated.
    #[arg(long, short)]
    pub verbose: bool,
}
