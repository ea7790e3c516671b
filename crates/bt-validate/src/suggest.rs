//! Fix hints: "did you mean GRASP?" for unknown node names, "GRASP takes obj" for bad attributes.

use bt_core::Registry;
use bt_core::manifest::NodeManifest;

fn normalise(name: &str) -> String {
    name.trim().replace(['-', ' '], "_").to_ascii_uppercase()
}

/// The registered node type `name` most likely meant, as a hint.
pub fn unknown_node(name: &str, registry: &Registry) -> Option<String> {
    if let Some(primitive) = registry.library().synonym_of(name) {
        return Some(format!("did you mean {primitive}? ({name} is not a primitive of this library)"));
    }
    let wanted = normalise(name);
    if let Some(m) = registry.manifests().iter().find(|m| normalise(&m.id) == wanted) {
        return Some(format!("did you mean {}? node names are case-sensitive and use '_'", m.id));
    }
    let limit = (wanted.chars().count() / 3).clamp(1, 3);
    registry
        .manifests()
        .iter()
        .map(|m| (strsim::damerau_levenshtein(&normalise(&m.id), &wanted), m))
        .filter(|&(distance, _)| distance <= limit)
        .min_by_key(|&(distance, m)| (distance, m.builtin))
        .map(|(_, m)| format!("did you mean {}?", m.id))
}

/// A hint for attribute `attribute` that `manifest` does not declare.
pub fn undeclared_port(attribute: &str, manifest: &NodeManifest) -> String {
    if let Some(port) = manifest.ports.iter().find(|p| p.name.eq_ignore_ascii_case(attribute)) {
        return format!("port names are case-sensitive: did you mean {}?", port.name);
    }
    match manifest.ports.as_slice() {
        [] => format!("{} takes no parameters", manifest.id),
        ports => {
            let names: Vec<_> = ports.iter().map(|p| p.name.as_str()).collect();
            format!("{} takes {}", manifest.id, names.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hints_name_the_intended_node() {
        let registry = Registry::pal_v1();
        assert!(unknown_node("GRAB", &registry).unwrap().starts_with("did you mean GRASP?"));
        assert!(unknown_node("PICK_UP", &registry).unwrap().starts_with("did you mean GRASP?"));
        assert!(unknown_node("sequence", &registry).unwrap().starts_with("did you mean Sequence?"));
        assert!(unknown_node("PLACE-ON-TOP", &registry).unwrap().starts_with("did you mean PLACE_ON_TOP?"));
        assert_eq!(unknown_node("NAVIGATE_TOO", &registry).as_deref(), Some("did you mean NAVIGATE_TO?"));
        assert_eq!(unknown_node("Xyzzy", &registry), None);
    }

    #[test]
    fn port_hints() {
        let registry = Registry::pal_v1();
        assert_eq!(undeclared_port("destination", registry.get("PLACE_NEXT_TO").unwrap()), "PLACE_NEXT_TO takes obj");
        assert_eq!(undeclared_port("obj", registry.get("RELEASE").unwrap()), "RELEASE takes no parameters");
        assert_eq!(
            undeclared_port("Obj", registry.get("GRASP").unwrap()),
            "port names are case-sensitive: did you mean obj?"
        );
    }
}
