//! The registry: every node type a factory knows, builtins plus a primitive library.

use crate::builtins::builtin_manifests;
use crate::library::PrimitiveLibrary;
use crate::manifest::NodeManifest;
use rustc_hash::FxHashMap;

/// The node types a BT.CPP factory would have registered.
#[derive(Debug, Clone)]
pub struct Registry {
    manifests: Vec<NodeManifest>,
    by_id: FxHashMap<String, usize>,
    library: PrimitiveLibrary,
}

/// A library node that clashes with a builtin (BT.CPP refuses to register it).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{0}' is already registered by BehaviorTree.CPP")]
pub struct AlreadyRegistered(pub String);

impl Registry {
    /// BT.CPP 4.8.2's builtins plus `library`.
    pub fn new(library: PrimitiveLibrary) -> Result<Self, AlreadyRegistered> {
        let mut registry = Self { manifests: Vec::new(), by_id: FxHashMap::default(), library: library.clone() };
        for manifest in builtin_manifests().into_iter().chain(library.manifests()) {
            if registry.by_id.contains_key(&manifest.id) {
                return Err(AlreadyRegistered(manifest.id));
            }
            registry.by_id.insert(manifest.id.clone(), registry.manifests.len());
            registry.manifests.push(manifest);
        }
        Ok(registry)
    }

    /// Builtins plus the embedded PAL v1 library.
    pub fn pal_v1() -> Self {
        Self::new(PrimitiveLibrary::pal_v1()).expect("PAL v1 does not clash with builtins")
    }

    /// The manifest registered under `id` (exact, case-sensitive).
    pub fn get(&self, id: &str) -> Option<&NodeManifest> {
        self.by_id.get(id).map(|&i| &self.manifests[i])
    }

    /// Where [`Registry::manifests`] holds the manifest registered under `id`.
    pub(crate) fn place(&self, id: &str) -> Option<usize> {
        self.by_id.get(id).copied()
    }

    /// Whether `id` is registered.
    pub fn contains(&self, id: &str) -> bool {
        self.by_id.contains_key(id)
    }

    /// All registered node types, builtins first.
    pub fn manifests(&self) -> &[NodeManifest] {
        &self.manifests
    }

    /// The primitive library this registry was built with.
    pub fn library(&self) -> &PrimitiveLibrary {
        &self.library
    }
}

impl Default for Registry {
    fn default() -> Self {
        Self::pal_v1()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kind::NodeKind;

    #[test]
    fn builtins_and_primitives_are_registered_case_sensitively() {
        let registry = Registry::pal_v1();
        assert_eq!(registry.get("Sequence").unwrap().kind, NodeKind::Control);
        assert_eq!(registry.get("GRASP").unwrap().kind, NodeKind::Action);
        assert_eq!(registry.get("IS_OPEN").unwrap().kind, NodeKind::Condition);
        assert!(registry.get("sequence").is_none());
        assert!(registry.get("SequenceStar").is_none());
        assert!(registry.get("TryCatch").is_none());
    }

    #[test]
    fn a_library_node_may_not_shadow_a_builtin() {
        let library = PrimitiveLibrary::from_json(r#"{"primitives":{"Sequence":{}}}"#).unwrap();
        assert_eq!(Registry::new(library).unwrap_err(), AlreadyRegistered("Sequence".into()));
    }
}
