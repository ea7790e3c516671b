//! The entity-expansion budget of the strict XML check (see docs/limits.md).
//!
//! A strict parser replaces every reference to an internal entity by the entity's text, so a small
//! file can stand for gigabytes: one 100 KB entity referenced 50,000 times is 5 GB, with no nesting
//! at all. Before the strict parser runs, this pass works out from the DTD how many bytes each
//! entity expands to (nested references included) and adds them up over the references of the
//! document, stopping at the first reference that takes the total past the budget.

use memchr::memmem;
use std::collections::HashMap;

/// Bytes that the entity references of one document may expand to, all together.
pub const MAX_EXPANDED_BYTES: u64 = 1 << 20;

/// Entities nested deeper than this are refused (the strict parser allows as many).
pub const MAX_NESTING: u32 = 10;

/// Why a document's entity references are refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// The references up to and including the one at `at` expand to `total` bytes, more than `cap`.
    OverBudget {
        /// Byte offset of the reference that crosses the cap.
        at: usize,
        /// The entity it names.
        name: String,
        /// Expanded bytes up to and including it.
        total: u64,
        /// The cap that was crossed.
        cap: u64,
    },
    /// The entity referenced at `at` refers to itself, directly or through others.
    Loop {
        /// Byte offset of the reference.
        at: usize,
        /// The entity it names.
        name: String,
    },
    /// The entity referenced at `at` nests references more than [`MAX_NESTING`] deep.
    TooDeep {
        /// Byte offset of the reference.
        at: usize,
        /// The entity it names.
        name: String,
    },
}

impl Refusal {
    /// Byte offset of the offending reference.
    pub fn at(&self) -> usize {
        match self {
            Refusal::OverBudget { at, .. } | Refusal::Loop { at, .. } | Refusal::TooDeep { at, .. } => *at,
        }
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::OverBudget { name, total, cap, .. } => write!(
                f,
                "entity references expand to more than {cap} bytes (at least {total} by this &{name};); refused as hostile"
            ),
            Refusal::Loop { name, .. } => write!(f, "entity &{name}; refers to itself"),
            Refusal::TooDeep { name, .. } => {
                write!(f, "entity &{name}; nests references more than {MAX_NESTING} deep")
            }
        }
    }
}

/// Checks the references of `text` against `cap` expanded bytes. `Ok` holds the expanded total.
///
/// Every reference outside comments, CDATA sections, processing instructions and entity
/// declarations counts, whether in character data or in an attribute value; a reference that
/// the strict parser would reject anyway (an undeclared name) counts nothing.
pub fn check(text: &str, cap: u64) -> Result<u64, Refusal> {
    let declarations = declarations(text);
    if declarations.is_empty() {
        return Ok(0);
    }
    let sizes = measure(text, &declarations);
    let by_name: HashMap<&str, usize> = declarations.iter().enumerate().rev().map(|(i, d)| (d.name, i)).collect();
    let mut total: u64 = 0;
    references(text, &declarations, |at, name| {
        let Some(&index) = by_name.get(name) else { return Ok(()) };
        match sizes[index] {
            Size::Loop => Err(Refusal::Loop { at, name: name.to_owned() }),
            Size::Bytes { height, .. } if height > MAX_NESTING => Err(Refusal::TooDeep { at, name: name.to_owned() }),
            Size::Bytes { bytes, .. } => {
                total = total.saturating_add(bytes);
                if total <= cap { Ok(()) } else { Err(Refusal::OverBudget { at, name: name.to_owned(), total, cap }) }
            }
        }
    })?;
    Ok(total)
}

/// An internal general entity: `<!ENTITY name "value">`.
struct Declaration<'t> {
    name: &'t str,
    /// The value between the quotes, as byte offsets into the text.
    value: std::ops::Range<usize>,
    /// The whole declaration, whose references are not the document's.
    span: std::ops::Range<usize>,
}

/// What one entity expands to.
#[derive(Clone, Copy, PartialEq)]
enum Size {
    /// `bytes` of text through `height` levels of references (1: none inside).
    Bytes { bytes: u64, height: u32 },
    /// It refers to itself.
    Loop,
}

/// The internal general entity declarations, in source order (comments, CDATA sections and
/// processing instructions skipped). Parameter and external entities expand to nothing here.
fn declarations(text: &str) -> Vec<Declaration<'_>> {
    let mut found = Vec::new();
    let mut scan = Markup { text, pos: 0 };
    while let Some(at) = scan.next_markup() {
        let Some(end) = scan.skip_opaque(at) else {
            if let Some(declaration) = declaration(text, at) {
                scan.pos = declaration.span.end;
                found.push(declaration);
            } else {
                scan.pos = at + 1;
            }
            continue;
        };
        scan.pos = end;
    }
    found
}

/// The declaration at `at`, when it is one of an internal general entity.
fn declaration(text: &str, at: usize) -> Option<Declaration<'_>> {
    let rest = text[at..].strip_prefix("<!ENTITY")?;
    let after_keyword = rest.trim_start_matches(is_space);
    if after_keyword.len() == rest.len() || after_keyword.starts_with('%') {
        return None;
    }
    let name_len = after_keyword.find(|c: char| is_space(c) || matches!(c, '"' | '\'' | '>')).unwrap_or(0);
    let name = &after_keyword[..name_len];
    let value_part = after_keyword[name_len..].trim_start_matches(is_space);
    let quote = value_part.chars().next().filter(|&q| q == '"' || q == '\'')?;
    let value_start = text.len() - value_part.len() + 1;
    let value_len = text[value_start..].find(quote)?;
    let value = value_start..value_start + value_len;
    let end = text[value.end..].find('>').map_or(text.len(), |gt| value.end + gt + 1);
    (!name.is_empty()).then_some(Declaration { name, value, span: at..end })
}

fn is_space(c: char) -> bool {
    matches!(c, ' ' | '\t' | '\n' | '\r')
}

/// Bytes and nesting height of every entity, by an iterative depth-first walk over the references
/// inside the values (so neither a long chain nor a cycle can exhaust the stack).
fn measure(text: &str, declarations: &[Declaration<'_>]) -> Vec<Size> {
    let by_name: HashMap<&str, usize> = declarations.iter().enumerate().rev().map(|(i, d)| (d.name, i)).collect();
    // Each value's own bytes and the entities it references, with repeats.
    let parts: Vec<(u64, Vec<usize>)> = declarations
        .iter()
        .map(|d| {
            let value = &text[d.value.clone()];
            let refs: Vec<usize> =
                entity_references(value, 0).filter_map(|(_, name)| by_name.get(name).copied()).collect();
            // The references themselves are replaced, so they are not the value's own bytes.
            let reference_bytes: usize = entity_references(value, 0)
                .filter(|(_, name)| by_name.contains_key(name))
                .map(|(_, n)| n.len() + 2)
                .sum();
            ((value.len() - reference_bytes) as u64, refs)
        })
        .collect();
    #[derive(Clone, Copy, PartialEq)]
    enum Visit {
        New,
        Open,
        Done(Size),
    }
    let mut visit = vec![Visit::New; declarations.len()];
    for start in 0..declarations.len() {
        if visit[start] != Visit::New {
            continue;
        }
        visit[start] = Visit::Open;
        let mut stack = vec![(start, 0usize)];
        while let Some((entity, next)) = stack.last_mut() {
            let entity = *entity;
            if let Some(&child) = parts[entity].1.get(*next) {
                *next += 1;
                if visit[child] == Visit::New {
                    visit[child] = Visit::Open;
                    stack.push((child, 0));
                }
                continue;
            }
            stack.pop();
            let (own, refs) = &parts[entity];
            let mut size = Size::Bytes { bytes: *own, height: 1 };
            for &child in refs {
                size = match (size, visit[child]) {
                    (Size::Bytes { bytes, height }, Visit::Done(Size::Bytes { bytes: b, height: h })) => {
                        Size::Bytes { bytes: bytes.saturating_add(b), height: height.max(h.saturating_add(1)) }
                    }
                    // A child still open is an ancestor: the references form a cycle.
                    _ => Size::Loop,
                };
            }
            visit[entity] = Visit::Done(size);
        }
    }
    visit.into_iter().map(|v| if let Visit::Done(size) = v { size } else { Size::Loop }).collect()
}

/// Calls `visit` on each of the document's references to named entities (those inside entity
/// declarations and opaque markup left out), with its byte offset, until `visit` fails.
fn references<'t>(
    text: &'t str,
    declarations: &[Declaration<'_>],
    mut visit: impl FnMut(usize, &'t str) -> Result<(), Refusal>,
) -> Result<(), Refusal> {
    let mut skipped = declarations.iter().map(|d| d.span.clone()).peekable();
    let mut scan = Markup { text, pos: 0 };
    loop {
        // Character data, and the inside of a tag with its attribute values, run to the next `<`.
        let from = scan.pos;
        let markup = scan.next_markup();
        for (at, name) in entity_references(&text[from..markup.unwrap_or(text.len())], from) {
            visit(at, name)?;
        }
        let Some(markup) = markup else { return Ok(()) };
        while skipped.next_if(|s| s.end <= markup).is_some() {}
        scan.pos = match (scan.skip_opaque(markup), skipped.peek()) {
            (Some(end), _) => end,
            (None, Some(declaration)) if declaration.start == markup => declaration.end,
            (None, _) => markup + 1,
        };
    }
}

/// `&name;` references in `raw` (character references and the five predefined entities left out),
/// with offsets shifted by `base`.
fn entity_references(raw: &str, base: usize) -> impl Iterator<Item = (usize, &str)> {
    memchr::memchr_iter(b'&', raw.as_bytes()).filter_map(move |amp| {
        let body = &raw[amp + 1..];
        let semicolon = body.find(|c: char| c == ';' || is_space(c) || matches!(c, '&' | '<' | '"' | '\''))?;
        let name = &body[..semicolon];
        let named = body[semicolon..].starts_with(';')
            && !name.is_empty()
            && !name.starts_with('#')
            && !matches!(name, "lt" | "gt" | "amp" | "apos" | "quot");
        named.then_some((base + amp, name))
    })
}

/// A cursor over the text's markup.
struct Markup<'t> {
    text: &'t str,
    pos: usize,
}

impl Markup<'_> {
    /// The offset of the next `<` at or after the cursor.
    fn next_markup(&self) -> Option<usize> {
        memchr::memchr(b'<', &self.text.as_bytes()[self.pos..]).map(|i| self.pos + i)
    }

    /// The end of the comment, CDATA section or processing instruction at `at`, whose text holds
    /// no references; `None` when `at` starts other markup.
    fn skip_opaque(&self, at: usize) -> Option<usize> {
        let rest = &self.text.as_bytes()[at..];
        let (open, close): (&[u8], &[u8]) = if rest.starts_with(b"<!--") {
            (b"<!--", b"-->")
        } else if rest.starts_with(b"<![CDATA[") {
            (b"<![CDATA[", b"]]>")
        } else if rest.starts_with(b"<?") {
            (b"<?", b"?>")
        } else {
            return None;
        };
        let body = at + open.len();
        Some(memmem::find(&self.text.as_bytes()[body..], close).map_or(self.text.len(), |i| body + i + close.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dtd(entities: &str, body: &str) -> String {
        format!("<?xml version=\"1.0\"?>\n<!DOCTYPE root [\n{entities}\n]>\n<root>{body}</root>")
    }

    #[test]
    fn sums_nested_entities_over_text_and_attributes() {
        let text = dtd(
            "<!ENTITY a \"12345\"><!ENTITY b '&a;&a;-'>",
            "<x v=\"&b;\">&a; &amp; &#65; <!-- &b; --><![CDATA[&b;]]></x>",
        );
        // b is 11 bytes (two a's and a dash); the comment and CDATA do not count.
        assert_eq!(check(&text, MAX_EXPANDED_BYTES), Ok(11 + 5));
    }

    #[test]
    fn the_counter_stops_at_the_first_reference_past_the_cap() {
        let text = dtd("<!ENTITY e \"0123456789\">", &"&e;".repeat(1000));
        let first_reference = text.find("&e;").unwrap();
        let refusal = check(&text, 95).unwrap_err();
        // Nine references make 90 bytes; the tenth crosses 95.
        assert_eq!(refusal, Refusal::OverBudget { at: first_reference + 9 * 3, name: "e".into(), total: 100, cap: 95 });
    }

    #[test]
    fn the_first_declaration_of_a_name_wins_and_declarations_in_comments_do_not_count() {
        let text = dtd("<!-- <!ENTITY e \"very long text\"> --><!ENTITY e \"x\"><!ENTITY e \"yy\">", "&e;&e;");
        assert_eq!(check(&text, MAX_EXPANDED_BYTES), Ok(2));
    }

    #[test]
    fn loops_and_deep_nesting_are_refused_without_recursion() {
        let looped = dtd("<!ENTITY a \"&b;\"><!ENTITY b \"&a;\">", "&a;");
        assert!(matches!(check(&looped, MAX_EXPANDED_BYTES), Err(Refusal::Loop { .. })));
        // A chain of 1,000 entities, each naming the next.
        let chain: String = (0..1000).map(|i| format!("<!ENTITY e{i} \"&e{};\">", i + 1)).collect();
        let deep = dtd(&format!("{chain}<!ENTITY e1000 \"end\">"), "&e0;");
        assert!(matches!(check(&deep, MAX_EXPANDED_BYTES), Err(Refusal::TooDeep { .. })));
        let allowed: String = (0..9).map(|i| format!("<!ENTITY e{i} \"&e{};\">", i + 1)).collect();
        let shallow = dtd(&format!("{allowed}<!ENTITY e9 \"end\">"), "&e0;");
        assert_eq!(check(&shallow, MAX_EXPANDED_BYTES), Ok(3));
    }

    #[test]
    fn parameter_and_external_entities_and_undeclared_names_count_nothing() {
        let text = dtd("<!ENTITY % p \"xxxx\"><!ENTITY ext SYSTEM \"file.xml\">", "&p;&ext;&nope;");
        assert_eq!(check(&text, MAX_EXPANDED_BYTES), Ok(0));
    }
}
