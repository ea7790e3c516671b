//! The playground `bt-gen serve` answers at `/` and the model-free endpoints behind it, on the
//! tiny random SmolVLM2: the page and its assets, `/v1/tasks`, `/v1/lint` and `/v1/dryrun` with
//! good and malformed requests; then the page itself in headless Chromium (skipped when none is
//! installed; `MMBT_CHROMIUM` names the binary), driven over the DevTools protocol in real time:
//! it must stream a model's candidates in, draw the server's tree, list a broken tree's
//! diagnostics with their lines, mark the dry run's failing node and show server errors.

#[path = "playground/cdp.rs"]
mod cdp;
mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use cdp::Browser;
use common::{Server, assert_error, request};
use serde_json::json;

/// A tree for task 01 with a disallowed action on line 5 (a diagnostic there) whose first action
/// fails the strict dry run (nothing grasps what it has not navigated to).
const BROKEN_TREE: &str = r#"<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Action ID="GRASP" obj="can_of_soda_1"/>
      <Action ID="OPEN" obj="ashcan"/>
    </Sequence>
  </BehaviorTree>
</root>"#;

#[test]
fn playground_endpoints_check_trees_and_reject_malformed_requests() {
    let mut server = Server::start(&["--max-body-mib", "1"]);
    let addr = server.addr.clone();

    let page = request(&addr, "GET", "/", "");
    assert_eq!(page.status, 200);
    assert!(page.headers.contains("content-type: text/html"), "{}", page.headers);
    assert!(page.body.contains("<script src=\"/playground.js\">") && page.body.contains("id=\"graph\""));
    for (path, kind, needle) in
        [("/playground.js", "text/javascript", "/v1/lint"), ("/playground.css", "text/css", "#graph")]
    {
        let asset = request(&addr, "GET", path, "");
        assert_eq!(asset.status, 200, "{path}");
        assert!(asset.headers.contains(&format!("content-type: {kind}")), "{}", asset.headers);
        assert!(asset.body.contains(needle), "{path}");
        // No asset refers to anything off the server.
        assert!(!asset.body.contains("http://") && !asset.body.contains("https://"), "{path}");
    }
    assert!(!page.body.contains("http://") && !page.body.contains("https://"));

    let tasks = request(&addr, "GET", "/v1/tasks", "");
    assert_eq!(tasks.status, 200);
    let tasks = tasks.json();
    let data = tasks["data"].as_array().unwrap();
    assert_eq!(data.len(), 15);
    assert_eq!(data[1]["id"], "01_picking_up_trash");
    assert_eq!(data[1]["actions"], json!(["NAVIGATE_TO", "GRASP", "PLACE_INSIDE"]));
    assert!(data.iter().all(|t| !t["objects"].as_array().unwrap().is_empty() && t["difficulty"].is_string()));
    assert_error(&request(&addr, "POST", "/v1/tasks", "{}"), 405, "not allowed");

    // A broken tree is data: its diagnostics with lines, the picture, each box's node path.
    let lint = request(&addr, "POST", "/v1/lint", &json!({ "xml": BROKEN_TREE, "task": "01" }).to_string());
    assert_eq!(lint.status, 200, "{}", lint.body);
    let lint = lint.json();
    assert_eq!((lint["btcpp_valid"].as_bool(), lint["conformant"].as_bool()), (Some(true), Some(false)));
    let diagnostics = lint["validation"]["diagnostics"].as_array().unwrap();
    assert!(diagnostics.iter().any(|d| d["line"] == 5 && d["severity"] == "error"), "{lint}");
    assert_eq!(lint["paths"], json!(["", "0", "0/0", "0/1"]));
    assert_eq!(lint["svg"].as_str().unwrap().matches("<g class=").count(), 4);
    let unreadable = request(&addr, "POST", "/v1/lint", r#"{"xml": "<root><BehaviorTree>"}"#).json();
    assert_eq!(unreadable["xml_valid"], false);
    assert!(unreadable["svg"].is_null() && unreadable["picture_error"].is_string(), "{unreadable}");

    // The dry run, step by step: the first action fails and says why.
    let run = request(&addr, "POST", "/v1/dryrun", &json!({ "xml": BROKEN_TREE, "task": "01" }).to_string());
    assert_eq!(run.status, 200, "{}", run.body);
    let run = run.json();
    assert_eq!((run["loads"].as_bool(), run["completed"].as_bool()), (Some(true), Some(false)));
    let steps = run["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 1, "{run}");
    assert_eq!((steps[0]["action"].as_str(), steps[0]["path"].as_str()), (Some("GRASP"), Some("0/0")));
    assert_eq!(steps[0]["success"], false);
    assert!(!steps[0]["reason"].as_str().unwrap().is_empty());
    let unloadable = request(&addr, "POST", "/v1/dryrun", r#"{"xml": "not a tree", "task": "01"}"#).json();
    assert_eq!(unloadable["loads"], false);
    assert!(unloadable["load_error"].is_string(), "{unloadable}");

    // Malformed requests: 4xx in the server's error shape, naming the field where there is one.
    for path in ["/v1/lint", "/v1/dryrun"] {
        assert_error(&request(&addr, "POST", path, "{not json"), 400, "not valid");
        assert_error(&request(&addr, "POST", path, r#"{"xml": 3, "task": "01"}"#), 400, "invalid type");
        assert_error(
            &request(&addr, "POST", path, r#"{"xml": "<root/>", "task": "01", "x": 1}"#),
            400,
            "unknown field",
        );
        let error =
            assert_error(&request(&addr, "POST", path, r#"{"xml": "<root/>", "task": "nope"}"#), 400, "known tasks");
        assert_eq!(error["param"], "task");
        assert_error(&request(&addr, "GET", path, ""), 405, "not allowed");
        let big = json!({ "xml": "a".repeat(1024 * 1024 + 10), "task": "01" }).to_string();
        assert_eq!(request(&addr, "POST", path, &big).status, 413);
    }
    assert_error(&request(&addr, "POST", "/v1/dryrun", r#"{"xml": "<root/>"}"#), 400, "missing field `task`");
    assert_error(&request(&addr, "POST", "/v1/lint", r#"{"task": "01"}"#), 400, "missing field `xml`");
    let error = assert_error(
        &request(&addr, "POST", "/v1/lint", r#"{"xml": "<root/>", "actions": ["FLY"]}"#),
        400,
        "'FLY' is not in the primitive library",
    );
    assert!(error["param"].is_null(), "{error}");
    let error = assert_error(
        &request(&addr, "POST", "/v1/lint", r#"{"xml": "<root/>", "task": "01", "objects": ["cup"]}"#),
        400,
        "not both",
    );
    assert_eq!(error["param"], "task");
    let error = assert_error(
        &request(&addr, "POST", "/v1/lint", r#"{"xml": "<root/>", "objects": ["cup"]}"#),
        400,
        "need `actions`",
    );
    assert_eq!(error["param"], "actions");
    assert_eq!(request(&addr, "GET", "/v1/models", "").status, 200);
    assert!(server.is_running());
}

/// The Chromium binary: `MMBT_CHROMIUM`, else the first of the usual names on `PATH`.
fn chromium() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("MMBT_CHROMIUM") {
        return Some(PathBuf::from(path));
    }
    let dirs: Vec<PathBuf> = std::env::split_paths(&std::env::var_os("PATH")?).collect();
    ["chromium", "chromium-browser", "google-chrome", "google-chrome-stable"]
        .iter()
        .flat_map(|name| dirs.iter().map(move |dir| dir.join(name)))
        .find(|path| path.is_file())
}

/// Opens `url` in a fresh headless Chromium and waits until the page's work ends (`done` or
/// `error`, three minutes at most); the browser, the state reached and every state seen.
fn open_page(binary: &Path, profile: &Path, url: &str) -> (Browser, String, Vec<String>) {
    let mut browser = Browser::launch(binary, profile);
    browser.open(url);
    let mut seen = Vec::new();
    let state = browser.wait_for_state(&["done", "error"], Duration::from_secs(180), &mut seen);
    (browser, state, seen)
}

/// The text between `start` and the next `end` after it.
fn between<'a>(text: &'a str, start: &str, end: &str) -> &'a str {
    let from = text.find(start).unwrap_or_else(|| panic!("no {start:?} in {text}")) + start.len();
    &text[from..from + text[from..].find(end).unwrap_or_else(|| panic!("no {end:?} after {start:?}"))]
}

/// The labels an SVG draws, in order (quotes unescaped: a browser writes them plain).
fn svg_labels(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .map(|t| between(t, ">", "</text>").replace("&quot;", "\"").replace("&#39;", "'"))
        .collect()
}

fn query(value: &str) -> String {
    value
        .bytes()
        .map(|b| if b.is_ascii_alphanumeric() { (b as char).to_string() } else { format!("%{b:02X}") })
        .collect()
}

#[test]
fn the_page_in_headless_chromium_streams_draws_checks_and_dry_runs() {
    let Some(binary) = chromium() else {
        eprintln!("skipped: no chromium binary found (install Debian's `chromium` or set MMBT_CHROMIUM)");
        return;
    };
    let server = Server::start(&[]);
    let addr = server.addr.clone();
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("playground");
    std::fs::create_dir_all(&out).expect("output dir");
    let profile = tempfile::tempdir().expect("profile dir");

    // A benchmark task through the model, streamed (the page's default): the candidates stream
    // in with their verdicts, the stream ends on the answer judged, and the page draws exactly
    // the server's picture of the tree it got (the same request again is deterministic: seed 0).
    let task = "task=01_picking_up_trash&samples=2&max_tokens=300&run=1";
    let (mut page, state, seen) = open_page(&binary, profile.path(), &format!("http://{addr}/?{task}"));
    let dom = page.dom();
    std::fs::write(out.join("task.html"), &dom).expect("write task.html");
    assert_eq!(state, "done", "the page did not finish ({seen:?}): {dom}");
    let streamed = page.eval("document.getElementById('stream').textContent");
    let streamed = streamed.as_str().expect("the stream's text");
    assert!(streamed.starts_with("— candidate 0 —\n"), "no candidate header streamed: {streamed}");
    assert!(streamed.contains("— candidate 0 passes —") || streamed.contains("— candidate 0 fails —"), "{streamed}");
    let answer = page.eval("document.getElementById('answer').textContent");
    let answer = answer.as_str().expect("the answer's text");
    let shown = page.eval("document.querySelector('#stream .text[data-candidate=\"0\"]').textContent");
    assert_eq!(shown.as_str(), Some(answer), "the stream does not end on the answer judged");
    // The tiny random model runs into the token cap, so the grammar closed its answer.
    assert!(streamed.contains("— the token budget ran out: the grammar closed the answer —"), "{streamed}");
    drop(page);
    let plan = request(&addr, "POST", "/v1/bt", r#"{"task": "01_picking_up_trash", "samples": 2, "max_tokens": 300}"#);
    assert_eq!(plan.status, 200, "{}", plan.body);
    let plan = plan.json();
    assert_eq!(plan["raw"].as_str(), Some(answer), "the streamed answer differs from the one-piece one");
    let xml = plan["xml"].as_str().expect("a tree").to_owned();
    let lint = request(&addr, "POST", "/v1/lint", &json!({ "xml": xml, "task": "01_picking_up_trash" }).to_string());
    let lint = lint.json();
    let drawn = between(&dom, "<div id=\"graph\">", "</svg>");
    let labels = svg_labels(drawn);
    assert!(labels.len() >= 2, "{drawn}");
    assert_eq!(labels, svg_labels(lint["svg"].as_str().unwrap()));
    assert_eq!(drawn.matches("<g class=").count(), lint["paths"].as_array().unwrap().len());
    assert!(between(&dom, "<ol id=\"steps\">", "</ol>").contains("<li"), "no dry-run steps: {dom}");

    // `stream=0` asks for the plan in one piece and draws the same picture.
    let (mut page, state, seen) = open_page(&binary, profile.path(), &format!("http://{addr}/?{task}&stream=0"));
    let one_piece = page.dom();
    assert_eq!(state, "done", "the page did not finish ({seen:?}): {one_piece}");
    assert_eq!(svg_labels(between(&one_piece, "<div id=\"graph\">", "</svg>")), labels);
    assert!(between(&one_piece, "<pre id=\"stream\">", "</pre>").is_empty(), "stream=0 streamed");
    drop(page);

    // A pasted broken tree: its diagnostic with its line, the failing node marked, the step's reason.
    let url = format!("http://{addr}/?task=01&run=1&xml={}", query(BROKEN_TREE));
    let (mut page, state, seen) = open_page(&binary, profile.path(), &url);
    let dom = page.dom();
    std::fs::write(out.join("broken.html"), &dom).expect("write broken.html");
    assert_eq!(state, "done", "the page did not finish ({seen:?}): {dom}");
    let diagnostics = between(&dom, "<ul id=\"diagnostics\">", "</ul>");
    assert!(
        diagnostics.contains("<li class=\"error\"><span class=\"where\">line 5:"),
        "no diagnostic on line 5: {diagnostics}"
    );
    assert!(dom.contains("<span class=\"line marked\"><span class=\"no\">  5</span>"), "line 5 not marked: {dom}");
    let graph = between(&dom, "<div id=\"graph\">", "</svg>");
    assert!(graph.contains("<g class=\"action failed\" data-path=\"0/0\">"), "GRASP not marked failed: {graph}");
    let steps = between(&dom, "<ol id=\"steps\">", "</ol>");
    assert!(
        steps.contains(
            "<li class=\"failed\" data-path=\"0/0\" title=\"step 1, node 0/0\"><code>GRASP can_of_soda_1</code>"
        ),
        "{steps}"
    );
    assert!(steps.contains(" — FAILED: "), "{steps}");
    let png = page.screenshot();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{} bytes", png.len());
    let size = image::load_from_memory(&png).expect("a readable PNG");
    assert_eq!((size.width(), size.height()), cdp::VIEWPORT);
    let screenshot = out.join("playground.png");
    std::fs::write(&screenshot, &png).expect("write the screenshot");
    eprintln!("screenshot: {}", screenshot.display());
    drop(page);

    // A request the server refuses: the page shows its error.
    let url = format!("http://{addr}/?instruction=fly&actions=FLY&run=1");
    let (mut page, state, seen) = open_page(&binary, profile.path(), &url);
    let dom = page.dom();
    assert_eq!(state, "error", "{seen:?}: {dom}");
    let error = between(&dom, "<div id=\"error\" class=\"error\" role=\"alert\">", "</div>");
    assert!(
        error.contains("POST /v1/bt failed with 400") && error.contains("'FLY' is not in the primitive library"),
        "{error}"
    );
}
