//! Hostile input: huge, deep, entity bombs, invalid UTF-8, NUL bytes. Each must give a verdict
//! (no panic, no stack overflow); time and memory stay bounded because every pass is linear and
//! iterative.

use crate::util::validator;

#[test]
fn deep_nesting_is_rejected_without_overflowing_the_stack() {
    let deep = format!(
        "<root><BehaviorTree ID=\"A\">{}{}</BehaviorTree></root>",
        "<Sequence>".repeat(100_000),
        "</Sequence>".repeat(100_000)
    );
    // Run on a small stack to prove no pass recurses with the input's depth.
    let report = std::thread::Builder::new()
        .stack_size(256 * 1024)
        .spawn(move || validator().validate(&deep))
        .unwrap()
        .join()
        .unwrap();
    assert!(!report.btcpp_valid);
    assert!(report.diagnostics.iter().any(|d| d.message.contains("XML_ERROR_ELEMENT_DEPTH_EXCEEDED")));
}

#[test]
fn deep_but_legal_nesting_loads_on_a_small_stack() {
    let depth = 495;
    let xml = format!(
        "<root><BehaviorTree ID=\"A\">{}<AlwaysSuccess/>{}</BehaviorTree></root>",
        "<Inverter>".repeat(depth),
        "</Inverter>".repeat(depth)
    );
    let report = std::thread::Builder::new()
        .stack_size(2 * 1024 * 1024)
        .spawn(move || validator().validate(&xml))
        .unwrap()
        .join()
        .unwrap();
    assert!(report.btcpp_valid, "{:?}", report.diagnostics);
}

#[test]
fn a_hundred_megabytes_of_input_gets_a_verdict() {
    let leaf = "<AlwaysSuccess/>";
    let count = 100 * 1024 * 1024 / leaf.len();
    let xml = format!("<root><BehaviorTree ID=\"A\"><Sequence>{}</Sequence></BehaviorTree></root>", leaf.repeat(count));
    let report = validator().validate(&xml);
    assert!(report.btcpp_valid, "{:?}", report.diagnostics.first());
    assert!(!report.conformant, "AlwaysSuccess is not a robot primitive");
}

#[test]
fn entity_expansion_bombs_are_refused() {
    let mut bomb = String::from("<?xml version=\"1.0\"?>\n<!DOCTYPE lolz [\n<!ENTITY lol \"lol\">\n");
    for i in 1..=9 {
        let prev = if i == 1 { "lol".to_owned() } else { format!("lol{}", i - 1) };
        bomb.push_str(&format!("<!ENTITY lol{i} \"{}\">\n", format!("&{prev};").repeat(10)));
    }
    bomb.push_str("]>\n<root BTCPP_format=\"4\"><BehaviorTree ID=\"A\"><GRASP obj=\"&lol9;\"/></BehaviorTree></root>");
    let report = validator().validate(&bomb);
    // tinyxml2 ignores the DTD and keeps `&lol9;` as text, so BT.CPP loads it; strict XML refuses
    // to expand a billion entities.
    assert!(report.btcpp_valid, "{:?}", report.diagnostics);
    assert!(!report.xml_valid);
}

#[test]
fn invalid_utf8_and_nul_bytes_get_verdicts() {
    let mut bytes = b"<root><BehaviorTree ID=\"A\"><GRASP obj=\"".to_vec();
    bytes.extend([0xff, 0xfe]);
    bytes.extend(b"\"/></BehaviorTree></root>");
    let report = validator().validate_bytes(&bytes);
    assert!(!report.xml_valid);
    assert!(report.btcpp_valid, "tinyxml2 does not check UTF-8");
    assert_eq!(report.diagnostics[0].code.as_str(), "X002");

    let after = validator().validate("<root><BehaviorTree ID=\"A\"><GRASP obj=\"x\"/></BehaviorTree></root>\0junk");
    assert!(after.btcpp_valid && !after.xml_valid);
    let before = validator().validate("<root><BehaviorTree ID=\"A\"><GRASP obj=\"x\"/>\0</BehaviorTree></root>");
    assert!(!before.btcpp_valid);
}

#[test]
fn exponential_subtree_fan_out_is_cut_off() {
    let mut xml = String::from("<root main_tree_to_execute=\"T0\">");
    for i in 0..40 {
        xml.push_str(&format!("<BehaviorTree ID=\"T{i}\"><Sequence><SubTree ID=\"T{n}\"/><SubTree ID=\"T{n}\"/></Sequence></BehaviorTree>", n = i + 1));
    }
    xml.push_str("<BehaviorTree ID=\"T40\"><AlwaysSuccess/></BehaviorTree></root>");
    let report = validator().validate(&xml);
    assert!(!report.btcpp_valid);
    assert_eq!(report.load_error().unwrap().code.as_str(), "E019");
}
