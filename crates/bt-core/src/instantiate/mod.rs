//! How BehaviorTree.CPP 4.8.2 instantiates a parsed document: which tree is the main one, what a
//! `<SubTree>` element remaps ([`SubtreeCall`]), the blackboard scopes that remapping links
//! ([`Blackboards`]), and the syntax of `{key}` references and bools ([`syntax`]).
//!
//! bt-validate's load check and bt-exec's loader both walk a tree with these rules; each builds
//! its own result (diagnostics, a program). The rules are in `docs/btcpp-rules.md`, confirmed
//! against the real library.
//!
//! ```
//! use bt_core::instantiate::{Blackboards, ScopeId, SubtreeCall, Trees};
//! use bt_core::{Registry, parse};
//!
//! let doc = parse(r#"<root main_tree_to_execute="Main">
//!     <BehaviorTree ID="Main"><SubTree ID="Pick" target="cup" _autoremap="True"/></BehaviorTree>
//!     <BehaviorTree ID="Pick"><GRASP obj="{target}"/></BehaviorTree></root>"#, &Registry::pal_v1())?;
//! let trees = Trees::new(&doc);
//! let (main, tree) = trees.main(&doc)?;
//! let call = SubtreeCall::parse(&tree.top().unwrap(), &[]).unwrap();
//! let mut blackboards = Blackboards::new(main);
//! let pick = blackboards.enter(ScopeId::MAIN, "Pick", &call, str::to_owned)?;
//! assert_eq!(blackboards.get(pick, "target").map(String::as_str), Some("cup"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod blackboard;
mod subtree;
pub mod syntax;

pub use blackboard::{Blackboards, Cycle, ScopeId};
pub use subtree::{ModelPort, Remap, SubtreeCall, SubtreeError};

use crate::tree::{BehaviorTree, Document};
use rustc_hash::FxHashMap;
use std::borrow::Cow;

/// The name BT.CPP registers the `index`-th `<BehaviorTree>` (0-based, source order) under: its
/// `ID`, or `BehaviorTree_{index}` without one.
pub fn tree_name<'d>(index: usize, tree: &BehaviorTree<'d>) -> Cow<'d, str> {
    tree.id.map_or_else(|| format!("BehaviorTree_{index}").into(), Cow::Borrowed)
}

/// A document's trees by registered name; for a repeated name the later tree.
#[derive(Debug, Clone, Default)]
pub struct Trees<'d> {
    by_name: FxHashMap<Cow<'d, str>, BehaviorTree<'d>>,
}

/// Why no main tree can be chosen.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MainTreeError {
    /// `main_tree_to_execute` names no tree.
    #[error("Can't find a tree with name: {0}")]
    NotFound(String),
    /// No `main_tree_to_execute`, and not exactly one tree.
    #[error("[main_tree_to_execute] was not specified correctly")]
    NotSpecified,
}

impl<'d> Trees<'d> {
    /// Registers `doc`'s trees as BT.CPP does.
    pub fn new(doc: &'d Document<'_>) -> Self {
        let by_name = doc.trees().enumerate().map(|(index, tree)| (tree_name(index, &tree), tree)).collect();
        Self { by_name }
    }

    /// The tree registered as `name`.
    pub fn get(&self, name: &str) -> Option<BehaviorTree<'d>> {
        self.by_name.get(name).copied()
    }

    /// Number of registered names.
    pub fn len(&self) -> usize {
        self.by_name.len()
    }

    /// Whether no tree is registered.
    pub fn is_empty(&self) -> bool {
        self.by_name.is_empty()
    }

    /// Every registered tree with its name, in no particular order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, BehaviorTree<'d>)> + '_ {
        self.by_name.iter().map(|(name, tree)| (name.as_ref(), *tree))
    }

    /// The tree BT.CPP executes, with its name: the one `main_tree_to_execute` names (even an
    /// empty name), otherwise the only one.
    pub fn main(&self, doc: &Document) -> Result<(Cow<'d, str>, BehaviorTree<'d>), MainTreeError> {
        let found = match doc.main_tree_to_execute() {
            Some(name) => self.by_name.get_key_value(name).ok_or_else(|| MainTreeError::NotFound(name.to_owned()))?,
            None if self.by_name.len() == 1 => self.by_name.iter().next().expect("one tree"),
            None => return Err(MainTreeError::NotSpecified),
        };
        Ok((found.0.clone(), *found.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Registry, parse};

    #[test]
    fn the_main_tree_is_named_or_the_only_one() {
        let registry = Registry::pal_v1();
        let doc = |xml: &'static str| parse(xml, &registry).unwrap();
        let two =
            doc("<root><BehaviorTree ID='A'><GRASP/></BehaviorTree><BehaviorTree ID='B'><CUT/></BehaviorTree></root>");
        assert_eq!(Trees::new(&two).main(&two).unwrap_err(), MainTreeError::NotSpecified);
        let unnamed = doc("<root><BehaviorTree><GRASP/></BehaviorTree></root>");
        assert_eq!(Trees::new(&unnamed).main(&unnamed).unwrap().0, "BehaviorTree_0");
        let chosen = doc(
            "<root main_tree_to_execute='B'><BehaviorTree ID='A'><GRASP/></BehaviorTree><BehaviorTree ID='B'><CUT/></BehaviorTree><BehaviorTree ID='B'><OPEN/></BehaviorTree></root>",
        );
        let trees = Trees::new(&chosen);
        let (name, tree) = trees.main(&chosen).unwrap();
        assert_eq!((name.as_ref(), tree.top().unwrap().id()), ("B", "OPEN"), "the later B replaces the earlier");
        assert_eq!(trees.len(), 2);
        let missing = doc("<root main_tree_to_execute=''><BehaviorTree ID='A'><GRASP/></BehaviorTree></root>");
        assert_eq!(Trees::new(&missing).main(&missing).unwrap_err(), MainTreeError::NotFound(String::new()));
    }
}
