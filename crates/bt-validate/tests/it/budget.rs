//! The resource budget of judging (docs/limits.md): hostile shapes that once took gigabytes or
//! minutes get a verdict from a bounded amount of work, checked through structural bounds rather
//! than timings.

use crate::util::validator;
use bt_validate::checks::strict::expansion;

const TREE_START: &str = "<root BTCPP_format=\"4\"><BehaviorTree ID=\"A\"><Sequence>";
const TREE_END: &str = "</Sequence></BehaviorTree></root>";

/// One 100 KB entity referenced 50,000 times: 5 GB once expanded, with no nesting at all.
fn flat_entity_bomb(in_attribute: bool) -> String {
    let references = "&big;".repeat(50_000);
    let node = if in_attribute { format!("<GRASP obj=\"{references}\"/>") } else { "<GRASP obj=\"cup\"/>".into() };
    let text = if in_attribute { String::new() } else { references };
    format!(
        "<?xml version=\"1.0\"?>\n<!DOCTYPE root [<!ENTITY big \"{}\">]>\n{TREE_START}{node}{text}{TREE_END}",
        "x".repeat(100_000)
    )
}

#[test]
fn a_flat_entity_bomb_is_refused_in_text_and_in_attributes() {
    for in_attribute in [false, true] {
        let bomb = flat_entity_bomb(in_attribute);
        let report = validator().validate(&bomb);
        assert!(!report.xml_valid);
        // tinyxml2 does not expand DTD entities, so BT.CPP loads the tree.
        assert!(report.btcpp_valid, "{:?}", report.diagnostics);
        let d = &report.diagnostics[0];
        assert_eq!(d.code.as_str(), "X001");
        assert!(d.message.contains("expand to more than 1048576 bytes"), "{}", d.message);
    }
}

#[test]
fn the_expansion_counter_stops_at_the_cap() {
    let bomb = flat_entity_bomb(false);
    let Err(expansion::Refusal::OverBudget { at, total, cap, .. }) =
        expansion::check(&bomb, expansion::MAX_EXPANDED_BYTES)
    else {
        panic!("the bomb is within budget");
    };
    // The count ends at the first reference past the cap: the eleventh of 50,000.
    assert_eq!(cap, 1 << 20);
    assert_eq!(total, 11 * 100_000);
    assert_eq!(at, bomb.find("&big;").unwrap() + 10 * "&big;".len());
}

#[test]
fn entities_within_budget_keep_their_verdict() {
    let text = format!("<!DOCTYPE root [<!ENTITY cup \"red cup\">]>\n{TREE_START}<GRASP obj=\"&cup;\"/>{TREE_END}");
    assert!(validator().validate(&text).xml_valid);
    assert_eq!(expansion::check(&text, expansion::MAX_EXPANDED_BYTES), Ok(7));
}

/// A tag with `count` attributes after `obj`.
fn wide_tag(declaration: bool, count: usize) -> String {
    let attributes: String = (0..count).map(|i| format!(" a{i}=\"x\"")).collect();
    let declaration = if declaration { "<?xml version=\"1.0\"?>\n" } else { "" };
    format!("{declaration}{TREE_START}<GRASP obj=\"cup\"{attributes}/>{TREE_END}")
}

#[test]
fn a_tag_with_a_hundred_thousand_attributes_gets_all_its_verdicts() {
    // Well-formed on both paths (the strict check finds repeated names through a hash set too);
    // BT.CPP refuses the unknown ports.
    for declaration in [false, true] {
        let report = validator().validate(&wide_tag(declaration, 100_000));
        assert!(report.xml_valid);
        assert!(!report.btcpp_valid && !report.conformant);
        assert_eq!(report.load_error().unwrap().message.matches("[a0]").count(), 1);
    }
}

#[test]
fn duplicate_attributes_are_found_among_many() {
    // The duplicate comes last, after the parser has switched to a hash set.
    let text = wide_tag(false, 5_000).replace("/>", " a17=\"y\"/>");
    let report = validator().validate(&text);
    assert!(!report.btcpp_valid);
    assert!(report.diagnostics[0].message.contains("duplicate attribute 'a17'"), "{:?}", report.diagnostics[0]);
}
