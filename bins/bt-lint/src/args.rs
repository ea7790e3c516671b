//! Command-line arguments.

use clap::{Parser, ValueEnum};
use std::path::PathBuf;

/// Lint BehaviorTree.CPP XML trees and raw model outputs.
///
/// Each input gets three verdicts: xml_valid (well-formed XML 1.0), btcpp_valid (BehaviorTree.CPP
/// 4.8.2 would load it with the primitive library registered) and conformant (only allowed
/// primitives, with their required parameters). Raw model outputs have their tree extracted first:
/// by default every input except `.xml` files and `--jsonl` records that does not start with '<'.
///
/// `--groot FILE` and `--render FORMAT --out FILE` also write a file from the input (after
/// extraction, where it happens); they take exactly one input and refuse several.
///
/// Exit status: 0 when every input is btcpp_valid and conformant, 1 otherwise, 2 on usage or I/O
/// errors (a file that --groot or --render cannot write included).
#[derive(Debug, Parser)]
#[command(name = "bt-lint", version, max_term_width = 100)]
pub struct Args {
    /// XML files or model outputs; `-` or nothing reads standard input.
    pub files: Vec<PathBuf>,

    /// Primitive library (JSON, pal_v1 format) [default: the embedded PAL v1].
    #[arg(long, value_name = "FILE", env = "MMBT_LIBRARY")]
    pub library: Option<PathBuf>,

    /// Allowed actions, comma-separated [default: every primitive of the library].
    #[arg(long, value_name = "A,B,..", value_delimiter = ',')]
    pub allowed: Option<Vec<String>>,

    /// Allowed conditions, comma-separated [default: every condition of the library].
    #[arg(long, value_name = "A,B,..", value_delimiter = ',')]
    pub allowed_conditions: Option<Vec<String>>,

    /// Print one JSON object per input (JSON Lines) instead of human-readable diagnostics.
    #[arg(long)]
    pub json: bool,

    /// Read JSON Lines `{"id": .., "xml": ..}` (from the files, or standard input).
    #[arg(long)]
    pub jsonl: bool,

    /// When to extract the tree from model text before judging it.
    #[arg(long, value_enum, default_value_t = Extract::Auto)]
    pub extract: Extract,

    /// Show errors only (no warnings, no notes).
    #[arg(short, long)]
    pub quiet: bool,

    /// Also show notes (e.g. the missing BTCPP_format attribute).
    #[arg(short, long, conflicts_with = "quiet")]
    pub verbose: bool,

    /// When to colour the output.
    #[arg(long, value_enum, default_value_t = Color::Auto)]
    pub color: Color,

    /// Also write a Groot2-ready copy of the input to FILE: `BTCPP_format="4"` and a
    /// `<TreeNodesModel>` declaring the library primitives it uses with their ports; the rest of
    /// the text is kept as it is.
    #[arg(long, value_name = "FILE")]
    pub groot: Option<PathBuf>,

    /// Also draw the input's tree (the main tree, subtrees expanded) to --out: top-down boxes
    /// coloured by kind, as SVG, PNG, or the layout as JSON.
    #[arg(long, value_enum, value_name = "FORMAT", requires = "out")]
    pub render: Option<Picture>,

    /// The file --render writes.
    #[arg(long, value_name = "FILE", requires = "render")]
    pub out: Option<PathBuf>,

    /// List the diagnostic codes and exit.
    #[arg(long)]
    pub rules: bool,
}

/// Whether inputs are XML or model text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Extract {
    /// `.xml` files and `--jsonl` records are XML as given; other text is extracted unless it
    /// starts with '<'.
    Auto,
    /// Every input is model text: always extract.
    Always,
    /// Every input is XML as given (exactly what BehaviorTree.CPP would be handed).
    Never,
}

/// Colour choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Color {
    /// Colour when writing to a terminal and NO_COLOR is unset.
    Auto,
    /// Always colour.
    Always,
    /// Never colour.
    Never,
}

/// What `--render` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Picture {
    /// An SVG document.
    Svg,
    /// A PNG image.
    Png,
    /// The layout (boxes, edges, sizes in pixels) as JSON.
    Json,
}
