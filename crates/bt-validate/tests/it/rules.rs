//! One minimal example per diagnostic code: each rule fires on its example, and every published
//! code is reachable.

use crate::util::validator;
use bt_validate::{Code, Options, Validator};

/// Wraps nodes in a v4 document with one tree.
fn tree(nodes: &str) -> String {
    format!("<root BTCPP_format=\"4\"><BehaviorTree ID=\"Main\">{nodes}</BehaviorTree></root>")
}

fn examples() -> Vec<(Code, String)> {
    use Code::*;
    let bomb_free_entities: String = (0..1001).map(|i| format!("<!ENTITY e{i} \"x\">")).collect();
    vec![
        (NotWellFormed, tree("<GRASP obj=\"a<b\"/>")),
        (XmlParse, tree("<GRASP obj=cup/>")),
        (NoTree, "I cannot help with that.".into()),
        (MissingRoot, "<!-- nothing -->".into()),
        (RootName, "<Root><BehaviorTree><AlwaysSuccess/></BehaviorTree></Root>".into()),
        (Include, "<root BTCPP_format=\"4\"><include path=\"x.xml\"/></root>".into()),
        (MultipleModels, "<root BTCPP_format=\"4\"><TreeNodesModel/><TreeNodesModel/><BehaviorTree ID=\"A\"><AlwaysSuccess/></BehaviorTree></root>".into()),
        (MissingId, tree("<Action obj=\"cup\"/>")),
        (ReservedId, "<root BTCPP_format=\"4\"><BehaviorTree ID=\"GRASP\"><AlwaysSuccess/></BehaviorTree></root>".into()),
        (ChildCount, tree("<Sequence/>")),
        (UnknownNode, tree("<GRAB obj=\"cup\"/>")),
        (MainTree, "<root BTCPP_format=\"4\" main_tree_to_execute=\"Nope\"><BehaviorTree ID=\"A\"><AlwaysSuccess/></BehaviorTree></root>".into()),
        (UnknownTree, tree("<SubTree ID=\"Missing\"/>")),
        (UndeclaredPort, tree("<PLACE_ON_TOP destination=\"table\"/>")),
        (BadPortValue, tree("<RetryUntilSuccessful num_attempts=\"three\"><GRASP obj=\"cup\"/></RetryUntilSuccessful>")),
        (BlackboardType, tree("<Sequence><Sleep msec=\"{t}\"/><RetryUntilSuccessful num_attempts=\"{t}\"><AlwaysSuccess/></RetryUntilSuccessful></Sequence>")),
        (Script, tree("<Script code=\"x := \"/>")),
        (MissingLoadPort, tree("<Script/>")),
        (SubtreeModel, "<root BTCPP_format=\"4\" main_tree_to_execute=\"A\"><TreeNodesModel><SubTree ID=\"B\"><input_port name=\"target\"/></SubTree></TreeNodesModel><BehaviorTree ID=\"A\"><SubTree ID=\"B\"/></BehaviorTree><BehaviorTree ID=\"B\"><AlwaysSuccess/></BehaviorTree></root>".into()),
        (SubtreeCycle, "<root BTCPP_format=\"4\" main_tree_to_execute=\"A\"><BehaviorTree ID=\"A\"><SubTree ID=\"B\"/></BehaviorTree><BehaviorTree ID=\"B\"><SubTree ID=\"A\"/></BehaviorTree></root>".into()),
        (TooLarge, {
            let mut xml = String::from("<root BTCPP_format=\"4\" main_tree_to_execute=\"T0\">");
            for i in 0..30 {
                xml.push_str(&format!("<BehaviorTree ID=\"T{i}\"><Sequence><SubTree ID=\"T{n}\"/><SubTree ID=\"T{n}\"/></Sequence></BehaviorTree>", n = i + 1));
            }
            xml + "<BehaviorTree ID=\"T30\"><AlwaysSuccess/></BehaviorTree></root>"
        }),
        (MissingEntryPort, tree("<WasEntryUpdated/>")),
        (ModelWithoutId, "<root BTCPP_format=\"4\"><TreeNodesModel><SubTree/></TreeNodesModel><BehaviorTree ID=\"A\"><AlwaysSuccess/></BehaviorTree></root>".into()),
        (MissingFormat, "<root><BehaviorTree><GRASP obj=\"cup\"/></BehaviorTree></root>".into()),
        (DuplicateTree, "<root BTCPP_format=\"4\" main_tree_to_execute=\"A\"><BehaviorTree ID=\"A\"><GRASP obj=\"cup\"/></BehaviorTree><BehaviorTree ID=\"A\"><GRASP obj=\"cup\"/></BehaviorTree></root>".into()),
        (TickMissingPort, tree("<RetryUntilSuccessful><GRASP obj=\"cup\"/></RetryUntilSuccessful>")),
        (TickChildCount, tree("<IfThenElse><GRASP obj=\"cup\"/></IfThenElse>")),
        (TickBadValue, tree("<Precondition if=\"x == 1\" else=\"failure\"><GRASP obj=\"cup\"/></Precondition>")),
        (IgnoredAttribute, "<root BTCPP_format=\"4\" main_tree_to_execute=\"A\"><BehaviorTree ID=\"A\"><SubTree ID=\"B\" __shared_blackboard=\"true\"/></BehaviorTree><BehaviorTree ID=\"B\"><GRASP obj=\"cup\"/></BehaviorTree></root>".into()),
        (UnusedTree, "<root BTCPP_format=\"4\" main_tree_to_execute=\"A\"><BehaviorTree ID=\"A\"><GRASP obj=\"cup\"/></BehaviorTree><BehaviorTree ID=\"B\"><GRASP target=\"cup\"/></BehaviorTree></root>".into()),
        (NotAllowed, tree("<Sequence><GRASP obj=\"cup\"/><CUT obj=\"bread\"/></Sequence>")),
        (MissingParam, tree("<GRASP/>")),
        (UnknownParam, tree("<GRASP obj=\"cup\" _description=\"x\"/>")),
        (EmptyParam, tree("<GRASP obj=\" \"/>")),
        (CategoryMismatch, tree("<Condition ID=\"NAVIGATE_TO\" obj=\"table\"/>")),
        (InvalidUtf8, String::new()),
        (NotWellFormed, format!("<?xml version=\"1.0\"?><!DOCTYPE root [{bomb_free_entities}]><root BTCPP_format=\"4\"><BehaviorTree><GRASP obj=\"x\"/></BehaviorTree></root>")),
    ]
}

#[test]
fn every_code_has_an_example_that_triggers_it() {
    let allowed = Options { allowed_actions: Some(["GRASP".to_owned()].into()), allowed_conditions: None };
    let strict = Validator::new(bt_core::Registry::pal_v1(), allowed);
    let plain = validator();
    let examples = examples();
    for code in Code::ALL {
        assert!(examples.iter().any(|(c, _)| c == code), "no example for {}", code.as_str());
    }
    for (code, text) in examples {
        let report = match code {
            Code::InvalidUtf8 => plain
                .validate_bytes(b"<root BTCPP_format=\"4\"><BehaviorTree><GRASP obj=\"\xff\"/></BehaviorTree></root>"),
            Code::NotAllowed => strict.validate(&text),
            _ => plain.validate_model_output(&text),
        };
        let found = report.diagnostics.iter().find(|d| d.code == code);
        assert!(found.is_some(), "{} did not fire on {text:?}: {:?}", code.as_str(), report.diagnostics);
        // An error fails exactly the verdict its code names.
        if code.severity() == bt_validate::Severity::Error {
            let failed = match code.verdict() {
                bt_validate::Verdict::Xml => !report.xml_valid,
                bt_validate::Verdict::Btcpp => !report.btcpp_valid,
                bt_validate::Verdict::Conformance => !report.conformant,
            };
            assert!(failed, "{} did not fail its verdict", code.as_str());
        }
        let d = found.unwrap();
        assert!(d.line >= 1 && d.column >= 1);
    }
}
