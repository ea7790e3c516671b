//! What a `<SubTree>` element asks of the tree it expands: BT.CPP 4.8.2's remapping rules.

use super::syntax::{blackboard_pointer, is_port_name, parse_bool};
use crate::Text;
use crate::tree::{Attribute, Node};

/// How one port of an expanded tree gets its value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Remap {
    /// It is the parent's entry with this key (`port="{key}"`; `port="{=}"` is the port's own name).
    Key(Text),
    /// It is this string, stored in the expanded tree's own blackboard.
    Literal(Text),
}

impl Remap {
    /// A remapping value as BT.CPP reads it: a [`blackboard_pointer`] is a key, anything else a
    /// literal (a bare `=` too).
    pub fn parse(value: &str) -> Self {
        match blackboard_pointer(value) {
            Some(key) => Remap::Key(key.into()),
            None => Remap::Literal(value.into()),
        }
    }
}

/// A port a `<TreeNodesModel>` declares for a SubTree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelPort<'a> {
    /// Port name.
    pub name: &'a str,
    /// Its default; a port without one (or with an empty one) must be remapped.
    pub default: Option<&'a str>,
}

/// The remapping of one `<SubTree>` element.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SubtreeCall {
    /// `_autoremap`: keys the expanded tree does not remap or hold fall through to the parent's
    /// blackboard (except private keys, which start with `_`).
    pub autoremap: bool,
    /// Port → value, in attribute order, then model defaults.
    pub remapping: Vec<(Text, Remap)>,
}

/// Why a `<SubTree>` element cannot be expanded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SubtreeError<'n> {
    /// `_autoremap` is not one of BT.CPP's bool spellings.
    #[error("convertFromString(): invalid bool conversion of _autoremap=\"{}\"", .0.value)]
    BadAutoremap(Attribute<'n>),
    /// A model port without default that the element neither remaps nor autoremaps.
    #[error(
        "In the <TreeNodesModel> the <Subtree ID=\"{tree}\"> is defining a mandatory port called [{port}], but you are not remapping it"
    )]
    UnmappedPort {
        /// The SubTree's ID.
        tree: Text,
        /// The port.
        port: Text,
    },
}

impl SubtreeCall {
    /// Reads `node`'s attributes as BT.CPP does, in order: `{=}` means `{port}`; `_autoremap` must
    /// be a bool; other attributes count only when [`is_port_name`]. Then every `model` port not
    /// remapped gets its default, unless `_autoremap` is on.
    pub fn parse<'n>(node: &Node<'n>, model: &[ModelPort<'_>]) -> Result<Self, SubtreeError<'n>> {
        let mut call = SubtreeCall::default();
        for attribute in node.attributes() {
            if attribute.name == "_autoremap" {
                call.autoremap = parse_bool(attribute.value).ok_or(SubtreeError::BadAutoremap(attribute))?;
            } else if is_port_name(attribute.name) {
                let remap = if attribute.value == "{=}" {
                    Remap::Key(attribute.name.into())
                } else {
                    Remap::parse(attribute.value)
                };
                call.remapping.push((attribute.name.into(), remap));
            }
        }
        if call.autoremap {
            return Ok(call);
        }
        for port in model {
            if call.remapping.iter().any(|(name, _)| name == port.name) {
                continue;
            }
            match port.default.filter(|d| !d.is_empty()) {
                Some(default) => call.remapping.push((port.name.into(), Remap::parse(default))),
                None => return Err(SubtreeError::UnmappedPort { tree: node.id().into(), port: port.name.into() }),
            }
        }
        Ok(call)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Registry, parse};

    /// What `f` makes of the `<SubTree ID='B' …/>` with `attributes`.
    fn with_subtree<R>(attributes: &str, f: impl FnOnce(&Node) -> R) -> R {
        let xml = format!("<root><BehaviorTree ID='A'><SubTree ID='B' {attributes}/></BehaviorTree></root>");
        let doc = parse(&xml, &Registry::pal_v1()).unwrap();
        f(&doc.tree("A").unwrap().top().unwrap())
    }

    fn call(attributes: &str, model: &[ModelPort<'_>]) -> Result<SubtreeCall, String> {
        with_subtree(attributes, |node| SubtreeCall::parse(node, model).map_err(|e| e.to_string()))
    }

    #[test]
    fn attributes_become_keys_or_literals() {
        let call =
            call(r#"name="n" ID2="x" a="{=}" b="=" c=" {k} " d="{ k }" e="cup" _private="{p}" _autoremap="True""#, &[])
                .unwrap();
        assert!(call.autoremap);
        let key = |k: &str| Remap::Key(k.into());
        let literal = |v: &str| Remap::Literal(v.into());
        assert_eq!(
            call.remapping,
            [
                ("ID2".into(), literal("x")),
                ("a".into(), key("a")),
                ("b".into(), literal("=")),
                ("c".into(), key("k")),
                ("d".into(), key(" k ")),
                ("e".into(), literal("cup")),
            ]
        );
    }

    #[test]
    fn autoremap_must_be_a_bool() {
        for value in [" true", "yes", "", "{=}"] {
            let bad = with_subtree(
                &format!("_autoremap=\"{value}\""),
                |node| matches!(SubtreeCall::parse(node, &[]), Err(SubtreeError::BadAutoremap(a)) if a.value == value),
            );
            assert!(bad, "{value:?}");
        }
        assert!(!call("_autoremap='FALSE'", &[]).unwrap().autoremap);
    }

    #[test]
    fn model_ports_need_a_remapping_a_default_or_autoremap() {
        let mandatory = [ModelPort { name: "target", default: None }];
        let defaulted = [ModelPort { name: "target", default: Some("{obj}") }];
        assert_eq!(
            call("", &mandatory).unwrap_err(),
            "In the <TreeNodesModel> the <Subtree ID=\"B\"> is defining a mandatory port called [target], but you are not remapping it"
        );
        assert!(call("target='cup'", &mandatory).is_ok());
        assert_eq!(call("_autoremap='1'", &mandatory).unwrap().remapping, []);
        assert_eq!(call("", &defaulted).unwrap().remapping, [("target".into(), Remap::Key("obj".into()))]);
    }
}
