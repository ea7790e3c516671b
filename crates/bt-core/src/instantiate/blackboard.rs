//! Blackboard scopes of an instantiated tree: one per tree instance, linked to its parent by the
//! SubTree's remapping, as BT.CPP 4.8.2 builds them. The entries are whatever the caller tracks
//! (a port type for the validator, a value for the executor).

use super::subtree::{Remap, SubtreeCall};
use rustc_hash::FxHashMap;
use std::borrow::Cow;

/// One scope: the main tree's (the first) or an expanded SubTree's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ScopeId(usize);

impl ScopeId {
    /// The main tree's scope.
    pub const MAIN: ScopeId = ScopeId(0);
}

/// A SubTree that names a tree already being expanded above it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("Recursive behavior tree cycle detected: {}", .trees.join(" -> "))]
pub struct Cycle {
    /// The trees from the first occurrence of the repeated one down to the repetition.
    pub trees: Vec<String>,
}

#[derive(Debug, Clone)]
struct Scope<'t, V> {
    tree: Cow<'t, str>,
    parent: Option<ScopeId>,
    entries: FxHashMap<String, V>,
    remap: FxHashMap<String, String>,
    autoremap: bool,
}

/// Every scope created so far, the main tree's first.
#[derive(Debug, Clone)]
pub struct Blackboards<'t, V> {
    scopes: Vec<Scope<'t, V>>,
}

impl<'t, V> Blackboards<'t, V> {
    /// The main tree's empty scope, [`ScopeId::MAIN`].
    pub fn new(main: impl Into<Cow<'t, str>>) -> Self {
        let main = Scope {
            tree: main.into(),
            parent: None,
            entries: FxHashMap::default(),
            remap: FxHashMap::default(),
            autoremap: false,
        };
        Self { scopes: vec![main] }
    }

    /// Creates the scope of `tree` expanded from a SubTree in `parent` with `call`'s remapping;
    /// each literal becomes an entry of the new scope through `literal`. Fails when `tree` is
    /// `parent`'s tree or one of its ancestors'.
    pub fn enter(
        &mut self,
        parent: ScopeId,
        tree: impl Into<Cow<'t, str>>,
        call: &SubtreeCall,
        mut literal: impl FnMut(&str) -> V,
    ) -> Result<ScopeId, Cycle> {
        let tree = tree.into();
        if self.ancestors(parent).any(|scope| scope.tree == tree) {
            let mut trees: Vec<String> = vec![tree.to_string()];
            for scope in self.ancestors(parent) {
                trees.push(scope.tree.to_string());
                if scope.tree == tree {
                    break;
                }
            }
            trees.reverse();
            return Err(Cycle { trees });
        }
        let mut scope = Scope {
            tree,
            parent: Some(parent),
            entries: FxHashMap::default(),
            remap: FxHashMap::default(),
            autoremap: call.autoremap,
        };
        for (port, remap) in &call.remapping {
            match remap {
                Remap::Key(key) => scope.remap.insert(port.to_string(), key.to_string()).map(drop),
                Remap::Literal(value) => scope.entries.insert(port.to_string(), literal(value)).map(drop),
            };
        }
        self.scopes.push(scope);
        Ok(ScopeId(self.scopes.len() - 1))
    }

    /// `scope` and the scopes above it, innermost first.
    fn ancestors(&self, scope: ScopeId) -> impl Iterator<Item = &Scope<'t, V>> {
        std::iter::successors(Some(&self.scopes[scope.0]), |s| s.parent.map(|p| &self.scopes[p.0]))
    }

    /// The tree whose instance `scope` is.
    pub fn tree(&self, scope: ScopeId) -> &str {
        &self.scopes[scope.0].tree
    }

    /// The trees instantiated so far, once per instance, the main tree first.
    pub fn trees(&self) -> impl Iterator<Item = &str> {
        self.scopes.iter().map(|s| s.tree.as_ref())
    }

    /// The scope that holds (or would create) `key` as seen from `scope`, and the key there:
    /// `@key` is the main tree's; otherwise a scope's own entry, else its remapping into the
    /// parent, else with `_autoremap` the parent's key of the same name unless it starts with
    /// `_`, else the scope's own (new) entry.
    pub fn owner(&self, mut scope: ScopeId, key: &str) -> (ScopeId, String) {
        if let Some(main_key) = key.strip_prefix('@') {
            return (ScopeId::MAIN, main_key.to_owned());
        }
        let mut key = key.to_owned();
        loop {
            let s = &self.scopes[scope.0];
            if s.entries.contains_key(&key) {
                return (scope, key);
            }
            let Some(parent) = s.parent else { return (scope, key) };
            if let Some(mapped) = s.remap.get(&key) {
                key.clone_from(mapped);
            } else if !s.autoremap || key.starts_with('_') {
                return (scope, key);
            }
            scope = parent;
        }
    }

    /// The entry `key` names from `scope`, if it exists.
    pub fn get(&self, scope: ScopeId, key: &str) -> Option<&V> {
        let (owner, key) = self.owner(scope, key);
        self.scopes[owner.0].entries.get(&key)
    }

    /// Creates or replaces the entry `key` names from `scope`.
    pub fn insert(&mut self, scope: ScopeId, key: &str, value: V) {
        let (owner, key) = self.owner(scope, key);
        self.scopes[owner.0].entries.insert(key, value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Text;

    fn call(autoremap: bool, remapping: &[(&str, Remap)]) -> SubtreeCall {
        SubtreeCall { autoremap, remapping: remapping.iter().map(|(p, r)| (Text::from(*p), r.clone())).collect() }
    }

    #[test]
    fn keys_follow_remapping_and_autoremap() {
        let mut bb: Blackboards<'_, String> = Blackboards::new("Main");
        bb.insert(ScopeId::MAIN, "obj", "cup".into());
        bb.insert(ScopeId::MAIN, "_secret", "s".into());
        let remapping = [("thing", Remap::Key("obj".into())), ("n", Remap::Literal("3".into()))];
        let remapped = bb.enter(ScopeId::MAIN, "A", &call(false, &remapping), |v| format!("literal {v}")).unwrap();
        let get = |bb: &Blackboards<'_, String>, scope, key| bb.get(scope, key).cloned();
        assert_eq!(get(&bb, remapped, "thing").as_deref(), Some("cup"));
        assert_eq!(get(&bb, remapped, "n").as_deref(), Some("literal 3"));
        assert_eq!(get(&bb, remapped, "obj"), None, "no autoremap: the parent's keys are not visible");
        assert_eq!(get(&bb, remapped, "@obj").as_deref(), Some("cup"));
        let auto = bb.enter(remapped, "B", &call(true, &[]), str::to_owned).unwrap();
        assert_eq!(get(&bb, auto, "thing").as_deref(), Some("cup"));
        assert_eq!(get(&bb, auto, "_secret"), None, "private keys are not autoremapped");
        bb.insert(auto, "fresh", "new".into());
        assert_eq!(get(&bb, remapped, "fresh").as_deref(), Some("new"), "an autoremapped key is created in the parent");
        assert_eq!(bb.trees().collect::<Vec<_>>(), ["Main", "A", "B"]);
        assert_eq!(bb.tree(auto), "B");
    }

    #[test]
    fn a_tree_may_not_expand_inside_itself() {
        let mut bb: Blackboards<'_, ()> = Blackboards::new("Main");
        let a = bb.enter(ScopeId::MAIN, "A", &SubtreeCall::default(), |_| ()).unwrap();
        let b = bb.enter(a, "B", &SubtreeCall::default(), |_| ()).unwrap();
        let cycle = bb.enter(b, "A", &SubtreeCall::default(), |_| ()).unwrap_err();
        assert_eq!(cycle.trees, ["A", "B", "A"]);
        assert_eq!(
            bb.enter(ScopeId::MAIN, "Main", &SubtreeCall::default(), |_| ()).unwrap_err().trees,
            ["Main", "Main"]
        );
        assert!(bb.enter(b, "C", &SubtreeCall::default(), |_| ()).is_ok(), "siblings may repeat");
    }
}
