//! Lexical augmentation: action IDs renamed to synonyms or rare variants, placement actions
//! given a second parameter (the object held since the last GRASP), comments regenerated, and
//! the tree re-serialised as the reference's ElementTree writer does.

use bt_core::NodeForm;
use bt_core::owned::{Attribute, Child, Document, RootItem};
use bt_core::xml::write::{Layout, to_xml};
use bt_core::{NodeKind, Registry};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The embedded tables (`data/dataset/lexical.json`).
pub const LEXICAL_JSON: &str = include_str!("../../../../data/dataset/lexical.json");

/// A two-parameter variant: parameter names and comment template.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct TwoParam {
    /// `[held object's name, destination's name]` (`["obj", "surface"]`).
    pub params: [String; 2],
    /// Comment template over the two names (`Place {obj} on {surface}`).
    pub comment: String,
}

/// Weights of the transform types.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct TypeWeights {
    /// For primitives without a two-parameter variant: `synonym`, `solitary`.
    pub plain: BTreeMap<String, f64>,
    /// For those with one: `synonym`, `two_param`, `solitary`.
    pub two_param_capable: BTreeMap<String, f64>,
}

/// The lexical tables and probabilities.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct LexicalConfig {
    /// Primitive → its three synonyms.
    pub synonyms: BTreeMap<String, Vec<String>>,
    /// Primitive → its two rare variants.
    pub solitary: BTreeMap<String, Vec<String>>,
    /// Primitive → its two-parameter variant.
    pub two_params: BTreeMap<String, TwoParam>,
    /// ID → comment template, where it differs from the default rule.
    pub comment_templates: BTreeMap<String, String>,
    /// Fraction of each dataset's episodes transformed (rounded up).
    pub episode_fraction: f64,
    /// Probability that an action of a transformed episode changes.
    pub action_probability: f64,
    /// Weights of the transform types.
    pub type_weights: TypeWeights,
}

impl LexicalConfig {
    /// The embedded tables.
    pub fn embedded() -> Self {
        serde_json::from_str(LEXICAL_JSON).expect("data/dataset/lexical.json is valid")
    }

    /// The comment of an action `id` acting on `obj`: the template, else the ID's words
    /// lower-cased with the first capitalised, then `obj`.
    pub fn comment(&self, id: &str, obj: &str) -> String {
        match self.comment_templates.get(id) {
            Some(template) => template.replace("{obj}", obj),
            None => {
                let words = id.to_lowercase().replace('_', " ");
                let mut chars = words.chars();
                let first = chars.next().map(|c| c.to_uppercase().collect::<String>()).unwrap_or_default();
                format!("{first}{} {obj}", chars.as_str())
            }
        }
    }
}

/// The kind of a lexical change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransformType {
    /// Renamed to one of three synonyms.
    Synonym,
    /// Renamed to a rare variant.
    Solitary,
    /// Same ID, two parameters.
    TwoParam,
}

/// One change, in the reference log's schema (`augmentation_log.json` transformations).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LexicalChange {
    /// Index of the Action among all Actions of the document, in document order.
    pub action_index: usize,
    /// The ID before.
    pub original_id: String,
    /// The `obj` before (empty when none).
    #[serde(default)]
    pub original_obj: String,
    /// The kind of change.
    pub transform_type: TransformType,
    /// The ID after.
    pub new_id: String,
    /// For two-parameter changes: the new attributes, written `obj` (or the first name) first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params: Option<BTreeMap<String, String>>,
}

/// Why changes could not be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LexicalError {
    /// The tree does not parse.
    #[error("the tree does not parse: {0}")]
    Parse(String),
    /// A change names an Action the tree does not have, or with another ID.
    #[error("change of action {index}: {message}")]
    Mismatch {
        /// The change's action index.
        index: usize,
        /// What does not match.
        message: String,
    },
}

/// Calls `f(siblings, position)` for every Action, in document order.
fn visit_actions(children: &mut [Child], f: &mut dyn FnMut(&mut [Child], usize)) {
    for i in 0..children.len() {
        let is_action = matches!(&children[i], Child::Node(n) if is_action(n.kind, n.form));
        if is_action {
            f(children, i);
        }
        if let Child::Node(node) = &mut children[i] {
            visit_actions(&mut node.children, f);
        }
    }
}

/// Whether a node of category `kind` written in `form` is an Action.
fn is_action(kind: Option<NodeKind>, form: NodeForm) -> bool {
    kind == Some(NodeKind::Action) || matches!(form, NodeForm::Explicit(NodeKind::Action))
}

fn trees_mut(document: &mut Document) -> impl Iterator<Item = &mut Vec<Child>> {
    document.items.iter_mut().filter_map(|item| match item {
        RootItem::Tree(tree) => Some(&mut tree.children),
        _ => None,
    })
}

/// Writes a document as the reference's ElementTree pass does: two-space indent, `" />"`,
/// trailing newline.
pub fn write_elementtree(document: &Document) -> String {
    let mut xml = to_xml(document, Layout::V3).replace("/>", " />");
    xml.push('\n');
    xml
}

/// Applies `changes` to `xml`: IDs renamed, two-parameter attributes set (`obj` first), the
/// comment before each changed Action (when there is one) set to ` <template> `; returns the
/// re-serialised tree.
pub fn apply(xml: &str, changes: &[LexicalChange], config: &LexicalConfig) -> Result<String, LexicalError> {
    let registry = Registry::pal_v1();
    let mut document = bt_core::parse(xml, &registry).map_err(|e| LexicalError::Parse(e.to_string()))?.to_owned_tree();
    let by_index: BTreeMap<usize, &LexicalChange> = changes.iter().map(|c| (c.action_index, c)).collect();
    let mut index = 0usize;
    let mut error = None;
    for children in trees_mut(&mut document) {
        visit_actions(children, &mut |siblings, position| {
            let current = index;
            index += 1;
            let Some(change) = by_index.get(&current) else { return };
            let Child::Node(node) = &mut siblings[position] else { return };
            if node.id != change.original_id {
                error.get_or_insert(LexicalError::Mismatch {
                    index: current,
                    message: format!("the tree has {}, the change expects {}", node.id, change.original_id),
                });
                return;
            }
            let obj = node.attribute("obj").unwrap_or("").to_owned();
            node.id = change.new_id.as_str().into();
            let comment = match (&change.params, config.two_params.get(&change.new_id)) {
                (Some(params), Some(two)) => {
                    node.attributes =
                        ordered_params(params, &two.params).into_iter().map(|(k, v)| Attribute::new(k, v)).collect();
                    params.iter().fold(two.comment.clone(), |text, (k, v)| text.replace(&format!("{{{k}}}"), v))
                }
                _ => config.comment(&change.new_id, &obj),
            };
            let text = format!(" {comment} ");
            if position > 0
                && let Child::Comment(previous) = &mut siblings[position - 1]
            {
                previous.text = text.into();
            }
        });
    }
    if let Some(error) = error {
        return Err(error);
    }
    if let Some(change) = changes.iter().find(|c| c.action_index >= index) {
        return Err(LexicalError::Mismatch {
            index: change.action_index,
            message: format!("the tree has only {index} actions"),
        });
    }
    Ok(write_elementtree(&document))
}

/// Parameters in the order the variant names them (the held object first), others after.
fn ordered_params(params: &BTreeMap<String, String>, names: &[String; 2]) -> Vec<(String, String)> {
    let mut ordered: Vec<(String, String)> =
        names.iter().filter_map(|n| params.get(n).map(|v| (n.clone(), v.clone()))).collect();
    ordered.extend(params.iter().filter(|(k, _)| !names.contains(k)).map(|(k, v)| (k.clone(), v.clone())));
    ordered
}

/// The Allowed Actions line of a changed tree: every distinct `ID(params)` in first-appearance
/// order.
pub fn allowed_actions(xml: &str) -> Result<String, LexicalError> {
    let registry = Registry::pal_v1();
    let document = bt_core::parse(xml, &registry).map_err(|e| LexicalError::Parse(e.to_string()))?;
    let mut signatures: Vec<String> = Vec::new();
    for tree in document.trees() {
        for node in tree.walk().filter(|n| is_action(n.kind(), n.form())) {
            let params: Vec<&str> = node.attributes().map(|a| a.name).collect();
            let signature = format!("{}({})", node.id(), params.join(", "));
            if !signatures.contains(&signature) {
                signatures.push(signature);
            }
        }
    }
    Ok(format!("Allowed Actions: [{}]", signatures.join(", ")))
}

/// Replaces the `Allowed Actions:` line of a student prompt (other lines kept).
pub fn rebuild_prompt(prompt: &str, allowed: &str) -> String {
    let mut out: String = prompt
        .lines()
        .map(|line| if line.starts_with("Allowed Actions:") { allowed } else { line })
        .collect::<Vec<_>>()
        .join("\n");
    out.push('\n');
    out
}

/// Draws the changes of one transformed episode: each Action independently with
/// `action_probability`; the type by the configured weights (two-parameter only with a held
/// object: the `obj` of the last GRASP before it); the variant uniformly.
pub fn draw_changes(
    xml: &str,
    config: &LexicalConfig,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<LexicalChange>, LexicalError> {
    let registry = Registry::pal_v1();
    let document = bt_core::parse(xml, &registry).map_err(|e| LexicalError::Parse(e.to_string()))?;
    let mut changes = Vec::new();
    let mut held: Option<String> = None;
    let actions = document.trees().flat_map(|t| t.walk().filter(|n| is_action(n.kind(), n.form())));
    for (index, node) in actions.enumerate() {
        let id = node.id().to_string();
        let obj = node.attribute("obj").unwrap_or("").to_owned();
        let transform = rng.random_bool(config.action_probability);
        let chosen = if transform { choose(config, &id, &obj, held.as_deref(), rng) } else { None };
        if id == "GRASP" {
            held = Some(obj.clone());
        }
        if let Some((transform_type, new_id, params)) = chosen {
            changes.push(LexicalChange {
                action_index: index,
                original_id: id,
                original_obj: obj,
                transform_type,
                new_id,
                params,
            });
        }
    }
    Ok(changes)
}

type Choice = (TransformType, String, Option<BTreeMap<String, String>>);

fn choose(config: &LexicalConfig, id: &str, obj: &str, held: Option<&str>, rng: &mut ChaCha8Rng) -> Option<Choice> {
    let synonyms = config.synonyms.get(id)?;
    let two = config.two_params.get(id).filter(|_| held.is_some() && !obj.is_empty());
    let weights = if two.is_some() { &config.type_weights.two_param_capable } else { &config.type_weights.plain };
    let total: f64 = weights.values().sum();
    let mut draw = rng.random_range(0.0..total);
    let mut kind = "synonym";
    for (name, weight) in weights {
        if draw < *weight {
            kind = name;
            break;
        }
        draw -= weight;
    }
    let pick = |list: &Vec<String>, rng: &mut ChaCha8Rng| list[rng.random_range(0..list.len())].clone();
    match (kind, two) {
        ("two_param", Some(two)) => {
            let params = BTreeMap::from([
                (two.params[0].clone(), held.unwrap_or_default().to_owned()),
                (two.params[1].clone(), obj.to_owned()),
            ]);
            Some((TransformType::TwoParam, id.to_owned(), Some(params)))
        }
        ("solitary", _) => config.solitary.get(id).map(|list| (TransformType::Solitary, pick(list, rng), None)),
        _ => Some((TransformType::Synonym, pick(synonyms, rng), None)),
    }
}

/// Which episodes of one dataset are transformed: `ceil(fraction·n)` of the `n` positions,
/// drawn with `rng`; returns a flag per position.
pub fn transformed_episodes(n: usize, fraction: f64, rng: &mut ChaCha8Rng) -> Vec<bool> {
    let chosen = ((n as f64) * fraction).ceil() as usize;
    let mut positions: Vec<usize> = (0..n).collect();
    rand::seq::SliceRandom::shuffle(positions.as_mut_slice(), rng);
    let mut flags = vec![false; n];
    for &p in positions.iter().take(chosen) {
        flags[p] = true;
    }
    flags
}

/// A seeded generator for `key` (`<dataset>/<episode>` or a dataset id).
pub fn rng_for(seed: u64, key: &str) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ crate::records::stable_hash(key))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `asu_table_top_converted_externally_to_rlds_0.1.0/episode_010` of the teacher corpus.
    const BASE: &str = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Navigate to glass_bottle -->\n      <Action ID=\"NAVIGATE_TO\" obj=\"glass_bottle\"/>\n      <!-- Grasp glass_bottle -->\n      <Action ID=\"GRASP\" obj=\"glass_bottle\"/>\n      <!-- Navigate to table -->\n      <Action ID=\"NAVIGATE_TO\" obj=\"table\"/>\n      <!-- Place on table -->\n      <Action ID=\"PLACE_ON_TOP\" obj=\"table\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>";

    /// The lexical tree of the same episode, as the spec gives it (§4.2.1 example).
    const LEXICAL: &str = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Go to glass_bottle -->\n      <Action ID=\"GO_TO\" obj=\"glass_bottle\" />\n      <!-- Grab glass_bottle -->\n      <Action ID=\"GRAB\" obj=\"glass_bottle\" />\n      <!-- Navigate to table -->\n      <Action ID=\"NAVIGATE_TO\" obj=\"table\" />\n      <!-- Place glass_bottle on table -->\n      <Action ID=\"PLACE_ON_TOP\" obj=\"glass_bottle\" surface=\"table\" />\n    </Sequence>\n  </BehaviorTree>\n</root>\n";

    fn logged_changes() -> Vec<LexicalChange> {
        // The three transformations in the reference log's JSON schema.
        serde_json::from_str(
            r#"[
            {"action_index": 0, "original_id": "NAVIGATE_TO", "original_obj": "glass_bottle", "transform_type": "synonym", "new_id": "GO_TO"},
            {"action_index": 1, "original_id": "GRASP", "original_obj": "glass_bottle", "transform_type": "synonym", "new_id": "GRAB"},
            {"action_index": 3, "original_id": "PLACE_ON_TOP", "original_obj": "table", "transform_type": "two_param", "new_id": "PLACE_ON_TOP",
             "params": {"surface": "table", "obj": "glass_bottle"}}
        ]"#,
        )
        .unwrap()
    }

    #[test]
    fn replaying_the_logged_changes_reproduces_the_reference_tree_and_prompt() {
        let config = LexicalConfig::embedded();
        let changed = apply(BASE, &logged_changes(), &config).unwrap();
        assert_eq!(changed, LEXICAL);
        assert_eq!(
            allowed_actions(&changed).unwrap(),
            "Allowed Actions: [GO_TO(obj), GRAB(obj), NAVIGATE_TO(obj), PLACE_ON_TOP(obj, surface)]"
        );
        let prompt =
            "Instruction: put down glass bottle\nAllowed Actions: [PLACE_ON_TOP(obj), GRASP(obj), NAVIGATE_TO(obj)]\n";
        assert_eq!(
            rebuild_prompt(prompt, &allowed_actions(&changed).unwrap()),
            "Instruction: put down glass bottle\nAllowed Actions: [GO_TO(obj), GRAB(obj), NAVIGATE_TO(obj), PLACE_ON_TOP(obj, surface)]\n"
        );
    }

    #[test]
    fn a_recorded_log_replays_onto_the_built_records() {
        use crate::augment::run::{LexicalLog, lexical_replay};
        use crate::build::store::{Store, committed};
        let dir = tempfile::tempdir().unwrap();
        let dataset = "asu_table_top_converted_externally_to_rlds_0.1.0";
        let mut store = Store::open(dir.path(), "episodes", false).unwrap();
        for episode in ["episode_010", "episode_011", "episode_012"] {
            let record = crate::records::EpisodeRecord {
                key: format!("{dataset}/{episode}"),
                dataset: dataset.into(),
                episode: episode.into(),
                split: "train".into(),
                source: crate::records::Source::Base,
                instruction: "put down glass bottle".into(),
                student_prompt: "Instruction: put down glass bottle\nAllowed Actions: [PLACE_ON_TOP(obj), GRASP(obj), NAVIGATE_TO(obj)]\n".into(),
                scene_analysis: "scene_analysis:".into(),
                architect_xml: BASE.into(),
                conformance_xml: BASE.into(),
                student_image: String::new(),
                teacher_image: String::new(),
                frame_indices: vec![],
                rejected: vec![],
                usage: Default::default(),
                augmentation: None,
            };
            store.append(&record.key.clone(), &record).unwrap();
        }
        let log: LexicalLog = serde_json::from_value(serde_json::json!({
            "metadata": {"source_dataset": "dataset_agentic", "mode": "full", "seed": 42},
            "episodes": [
                {"dataset_id": dataset, "episode_id": "episode_010", "source": "base", "preserved": false,
                 "transformations": serde_json::to_value(logged_changes()).unwrap()},
                {"dataset_id": dataset, "episode_id": "episode_011", "source": "base", "preserved": true, "transformations": []},
            ],
        }))
        .unwrap();
        let summary =
            lexical_replay(dir.path(), "episodes", "episodes_lexical", &log, &LexicalConfig::embedded()).unwrap();
        assert_eq!((summary.records, summary.transformed, summary.changed), (3, 1, 1));
        let records: Vec<crate::records::EpisodeRecord> = committed(dir.path(), "episodes_lexical").unwrap();
        assert_eq!(records[0].conformance_xml, LEXICAL);
        assert!(records[0].student_prompt.contains("PLACE_ON_TOP(obj, surface)"));
        assert_eq!((records[1].conformance_xml.as_str(), records[2].conformance_xml.as_str()), (BASE, BASE));
    }

    #[test]
    fn changes_that_do_not_fit_the_tree_are_errors() {
        let config = LexicalConfig::embedded();
        let mut wrong = logged_changes();
        wrong[1].original_id = "PUSH".into();
        assert_eq!(
            apply(BASE, &wrong, &config).unwrap_err(),
            LexicalError::Mismatch { index: 1, message: "the tree has GRASP, the change expects PUSH".into() }
        );
        wrong[1].original_id = "GRASP".into();
        wrong[1].action_index = 9;
        assert!(matches!(apply(BASE, &wrong, &config), Err(LexicalError::Mismatch { index: 9, .. })));
    }

    #[test]
    fn comments_follow_the_templates() {
        let config = LexicalConfig::embedded();
        assert_eq!(config.comment("LATCH_ONTO", "cup"), "Latch onto cup");
        assert_eq!(config.comment("LET_GO", ""), "Let go");
        assert_eq!(config.comment("DANGLE", "hook"), "Dangle from hook");
        assert_eq!(config.comment("PLACE_ON_TOP", "table"), "Place on table");
    }

    #[test]
    fn drawn_changes_are_seeded_and_two_param_needs_a_held_object() {
        let config = LexicalConfig::embedded();
        let first = draw_changes(BASE, &config, &mut rng_for(42, "a/episode_010")).unwrap();
        assert_eq!(first, draw_changes(BASE, &config, &mut rng_for(42, "a/episode_010")).unwrap());
        let mut two_params = 0;
        for seed in 0..200 {
            for change in draw_changes(BASE, &config, &mut rng_for(seed, "k")).unwrap() {
                if change.transform_type == TransformType::TwoParam {
                    two_params += 1;
                    assert_eq!(change.action_index, 3);
                    assert_eq!(change.params.as_ref().unwrap()["obj"], "glass_bottle");
                }
                apply(BASE, &[change], &config).unwrap();
            }
        }
        // PLACE_ON_TOP changes in about half the draws, then two_param 43 % of the time.
        assert!((20..70).contains(&two_params), "{two_params}");
        let flags = transformed_episodes(7, 0.5, &mut rng_for(42, "dataset"));
        assert_eq!(flags.iter().filter(|f| **f).count(), 4);
    }
}
