//! Primitive libraries: the robot's own node types, loaded from JSON at run time.
//!
//! The format is the reference system's `pal_v1.json`: `primitives` maps each Action ID to its
//! `params` (`name → type`) and the `required` subset. mmbt adds an optional `conditions` map of the
//! same shape for Condition nodes (`IS_OPEN`, `IS_REACHABLE`, used by the augmented dataset).
//! Types are `string`, `int`, `unsigned`, `bool`, `double` or `any`.

use crate::kind::{NodeKind, PortType};
use crate::manifest::{NodeManifest, PortSpec, Requirement};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The library mmbt ships: PAL v1, 22 primitives (and the augmented dataset's conditions).
pub const PAL_V1_JSON: &str = include_str!("../data/pal_v1.json");

/// A set of custom node types.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct PrimitiveLibrary {
    /// Library name.
    #[serde(default)]
    pub name: String,
    /// Library version.
    #[serde(default)]
    pub version: String,
    /// Action primitives by ID.
    pub primitives: BTreeMap<String, PrimitiveSpec>,
    /// Condition primitives by ID.
    #[serde(default)]
    pub conditions: BTreeMap<String, PrimitiveSpec>,
}

/// One primitive: its parameters (ports) and which of them are required.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct PrimitiveSpec {
    /// Parameter name → type name.
    #[serde(default)]
    pub params: BTreeMap<String, String>,
    /// Parameters a conformant tree must give.
    #[serde(default)]
    pub required: Vec<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Other names models use for this primitive (`GRAB` for `GRASP`), for "did you mean" hints.
    #[serde(default)]
    pub synonyms: Vec<String>,
}

/// Why a library could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    /// The file could not be read.
    #[error("cannot read primitive library {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The JSON is malformed or has the wrong shape.
    #[error("malformed primitive library: {0}")]
    Json(serde_json::Error),
    /// A parameter has a type this crate does not know.
    #[error(
        "primitive {primitive}: parameter '{param}' has unknown type '{ty}' (expected string, int, unsigned, bool, double or any)"
    )]
    UnknownType {
        /// Primitive ID.
        primitive: String,
        /// Parameter.
        param: String,
        /// The type as written.
        ty: String,
    },
    /// A required parameter is not among the parameters.
    #[error("primitive {primitive}: required parameter '{param}' is not declared in params")]
    UndeclaredRequired {
        /// Primitive ID.
        primitive: String,
        /// Parameter.
        param: String,
    },
    /// An ID appears both as an action and as a condition.
    #[error("'{0}' is declared both as a primitive and as a condition")]
    Duplicate(String),
}

impl PrimitiveLibrary {
    /// The built-in PAL v1 library.
    pub fn pal_v1() -> Self {
        Self::from_json(PAL_V1_JSON).expect("the embedded PAL v1 library is valid")
    }

    /// Parses and checks a library from JSON text.
    pub fn from_json(text: &str) -> Result<Self, LibraryError> {
        let library: Self = serde_json::from_str(text)?;
        library.check()?;
        Ok(library)
    }

    /// Reads a library file.
    pub fn from_path(path: &Path) -> Result<Self, LibraryError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| LibraryError::Io { path: path.display().to_string(), source })?;
        Self::from_json(&text)
    }

    fn check(&self) -> Result<(), LibraryError> {
        for (id, spec) in self.primitives.iter().chain(&self.conditions) {
            for (param, ty) in &spec.params {
                if port_type(ty).is_none() {
                    return Err(LibraryError::UnknownType {
                        primitive: id.clone(),
                        param: param.clone(),
                        ty: ty.clone(),
                    });
                }
            }
            if let Some(param) = spec.required.iter().find(|r| !spec.params.contains_key(*r)) {
                return Err(LibraryError::UndeclaredRequired { primitive: id.clone(), param: param.clone() });
            }
        }
        if let Some(id) = self.primitives.keys().find(|id| self.conditions.contains_key(*id)) {
            return Err(LibraryError::Duplicate(id.clone()));
        }
        Ok(())
    }

    /// The library's node types, as BT.CPP would see them once registered. Ports are untyped
    /// strings in BT.CPP terms only when declared `string`; required parameters are checked by
    /// conformance, since BT.CPP itself only fails at tick.
    pub fn manifests(&self) -> Vec<NodeManifest> {
        let kinds = self
            .primitives
            .iter()
            .map(|p| (p, NodeKind::Action))
            .chain(self.conditions.iter().map(|c| (c, NodeKind::Condition)));
        kinds
            .map(|((id, spec), kind)| NodeManifest {
                id: id.clone(),
                kind,
                ports: spec
                    .params
                    .iter()
                    .map(|(name, ty)| {
                        let port = PortSpec::input(name, port_type(ty).unwrap_or(PortType::Any));
                        if spec.required.contains(name) { port.required(Requirement::AtTick) } else { port }
                    })
                    .collect(),
                builtin: false,
                tick_children: None,
            })
            .collect()
    }

    /// The primitive that `name` is a listed synonym of.
    pub fn synonym_of(&self, name: &str) -> Option<&str> {
        self.primitives
            .iter()
            .chain(&self.conditions)
            .find_map(|(id, spec)| spec.synonyms.iter().any(|s| s.eq_ignore_ascii_case(name)).then_some(id.as_str()))
    }
}

fn port_type(name: &str) -> Option<PortType> {
    Some(match name {
        "string" | "str" => PortType::String,
        "int" | "integer" => PortType::Int,
        "unsigned" => PortType::Unsigned,
        "bool" | "boolean" => PortType::Bool,
        "double" | "float" | "number" => PortType::Double,
        "any" => PortType::Any,
        _ => return None,
    })
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<serde_json::Error> for LibraryError {
    fn from(e: serde_json::Error) -> Self {
        LibraryError::Json(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pal_v1_has_22_primitives_and_release_takes_no_obj() {
        let pal = PrimitiveLibrary::pal_v1();
        assert_eq!(pal.primitives.len(), 22);
        assert!(pal.primitives["RELEASE"].params.is_empty());
        for (id, spec) in pal.primitives.iter().filter(|(id, _)| *id != "RELEASE") {
            assert_eq!(spec.required, ["obj"], "{id}");
        }
        assert!(pal.conditions.contains_key("IS_REACHABLE"));
        assert_eq!(pal.synonym_of("grab"), Some("GRASP"));
        assert_eq!(pal.synonym_of("GRASP"), None);
    }

    #[test]
    fn bad_libraries_are_rejected_precisely() {
        let err = PrimitiveLibrary::from_json(r#"{"primitives":{"X":{"params":{"obj":"vec3"}}}}"#).unwrap_err();
        assert!(err.to_string().contains("unknown type 'vec3'"), "{err}");
        let err = PrimitiveLibrary::from_json(r#"{"primitives":{"X":{"required":["obj"]}}}"#).unwrap_err();
        assert!(err.to_string().contains("required parameter 'obj'"), "{err}");
        assert!(PrimitiveLibrary::from_json("{").is_err());
    }
}
