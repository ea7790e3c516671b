//! [`Rules`]: the switches that separate the recorded OmniGibson behaviour (quirks included,
//! docs/simulator.md) from a physically plausible [`Rules::strict`] reading, as plain data so that
//! per-task overrides can come from task files (`serde`, every field defaulting to
//! [`Rules::omnigibson`]).

use super::affordance::Affordances;
use crate::goal::ForN;
use serde::{Deserialize, Serialize};

/// What GRASP does to a fixed scene object (tree, floor, wall; [`Affordances::fixed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FixedGrasp {
    /// Treated like any other object.
    Allowed,
    /// The action fails, nothing changes.
    Fails,
    /// The simulator crashes: the action fails with [`super::Reason::SimulatorCrash`] and the
    /// episode is aborted (as recorded: ticks 0, success false, no predicates).
    AbortsEpisode,
}

/// What PLACE_INSIDE does with a *closed* openable container.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ClosedPlace {
    /// Closed does not matter: the object ends inside.
    Inside,
    /// Containers whose category matches one of these lemmas (suffix match, see
    /// [`Affordances`]) reject it: the object is dropped beside the container and the action
    /// still SUCCEEDS (OmniGibson accepts the unverified pose). Others take it inside (recorded:
    /// cabinet and car take it, the fridge does not).
    BesideFor(Vec<String>),
    /// The action fails and the object stays in the hand.
    Refuse,
}

/// What PLACE_INSIDE does with a target that is not a container.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum NonContainerPlace {
    /// The object is released first (it ends next to the target, on the floor under it, hand
    /// empty), then the action FAILS (the recorded behaviour).
    ReleaseThenFail,
    /// The action fails before anything changes.
    Refuse,
}

/// A task-13 style "join": whenever `carrier` is placed inside something, `passenger` is put
/// (back) inside `carrier`, wherever it was.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Join {
    /// The BDDL instance whose placement triggers the join, e.g. `container.n.01_1`.
    pub carrier: String,
    /// The BDDL instance re-inserted into it, e.g. `digital_camera.n.01_1`.
    pub passenger: String,
}

/// The rule switches (see the module docs). Construct with [`Rules::omnigibson`],
/// [`Rules::omnigibson_for_task`] or [`Rules::strict`] and adjust fields as needed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Rules {
    /// `forn` counting in goal evaluation (at least N reproduces the recorded mousetrap runs).
    pub forn: ForN,
    /// The goal-reached short-circuit (see [`super::short_circuit`]).
    pub goal_short_circuit: bool,
    /// A PLACE_* whose target is the held object goes to the last NAVIGATE_TO target.
    pub place_target_fallback: bool,
    /// Manipulating an object (GRASP, PLACE_*, OPEN, CLOSE, TOGGLE_*, SOAK_*, WIPE, CUT,
    /// PLACE_NEAR_HEATING_ELEMENT) needs the robot near it: the last NAVIGATE_TO target is the
    /// object, or one is on/in/under the other (transitively), they are next to each other, or
    /// they share a support or container that is not a floor. OmniGibson never checks reach.
    pub require_navigation: bool,
    /// Whether GRASP may take, and PLACE_ON_TOP / PLACE_NEXT_TO / PLACE_NEAR_HEATING_ELEMENT may
    /// use, an object enclosed by a closed openable container. OmniGibson: yes (recorded runs).
    pub reach_into_closed: bool,
    /// PLACE_INSIDE into a closed openable container.
    pub closed_place: ClosedPlace,
    /// PLACE_INSIDE onto something that is not a container.
    pub non_container_place: NonContainerPlace,
    /// Whether objects inside a grasped object travel with it (they stay inside it). OmniGibson:
    /// no, they are left behind on the grasped object's former support or container.
    pub carry_contents: bool,
    /// GRASP of a fixed scene object.
    pub fixed_grasp: FixedGrasp,
    /// Task 05: PLACE_NEXT_TO puts the object on the floor *under* the target (`under`, `ontop
    /// floor`) instead of beside it.
    pub next_to_places_under: bool,
    /// Tasks 02 and 11: a successful CLOSE also closes every instance whose name contains this.
    pub close_all_matching: Option<String>,
    /// Task 13: the camera-into-container joins.
    pub joins: Vec<Join>,
    /// WIPE needs the tool to be saturated with some fluid first.
    pub wipe_needs_soaked: bool,
    /// The episode step limit that also raises OmniGibson's `done` (5000; 15000 in task 14).
    /// Kept as data for the executor; the primitives do not count steps.
    pub step_limit: u32,
    /// Which categories are openable, containers, fixed, … .
    pub affordances: Affordances,
}

impl Default for Rules {
    fn default() -> Self {
        Rules::omnigibson()
    }
}

impl Rules {
    /// The recorded OmniGibson behaviour (docs/simulator.md#calibration), without per-task
    /// overrides.
    pub fn omnigibson() -> Rules {
        Rules {
            forn: ForN::AtLeast,
            goal_short_circuit: true,
            place_target_fallback: true,
            require_navigation: false,
            reach_into_closed: true,
            closed_place: ClosedPlace::BesideFor(vec!["refrigerator".into(), "fridge".into()]),
            non_container_place: NonContainerPlace::ReleaseThenFail,
            carry_contents: false,
            fixed_grasp: FixedGrasp::AbortsEpisode,
            next_to_places_under: false,
            close_all_matching: None,
            joins: Vec::new(),
            wipe_needs_soaked: false,
            step_limit: 5000,
            affordances: Affordances::default(),
        }
    }

    /// [`Rules::omnigibson`] with the overrides of task folder `task` (`05_setting_mousetraps`, or
    /// just its number `05`). The overrides are data, not code:
    /// `data/benchmarks/behavior1k/rule_overrides.json` (embedded) holds, per task number, only the
    /// fields that differ (close-all-cabinets for 02 and 11, place-under for 05, the camera join
    /// for 13, step limit 15000 for 14). A task without an entry gets plain [`Rules::omnigibson`].
    pub fn omnigibson_for_task(task: &str) -> Rules {
        let number = task.split('_').next().unwrap_or("");
        task_overrides()
            .get(number)
            .map(|fields| serde_json::from_value(fields.clone()).expect("rule_overrides.json holds valid Rules fields"))
            .unwrap_or_else(Rules::omnigibson)
    }

    /// A physically plausible rule set: exact-N `forn`; no goal short-circuit; no PLACE target
    /// redirection; the robot must have navigated near what it manipulates; nothing is taken
    /// from, put on, or put into a closed container; PLACE_INSIDE onto a non-container fails
    /// with the object still held; contents travel inside what is carried; fixed objects cannot
    /// be grasped; WIPE needs a soaked tool.
    pub fn strict() -> Rules {
        Rules {
            forn: ForN::Exactly,
            goal_short_circuit: false,
            place_target_fallback: false,
            require_navigation: true,
            reach_into_closed: false,
            closed_place: ClosedPlace::Refuse,
            non_container_place: NonContainerPlace::Refuse,
            carry_contents: true,
            fixed_grasp: FixedGrasp::Fails,
            next_to_places_under: false,
            close_all_matching: None,
            joins: Vec::new(),
            wipe_needs_soaked: true,
            step_limit: 5000,
            affordances: Affordances::default(),
        }
    }

    /// The goal-evaluation options these rules imply (their `forn`, the default budget).
    pub fn eval_options(&self) -> crate::goal::EvalOptions {
        crate::goal::EvalOptions { forn: self.forn, ..crate::goal::EvalOptions::default() }
    }
}

/// The per-task override table, parsed once from the embedded data file.
fn task_overrides() -> &'static serde_json::Map<String, serde_json::Value> {
    static TABLE: std::sync::OnceLock<serde_json::Map<String, serde_json::Value>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        serde_json::from_str(include_str!("../../../../data/benchmarks/behavior1k/rule_overrides.json"))
            .expect("rule_overrides.json is a JSON object")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_overrides_are_data() {
        assert_eq!(
            Rules::omnigibson_for_task("02_putting_away_Halloween_decorations").close_all_matching.as_deref(),
            Some("cabinet")
        );
        assert_eq!(Rules::omnigibson_for_task("11").close_all_matching.as_deref(), Some("cabinet"));
        assert!(Rules::omnigibson_for_task("05_setting_mousetraps").next_to_places_under);
        assert_eq!(Rules::omnigibson_for_task("13_loading_the_car").joins.len(), 1);
        assert_eq!(Rules::omnigibson_for_task("14_carrying_in_groceries").step_limit, 15000);
        assert_eq!(Rules::omnigibson_for_task("00_turning_on_radio"), Rules::omnigibson());
        assert_eq!(Rules::omnigibson_for_task(""), Rules::omnigibson());
    }

    #[test]
    fn the_two_sets_differ_where_documented() {
        let (og, strict) = (Rules::omnigibson(), Rules::strict());
        assert_eq!((og.forn, strict.forn), (ForN::AtLeast, ForN::Exactly));
        assert!(og.reach_into_closed && !strict.reach_into_closed);
        assert!(!og.require_navigation && strict.require_navigation);
        assert_eq!(og.eval_options().forn, ForN::AtLeast);
        assert_eq!(Rules::default(), og);
    }

    #[test]
    fn every_task_override_is_valid_data_that_changes_something() {
        for (number, fields) in task_overrides().iter().filter(|(k, _)| !k.starts_with('_')) {
            let rules: Rules = serde_json::from_value(fields.clone()).expect("valid Rules fields");
            assert_ne!(rules, Rules::omnigibson(), "task {number}: an override that changes nothing");
            assert_eq!(Rules::omnigibson_for_task(number), rules);
        }
        assert!(Rules::omnigibson_for_task("05_setting_mousetraps").next_to_places_under);
        assert_eq!(Rules::omnigibson_for_task("14").step_limit, 15000);
        assert_eq!(Rules::omnigibson_for_task("13_loading_the_car").joins.len(), 1);
        assert_eq!(Rules::omnigibson_for_task("00_turning_on_radio"), Rules::omnigibson());
    }
}
