//! The strict XML 1.0 check against roxmltree, on arbitrary text: both must reach the same verdict
//! with the same first error, except where roxmltree stops on a namespace rule (not part of
//! XML 1.0, and left out of the check).

#![no_main]

use bt_validate::checks::strict::wellformed;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let options = roxmltree::ParsingOptions { allow_dtd: true, ..roxmltree::ParsingOptions::default() };
    let expected = match roxmltree::Document::parse_with_options(text, options) {
        Ok(_) => Ok(()),
        Err(e) if wellformed::namespace_rule(&e) => return,
        Err(e) => Err(e.to_string()),
    };
    let ours = wellformed::check(text).map_err(|e| e.to_string());
    assert_eq!(ours, expected, "input: {text:?}");
});
