//! What a SubTree's ports hold, against BehaviorTree.CPP 4.8.2: the goldens in
//! `tests/fixtures/remap_values.jsonl` were written by `python/make_remap_values.py` from the
//! oracle's ticks (a ScriptCondition compares one key with one value), and when `BT_ORACLE_PYTHON`
//! names a Python with `behaviortreepy==0.1.4` the oracle is asked again.

use bt_core::instantiate::{Blackboards, ScopeId, SubtreeCall, Trees};
use bt_core::{NodeKind, Registry, parse};
use serde_json::{Value, json};
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

struct Golden {
    id: String,
    xml: String,
    key: String,
    value: String,
    holds: bool,
    tick: String,
}

fn goldens() -> Vec<Golden> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/remap_values.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let field = |v: &Value, name: &str| v[name].as_str().unwrap_or_else(|| panic!("no {name}: {v}")).to_owned();
    text.lines()
        .map(|line| {
            let v: Value = serde_json::from_str(line).expect("valid JSONL");
            Golden {
                id: field(&v, "id"),
                xml: field(&v, "xml"),
                key: field(&v, "key"),
                value: field(&v, "value"),
                holds: v["holds"].as_bool().expect("holds"),
                tick: field(&v, "tick"),
            }
        })
        .collect()
}

/// The value `key` has at the first non-SubTree node below the main tree, SubTrees expanded with
/// bt-core's rules.
fn resolve(xml: &str, key: &str) -> Option<String> {
    let doc = parse(xml, &Registry::pal_v1()).expect("parses");
    let trees = Trees::new(&doc);
    let (main, tree) = trees.main(&doc).expect("a main tree");
    let mut blackboards = Blackboards::new(main);
    let mut scope = ScopeId::MAIN;
    let mut node = tree.top().expect("one top node");
    while node.kind() == Some(NodeKind::SubTree) {
        let call = SubtreeCall::parse(&node, &[]).expect("a valid SubTree");
        scope = blackboards.enter(scope, node.id(), &call, str::to_owned).expect("no cycle");
        node = trees.get(node.id()).and_then(|t| t.top()).expect("the SubTree's tree");
    }
    blackboards.get(scope, key).cloned()
}

#[test]
fn subtree_ports_hold_what_btcpp_gives_them() {
    let goldens = goldens();
    assert!(goldens.len() >= 15);
    assert!(goldens.iter().any(|g| g.holds) && goldens.iter().any(|g| !g.holds));
    for g in &goldens {
        let want = g.holds.then(|| g.value.clone());
        assert_eq!(
            resolve(&g.xml, &g.key),
            want,
            "{}: {} should {}hold {:?}",
            g.id,
            g.key,
            if g.holds { "" } else { "not " },
            g.value
        );
    }
}

#[test]
fn the_goldens_match_live_btcpp() {
    let Ok(python) = std::env::var("BT_ORACLE_PYTHON") else {
        eprintln!("SKIPPED: set BT_ORACLE_PYTHON to a Python with behaviortreepy==0.1.4 to re-check the goldens");
        return;
    };
    let goldens = goldens();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python/btcpp_oracle.py");
    let mut child = Command::new(python)
        .arg(script)
        .arg("--tick")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("the oracle starts");
    let input: String = goldens.iter().map(|g| format!("{}\n", json!({"id": g.id, "xml": g.xml}))).collect();
    let mut stdin = child.stdin.take().expect("stdin");
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let output = child.wait_with_output().expect("the oracle runs");
    writer.join().expect("writer").expect("input written");
    assert!(output.status.success(), "the oracle failed");
    let results: Vec<Value> = String::from_utf8(output.stdout)
        .expect("UTF-8")
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(results.len(), goldens.len());
    for (g, r) in goldens.iter().zip(&results) {
        assert_eq!(r["id"].as_str(), Some(g.id.as_str()));
        assert_eq!(r["tick"].as_str(), Some(g.tick.as_str()), "{}: the golden is stale: {r}", g.id);
    }
}
