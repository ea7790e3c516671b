//! Grounding the object names a behaviour tree uses (`can_of_soda_2`, `trash_can`,
//! `cabinet.n.01_1`, `fridge_petcxr_0`) to world instances, by the reference bridge's ordered rules
//! (docs/simulator.md#grounding):
//!
//! 1. **Instance**: the name is a BDDL instance (a key of the mapping when one is given, else a
//!    world instance). Exact, case-sensitive.
//! 2. **Alias** ([`AliasTable`]): if the name is `BASE_N` and BASE maps to a list, the element
//!    ending in `_N`, else element N-1 clamped to the list; else if the name itself is an alias,
//!    its single value or the *first* list element. The value is an instance or a scene name; if it
//!    is neither in the world, the search goes on with the original name.
//! 3. **Scene name**: a value of the mapping (`fridge_petcxr_0`).
//! 4. **Category**: strip a trailing `_digits` / `_*`, cut from `.n.` / `.v.` on, replace `__` by
//!    `_`; the first instance (world order) whose category equals it, case-insensitively. The
//!    category of an instance is derived from its scene name (drop the `_index`, and a 6-letter
//!    model id before it); without a mapping, from its BDDL synset's lemma.
//! 5. Otherwise [`GroundingError::NotFound`], naming the closest known names.
//!
//! No normalisation (case, hyphens, spaces) happens on this path, as in the reference.
//!
//! ```
//! use bddl_sim::bddl::parse_problem;
//! use bddl_sim::grounding::{AliasTable, Grounder, Rule};
//! use bddl_sim::world::World;
//!
//! let problem = parse_problem("(define (problem p) (:domain omnigibson)
//!     (:objects can__of__soda.n.01_1 can__of__soda.n.01_2 - can__of__soda.n.01 ashcan.n.01_1 - ashcan.n.01)
//!     (:init) (:goal (and)))").expect("parses");
//! let world = World::from_problem(&problem).expect("builds");
//! let aliases = AliasTable::from_json(r#"{"can_of_soda": ["can__of__soda.n.01_1", "can__of__soda.n.01_2"],
//!                                         "trash_can": "ashcan.n.01_1"}"#).expect("valid table");
//! let grounder = Grounder::new(&world, Some(aliases), None::<Vec<(String, String)>>);
//! let hit = grounder.resolve("can_of_soda_2").expect("found");
//! assert_eq!((world.name(hit.obj), hit.rule), ("can__of__soda.n.01_2", Rule::AliasSuffix));
//! assert_eq!(world.name(grounder.resolve("trash_can").expect("found").obj), "ashcan.n.01_1");
//! assert!(grounder.resolve("trash").unwrap_err().to_string().contains("trash_can"));
//! ```

use crate::world::{ObjId, World};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};

/// How many close names a [`GroundingError::NotFound`] suggests.
pub const SUGGESTIONS: usize = 3;

/// Why a name could not be grounded, or an alias table could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GroundingError {
    /// No grounding rule resolves the name.
    #[error("unknown object `{name}`{}", suggest(.suggestions))]
    NotFound {
        /// The name as written in the tree.
        name: String,
        /// The closest known names (instances, aliases, scene names), best first.
        suggestions: Vec<String>,
    },
    /// The alias JSON is not valid or not shaped as `{name: instance | [instance, …]}`
    /// (per task) or `{task: {…}}` (whole file).
    #[error("malformed alias table: {0}")]
    Malformed(String),
}

fn suggest(names: &[String]) -> String {
    if names.is_empty() { String::new() } else { format!(" (closest known: {})", names.join(", ")) }
}

/// What an alias stands for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AliasValue {
    /// One instance (or raw scene name).
    One(String),
    /// An ordered list of instances; a bare alias means the first.
    Many(Vec<String>),
}

/// One task's alias table (the reference's `BDDL_OBJECT_MAPPINGS[task]`): name → value.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct AliasTable {
    entries: BTreeMap<String, AliasValue>,
}

impl AliasTable {
    /// Reads one task's table, a JSON object `{name: "instance" | ["instance", …]}`.
    pub fn from_json(text: &str) -> Result<AliasTable, GroundingError> {
        serde_json::from_str(text).map_err(|e| GroundingError::Malformed(e.to_string()))
    }

    /// A table from entries.
    pub fn from_entries(entries: impl IntoIterator<Item = (String, AliasValue)>) -> AliasTable {
        AliasTable { entries: entries.into_iter().collect() }
    }

    /// The value of alias `name`.
    pub fn get(&self, name: &str) -> Option<&AliasValue> {
        self.entries.get(name)
    }

    /// Every alias with its value, sorted by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &AliasValue)> {
        self.entries.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// How many aliases there are.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The value chosen for `name` by grounding rule 2 (aliases), with the rule that chose it.
    pub fn lookup(&self, name: &str) -> Option<(&str, Rule)> {
        if let Some((base, n)) = numbered(name)
            && let Some(AliasValue::Many(list)) = self.get(base)
            && !list.is_empty()
        {
            let suffix = &name[base.len()..];
            let chosen = list.iter().find(|v| v.ends_with(suffix)).or_else(|| {
                let index = n.saturating_sub(1).min(list.len() - 1);
                list.get(index)
            });
            if let Some(v) = chosen {
                return Some((v.as_str(), Rule::AliasSuffix));
            }
        }
        match self.get(name)? {
            AliasValue::One(v) => Some((v.as_str(), Rule::Alias)),
            AliasValue::Many(list) => list.first().map(|v| (v.as_str(), Rule::Alias)),
        }
    }
}

/// The whole alias file: task folder (`01_picking_up_trash`) → [`AliasTable`].
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct AliasFile {
    tasks: BTreeMap<String, AliasTable>,
}

impl AliasFile {
    /// Reads `{task: {name: value}}` (e.g. `data/benchmarks/behavior1k/aliases.json`).
    pub fn from_json(text: &str) -> Result<AliasFile, GroundingError> {
        serde_json::from_str(text).map_err(|e| GroundingError::Malformed(e.to_string()))
    }

    /// The table of task folder `task`.
    pub fn task(&self, task: &str) -> Option<&AliasTable> {
        self.tasks.get(task)
    }

    /// Every task with its table, sorted by folder name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &AliasTable)> {
        self.tasks.iter().map(|(k, v)| (k.as_str(), v))
    }
}

/// `BASE_N`: the part before the last `_` and N, when everything after it is ASCII digits.
fn numbered(name: &str) -> Option<(&str, usize)> {
    let (base, digits) = name.rsplit_once('_')?;
    if base.is_empty() || digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((base, digits.parse().unwrap_or(usize::MAX)))
}

/// Which grounding rule grounded a name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Rule {
    /// 1: a BDDL instance name.
    Instance,
    /// 2: `BASE_N` picking from a list alias.
    AliasSuffix,
    /// 2: the name is an alias (single value or first list element).
    Alias,
    /// 3: an exact scene-object name.
    SceneName,
    /// 4: the normalised name equals an object's category. The reference searched the whole
    /// scene here, so a hit may differ from the real run's (callers may flag it).
    Category,
}

/// A grounded name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grounded {
    /// The world instance.
    pub obj: ObjId,
    /// The rule that found it.
    pub rule: Rule,
}

/// Resolves tree object names to instances of one world (and its clones).
#[derive(Debug, Clone, Default)]
pub struct Grounder {
    aliases: AliasTable,
    /// Instance name → id (mapping keys when a mapping is given, else all world instances).
    instances: HashMap<String, ObjId>,
    /// Scene name → id.
    scene: HashMap<String, ObjId>,
    /// (lower-case category, id) in world order.
    categories: Vec<(String, ObjId)>,
    /// Every known name, for suggestions.
    known: Vec<String>,
}

impl Grounder {
    /// A grounder for `world`, with an optional task alias table and an optional mapping
    /// (BDDL instance → scene name, OmniGibson's `inst_to_name`). Mapping entries whose instance
    /// is not in the world are ignored.
    pub fn new<M, K, V>(world: &World, aliases: Option<AliasTable>, mapping: Option<M>) -> Grounder
    where
        M: IntoIterator<Item = (K, V)>,
        K: AsRef<str>,
        V: AsRef<str>,
    {
        let mut g = Grounder { aliases: aliases.unwrap_or_default(), ..Grounder::default() };
        let mut scene_of: HashMap<ObjId, String> = HashMap::new();
        if let Some(mapping) = mapping {
            for (inst, scene) in mapping {
                if let Some(id) = world.object(inst.as_ref()) {
                    g.instances.insert(inst.as_ref().to_owned(), id);
                    g.scene.insert(scene.as_ref().to_owned(), id);
                    scene_of.insert(id, scene.as_ref().to_owned());
                }
            }
            for id in world.instances() {
                if let Some(scene) = scene_of.get(&id) {
                    g.categories.push((scene_category(scene).to_lowercase(), id));
                }
            }
        } else {
            for id in world.instances() {
                g.instances.insert(world.name(id).to_owned(), id);
                g.categories.push((lemma(world.category(id)).to_lowercase(), id));
            }
        }
        g.known = g.instances.keys().chain(g.scene.keys()).cloned().collect();
        g.known.extend(g.aliases.iter().map(|(k, _)| k.to_owned()));
        g.known.sort();
        g.known.dedup();
        g
    }

    /// Grounds `name` by the rules of the [module docs](self).
    pub fn resolve(&self, name: &str) -> Result<Grounded, GroundingError> {
        if let Some(&obj) = self.instances.get(name) {
            return Ok(Grounded { obj, rule: Rule::Instance });
        }
        if let Some((value, rule)) = self.aliases.lookup(name)
            && let Some(&obj) = self.instances.get(value).or_else(|| self.scene.get(value))
        {
            return Ok(Grounded { obj, rule });
        }
        if let Some(&obj) = self.scene.get(name) {
            return Ok(Grounded { obj, rule: Rule::SceneName });
        }
        let wanted = normalise(name).to_lowercase();
        if let Some(&(_, obj)) = self.categories.iter().find(|(c, _)| *c == wanted) {
            return Ok(Grounded { obj, rule: Rule::Category });
        }
        Err(GroundingError::NotFound { name: name.to_owned(), suggestions: self.closest(name) })
    }

    /// The known names (instances, aliases, scene names) closest to `name`, best first.
    pub fn closest(&self, name: &str) -> Vec<String> {
        let mut scored: Vec<(f64, &String)> =
            self.known.iter().map(|k| (strsim::jaro_winkler(name, k), k)).filter(|(s, _)| *s > 0.5).collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0).then_with(|| a.1.cmp(b.1)));
        scored.into_iter().take(SUGGESTIONS).map(|(_, k)| k.clone()).collect()
    }
}

/// Rule 4's normalisation: strip a trailing `_digits` or `_*`, cut from `.n.` / `.v.` on,
/// replace `__` by `_` (`can__of__soda.n.01_1` → `can_of_soda`).
pub fn normalise(name: &str) -> String {
    let stripped = match name.rsplit_once('_') {
        Some((base, tail)) if !base.is_empty() && (tail == "*" || numbered(name).is_some()) => base,
        _ => name,
    };
    let cut = [".n.", ".v."].iter().filter_map(|m| stripped.find(m)).min().map_or(stripped, |i| &stripped[..i]);
    cut.replace("__", "_")
}

/// The OmniGibson category of a scene object name: drop the trailing `_index`, then a 6-letter
/// lower-case model id before it (`bottom_cabinet_rhdbzv_0` → `bottom_cabinet`, `paper_bag_81` →
/// `paper_bag`). A name without an index is returned whole.
pub fn scene_category(scene: &str) -> &str {
    let Some((base, _)) = numbered(scene) else { return scene };
    match base.rsplit_once('_') {
        Some((head, id)) if !head.is_empty() && id.len() == 6 && id.bytes().all(|b| b.is_ascii_lowercase()) => head,
        _ => base,
    }
}

/// The lemma of a synset with `__` as `_` (`can__of__soda.n.01` → `can_of_soda`).
pub fn lemma(synset: &str) -> String {
    normalise(synset)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bddl::parse_problem;

    fn world() -> World {
        let p = parse_problem(
            "(define (problem t) (:domain omnigibson)
             (:objects pillar_candle.n.01_1 pillar_candle.n.01_2 - pillar_candle.n.01
                       can__of__soda.n.01_1 can__of__soda.n.01_2 can__of__soda.n.01_3 - can__of__soda.n.01
                       caldron.n.01_1 - caldron.n.01 table.n.02_1 table.n.02_2 - table.n.02
                       cabinet.n.01_1 - cabinet.n.01 floor.n.01_1 - floor.n.01)
             (:init) (:goal (and)))",
        )
        .expect("parses");
        World::from_problem(&p).expect("builds")
    }

    fn aliases() -> AliasTable {
        AliasTable::from_json(
            r#"{"pillar_candle": ["pillar_candle.n.01_1", "pillar_candle.n.01_2"],
                "can_of_soda": ["can__of__soda.n.01_1", "can__of__soda.n.01_2", "can__of__soda.n.01_3"],
                "odd": ["can__of__soda.n.01_3", "can__of__soda.n.01_1"],
                "trash_can": "cabinet.n.01_1", "door": "door_bexenl_0", "ghost": "nothing.n.01_1",
                "fridge": "fridge_abcdef_0", "empty": [], "cabinet_1": "table.n.02_2"}"#,
        )
        .expect("valid")
    }

    fn mapping() -> Vec<(&'static str, &'static str)> {
        vec![
            ("pillar_candle.n.01_1", "pillar_candle_12"),
            ("pillar_candle.n.01_2", "pillar_candle_11"),
            ("can__of__soda.n.01_1", "can_of_soda_115"),
            ("can__of__soda.n.01_2", "can_of_soda_114"),
            ("can__of__soda.n.01_3", "can_of_soda_113"),
            ("caldron.n.01_1", "cauldron_92"),
            ("table.n.02_1", "nightstand_wbxekb_1"),
            ("table.n.02_2", "nightstand_wbxekb_0"),
            ("cabinet.n.01_1", "bottom_cabinet_rhdbzv_0"),
            ("floor.n.01_1", "floors_ulujpr_0"),
        ]
    }

    fn resolve(g: &Grounder, w: &World, name: &str) -> Option<(String, Rule)> {
        g.resolve(name).ok().map(|h| (w.name(h.obj).to_owned(), h.rule))
    }

    fn hit(name: &str, rule: Rule) -> Option<(String, Rule)> {
        Some((name.to_owned(), rule))
    }

    #[test]
    fn rule_1_instance_names_are_exact() {
        let w = world();
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        assert_eq!(resolve(&g, &w, "cabinet.n.01_1"), hit("cabinet.n.01_1", Rule::Instance));
        assert!(g.resolve("Caldron.n.01_1").is_err(), "case-sensitive");
        assert_eq!(resolve(&g, &w, "Cauldron_92"), hit("caldron.n.01_1", Rule::Category), "only rule 4 ignores case");
    }

    #[test]
    fn rule_1_with_a_mapping_needs_a_mapping_key() {
        let w = world();
        let g = Grounder::new(&w, None, Some(vec![("caldron.n.01_1", "cauldron_92")]));
        assert_eq!(resolve(&g, &w, "caldron.n.01_1"), hit("caldron.n.01_1", Rule::Instance));
        assert!(g.resolve("floor.n.01_1").is_err());
    }

    #[test]
    fn rule_2_numbered_suffix_picks_the_element_ending_in_n() {
        let w = world();
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        assert_eq!(resolve(&g, &w, "can_of_soda_2"), hit("can__of__soda.n.01_2", Rule::AliasSuffix));
        assert_eq!(resolve(&g, &w, "odd_1"), hit("can__of__soda.n.01_1", Rule::AliasSuffix), "by suffix, not index");
        assert_eq!(resolve(&g, &w, "odd_3"), hit("can__of__soda.n.01_3", Rule::AliasSuffix));
    }

    #[test]
    fn rule_2_clamps_a_suffix_beyond_the_list() {
        let w = world();
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        // `pillar_candle_3` with a 2-element list is clamped to its last element, `pillar_candle.n.01_2`.
        assert_eq!(resolve(&g, &w, "pillar_candle_3"), hit("pillar_candle.n.01_2", Rule::AliasSuffix));
        assert_eq!(resolve(&g, &w, "pillar_candle_99"), hit("pillar_candle.n.01_2", Rule::AliasSuffix));
        assert_eq!(resolve(&g, &w, "odd_2"), hit("can__of__soda.n.01_1", Rule::AliasSuffix), "element 1 = N-1");
        assert_eq!(resolve(&g, &w, "odd_0"), hit("can__of__soda.n.01_3", Rule::AliasSuffix), "index clamped to 0");
        assert_eq!(
            resolve(&g, &w, "odd_99999999999999999999999"),
            hit("can__of__soda.n.01_1", Rule::AliasSuffix),
            "a huge N clamps to the last element"
        );
    }

    #[test]
    fn rule_2_bare_alias_is_the_single_value_or_the_first_element() {
        let w = world();
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        assert_eq!(resolve(&g, &w, "can_of_soda"), hit("can__of__soda.n.01_1", Rule::Alias));
        assert_eq!(resolve(&g, &w, "trash_can"), hit("cabinet.n.01_1", Rule::Alias));
        // `cabinet_1` is itself an alias, but `cabinet` is no list alias, so the suffix rule passes.
        assert_eq!(resolve(&g, &w, "cabinet_1"), hit("table.n.02_2", Rule::Alias));
    }

    #[test]
    fn rule_2_value_may_be_a_scene_name_and_unknown_values_fall_through() {
        let w = world();
        let mut m = mapping();
        m.push(("table.n.02_2", "door_bexenl_0"));
        let g = Grounder::new(&w, Some(aliases()), Some(m));
        assert_eq!(resolve(&g, &w, "door"), hit("table.n.02_2", Rule::Alias));
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        assert!(g.resolve("door").is_err(), "a door outside the scope is not found");
        assert!(g.resolve("ghost").is_err());
        assert!(g.resolve("empty").is_err());
        assert!(g.resolve("empty_1").is_err());
    }

    #[test]
    fn rule_3_scene_names() {
        let w = world();
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        assert_eq!(resolve(&g, &w, "cauldron_92"), hit("caldron.n.01_1", Rule::SceneName));
        assert_eq!(resolve(&g, &w, "bottom_cabinet_rhdbzv_0"), hit("cabinet.n.01_1", Rule::SceneName));
    }

    #[test]
    fn rule_4_category_of_the_scene_object() {
        let w = world();
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        assert_eq!(resolve(&g, &w, "cauldron.n.01_1"), hit("caldron.n.01_1", Rule::Category));
        assert_eq!(resolve(&g, &w, "nightstand"), hit("table.n.02_1", Rule::Category), "first in world order");
        assert_eq!(resolve(&g, &w, "nightstand_2"), hit("table.n.02_1", Rule::Category));
        assert_eq!(resolve(&g, &w, "bottom_cabinet_*"), hit("cabinet.n.01_1", Rule::Category));
        assert_eq!(resolve(&g, &w, "FLOORS"), hit("floor.n.01_1", Rule::Category), "case-insensitive");
        assert_eq!(resolve(&g, &w, "can__of__soda.n.01_7"), hit("can__of__soda.n.01_1", Rule::Category));
        assert!(g.resolve("caldron").is_err(), "the OG category is `cauldron`, not the lemma");
    }

    #[test]
    fn rule_4_without_a_mapping_uses_the_bddl_lemma() {
        let w = world();
        let g = Grounder::new(&w, None, None::<Vec<(String, String)>>);
        assert_eq!(resolve(&g, &w, "caldron"), hit("caldron.n.01_1", Rule::Category));
        assert_eq!(resolve(&g, &w, "can_of_soda_3"), hit("can__of__soda.n.01_1", Rule::Category));
        assert_eq!(resolve(&g, &w, "table.n.02_2"), hit("table.n.02_2", Rule::Instance));
    }

    #[test]
    fn observed_failures_stay_failures_and_name_close_objects() {
        let w = world();
        let g = Grounder::new(&w, Some(aliases()), Some(mapping()));
        for name in ["candle_n.01_1", "2_pumpkins", "container", "trunk", "kitchen", "table", "", "_", "_1", "é_3"] {
            assert!(g.resolve(name).is_err(), "{name}");
        }
        let long = "x_".repeat(10_000) + "7";
        for hostile in ["__", "a_", "_*", "*", "ü_99", "\u{0}_1", ".n.", "a.n._1", "pillar_candle_", long.as_str()] {
            let _ = g.resolve(hostile);
            let _ = Grounder::new(&w, None, None::<Vec<(String, String)>>).resolve(hostile);
        }
        let err = g.resolve("pillar_candles").unwrap_err();
        let GroundingError::NotFound { suggestions, .. } = &err else { panic!("not found expected") };
        assert_eq!(suggestions.first().map(String::as_str), Some("pillar_candle"));
        assert!(err.to_string().starts_with("unknown object `pillar_candles` (closest known: pillar_candle"));
    }

    #[test]
    fn normalisation_and_scene_categories() {
        assert_eq!(normalise("can__of__soda.n.01_1"), "can_of_soda");
        assert_eq!(normalise("table.n.02_*"), "table");
        assert_eq!(normalise("tree_2"), "tree");
        assert_eq!(normalise("slice.v.01"), "slice");
        assert_eq!(normalise("_3"), "_3");
        assert_eq!(scene_category("bottom_cabinet_rhdbzv_0"), "bottom_cabinet");
        assert_eq!(scene_category("floors_ulujpr_0"), "floors");
        assert_eq!(scene_category("paper_bag_81"), "paper_bag");
        assert_eq!(scene_category("radio_89"), "radio");
        assert_eq!(scene_category("door"), "door");
        assert_eq!(lemma("electric_refrigerator.n.01"), "electric_refrigerator");
    }

    #[test]
    fn malformed_tables_are_errors() {
        for bad in ["", "[]", r#"{"a": 1}"#, r#"{"a": [1]}"#, r#"{"a": {"b": "c"}}"#, "{"] {
            assert!(matches!(AliasTable::from_json(bad), Err(GroundingError::Malformed(_))), "{bad}");
        }
        assert!(matches!(AliasFile::from_json(r#"{"t": {"a": 2}}"#), Err(GroundingError::Malformed(_))));
        let file = AliasFile::from_json(r#"{"t": {"a": "b", "c": ["d"]}}"#).expect("valid");
        assert_eq!(file.task("t").map(AliasTable::len), Some(2));
        assert_eq!(file.task("t").and_then(|t| t.get("c")), Some(&AliasValue::Many(vec!["d".into()])));
    }
}
