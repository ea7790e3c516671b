//! The names a prompt may allow: primitives of the library and object names. One rule serves the
//! prompt builder (bt-judge) and the grammar constraint (bt-constrain), so a list one accepts the
//! other accepts too.

use crate::{NodeKind, Registry};

/// The longest object name accepted in an objects list.
pub const MAX_OBJECT_NAME: usize = 64;

/// Why a name cannot be allowed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AllowedError {
    /// An allowed action or condition is not a primitive of the library.
    #[error("{kind} '{name}' is not in the primitive library '{library}'{hint}")]
    UnknownPrimitive {
        /// `action` or `condition`.
        kind: &'static str,
        /// The name as given.
        name: String,
        /// The library's name.
        library: String,
        /// `" (did you mean GRASP?)"` or empty.
        hint: String,
    },
    /// An object name cannot appear as an `obj` value.
    #[error("object name {name:?} is invalid: {reason}")]
    InvalidObject {
        /// The name as given.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
}

/// Checks that `name` is a primitive (not a builtin) of `kind` in `registry`; the error suggests
/// the library's name for a synonym, or says what kind of node the name is.
pub fn check_primitive(registry: &Registry, name: &str, kind: NodeKind) -> Result<(), AllowedError> {
    if registry.get(name).is_some_and(|m| !m.builtin && m.kind == kind) {
        return Ok(());
    }
    let library = registry.library();
    let hint = match library.synonym_of(name) {
        Some(id) => format!(" (did you mean {id}?)"),
        None => match registry.get(name) {
            Some(m) => format!(" (it is a {})", m.kind),
            None => String::new(),
        },
    };
    let kind = if kind == NodeKind::Condition { "condition" } else { "action" };
    Err(AllowedError::UnknownPrimitive { kind, name: name.to_owned(), library: library.name.clone(), hint })
}

/// Object names are what BDDL and the prompts use: ASCII letters, digits, `_`, `.` and `-`,
/// starting with a letter or digit, at most [`MAX_OBJECT_NAME`] bytes.
pub fn check_object_name(name: &str) -> Result<(), AllowedError> {
    let invalid = |reason| Err(AllowedError::InvalidObject { name: name.to_owned(), reason });
    match name.chars().next() {
        None => invalid("it is empty"),
        Some(first) if !first.is_ascii_alphanumeric() => invalid("it must start with a letter or digit"),
        _ if name.len() > MAX_OBJECT_NAME => invalid("it is longer than 64 characters"),
        _ if !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-')) => {
            invalid("only ASCII letters, digits, '_', '.' and '-' are allowed")
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_checked_by_kind_with_hints() {
        let registry = Registry::pal_v1();
        assert_eq!(check_primitive(&registry, "GRASP", NodeKind::Action), Ok(()));
        let synonym = check_primitive(&registry, "GRAB", NodeKind::Action).unwrap_err().to_string();
        assert!(
            synonym.contains("'GRAB' is not in the primitive library") && synonym.ends_with("(did you mean GRASP?)"),
            "{synonym}"
        );
        let builtin = check_primitive(&registry, "Sequence", NodeKind::Action).unwrap_err().to_string();
        assert!(builtin.ends_with("(it is a control)"), "{builtin}");
        let kind = check_primitive(&registry, "GRASP", NodeKind::Condition).unwrap_err().to_string();
        assert!(kind.starts_with("condition 'GRASP'"), "{kind}");
    }

    #[test]
    fn object_names() {
        for good in ["cup", "can_of_soda_1", "cabinet.n.01_1", "9-volt"] {
            assert_eq!(check_object_name(good), Ok(()), "{good}");
        }
        for (bad, reason) in
            [("", "empty"), ("_cup", "start with"), ("the cup", "only ASCII"), (&"x".repeat(65), "longer than 64")]
        {
            assert!(check_object_name(bad).unwrap_err().to_string().contains(reason), "{bad}");
        }
    }
}
