//! BehaviorTree.CPP 4.8.2's string conversions for typed ports, which run when a tree loads.

use bt_core::PortType;
use bt_core::instantiate::syntax::parse_bool;
use bt_core::kind::QueueElement;

/// Whether BT.CPP's load-time conversion of `value` to `ty` succeeds. Types BT.CPP does not convert
/// at load (`std::string`, untyped, `NodeStatus`) always succeed.
pub fn converts(value: &str, ty: PortType) -> bool {
    match ty {
        PortType::Int => int(value).is_some_and(|v| i32::try_from(v).is_ok()),
        // Read as a signed number, then range-checked: "-0" converts, "-5" does not.
        PortType::Unsigned => int(value).is_some_and(|v| u32::try_from(v).is_ok()),
        PortType::Bool => parse_bool(value).is_some(),
        PortType::Double => double(value),
        PortType::Queue(element) => value.split(';').all(|item| match element {
            QueueElement::Int => converts(item, PortType::Int),
            QueueElement::Bool => converts(item, PortType::Bool),
            QueueElement::Double => converts(item, PortType::Double),
            QueueElement::String => true,
        }),
        PortType::String | PortType::NodeStatus | PortType::Any => true,
    }
}

/// `std::from_chars` for integers: an optional `-`, then the longest run of decimal digits; the rest
/// of the text is ignored. No leading whitespace or `+`.
fn int(value: &str) -> Option<i64> {
    let digits_from = usize::from(value.starts_with('-'));
    let digits = value[digits_from..].bytes().take_while(u8::is_ascii_digit).count();
    if digits == 0 {
        return None;
    }
    let text = &value[..digits_from + digits];
    // Longer than any 64-bit value: certainly out of 32-bit range.
    text.parse::<i64>().ok().or(Some(i64::MAX))
}

/// `std::stod`: leading whitespace skipped, the longest numeric prefix read, a failure when there is
/// none or the value overflows.
fn double(value: &str) -> bool {
    let text = value.trim_start_matches([' ', '\t', '\n', '\r', '\x0b', '\x0c']);
    let unsigned = text.strip_prefix(['+', '-']).unwrap_or(text);
    let lower = unsigned.to_ascii_lowercase();
    if lower.starts_with("inf") || lower.starts_with("nan") {
        return true;
    }
    let bytes = unsigned.as_bytes();
    let mut end = bytes.iter().take_while(|b| b.is_ascii_digit()).count();
    let mut digits = end;
    if bytes.get(end) == Some(&b'.') {
        let fraction = bytes[end + 1..].iter().take_while(|b| b.is_ascii_digit()).count();
        digits += fraction;
        end += 1 + fraction;
    }
    if digits == 0 {
        return false;
    }
    if bytes.get(end).is_some_and(|&b| b == b'e' || b == b'E') {
        let mut j = end + 1;
        if bytes.get(j).is_some_and(|&b| b == b'+' || b == b'-') {
            j += 1;
        }
        let exponent = bytes[j.min(bytes.len())..].iter().take_while(|b| b.is_ascii_digit()).count();
        if exponent > 0 {
            end = j + exponent;
        }
    }
    unsigned[..end].parse::<f64>().is_ok_and(f64::is_finite)
}

/// BT.CPP's `NodeStatus` names, accepted when a `NodeStatus` port is read at tick.
pub fn node_status(value: &str) -> bool {
    matches!(value, "IDLE" | "RUNNING" | "SUCCESS" | "FAILURE" | "SKIPPED")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integers_follow_from_chars() {
        for ok in ["3", "3abc", "2.7", "0x10", "-1", "2147483647", "-2147483648"] {
            assert!(converts(ok, PortType::Int), "{ok}");
        }
        for bad in ["", " 3", "+3", "abc", "2147483648", "99999999999", "-"] {
            assert!(!converts(bad, PortType::Int), "{bad}");
        }
        assert!(converts("4294967295", PortType::Unsigned));
        assert!(!converts("-5", PortType::Unsigned));
        assert!(converts("-0", PortType::Unsigned));
        assert!(!converts("4294967296", PortType::Unsigned));
    }

    #[test]
    fn booleans_and_doubles() {
        assert!(converts("TRUE", PortType::Bool));
        assert!(!converts("yes", PortType::Bool));
        assert!(!converts("tRue", PortType::Bool));
        assert!(converts(" 2.5x", PortType::Double));
        assert!(converts(".5", PortType::Double));
        assert!(!converts("x", PortType::Double));
        assert!(!converts("1e999", PortType::Double));
        assert!(converts("1;2;3", PortType::Queue(QueueElement::Int)));
        assert!(!converts("1;b", PortType::Queue(QueueElement::Int)));
    }
}
