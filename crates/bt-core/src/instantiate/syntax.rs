//! The value syntax BT.CPP 4.8.2 reads while it instantiates a tree: port names, `{key}`
//! references and bools.

/// Whether BT.CPP treats attribute `name` as a port (`IsAllowedPortName`): the first character is
/// an ASCII letter and the name is not reserved (`name`, `ID`; the other reserved names start with
/// `_`).
pub fn is_port_name(name: &str) -> bool {
    name.as_bytes().first().is_some_and(u8::is_ascii_alphabetic) && name != "name" && name != "ID"
}

/// BT.CPP's `convertFromString<bool>`: exactly `1 true True TRUE` or `0 false False FALSE`, no
/// spaces.
pub fn parse_bool(value: &str) -> Option<bool> {
    match value {
        "1" | "true" | "True" | "TRUE" => Some(true),
        "0" | "false" | "False" | "FALSE" => Some(false),
        _ => None,
    }
}

/// The key of a blackboard reference (`isBlackboardPointer`): spaces around the braces are
/// dropped, spaces inside are part of the key (`" {k} "` names `k`, `"{ k }"` names `" k "`); at
/// least 3 characters once the outer spaces are gone.
pub fn blackboard_pointer(value: &str) -> Option<&str> {
    let trimmed = value.trim_matches(' ');
    (trimmed.len() >= 3 && trimmed.starts_with('{') && trimmed.ends_with('}')).then(|| &trimmed[1..trimmed.len() - 1])
}

/// The blackboard key a node's port `port` reads with value `value` (`getRemappedKey`): `{=}` and
/// a bare `=` name the port itself, otherwise [`blackboard_pointer`].
pub fn port_key<'v>(port: &'v str, value: &'v str) -> Option<&'v str> {
    if value == "{=}" || value == "=" { Some(port) } else { blackboard_pointer(value) }
}

/// BT.CPP's own test, before it converts a typed port's value at load, of whether the value is a
/// reference (and so not converted): `{…}` with at least 3 characters and nothing stripped. So
/// `" {k} "` on an `int` port fails to convert although [`port_key`] would read `k`.
pub fn skips_conversion(value: &str) -> bool {
    value.len() >= 3 && value.starts_with('{') && value.ends_with('}')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn references_strip_outer_spaces_only() {
        assert_eq!(blackboard_pointer("{k}"), Some("k"));
        assert_eq!(blackboard_pointer("  {k} "), Some("k"));
        assert_eq!(blackboard_pointer("{ k }"), Some(" k "));
        assert_eq!(blackboard_pointer("{=}"), Some("="));
        assert_eq!(blackboard_pointer("{}"), None);
        assert_eq!(blackboard_pointer(" {} "), None);
        assert_eq!(blackboard_pointer("k"), None);
        assert_eq!(blackboard_pointer("{k"), None);
        assert_eq!(blackboard_pointer("\t{k}"), None, "only spaces are stripped");
    }

    #[test]
    fn a_port_may_name_itself() {
        assert_eq!(port_key("msec", "{=}"), Some("msec"));
        assert_eq!(port_key("msec", "="), Some("msec"));
        assert_eq!(port_key("msec", " {=} "), Some("="));
        assert_eq!(port_key("msec", " {t} "), Some("t"));
        assert_eq!(port_key("msec", "10"), None);
        assert!(skips_conversion("{t}") && !skips_conversion(" {t} ") && !skips_conversion("{}"));
    }

    #[test]
    fn bools_and_port_names() {
        for (text, want) in [("True", Some(true)), ("TRUE", Some(true)), ("1", Some(true)), ("False", Some(false))] {
            assert_eq!(parse_bool(text), want, "{text}");
        }
        for text in [" true", "true ", "yes", "tRue", "", "{=}"] {
            assert_eq!(parse_bool(text), None, "{text:?}");
        }
        assert!(is_port_name("obj") && is_port_name("Obj") && is_port_name("x_1"));
        assert!(!is_port_name("name") && !is_port_name("ID") && !is_port_name("_autoremap"));
        assert!(!is_port_name("_description") && !is_port_name("1x") && !is_port_name(""));
        // The check above leaves out only `name` and `ID`: every other reserved name starts with `_`.
        for reserved in crate::builtins::RESERVED_ATTRIBUTES {
            assert!(!is_port_name(reserved), "{reserved}");
        }
    }
}
