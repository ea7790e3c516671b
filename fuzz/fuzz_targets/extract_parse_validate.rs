//! Arbitrary bytes through everything a user's input meets: the validator on raw bytes, tree
//! extraction from model text and validation of what it finds, and the typed-model round trip.
//!
//! Beyond "no panic", two properties are asserted: whatever `bt_core::tree::parse` accepts, writing
//! it (in either layout) gives a text that parses again and writes back identically (write → parse
//! → write is idempotent); and whatever the strict-XML fast path vouches for, the full strict check
//! accepts (strict_xml checks that one against roxmltree).

#![no_main]

use bt_core::Registry;
use bt_core::extract::extract_tree;
use bt_core::tree::parse;
use bt_core::xml::write::{Layout, to_xml};
use bt_validate::{Options, Validator};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn validator() -> &'static Validator {
    static VALIDATOR: OnceLock<Validator> = OnceLock::new();
    VALIDATOR.get_or_init(|| Validator::new(Registry::pal_v1(), Options::default()))
}

fn round_trip(text: &str) {
    let registry = validator().registry();
    let Ok(doc) = parse(text, registry).map(|doc| doc.to_owned_tree()) else { return };
    for layout in [Layout::V4, Layout::V3] {
        let first = to_xml(&doc, layout);
        let reparsed = match parse(&first, registry) {
            Ok(reparsed) => reparsed,
            Err(e) => panic!("{layout:?} output does not parse: {e}\ninput: {text:?}\noutput: {first:?}"),
        };
        let second = to_xml(&reparsed.to_owned_tree(), layout);
        assert_eq!(first, second, "{layout:?} writing is not idempotent\ninput: {text:?}");
    }
}

fuzz_target!(|data: &[u8]| {
    let validator = validator();
    let _ = validator.validate_bytes(data);
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = validator.validate_model_output(text);
    if bt_core::xml::parse(text).is_ok_and(|doc| doc.simple_subset) {
        assert!(bt_validate::checks::strict::full_check(text).is_none(), "the fast path accepted malformed XML: {text:?}");
    }
    round_trip(text);
    if let Ok(tree) = extract_tree(text) {
        let _ = validator.validate(&tree.xml);
        round_trip(&tree.xml);
    }
});
