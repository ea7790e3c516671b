//! `xml_valid`: strict XML 1.0 well-formedness, independent of BT.CPP's leniencies.
//!
//! Hostile text is refused before the check could spend unbounded time on it: too many entity
//! declarations, or entity references that expand past [`expansion`]'s budget.
//! The check itself ([`wellformed`]) builds no tree. docs/limits.md lists every limit.

pub mod expansion;
pub mod wellformed;

use crate::codes::Code;
use crate::diagnostic::Diagnostic;
use bt_core::Span;
use bt_core::xml::XmlDocument;

/// Entity declarations allowed in a DTD before the document counts as hostile.
pub const MAX_ENTITY_DECLARATIONS: usize = 1_000;

/// Checks well-formedness; `None` when the text is well-formed XML 1.0. `parsed` is the text's
/// tinyxml2 parse when the caller has it: a document in the simple subset needs no second look.
pub fn check(text: &str, parsed: Option<&XmlDocument>) -> Option<Diagnostic> {
    if parsed.is_some_and(|doc| doc.simple_subset) {
        return None;
    }
    full_check(text)
}

/// The full check, for everything the fast path does not vouch for.
pub fn full_check(text: &str) -> Option<Diagnostic> {
    if text.contains("<!ENTITY") && text.matches("<!ENTITY").count() > MAX_ENTITY_DECLARATIONS {
        return Some(Diagnostic::new(
            Code::NotWellFormed,
            Span::point(text.find("<!ENTITY").unwrap_or(0)),
            format!("more than {MAX_ENTITY_DECLARATIONS} entity declarations; refused as hostile"),
        ));
    }
    if text.contains("<!ENTITY")
        && let Err(refusal) = expansion::check(text, expansion::MAX_EXPANDED_BYTES)
    {
        return Some(Diagnostic::new(Code::NotWellFormed, Span::point(refusal.at()), refusal.to_string()));
    }
    let error = wellformed::check(text).err()?;
    let at = offset_of(text, error.pos());
    Some(Diagnostic::new(Code::NotWellFormed, Span::point(at), format!("not well-formed XML 1.0: {error}")))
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
    use super::full_check;
    use proptest::prelude::*;

    fn check(text: &str) -> Option<crate::Diagnostic> {
        super::check(text, bt_core::xml::parse(text).ok().as_ref())
    }

    fn simple_subset_is_well_formed(text: &str) -> bool {
        bt_core::xml::parse(text).is_ok_and(|doc| doc.simple_subset)
    }

    #[test]
    fn the_fast_path_covers_dataset_trees() {
        let tree = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Grasp cup -->\n      <Action ID=\"GRASP\" obj=\"cup &amp; lid\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>";
        assert!(simple_subset_is_well_formed(tree));
    }

    proptest! {
        /// Whatever the fast path vouches for, roxmltree accepts (and so does the full check).
        #[test]
        fn the_fast_path_never_accepts_malformed_xml(
            parts in proptest::collection::vec(prop_oneof![
                Just("<root>".to_owned()), Just("</root>".to_owned()), Just("<a x='1'>".to_owned()),
                Just("</a>".to_owned()), Just("<b/>".to_owned()), Just("<!-- c -->".to_owned()),
                Just("&amp;".to_owned()), Just("&#0;".to_owned()), Just("&#x41;".to_owned()), Just("&foo;".to_owned()),
                Just("]]>".to_owned()), Just("<!--a--b-->".to_owned()), Just(" ".to_owned()), Just("\u{1}".to_owned()),
                Just("<a y=\"<\"/>".to_owned()), Just("<a y='1'y='2'/>".to_owned()), Just("< a/>".to_owned()),
                Just("</a x='1'>".to_owned()), Just("<?xml version='1.0'?>".to_owned()), Just("\u{feff}".to_owned()),
                Just("<p:a/>".to_owned()), Just("&#xFFFE;".to_owned()), Just("\u{FFFE}".to_owned()), Just("\u{b}".to_owned()),
                Just("<!DOCTYPE a>".to_owned()), Just("<![CDATA[x]]>".to_owned()), Just("\0".to_owned()), Just("é".to_owned()),
                "[a-z<>&;'\"/= !-]{0,6}",
            ], 0..12)
        ) {
            let text = parts.concat();
            if simple_subset_is_well_formed(&text) {
                prop_assert!(roxmltree::Document::parse(&text).is_ok(), "fast path accepted {:?}", text);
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

    /// A chain of `height` entities, each naming the next, referenced once.
    fn entity_chain(height: usize) -> String {
        let chain: String = (1..height).map(|i| format!("<!ENTITY e{i} \"&e{};\">", i + 1)).collect();
        format!("<!DOCTYPE root [{chain}<!ENTITY e{height} \"end\">]><root>&e1;</root>")
    }

    #[test]
    fn the_nesting_limit_is_the_strict_parsers() {
        let roxmltree_accepts = |text: &str| {
            let options = roxmltree::ParsingOptions { allow_dtd: true, ..roxmltree::ParsingOptions::default() };
            roxmltree::Document::parse_with_options(text, options).is_ok()
        };
        let deepest = super::expansion::MAX_NESTING as usize;
        assert!(roxmltree_accepts(&entity_chain(deepest)) && check(&entity_chain(deepest)).is_none());
        assert!(!roxmltree_accepts(&entity_chain(deepest + 1)));
        assert!(check(&entity_chain(deepest + 1)).unwrap().message.contains("deep"));
    }

    #[test]
    fn a_flat_entity_bomb_is_refused_before_expansion() {
        let text = format!(
            "<!DOCTYPE root [<!ENTITY big \"{}\">]><root>{}</root>",
            "x".repeat(100_000),
            "&big;".repeat(50_000)
        );
        let d = check(&text).unwrap();
        assert!(d.message.starts_with("entity references expand to more than 1048576 bytes"), "{}", d.message);
        // The eleventh reference crosses the cap.
        assert_eq!(d.span.start, text.find("&big;").unwrap() + 10 * "&big;".len());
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
