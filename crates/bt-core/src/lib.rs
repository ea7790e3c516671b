//! # bt-core
//!
//! The BehaviorTree.CPP tree model that the rest of mmbt builds on.
//!
//! * [`xml`]: a tinyxml2-compatible XML reader (BT.CPP's parser, leniencies included) with byte
//!   spans, and writers for canonical v4 and the dataset's v3 layout.
//! * [`tree`]: the typed model, document → `<BehaviorTree>`s → nodes (control, decorator,
//!   action, condition, subtree), attributes in source order: views into the flat parsed XML.
//! * [`owned`]: owned trees without spans, to build or edit documents in code and write them.
//! * [`registry`], [`builtins`], [`library`]: the node types a BT.CPP factory knows, BT.CPP 4.8.2's
//!   builtins plus a primitive library loaded from JSON (PAL v1 embedded by default).
//! * [`instantiate`]: BT.CPP's instantiation rules: main tree, SubTree remapping and blackboard
//!   scopes, `{key}` references, bools.
//! * [`extract`]: the scene analysis and the tree from free model text.
//! * [`groot`]: Groot2-ready files (`BTCPP_format="4"` and a `<TreeNodesModel>` with ports).
//! * [`layout`], [`svg`]: a top-down picture of a tree, as boxes and edges (JSON) or as SVG.
//!
//! ```
//! use bt_core::{parse, Registry, xml::write::{to_xml, Layout}};
//!
//! let registry = Registry::pal_v1();
//! let doc = parse(r#"<root BTCPP_format="4"><BehaviorTree ID="Main">
//!     <Sequence><NAVIGATE_TO obj="table"/><GRASP obj="cup"/></Sequence>
//! </BehaviorTree></root>"#, &registry)?;
//! let ids: Vec<&str> = doc.main_tree().unwrap().walk().map(|n| n.id()).collect();
//! assert_eq!(ids, ["Sequence", "NAVIGATE_TO", "GRASP"]);
//! assert!(to_xml(&doc.to_owned_tree(), Layout::V3).contains(r#"<Action ID="GRASP" obj="cup"/>"#));
//! # Ok::<(), bt_core::ParseError>(())
//! ```
//!
//! **Invariant:** no I/O except [`library::PrimitiveLibrary::from_path`]; nothing here knows about
//! BDDL, models or validation verdicts.

/// The string type of names, values and comments in the tree model: stored inline up to 24 bytes,
/// so that typical node names and parameters cost no allocation. Derefs to `&str`.
pub type Text = compact_str::CompactString;

pub mod allowed;
pub mod builtins;
pub mod extract;
pub mod groot;
pub mod instantiate;
pub mod kind;
pub mod layout;
pub mod library;
pub mod manifest;
pub mod owned;
pub mod prompt;
pub mod registry;
pub mod span;
pub mod svg;
pub mod tree;
pub mod xml;

pub use kind::{NodeKind, PortDirection, PortType};
pub use library::PrimitiveLibrary;
pub use registry::Registry;
pub use span::{LineColumn, Span, line_column, line_columns};
pub use tree::{Attribute, BehaviorTree, Child, Comment, Document, Node, NodeForm, ParseError, RootItem, parse};
