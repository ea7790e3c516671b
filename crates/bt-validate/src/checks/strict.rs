//! `xml_valid`: strict XML 1.0 well-formedness, independent of BT.CPP's leniencies.

use crate::codes::Code;
use crate::diagnostic::Diagnostic;
use bt_core::Span;

/// Entity declarations allowed in a DTD before the document counts as hostile.
const MAX_ENTITY_DECLARATIONS: usize = 1_000;

/// Checks well-formedness; `None` when the text is well-formed XML 1.0.
pub fn check(text: &str) -> Option<Diagnostic> {
    if simple_subset_is_well_formed(text) {
        return None;
    }
    full_check(text)
}

/// The full check (roxmltree), for everything the fast path does not vouch for.
pub fn full_check(text: &str) -> Option<Diagnostic> {
    if text.contains("<!ENTITY") && text.matches("<!ENTITY").count() > MAX_ENTITY_DECLARATIONS {
        return Some(Diagnostic::new(
            Code::NotWellFormed,
            Span::point(text.find("<!ENTITY").unwrap_or(0)),
            format!("more than {MAX_ENTITY_DECLARATIONS} entity declarations; refused as hostile"),
        ));
    }
    let options = roxmltree::ParsingOptions { allow_dtd: true, ..roxmltree::ParsingOptions::default() };
    let error = roxmltree::Document::parse_with_options(text, options).err()?;
    // Namespace binding is not part of XML 1.0 well-formedness (expat without namespace
    // processing accepts `<a:GRASP/>`); roxmltree checks it anyway.
    if matches!(error, roxmltree::Error::UnknownNamespace(..)) {
        return None;
    }
    let at = offset_of(text, error.pos());
    Some(Diagnostic::new(Code::NotWellFormed, Span::point(at), format!("not well-formed XML 1.0: {error}")))
}

/// A one-pass check of the XML most trees are written in: ASCII names, comments, attributes with
/// the predefined entities and character references, one root, nothing but whitespace around it;
/// no declaration, DOCTYPE, CDATA, processing instruction or namespace prefix. `true` only when
/// the text is certainly well-formed; `false` means "use the full check", not "malformed".
/// Tested differentially against roxmltree (tests below, fuzz target, case corpus).
pub fn simple_subset_is_well_formed(text: &str) -> bool {
    let b = text.as_bytes();
    let mut i = 0;
    let mut open: Vec<&[u8]> = Vec::new();
    let mut names: Vec<&[u8]> = Vec::new();
    let mut roots = 0;
    while i < b.len() {
        if b[i] != b'<' {
            let end = memchr_lt(b, i);
            if !valid_text(&b[i..end], !open.is_empty()) {
                return false;
            }
            i = end;
            continue;
        }
        match b.get(i + 1) {
            Some(b'!') => {
                if !b[i..].starts_with(b"<!--") {
                    return false;
                }
                let Some(len) = find(&b[i + 4..], b"--") else { return false };
                // The first `--` must be the end of the comment.
                if b.get(i + 4 + len + 2) != Some(&b'>') {
                    return false;
                }
                let body = &b[i + 4..i + 4 + len];
                if body.last() == Some(&b'-') || !valid_chars(body) {
                    return false;
                }
                i += 4 + len + 3;
            }
            Some(b'/') => {
                let (name, after) = name(b, i + 2);
                let Some(expected) = open.pop() else { return false };
                if name.is_empty() || name != expected {
                    return false;
                }
                let after = skip_space(b, after);
                if b.get(after) != Some(&b'>') {
                    return false;
                }
                i = after + 1;
            }
            _ => {
                let (tag, mut j) = name(b, i + 1);
                let at_top = open.is_empty();
                if tag.is_empty() || (at_top && roots == 1) {
                    return false;
                }
                names.clear();
                loop {
                    let spaced = j;
                    j = skip_space(b, j);
                    match b.get(j) {
                        Some(b'>') => {
                            open.push(tag);
                            j += 1;
                            break;
                        }
                        Some(b'/') if b.get(j + 1) == Some(&b'>') => {
                            j += 2;
                            break;
                        }
                        Some(_) if j > spaced => {
                            let (attribute, after) = name(b, j);
                            if attribute.is_empty() || names.contains(&attribute) {
                                return false;
                            }
                            names.push(attribute);
                            let eq = skip_space(b, after);
                            if b.get(eq) != Some(&b'=') {
                                return false;
                            }
                            let q = skip_space(b, eq + 1);
                            let Some(&quote) = b.get(q).filter(|&&c| c == b'"' || c == b'\'') else { return false };
                            let Some(len) = memchr::memchr(quote, &b[q + 1..]) else { return false };
                            let value = &b[q + 1..q + 1 + len];
                            if value.contains(&b'<') || !valid_text(value, true) {
                                return false;
                            }
                            j = q + 1 + len + 1;
                        }
                        _ => return false,
                    }
                }
                if at_top {
                    roots += 1;
                }
                i = j;
            }
        }
    }
    open.is_empty() && roots == 1
}

/// The first occurrence of a short `needle` (memchr on its first byte, then compare).
fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    let mut from = 0;
    loop {
        let at = from + memchr::memchr(needle[0], &haystack[from..])?;
        if haystack[at..].starts_with(needle) {
            return Some(at);
        }
        from = at + 1;
    }
}

fn memchr_lt(b: &[u8], from: usize) -> usize {
    memchr::memchr(b'<', &b[from..]).map_or(b.len(), |p| from + p)
}

fn skip_space(b: &[u8], mut i: usize) -> usize {
    while b.get(i).is_some_and(|c| matches!(c, b' ' | b'\t' | b'\n' | b'\r')) {
        i += 1;
    }
    i
}

/// An ASCII XML name without `:`.
fn name(b: &[u8], from: usize) -> (&[u8], usize) {
    let mut i = from;
    if b.get(i).is_some_and(|c| c.is_ascii_alphabetic() || *c == b'_') {
        i += 1;
        while b.get(i).is_some_and(|c| c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'.')) {
            i += 1;
        }
    }
    (&b[from..i], i)
}

/// Character data: valid characters, references well-formed, no `]]>`; outside the root element
/// only whitespace.
fn valid_text(t: &[u8], inside: bool) -> bool {
    if !inside {
        return t.iter().all(|c| matches!(c, b' ' | b'\t' | b'\n' | b'\r'));
    }
    // Most text has none of the bytes that need a closer look.
    let plain = |c: &u8| *c >= 0x20 && !matches!(c, b'&' | b']' | 0xEF) || matches!(c, b'\t' | b'\n' | b'\r');
    if t.iter().all(plain) {
        return true;
    }
    if !valid_chars(t) || find(t, b"]]>").is_some() {
        return false;
    }
    let mut rest = t;
    while let Some(amp) = memchr::memchr(b'&', rest) {
        let Some(semi) = memchr::memchr(b';', &rest[amp..]) else { return false };
        if !valid_reference(&rest[amp + 1..amp + semi]) {
            return false;
        }
        rest = &rest[amp + semi + 1..];
    }
    true
}

fn valid_reference(body: &[u8]) -> bool {
    let code = match body {
        b"lt" | b"gt" | b"amp" | b"quot" | b"apos" => return true,
        [b'#', b'x', hex @ ..] if !hex.is_empty() && hex.len() <= 6 && hex.iter().all(u8::is_ascii_hexdigit) => {
            u32::from_str_radix(std::str::from_utf8(hex).unwrap_or("x"), 16).ok()
        }
        [b'#', dec @ ..] if !dec.is_empty() && dec.len() <= 7 && dec.iter().all(u8::is_ascii_digit) => {
            std::str::from_utf8(dec).ok().and_then(|d| d.parse().ok())
        }
        _ => None,
    };
    code.and_then(char::from_u32).is_some_and(is_xml_char)
}

fn is_xml_char(c: char) -> bool {
    matches!(c, '\t' | '\n' | '\r' | '\u{20}'..='\u{D7FF}' | '\u{E000}'..='\u{FFFD}' | '\u{10000}'..)
}

/// No control characters and no U+FFFE/U+FFFF (EF BF BE / EF BF BF, the only non-characters a
/// `&str` can hold).
fn valid_chars(t: &[u8]) -> bool {
    t.iter().enumerate().all(|(i, &c)| match c {
        0x20.. if c != 0xEF => true,
        b'\t' | b'\n' | b'\r' => true,
        0xEF => !(t.get(i + 1) == Some(&0xBF) && matches!(t.get(i + 2), Some(0xBE | 0xBF))),
        _ => false,
    })
}

/// The byte offset of roxmltree's 1-based row and column (columns count characters).
fn offset_of(text: &str, pos: roxmltree::TextPos) -> usize {
    let line_start = text
        .split_inclusive('\n')
        .take(pos.row.saturating_sub(1) as usize)
        .map(str::len)
        .sum::<usize>()
        .min(text.len());
    let column = pos.col.saturating_sub(1) as usize;
    text[line_start..].char_indices().nth(column).map_or(text.len(), |(i, _)| line_start + i)
}

#[cfg(test)]
mod tests {
    use super::{check, full_check, simple_subset_is_well_formed};
    use proptest::prelude::*;

    #[test]
    fn the_fast_path_covers_dataset_trees() {
        let tree = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Grasp cup -->\n      <Action ID=\"GRASP\" obj=\"cup &amp; lid\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>";
        assert!(simple_subset_is_well_formed(tree));
    }

    proptest! {
        /// Whatever the fast path vouches for, roxmltree accepts.
        #[test]
        fn the_fast_path_never_accepts_malformed_xml(
            parts in proptest::collection::vec(prop_oneof![
                Just("<root>".to_owned()), Just("</root>".to_owned()), Just("<a x='1'>".to_owned()),
                Just("</a>".to_owned()), Just("<b/>".to_owned()), Just("<!-- c -->".to_owned()),
                Just("&amp;".to_owned()), Just("&#0;".to_owned()), Just("&#x41;".to_owned()), Just("&foo;".to_owned()),
                Just("]]>".to_owned()), Just("<!--a--b-->".to_owned()), Just(" ".to_owned()), Just("\u{1}".to_owned()),
                Just("<a y=\"<\"/>".to_owned()), Just("<a y='1'y='2'/>".to_owned()), "[a-z<>&;'\"/= !-]{0,6}",
            ], 0..12)
        ) {
            let text = parts.concat();
            if simple_subset_is_well_formed(&text) {
                prop_assert!(full_check(&text).is_none(), "fast path accepted {:?}", text);
            }
        }
    }

    #[test]
    fn strict_xml_rejects_what_tinyxml2_tolerates() {
        assert!(check("<root><a/></root>").is_none());
        assert!(check("<?xml version=\"1.0\"?>\n<!DOCTYPE root>\n<root/>").is_none());
        for lenient in [
            "<root/><second/>",
            "text <root/>",
            "<root a=\"x < y\"/>",
            "<root>&foo;</root>",
            "<root><!-- a -- b --></root>",
        ] {
            assert!(check(lenient).is_some(), "{lenient}");
        }
    }

    #[test]
    fn unbound_prefixes_are_well_formed_xml_1_0() {
        assert!(check("<root><a:GRASP obj='x'/></root>").is_none());
    }

    #[test]
    fn the_position_points_into_the_input() {
        let text = "<root>\n  <a></b>\n</root>";
        let d = check(text).unwrap();
        assert_eq!(&text[d.span.start..d.span.start + 1], "<");
    }
}
