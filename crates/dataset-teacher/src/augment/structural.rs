//! Structural augmentation: the code picks the episodes, the decorator kind, the target action
//! and the parameters (the reference's mix and compatibility tables, `data/dataset/structural.json`);
//! the teacher applies them with the decorator template; the result is validated and its
//! Allowed Actions and Conditions are re-derived from the tree.

use super::lexical::write_elementtree;
use crate::records::{EpisodeRecord, Source, signature, stable_hash};
use crate::teacher::{Conformance, Usage, parse, prompts};
use bt_core::{NodeKind, PrimitiveLibrary, Registry};
use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// The embedded tables.
pub const STRUCTURAL_JSON: &str = include_str!("../../../../data/dataset/structural.json");
/// The decorator template (`data/dataset/prompts/augmentation.md`).
pub const TEMPLATE: &str = include_str!("../../../../data/dataset/prompts/augmentation.md");

/// Weights of the episode-selection score.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SelectionWeights {
    /// Weight of 1/(episodes with the same instruction).
    pub instruction: f64,
    /// Weight of 1/(episodes of the same dataset).
    pub dataset: f64,
    /// Weight of (distinct action types)/10.
    pub action_types: f64,
}

/// The structural tables.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct StructuralConfig {
    /// Fraction of each split's base records augmented (rounded down).
    pub budget_fraction: f64,
    /// Episode-selection score weights.
    pub selection_weights: SelectionWeights,
    /// Decorator kind → weight.
    pub kind_weights: BTreeMap<String, u32>,
    /// Mixed subtype → weight.
    pub mixed_weights: BTreeMap<String, u32>,
    /// Primitive → the single kinds it accepts.
    pub compatibility: BTreeMap<String, Vec<String>>,
    /// Mixed subtype → the primitives it may target.
    pub mixed_compatibility: BTreeMap<String, Vec<String>>,
    /// Primitive → its Plan-B whitelist.
    pub fallbacks: BTreeMap<String, Vec<String>>,
    /// Primitive → its condition IDs.
    pub conditions: BTreeMap<String, Vec<String>>,
    /// Condition for primitives without a list.
    pub default_condition: String,
    /// `num_attempts` choices (single retry).
    pub num_attempts: Vec<u32>,
    /// `num_attempts` choices in mixed subtypes.
    pub mixed_num_attempts: Vec<u32>,
    /// Primitive (or `default`) → `msec` choices (single timeout).
    pub msec: BTreeMap<String, Vec<u32>>,
    /// Mixed subtype (or `default`) → `msec` choices.
    pub mixed_msec: BTreeMap<String, Vec<u32>>,
    /// Component → the structure sentence of the template.
    pub structures: BTreeMap<String, String>,
    /// The system message of the call.
    pub system_prompt: String,
    /// Component → the XML tag it adds.
    pub tags: BTreeMap<String, String>,
}

impl StructuralConfig {
    /// The embedded tables.
    pub fn embedded() -> Self {
        serde_json::from_str(STRUCTURAL_JSON).expect("data/dataset/structural.json is valid")
    }

    fn accepts(&self, id: &str, kind: &str) -> bool {
        self.compatibility.get(id).is_some_and(|kinds| kinds.iter().any(|k| k == kind))
            && (kind != "fallback" || self.fallbacks.get(id).is_some_and(|f| !f.is_empty()))
    }
}

/// The decorator chosen for one episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Selection {
    /// `retry`, `timeout`, `fallback`, `condition`, `subtree` or `mixed`.
    pub decorator_type: String,
    /// The mixed subtype (`condition_timeout_retry`).
    pub subtype: Option<String>,
    /// The single kinds applied (one, or the subtype's parts).
    pub components: Vec<String>,
    /// Index of the target among the tree's Actions.
    pub target_index: usize,
    /// The target's ID.
    pub action_id: String,
    /// The target's `obj`.
    pub obj: String,
    /// Retry attempts.
    pub num_attempts: Option<u32>,
    /// Timeout in milliseconds.
    pub msec: Option<u32>,
    /// Condition ID.
    pub condition_id: Option<String>,
    /// Allowed Plan-B actions.
    pub valid_fallbacks: Vec<String>,
    /// Subtree name (`ApproachYellowPlate`).
    pub subtree_name: Option<String>,
}

fn weighted<'a>(weights: &'a BTreeMap<String, u32>, rng: &mut ChaCha8Rng) -> &'a str {
    let total: u32 = weights.values().sum();
    let mut draw = rng.random_range(0..total.max(1));
    for (name, weight) in weights {
        if draw < *weight {
            return name;
        }
        draw -= weight;
    }
    weights.keys().next().map_or("retry", String::as_str)
}

/// `Approach` + the object in CamelCase.
fn subtree_name(obj: &str) -> String {
    let camel: String = obj
        .split('_')
        .map(|w| {
            let mut c = w.chars();
            c.next().map(|f| f.to_uppercase().collect::<String>() + c.as_str()).unwrap_or_default()
        })
        .collect();
    format!("Approach{camel}")
}

/// Chooses the decorator of a tree with `actions` = (ID, obj) in document order.
pub fn select_decorator(actions: &[(String, String)], config: &StructuralConfig, rng: &mut ChaCha8Rng) -> Selection {
    let kind = weighted(&config.kind_weights, rng).to_owned();
    let candidates = |accept: &dyn Fn(&str) -> bool| -> Vec<usize> {
        (0..actions.len()).filter(|&i| actions[i].0 != "RELEASE" && accept(&actions[i].0)).collect()
    };
    let pick = |list: Vec<usize>, rng: &mut ChaCha8Rng| list.choose(rng).copied();
    let (decorator_type, subtype, target) = if kind == "mixed" {
        let subtype = weighted(&config.mixed_weights, rng).to_owned();
        let approach = actions.len() >= 2
            && actions[0].0 == "NAVIGATE_TO"
            && ["GRASP", "PICK_UP"].contains(&actions[1].0.as_str());
        let target = match subtype.as_str() {
            "subtree_timeout" => approach.then_some(0),
            "subtree_retry" => approach.then_some(1),
            _ => {
                let allowed = config.mixed_compatibility.get(&subtype).cloned().unwrap_or_default();
                let needs_fallback = subtype.contains("fallback");
                let fits = candidates(&|id| {
                    allowed.iter().any(|a| a == id)
                        && (!needs_fallback || config.fallbacks.get(id).is_some_and(|f| !f.is_empty()))
                });
                match pick(fits, rng) {
                    Some(t) => Some(t),
                    None if !needs_fallback => pick(candidates(&|id| config.accepts(id, "retry")), rng),
                    None => None,
                }
            }
        };
        ("mixed".to_owned(), Some(subtype), target)
    } else if kind == "subtree" {
        let decoratable = candidates(&|id| config.compatibility.get(id).is_some_and(|k| !k.is_empty()));
        (kind, None, (decoratable.len() >= 2 && !actions.is_empty()).then_some(0))
    } else {
        let target = pick(candidates(&|id| config.accepts(id, &kind)), rng);
        (kind, None, target)
    };
    let (decorator_type, subtype, target) = match target {
        Some(t) => (decorator_type, subtype, t),
        None => ["retry", "timeout", "condition", "fallback"]
            .iter()
            .find_map(|k| pick(candidates(&|id| config.accepts(id, k)), rng).map(|t| (k.to_string(), None, t)))
            .unwrap_or(("retry".into(), None, 0)),
    };
    let components: Vec<String> = match &subtype {
        Some(s) => s.split('_').map(str::to_owned).collect(),
        None => vec![decorator_type.clone()],
    };
    let (action_id, obj) = actions.get(target).cloned().unwrap_or_default();
    let mixed = subtype.is_some();
    let choose = |list: Option<&Vec<u32>>, rng: &mut ChaCha8Rng| list.and_then(|l| l.choose(rng).copied());
    let mut selection = Selection {
        decorator_type,
        subtype: subtype.clone(),
        components: components.clone(),
        target_index: target,
        action_id: action_id.clone(),
        obj: obj.clone(),
        num_attempts: None,
        msec: None,
        condition_id: None,
        valid_fallbacks: Vec::new(),
        subtree_name: None,
    };
    for component in &components {
        match component.as_str() {
            "retry" => {
                let list = if mixed { &config.mixed_num_attempts } else { &config.num_attempts };
                selection.num_attempts = choose(Some(list), rng);
            }
            "timeout" => {
                let list = if mixed {
                    config.mixed_msec.get(subtype.as_deref().unwrap_or_default()).or(config.mixed_msec.get("default"))
                } else {
                    config.msec.get(&action_id).or(config.msec.get("default"))
                };
                selection.msec = choose(list, rng);
            }
            "condition" => {
                let list = config.conditions.get(&action_id);
                selection.condition_id =
                    Some(list.and_then(|l| l.choose(rng).cloned()).unwrap_or_else(|| config.default_condition.clone()));
            }
            "fallback" => selection.valid_fallbacks = config.fallbacks.get(&action_id).cloned().unwrap_or_default(),
            "subtree" => {
                selection.subtree_name = Some(subtree_name(&actions.first().map(|a| a.1.clone()).unwrap_or_default()))
            }
            _ => {}
        }
    }
    selection
}

/// The (ID, obj) of every Action of a tree, in document order.
pub fn actions_of(xml: &str) -> Result<Vec<(String, String)>, String> {
    let document = bt_core::parse(xml, &Registry::pal_v1()).map_err(|e| e.to_string())?;
    Ok(document
        .trees()
        .flat_map(|t| t.walk().filter(|n| n.kind() == Some(NodeKind::Action)))
        .map(|n| (n.id().to_string(), n.attribute("obj").unwrap_or("").to_owned()))
        .collect())
}

/// Picks `budget` records without replacement, with probability proportional to
/// 0.6/(records with its instruction) + 0.3/(records of its dataset) + 0.1·(action types)/10.
pub fn select_episodes(
    records: &[&EpisodeRecord],
    budget: usize,
    config: &StructuralConfig,
    rng: &mut ChaCha8Rng,
) -> Vec<usize> {
    let mut by_instruction: HashMap<&str, usize> = HashMap::new();
    let mut by_dataset: HashMap<&str, usize> = HashMap::new();
    for r in records {
        *by_instruction.entry(&r.instruction).or_default() += 1;
        *by_dataset.entry(&r.dataset).or_default() += 1;
    }
    let w = &config.selection_weights;
    let mut scores: Vec<f64> = records
        .iter()
        .map(|r| {
            let types = crate::records::action_ids(&r.conformance_xml).len() as f64;
            w.instruction / by_instruction[r.instruction.as_str()] as f64
                + w.dataset / by_dataset[r.dataset.as_str()] as f64
                + w.action_types * types / 10.0
        })
        .collect();
    let mut chosen = Vec::new();
    while chosen.len() < budget.min(records.len()) {
        let total: f64 = scores.iter().sum();
        let mut draw = rng.random_range(0.0..total);
        let index = scores
            .iter()
            .position(|&s| {
                if draw < s && s > 0.0 {
                    return true;
                }
                draw -= s;
                false
            })
            .unwrap_or_else(|| scores.iter().rposition(|&s| s > 0.0).expect("a positive score remains"));
        scores[index] = 0.0;
        chosen.push(index);
    }
    chosen
}

/// A text-only teacher call: `(system, prompt)` → answer and usage.
pub trait TextTeacher: Sync {
    /// Sends one request.
    fn ask(&self, system: &str, prompt: &str) -> impl Future<Output = Result<(String, Usage), String>> + Send;
}

impl TextTeacher for crate::teacher::ChatClient {
    async fn ask(&self, system: &str, prompt: &str) -> Result<(String, Usage), String> {
        self.complete(prompt, None, Some(system)).await.map(|c| (c.content, c.usage)).map_err(|e| e.to_string())
    }
}

/// The template rendered for a record and its selection.
pub fn render_prompt(record: &EpisodeRecord, selection: &Selection, config: &StructuralConfig) -> String {
    let values: Vec<(String, String)> = vec![
        ("action_id".into(), selection.action_id.clone()),
        ("obj".into(), selection.obj.clone()),
        ("num_attempts".into(), selection.num_attempts.map(|n| n.to_string()).unwrap_or_default()),
        ("msec".into(), selection.msec.map(|m| m.to_string()).unwrap_or_default()),
        ("msec_seconds".into(), selection.msec.map(|m| (m / 1000).to_string()).unwrap_or_default()),
        ("condition_id".into(), selection.condition_id.clone().unwrap_or_default()),
        (
            "valid_fallbacks".into(),
            if selection.valid_fallbacks.is_empty() { "NONE".into() } else { selection.valid_fallbacks.join(", ") },
        ),
        ("subtree_name".into(), selection.subtree_name.clone().unwrap_or_default()),
    ];
    let pairs: Vec<(&str, &str)> = values.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let structure: Vec<String> = selection
        .components
        .iter()
        .filter_map(|c| config.structures.get(c))
        .map(|s| format!("- {}", prompts::render(s, &pairs)))
        .collect();
    let kind = selection.subtype.clone().unwrap_or_else(|| selection.decorator_type.clone());
    let mut all = pairs.clone();
    let structure = structure.join("\n");
    all.extend([
        ("original_prompt_md", record.student_prompt.as_str()),
        ("original_bt_xml", record.conformance_xml.as_str()),
        ("decorator_type", kind.as_str()),
        ("structure", structure.as_str()),
    ]);
    prompts::render(TEMPLATE, &all)
}

/// The value of a top-level YAML key: a `|` block (dedented) or an inline scalar.
pub fn yaml_value(text: &str, key: &str) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let start = lines.iter().position(|l| l.strip_prefix(key).is_some_and(|r| r.starts_with(':')))?;
    let inline = lines[start][key.len() + 1..].trim();
    if !inline.starts_with('|') {
        return Some(inline.trim_matches('"').to_owned());
    }
    let body: Vec<&str> = lines[start + 1..]
        .iter()
        .take_while(|l| l.trim().is_empty() || l.starts_with(' ') || l.starts_with('\t'))
        .copied()
        .collect();
    let indent =
        body.iter().filter(|l| !l.trim().is_empty()).map(|l| l.len() - l.trim_start().len()).min().unwrap_or(0);
    let dedented: Vec<&str> = body.iter().map(|l| if l.len() >= indent { &l[indent..] } else { "" }).collect();
    Some(dedented.join("\n").trim_end().to_owned() + "\n")
}

/// Checks an augmented tree against its original and selection; `Ok` with the tree written as
/// the reference re-serialises it.
pub fn validate(
    original: &str,
    answer_xml: &str,
    selection: &Selection,
    config: &StructuralConfig,
) -> Result<String, String> {
    let xml = parse::architect_xml(answer_xml).ok_or("no XML tree in modified_bt_xml")?;
    Conformance::decorated_pal_v1().check(&xml)?;
    let before: BTreeSet<(String, String)> = actions_of(original)?.into_iter().collect();
    let after_list = actions_of(&xml)?;
    let after: BTreeSet<(String, String)> = after_list.iter().cloned().collect();
    if let Some(missing) = before.difference(&after).next() {
        return Err(format!("the augmented tree lost {}(obj={:?})", missing.0, missing.1));
    }
    let document = bt_core::parse(&xml, &Registry::pal_v1()).map_err(|e| e.to_string())?;
    let tags: BTreeSet<String> = document.trees().flat_map(|t| t.walk().map(|n| node_tag(&n))).collect();
    for component in &selection.components {
        let tag = config.tags.get(component).ok_or_else(|| format!("unknown component {component}"))?;
        if !tags.contains(tag) {
            return Err(format!("the augmented tree has no {tag} ({} was asked for)", selection.decorator_type));
        }
    }
    let original_ids: BTreeSet<&str> = before.iter().map(|(id, _)| id.as_str()).collect();
    for (id, _) in &after_list {
        let plan_b = selection.valid_fallbacks.contains(id) && *id != selection.action_id;
        if !original_ids.contains(id.as_str()) && !plan_b {
            return Err(format!("new action {id} is not an allowed Plan B ({})", selection.valid_fallbacks.join(", ")));
        }
    }
    Ok(write_elementtree(&document.to_owned_tree()))
}

/// The tag a node stands for: `Condition` and `SubTree` for those categories, else its ID.
fn node_tag(node: &bt_core::Node) -> String {
    match node.kind() {
        Some(kind @ (NodeKind::Condition | NodeKind::SubTree)) => kind.explicit_tag().to_owned(),
        _ => node.id().to_string(),
    }
}

/// The augmented student prompt: the teacher's Instruction and Constraints lines, with Allowed
/// Actions (shuffled with `seed`) and Allowed Conditions re-derived from the tree.
pub fn augmented_prompt(
    modified_prompt: &str,
    original_instruction: &str,
    xml: &str,
    library: &PrimitiveLibrary,
    seed: u64,
) -> Result<(String, String), String> {
    let instruction = modified_prompt
        .lines()
        .find_map(|l| l.trim_start_matches("- ").strip_prefix("Instruction:"))
        .map_or(original_instruction.to_owned(), |i| i.trim().to_owned());
    let document = bt_core::parse(xml, &Registry::pal_v1()).map_err(|e| e.to_string())?;
    let mut actions: Vec<String> = Vec::new();
    let mut conditions: Vec<String> = Vec::new();
    for node in document.trees().flat_map(|t| t.walk()) {
        let list = match node.kind() {
            Some(NodeKind::Action) => &mut actions,
            Some(NodeKind::Condition) => &mut conditions,
            _ => continue,
        };
        if !list.contains(&node.id().to_string()) {
            list.push(node.id().to_string());
        }
    }
    actions.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let signatures: Vec<String> = actions.iter().map(|id| signature(library, id)).collect();
    let mut prompt = format!("Instruction: {instruction}\nAllowed Actions: [{}]\n", signatures.join(", "));
    if !conditions.is_empty() {
        prompt.push_str(&format!("Allowed Conditions: [{}]\n", conditions.join(", ")));
    }
    for line in modified_prompt.lines().filter(|l| l.trim_start().starts_with("* Constraints:")) {
        prompt.push_str(line.trim_start());
        prompt.push('\n');
    }
    Ok((instruction, prompt))
}

/// Attempts per episode when the answer does not parse or validate.
pub const ATTEMPTS: usize = 3;

/// Augments one record with `selection`: asks the teacher (up to [`ATTEMPTS`] times), validates,
/// and builds the augmented record (student image `frame1.jpg`). `Err` holds every attempt's reason.
pub async fn augment_record(
    record: &EpisodeRecord,
    selection: &Selection,
    teacher: &impl TextTeacher,
    config: &StructuralConfig,
    seed: u64,
) -> Result<EpisodeRecord, (Vec<String>, Usage)> {
    let prompt = render_prompt(record, selection, config);
    let library = PrimitiveLibrary::pal_v1();
    let mut reasons = Vec::new();
    let mut usage = Usage::default();
    for _ in 0..ATTEMPTS {
        let answer = match teacher.ask(&config.system_prompt, &prompt).await {
            Ok((answer, used)) => {
                usage.add(used);
                answer
            }
            Err(reason) => {
                reasons.push(reason);
                continue;
            }
        };
        let parsed = (|| {
            let xml = yaml_value(&answer, "modified_bt_xml").ok_or("no modified_bt_xml in the answer")?;
            let modified_prompt =
                yaml_value(&answer, "modified_prompt_md").ok_or("no modified_prompt_md in the answer")?;
            let tree = validate(&record.conformance_xml, &xml, selection, config)?;
            let (instruction, student_prompt) = augmented_prompt(
                &modified_prompt,
                &record.instruction,
                &tree,
                &library,
                seed ^ stable_hash(&record.key),
            )?;
            Ok::<_, String>((tree, instruction, student_prompt))
        })();
        match parsed {
            Ok((tree, instruction, student_prompt)) => {
                let image = format!("images/{}/{}/frame1.jpg", record.dataset, record.episode);
                return Ok(EpisodeRecord {
                    source: Source::Augmented,
                    instruction,
                    student_prompt,
                    architect_xml: tree.clone(),
                    conformance_xml: tree,
                    student_image: image,
                    rejected: reasons,
                    usage,
                    augmentation: Some(serde_json::to_value(selection).expect("selections serialize")),
                    ..record.clone()
                });
            }
            Err(reason) => reasons.push(reason),
        }
    }
    Err((reasons, usage))
}
