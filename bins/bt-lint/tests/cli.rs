//! bt-lint as a user runs it: exit codes, output shapes, bad input.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

fn bt_lint(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bt-lint"))
        .args(args)
        .current_dir(root())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bt-lint runs");
    // bt-lint may exit (on a usage error) before reading its input: a broken pipe is fine then.
    if let Err(e) = child.stdin.take().unwrap().write_all(stdin.as_bytes()) {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "{e}");
    }
    child.wait_with_output().unwrap()
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

#[test]
fn clean_examples_exit_zero() {
    let out = bt_lint(&["data/examples/pick_green_bottle.xml", "data/examples/place_with_retry_v4.xml"], "");
    assert_eq!(out.status.code(), Some(0), "{}", stdout(&out));
    assert!(stdout(&out).contains("2 input(s): 2 load in BehaviorTree.CPP and conform, 0 do not"));
}

#[test]
fn a_broken_model_answer_gets_rustc_style_diagnostics_and_exit_one() {
    let out = bt_lint(&["--color", "never", "data/examples/model_output_broken.txt"], "");
    assert_eq!(out.status.code(), Some(1));
    let text = stdout(&out);
    assert!(text.contains("error[E009]: Node not recognized: GRAB"), "{text}");
    assert!(text.contains("--> data/examples/model_output_broken.txt:13:19"), "{text}");
    assert!(text.contains("help: did you mean GRASP?"), "{text}");
    assert!(text.contains("help: PLACE_ON_TOP takes obj"), "{text}");
}

#[test]
fn json_output_has_one_object_per_input() {
    let out = bt_lint(&["--json", "data/examples/pick_green_bottle.xml", "data/examples/model_output_broken.txt"], "");
    assert_eq!(out.status.code(), Some(1));
    let lines: Vec<serde_json::Value> = stdout(&out).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["id"], "data/examples/pick_green_bottle.xml");
    assert_eq!(lines[0]["btcpp_valid"], true);
    assert_eq!(lines[1]["conformant"], false);
    let first_error = lines[1]["diagnostics"].as_array().unwrap().iter().find(|d| d["severity"] == "error").unwrap();
    for key in ["code", "severity", "message", "line", "column"] {
        assert!(first_error.get(key).is_some(), "missing {key}");
    }
    assert_eq!(first_error["code"], "E009");
    assert_eq!(first_error["line"], 13);
}

#[test]
fn jsonl_input_reports_bad_lines_and_scores_the_rest() {
    let input = concat!(
        r#"{"id":"good","xml":"<root BTCPP_format=\"4\"><BehaviorTree><GRASP obj=\"cup\"/></BehaviorTree></root>"}"#,
        "\n{not json}\n",
        r#"{"id":"noxml"}"#,
        "\n",
        r#"{"id":"bad","xml":"<root><Sequence/></root>"}"#,
        "\n"
    );
    let out = bt_lint(&["--jsonl", "--json"], input);
    assert_eq!(out.status.code(), Some(2), "malformed lines are input errors");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("<stdin>:2: malformed JSON line"), "{stderr}");
    assert!(stderr.contains("<stdin>:3: the line has no string field \"xml\""), "{stderr}");
    let ids: Vec<String> = stdout(&out)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["id"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(ids, ["good", "bad"]);
}

#[test]
fn a_large_batch_is_judged_in_parallel_and_reported_in_input_order() {
    // More lines than one parallel batch holds, valid and invalid trees interleaved, with a bad
    // line among them: the reports keep the input order and the bad line is still reported.
    let good = r#"<root BTCPP_format=\"4\"><BehaviorTree><GRASP obj=\"cup\"/></BehaviorTree></root>"#;
    let bad = r#"<root><Sequence/></root>"#;
    let mut input = String::new();
    for i in 0..9000 {
        if i == 5000 {
            input.push_str("{broken\n");
        }
        let xml = if i % 3 == 0 { bad } else { good };
        input.push_str(&format!("{{\"id\":{i},\"xml\":\"{xml}\"}}\n"));
    }
    let out = bt_lint(&["--jsonl", "--json"], &input);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("<stdin>:5001: malformed JSON line"));
    let reports: Vec<serde_json::Value> = stdout(&out).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(reports.len(), 9000);
    for (i, report) in reports.iter().enumerate() {
        assert_eq!(report["id"], i.to_string());
        assert_eq!(report["btcpp_valid"], i % 3 != 0, "{report}");
    }
}

#[test]
fn allowed_list_and_custom_library_are_honoured() {
    let out = bt_lint(&["--allowed", "NAVIGATE_TO", "data/examples/pick_green_bottle.xml"], "");
    assert_eq!(out.status.code(), Some(1));
    assert!(stdout(&out).contains("GRASP is not among the allowed actions [NAVIGATE_TO]"));
    let out = bt_lint(&["--allowed", "FLY", "-"], "<root/>");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--allowed names 'FLY'"));

    let dir = std::env::temp_dir().join(format!("bt-lint-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let library = dir.join("lib.json");
    std::fs::write(&library, r#"{"primitives":{"FLY":{"params":{"to":"string"},"required":["to"]}}}"#).unwrap();
    let out = bt_lint(
        &["--library", library.to_str().unwrap(), "-"],
        "<root BTCPP_format=\"4\"><BehaviorTree><FLY to=\"moon\"/></BehaviorTree></root>",
    );
    assert_eq!(out.status.code(), Some(0), "{}", stdout(&out));
    std::fs::write(&library, "{ broken").unwrap();
    let out = bt_lint(&["--library", library.to_str().unwrap(), "-"], "<root/>");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("malformed primitive library"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unreadable_files_are_reported_and_the_others_still_linted() {
    let out = bt_lint(&["does/not/exist.xml", "data/examples/pick_green_bottle.xml"], "");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read does/not/exist.xml"));
    assert!(stdout(&out).contains("pick_green_bottle.xml: xml_valid yes, btcpp_valid yes, conformant yes"));
}

#[test]
fn rules_and_help_are_available() {
    let out = bt_lint(&["--rules"], "");
    assert_eq!(out.status.code(), Some(0));
    assert!(stdout(&out).contains("E012  undeclared-port"));
    let out = bt_lint(&["--help"], "");
    assert!(stdout(&out).contains("Exit status: 0 when every input is btcpp_valid and conformant"));
}

/// `bt-lint --json` itself (not only the library) agrees with BehaviorTree.CPP 4.8.2 on every case
/// of the oracle corpus: JSONL records are judged as the XML BT.CPP would be handed.
#[test]
fn json_verdicts_agree_with_the_oracle_goldens() {
    for fixture in ["cases.jsonl", "calibration_oracle.jsonl"] {
        let path = root().join("crates/bt-validate/tests/fixtures").join(fixture);
        let out = bt_lint(&["--json", "--jsonl", path.to_str().unwrap()], "");
        let golden: std::collections::HashMap<String, (bool, bool)> = std::fs::read_to_string(&path)
            .unwrap()
            .lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                (
                    v["id"].as_str().unwrap().to_owned(),
                    (v["loads"].as_bool().unwrap(), v["xml_valid"].as_bool().unwrap()),
                )
            })
            .collect();
        let reports: Vec<serde_json::Value> = stdout(&out).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(reports.len(), golden.len(), "{fixture}");
        for r in reports {
            let id = r["id"].as_str().unwrap();
            let verdicts = (r["btcpp_valid"].as_bool().unwrap(), r["xml_valid"].as_bool().unwrap());
            assert_eq!(verdicts, golden[id], "{fixture}: {id}");
        }
    }
}

#[test]
fn xml_files_are_judged_as_given_and_other_text_is_extracted() {
    let dir = std::env::temp_dir().join(format!("bt-lint-extract-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let answer = "Here you go:\n<root BTCPP_format=\"4\"><BehaviorTree><GRASP obj=\"cup\"/></BehaviorTree></root>\n```";
    let xml = dir.join("answer.xml");
    let txt = dir.join("answer.txt");
    std::fs::write(&xml, answer).unwrap();
    std::fs::write(&txt, answer).unwrap();
    // As XML, the prose before and the fence after are what tinyxml2 sees: the fence fails.
    assert_eq!(bt_lint(&[xml.to_str().unwrap()], "").status.code(), Some(1));
    assert_eq!(bt_lint(&[txt.to_str().unwrap()], "").status.code(), Some(0));
    assert_eq!(bt_lint(&["--extract", "always", xml.to_str().unwrap()], "").status.code(), Some(0));
    assert_eq!(bt_lint(&["--extract", "never", txt.to_str().unwrap()], "").status.code(), Some(1));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A fresh directory for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bt-lint-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn groot_writes_a_groot2_file_for_one_input_and_refuses_several() {
    let dir = scratch("groot");
    let out_path = dir.join("groot.xml");
    let out = bt_lint(&["--groot", out_path.to_str().unwrap(), "data/examples/pick_green_bottle.xml"], "");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout(&out).contains("1 input(s): 1 load in BehaviorTree.CPP and conform"), "the lint still runs");
    let written = std::fs::read_to_string(&out_path).unwrap();
    let original = std::fs::read_to_string(root().join("data/examples/pick_green_bottle.xml")).unwrap();
    let registry = bt_core::Registry::pal_v1();
    assert_eq!(written, bt_core::groot::to_groot(&original, &registry).unwrap(), "the library's conversion");
    assert!(written.contains("<TreeNodesModel>") && written.contains("BTCPP_format=\"4\""), "{written}");

    let several = bt_lint(
        &[
            "--groot",
            out_path.to_str().unwrap(),
            "data/examples/pick_green_bottle.xml",
            "data/examples/place_with_retry_v4.xml",
        ],
        "",
    );
    assert_eq!(several.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&several.stderr);
    assert!(stderr.contains("write one file from one input, but there are 2 inputs"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&out_path).unwrap(), written, "nothing is written then");

    // A model answer is converted after extraction; text with no tree is an error (exit 2).
    let answer = "Sure:\n```xml\n<root><BehaviorTree><GRASP obj=\"cup\"/></BehaviorTree></root>\n```\n";
    let out = bt_lint(&["--groot", out_path.to_str().unwrap(), "-"], answer);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(&out_path).unwrap().starts_with("<root BTCPP_format=\"4\"><BehaviorTree>"));
    let out = bt_lint(&["--groot", out_path.to_str().unwrap(), "--extract", "never", "-"], "<root>");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--groot: cannot make a Groot file"), "{out:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

const DECORATED: &str = r#"<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence>
      <RetryUntilSuccessful num_attempts="3"><GRASP obj="a &amp; b &lt;c&gt;"/></RetryUntilSuccessful>
      <Inverter><IS_OPEN obj="drawer"/></Inverter>
      <SubTree ID="Put"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Put"><PLACE_ON_TOP obj="shelf"/></BehaviorTree>
</root>"#;

fn layout_json(dir: &std::path::Path, input: &str) -> serde_json::Value {
    let path = dir.join("layout.json");
    let out = bt_lint(&["--render", "json", "--out", path.to_str().unwrap(), "-"], input);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn render_svg_draws_one_escaped_box_per_node() {
    let dir = scratch("svg");
    let layout = layout_json(&dir, DECORATED);
    let boxes = layout["boxes"].as_array().unwrap();
    // Tree, Sequence, Retry, GRASP, Inverter, IS_OPEN, SubTree Put, PLACE_ON_TOP (expanded).
    assert_eq!(boxes.len(), 8, "{layout}");
    let path = dir.join("tree.svg");
    let out = bt_lint(&["--render", "svg", "--out", path.to_str().unwrap(), "-"], DECORATED);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(&path).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("the SVG is well-formed XML");
    let groups: Vec<_> = doc.descendants().filter(|n| n.has_tag_name("g")).collect();
    assert_eq!(groups.len(), boxes.len());
    let kinds: Vec<&str> = groups.iter().map(|g| g.attribute("class").unwrap()).collect();
    assert_eq!(kinds, ["tree", "control", "decorator", "action", "decorator", "condition", "sub_tree", "action"]);
    for (group, b) in groups.iter().zip(boxes) {
        let rect = group.children().find(|n| n.has_tag_name("rect")).unwrap();
        assert_eq!(rect.attribute("x").unwrap().parse::<f64>().unwrap(), b["x"].as_f64().unwrap());
        let texts: Vec<&str> = group.children().filter(|n| n.has_tag_name("text")).map(|t| t.text().unwrap()).collect();
        assert_eq!(texts[0], b["title"].as_str().unwrap());
    }
    let labels: Vec<&str> = doc.descendants().filter(|n| n.has_tag_name("text")).filter_map(|t| t.text()).collect();
    assert!(labels.contains(&"obj=a & b <c>"), "{labels:?}");
    assert!(svg.contains("obj=a &amp; b &lt;c&gt;"), "escaped in the file");
    assert_eq!(doc.descendants().filter(|n| n.has_tag_name("polyline")).count(), boxes.len() - 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn render_png_decodes_with_the_layout_size_and_the_kind_colours() {
    let dir = scratch("png");
    let layout = layout_json(&dir, DECORATED);
    let path = dir.join("tree.png");
    let out = bt_lint(&["--render", "png", "--out", path.to_str().unwrap(), "-"], DECORATED);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let image = image::open(&path).expect("a PNG").to_rgb8();
    assert_eq!(
        (image.width() as f64, image.height() as f64),
        (layout["width"].as_f64().unwrap(), layout["height"].as_f64().unwrap())
    );
    // Just inside each box's corner is its kind's fill colour.
    for b in layout["boxes"].as_array().unwrap() {
        let (x, y) = (b["x"].as_f64().unwrap() as u32 + 3, b["y"].as_f64().unwrap() as u32 + 3);
        let expected: Vec<u8> = match b["kind"].as_str().unwrap() {
            "tree" => vec![0xe0, 0xe0, 0xe0],
            "control" => vec![0x90, 0xca, 0xf9],
            "decorator" => vec![0xce, 0x93, 0xd8],
            "action" => vec![0xa5, 0xd6, 0xa7],
            "condition" => vec![0xff, 0xe0, 0x82],
            "sub_tree" => vec![0xff, 0xab, 0x91],
            other => panic!("unexpected kind {other}"),
        };
        assert_eq!(image.get_pixel(x, y).0.to_vec(), expected, "{b}");
    }
    // Text is drawn: dark pixels inside the first box.
    let first = &layout["boxes"][0];
    let (x0, y0) = (first["x"].as_f64().unwrap() as u32, first["y"].as_f64().unwrap() as u32);
    let dark = (x0 + 2..x0 + first["width"].as_f64().unwrap() as u32 - 2)
        .flat_map(|x| (y0 + 2..y0 + 40).map(move |y| (x, y)))
        .filter(|&(x, y)| image.get_pixel(x, y).0.iter().all(|&c| c < 100))
        .count();
    assert!(dark > 20, "no label drawn in the tree box ({dark} dark pixels)");

    let out = bt_lint(&["--render", "png", "-"], DECORATED);
    assert_eq!(out.status.code(), Some(2), "--render needs --out");
    let out = bt_lint(&["--render", "png", "--out", path.to_str().unwrap(), "-"], "<root/>");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no <BehaviorTree> to draw"), "{out:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
