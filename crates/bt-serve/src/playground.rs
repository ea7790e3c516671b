//! The browser playground and the model-free endpoints it uses.
//!
//! * `GET /` — one static page (HTML, CSS and JS embedded from `assets/`, nothing fetched from
//!   elsewhere): pick a benchmark task or type an instruction with its lists, or paste a tree;
//!   see the answer, the tree drawn, its diagnostics and its dry run step by step. Query
//!   parameters prefill the form and `run=1` submits it (`/?task=01&run=1`, `/?xml=…&run=1`).
//! * `GET /v1/tasks` — the benchmark tasks: id, activity, difficulty, allowed actions, objects.
//! * `POST /v1/lint` — `{xml, task? | actions?, conditions?, objects?}` → the verdict without the
//!   model (`validation` in bt-validate's JSON shape, `unlisted_objects`) and the picture: the SVG
//!   of [`bt_core::svg`] with, per box, the executor's path of its node (`paths`), or why the tree
//!   cannot be drawn (`picture_error`).
//! * `POST /v1/dryrun` — `{xml, task}` → the strict dry run [`bt_judge::Verifier`] judges by,
//!   every executed action and condition in order (`steps`, each with its `path`).
//!
//! A broken tree is data (diagnostics, a failed step), never an error; a malformed request is a
//! 400 in the server's error shape.

use std::sync::Arc;

use axum::body::Bytes;
use axum::extract::State;
use axum::extract::rejection::BytesRejection;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use bddl_sim::benchmark::Suite;
use bt_core::layout::{TreeLayout, layout_document};
use bt_core::tree::{Document, Node};
use bt_core::{NodeKind, Registry};
use bt_judge::{PromptSpec, Prompting, Scene, Verifier, dry_run_episode, find_task};
use serde::Deserialize;
use serde_json::{Value, json};

use crate::AppState;
use crate::api::parse_json;
use crate::error::ApiError;

const PAGE: &str = include_str!("../assets/playground.html");
const SCRIPT: &str = include_str!("../assets/playground.js");
const STYLE: &str = include_str!("../assets/playground.css");

/// `GET /`: the page.
pub async fn page() -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], PAGE).into_response()
}

/// `GET /playground.js`: the page's script.
pub async fn script() -> Response {
    ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8")], SCRIPT).into_response()
}

/// `GET /playground.css`: the page's style sheet.
pub async fn style() -> Response {
    ([(header::CONTENT_TYPE, "text/css; charset=utf-8")], STYLE).into_response()
}

/// `GET /v1/tasks`: the benchmark tasks, with the lists their chain-of-thought prompt shows.
pub async fn tasks(State(state): State<Arc<AppState>>) -> axum::Json<Value> {
    axum::Json(task_list(&state.suite))
}

/// The task list `GET /v1/tasks` answers.
pub fn task_list(suite: &Suite) -> Value {
    let data: Vec<Value> = suite
        .tasks()
        .iter()
        .map(|t| {
            json!({
                "id": t.id,
                "activity": t.activity,
                "difficulty": t.difficulty,
                "actions": t.info.prompts.cot.allowed_actions,
                "objects": t.info.prompts.cot.available_objects,
            })
        })
        .collect();
    json!({ "object": "list", "data": data })
}

/// `POST /v1/lint`'s body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LintBody {
    /// The tree, or a model's whole answer (the tree is extracted).
    pub xml: String,
    /// A benchmark task whose lists the tree must keep to (not with the lists).
    pub task: Option<String>,
    /// Allowed actions; without them and without `task`, every primitive of the library.
    pub actions: Option<Vec<String>>,
    /// Allowed conditions.
    pub conditions: Option<Vec<String>>,
    /// Objects in the scene.
    pub objects: Option<Vec<String>>,
}

/// `POST /v1/dryrun`'s body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DryRunBody {
    /// The tree, or a model's whole answer (the tree is extracted).
    pub xml: String,
    /// The benchmark task whose scene it runs in.
    pub task: String,
}

/// `POST /v1/lint`.
pub async fn lint(State(state): State<Arc<AppState>>, body: Result<Bytes, BytesRejection>) -> Response {
    respond(async move {
        let body: LintBody = parse_json(&crate::body_bytes(body)?)?;
        let prompt = lint_prompt(&body, &state.suite)?;
        blocking(move || lint_value(&prompt, &body.xml)).await
    })
    .await
}

/// `POST /v1/dryrun`.
pub async fn dryrun(State(state): State<Arc<AppState>>, body: Result<Bytes, BytesRejection>) -> Response {
    respond(async move {
        let body: DryRunBody = parse_json(&crate::body_bytes(body)?)?;
        let task = find_task(&state.suite, &body.task).map_err(|e| ApiError::bad_param("task", e.to_string()))?;
        let scene = Scene::from_task(task);
        blocking(move || dry_run_value(&scene, &body.xml)).await
    })
    .await
}

async fn respond(result: impl Future<Output = Result<Value, ApiError>>) -> Response {
    match result.await {
        Ok(value) => axum::Json(value).into_response(),
        Err(e) => e.into_response(),
    }
}

/// Runs CPU-bound checking off the async threads.
async fn blocking(work: impl FnOnce() -> Value + Send + 'static) -> Result<Value, ApiError> {
    tokio::task::spawn_blocking(work).await.map_err(|_| ApiError::internal("checking the tree failed"))
}

/// The prompt whose lists a linted tree is held to.
pub fn lint_prompt(body: &LintBody, suite: &Suite) -> Result<PromptSpec, ApiError> {
    let has_lists = body.actions.is_some() || body.conditions.is_some() || body.objects.is_some();
    match (&body.task, &body.actions) {
        (Some(_), _) if has_lists => {
            Err(ApiError::bad_param("task", "give either `task` or `actions`/`conditions`/`objects`, not both"))
        }
        (Some(name), _) => {
            let task = find_task(suite, name).map_err(|e| ApiError::bad_param("task", e.to_string()))?;
            Ok(PromptSpec::benchmark(task, Prompting::Cot)?)
        }
        // The instruction is not part of any check; the student prompt checks the lists.
        (None, Some(actions)) => Ok(PromptSpec::student(
            "lint",
            actions,
            body.conditions.as_deref().unwrap_or_default(),
            body.objects.as_deref().unwrap_or_default(),
        )?),
        (None, None) if has_lists => {
            Err(ApiError::bad_param("actions", "`conditions` and `objects` need `actions` too"))
        }
        (None, None) => Ok(PromptSpec::raw("")),
    }
}

/// The verdict and picture of `text` against `prompt` (the body of `/v1/lint`).
pub fn lint_value(prompt: &PromptSpec, text: &str) -> Value {
    let verdict = Verifier::new(prompt, None).verify(text);
    let xml = verdict.xml.clone().unwrap_or_else(|| text.to_owned());
    let (svg, paths, picture_error) = match picture(&xml) {
        Ok((svg, paths)) => (Some(svg), Some(paths), None),
        Err(e) => (None, None, Some(e)),
    };
    json!({
        "xml": xml,
        "xml_valid": verdict.xml_valid,
        "btcpp_valid": verdict.btcpp_valid,
        "conformant": verdict.conformant,
        "unlisted_objects": verdict.unlisted_objects,
        "validation": verdict.validation,
        "svg": svg,
        "paths": paths,
        "picture_error": picture_error,
    })
}

/// The dry run of `text` in `scene`, step by step (the body of `/v1/dryrun`).
pub fn dry_run_value(scene: &Scene, text: &str) -> Value {
    let result = dry_run_episode(scene, &tree_text(text));
    json!({
        "scene": scene.name,
        "rules": "strict",
        "loads": result.error.is_none() && result.load_error.is_none(),
        "load_error": result.error.or(result.load_error),
        "completed": result.bt_success,
        "bt_status": result.bt_status,
        "outcome": result.outcome,
        "goal_reached": result.success,
        "steps": result.trace,
        "failure": result.failure,
    })
}

/// The tree in `text` ([`bt_core::extract::tree_text`]), else the text (so that what fails shows
/// why).
fn tree_text(text: &str) -> String {
    bt_core::extract::tree_text(text).map_or_else(|| text.to_owned(), |tree| tree.into_owned())
}

/// The SVG of the tree `xml` and the executor's path of each box, or why it cannot be drawn.
fn picture(xml: &str) -> Result<(String, Vec<String>), String> {
    let document = bt_core::parse(xml, &Registry::pal_v1()).map_err(|e| format!("the tree cannot be read: {e}"))?;
    let layout = layout_document(&document).map_err(|e| e.to_string())?;
    let paths = box_paths(&document, &layout);
    Ok((bt_core::svg::to_svg(&layout), paths))
}

/// The executor's path of each box's node (`0` the main tree's top node, `0/2` its third child,
/// `0/1:Pick` the top node of the tree a `<SubTree>` at `0/1` expands); empty for the tree's own
/// box. The layout's boxes are the document's nodes depth first, a drawn subtree's nodes under its
/// `<SubTree>` box, so walking the document along the layout's edges names every box.
pub fn box_paths(document: &Document, layout: &TreeLayout) -> Vec<String> {
    let mut children = vec![Vec::new(); layout.boxes.len()];
    for edge in &layout.edges {
        if let Some(list) = children.get_mut(edge.parent) {
            list.push(edge.child);
        }
    }
    let mut paths = vec![String::new(); layout.boxes.len()];
    let Some(tree) = document.main_tree().or_else(|| document.trees().next()) else { return paths };
    // (box, its path, the nodes drawn under it, whether they are an expanded subtree's).
    let mut stack: Vec<(usize, Vec<Node>, Option<&str>)> = vec![(0, tree.nodes().collect(), None)];
    while let Some((parent, nodes, expanded)) = stack.pop() {
        for (i, (&child, node)) in children[parent].iter().zip(nodes).enumerate() {
            let path = match (parent, expanded) {
                (0, _) => i.to_string(),
                (_, Some(id)) => format!("{}:{id}", paths[parent]),
                (_, None) => format!("{}/{i}", paths[parent]),
            };
            if let Some(slot) = paths.get_mut(child) {
                *slot = path;
            }
            let drawn_subtree = (node.kind() == Some(NodeKind::SubTree)
                && !children.get(child).is_none_or(Vec::is_empty))
            .then(|| document.tree(node.id()))
            .flatten();
            match drawn_subtree {
                Some(subtree) => stack.push((child, subtree.nodes().collect(), Some(node.id()))),
                None => stack.push((child, node.nodes().collect(), None)),
            }
        }
    }
    paths
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paths_of(text: &str) -> Vec<(String, String)> {
        let document = bt_core::parse(text, &Registry::pal_v1()).unwrap();
        let layout = layout_document(&document).unwrap();
        let paths = box_paths(&document, &layout);
        layout.boxes.iter().zip(paths).map(|(b, p)| (b.title.clone(), p)).collect()
    }

    #[test]
    fn box_paths_follow_the_executor_and_expanded_subtrees() {
        let text = r#"<root main_tree_to_execute="A">
            <BehaviorTree ID="A"><Sequence><!-- c --><GRASP obj="x"/><SubTree ID="B"/><SubTree ID="Gone"/></Sequence></BehaviorTree>
            <BehaviorTree ID="B"><Fallback><IS_OPEN obj="d"/><OPEN obj="d"/></Fallback></BehaviorTree>
        </root>"#;
        let got = paths_of(text);
        let want = [
            ("A", ""),
            ("Sequence", "0"),
            ("GRASP", "0/0"),
            ("SubTree", "0/1"),
            ("Fallback", "0/1:B"),
            ("IS_OPEN", "0/1:B/0"),
            ("OPEN", "0/1:B/1"),
            ("SubTree", "0/2"),
        ];
        let want: Vec<(String, String)> = want.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn the_dry_run_names_the_failing_box() {
        let suite = Suite::behavior1k().unwrap();
        let task = find_task(&suite, "01_picking_up_trash").unwrap();
        let xml = r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
            <Action ID="NAVIGATE_TO" obj="can_of_soda_1"/><Action ID="PLACE_INSIDE" obj="ashcan"/>
            </Sequence></BehaviorTree></root>"#;
        let run = dry_run_value(&Scene::from_task(task), xml);
        let steps = run["steps"].as_array().unwrap();
        assert_eq!(steps.len(), 2, "{run}");
        assert_eq!((steps[0]["success"].as_bool(), steps[1]["success"].as_bool()), (Some(true), Some(false)));
        assert_eq!(steps[1]["path"], "0/1");
        assert!(steps[1]["reason"].as_str().is_some_and(|r| !r.is_empty()), "{run}");
        assert_eq!((run["loads"].as_bool(), run["completed"].as_bool()), (Some(true), Some(false)));
        let lint = lint_value(&PromptSpec::benchmark(task, Prompting::Cot).unwrap(), xml);
        assert_eq!(lint["paths"][3], "0/1");
        assert!(lint["svg"].as_str().unwrap().contains(">PLACE_INSIDE</text>"));
    }

    #[test]
    fn lint_reports_broken_trees_as_data_and_bad_lists_as_errors() {
        let suite = Suite::behavior1k().unwrap();
        let body: LintBody = parse_json(br#"{"xml": "<root><BehaviorTree>\n<FLY/>\n</BehaviorTree>"}"#).unwrap();
        let value = lint_value(&lint_prompt(&body, &suite).unwrap(), &body.xml);
        assert_eq!(value["xml_valid"], false);
        assert!(value["picture_error"].as_str().unwrap().contains("cannot be read"), "{value}");
        let diagnostics = value["validation"]["diagnostics"].as_array().unwrap();
        assert!(diagnostics.iter().all(|d| d["line"].as_u64().is_some()), "{value}");
        let unknown: LintBody = parse_json(br#"{"xml": "<root/>", "actions": ["FLY"]}"#).unwrap();
        assert!(lint_prompt(&unknown, &suite).unwrap_err().message.contains("'FLY'"));
        let both: LintBody = parse_json(br#"{"xml": "<root/>", "task": "01", "objects": ["a"]}"#).unwrap();
        assert_eq!(lint_prompt(&both, &suite).unwrap_err().param.as_deref(), Some("task"));
        let objects_only: LintBody = parse_json(br#"{"xml": "<root/>", "objects": ["a"]}"#).unwrap();
        assert_eq!(lint_prompt(&objects_only, &suite).unwrap_err().param.as_deref(), Some("actions"));
        assert!(parse_json::<LintBody>(br#"{"xml": 3}"#).is_err());
        assert!(parse_json::<DryRunBody>(br#"{"xml": "<root/>"}"#).is_err());
    }
}
