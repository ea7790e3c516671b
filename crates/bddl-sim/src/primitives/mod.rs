//! The 22 primitives (docs/simulator.md#primitives): parsing an action ID
//! ([`Primitive::from_id`]), the robot's state ([`Robot`]), and [`apply`], which checks a
//! primitive's preconditions and applies its effects on a [`World`] under a [`Rules`] set —
//! [`Rules::omnigibson`] (the recorded behaviour, quirks included) or [`Rules::strict`]
//! (physically plausible).
//!
//! A failed action leaves the world unchanged, except where OmniGibson acted before failing
//! (PLACE_INSIDE onto a non-container releases the object first, under
//! [`NonContainerPlace::ReleaseThenFail`]).
//!
//! Name grounding and parameter extraction happen before [`apply`]: it takes the
//! grounded target, `None` when the action had no object. The goal-reached short-circuit
//! needs the goal, so the executor asks [`short_circuit`] first.
//!
//! ```
//! use bddl_sim::bddl::parse_problem;
//! use bddl_sim::primitives::{apply, Primitive, Robot, Rules};
//! use bddl_sim::world::{Fact, Pred, World};
//!
//! let problem = parse_problem("(define (problem p) (:domain omnigibson)
//!     (:objects can.n.01_1 - can.n.01 ashcan.n.01_1 - ashcan.n.01 floor.n.01_1 - floor.n.01)
//!     (:init (ontop can.n.01_1 floor.n.01_1) (ontop ashcan.n.01_1 floor.n.01_1)) (:goal (and)))")
//!     .expect("parses");
//! let mut world = World::from_problem(&problem).expect("builds");
//! let (can, bin) = (world.object("can.n.01_1"), world.object("ashcan.n.01_1"));
//! let (mut robot, rules) = (Robot::default(), Rules::omnigibson());
//! apply(&mut world, &mut robot, Primitive::Grasp, can, &rules).expect("grasped");
//! assert_eq!(robot.held, can);
//! apply(&mut world, &mut robot, Primitive::PlaceInside, bin, &rules).expect("placed");
//! assert!(world.holds(&Fact::Binary(Pred::INSIDE, can.unwrap(), bin.unwrap())));
//! let err = apply(&mut world, &mut robot, Primitive::Push, can, &rules).unwrap_err();
//! assert_eq!(err.to_string(), "PUSH(can.n.01_1) failed: primitive not implemented");
//! ```

mod affordance;
mod articulate;
mod kinematics;
mod manipulate;
mod particles;
mod rules;

pub use affordance::{Affordances, lemma_of, matches};
pub use rules::{ClosedPlace, FixedGrasp, Join, NonContainerPlace, Rules};

use crate::world::{ObjId, World};
use serde::{Deserialize, Serialize};

/// One of the 22 primitives of `pal_v1.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Primitive {
    /// `GRASP`.
    Grasp,
    /// `PLACE_ON_TOP`.
    PlaceOnTop,
    /// `PLACE_INSIDE`.
    PlaceInside,
    /// `PLACE_NEXT_TO`.
    PlaceNextTo,
    /// `OPEN`.
    Open,
    /// `CLOSE`.
    Close,
    /// `NAVIGATE_TO`.
    NavigateTo,
    /// `RELEASE`.
    Release,
    /// `TOGGLE_ON`.
    ToggleOn,
    /// `TOGGLE_OFF`.
    ToggleOff,
    /// `SOAK_UNDER`.
    SoakUnder,
    /// `SOAK_INSIDE`.
    SoakInside,
    /// `WIPE`.
    Wipe,
    /// `CUT`.
    Cut,
    /// `PLACE_NEAR_HEATING_ELEMENT`.
    PlaceNearHeatingElement,
    /// `PUSH` (ghost).
    Push,
    /// `POUR` (ghost).
    Pour,
    /// `FOLD` (ghost).
    Fold,
    /// `UNFOLD` (ghost).
    Unfold,
    /// `SCREW` (ghost).
    Screw,
    /// `HANG` (ghost).
    Hang,
    /// `FLIP` (in `pal_v1.json` but unknown to the bridge).
    Flip,
}

/// Every primitive with its ID, in `pal_v1.json` order.
pub const ALL: [(Primitive, &str); 22] = [
    (Primitive::Grasp, "GRASP"),
    (Primitive::PlaceOnTop, "PLACE_ON_TOP"),
    (Primitive::PlaceInside, "PLACE_INSIDE"),
    (Primitive::PlaceNextTo, "PLACE_NEXT_TO"),
    (Primitive::Open, "OPEN"),
    (Primitive::Close, "CLOSE"),
    (Primitive::NavigateTo, "NAVIGATE_TO"),
    (Primitive::Release, "RELEASE"),
    (Primitive::ToggleOn, "TOGGLE_ON"),
    (Primitive::ToggleOff, "TOGGLE_OFF"),
    (Primitive::SoakUnder, "SOAK_UNDER"),
    (Primitive::SoakInside, "SOAK_INSIDE"),
    (Primitive::Wipe, "WIPE"),
    (Primitive::Cut, "CUT"),
    (Primitive::PlaceNearHeatingElement, "PLACE_NEAR_HEATING_ELEMENT"),
    (Primitive::Push, "PUSH"),
    (Primitive::Pour, "POUR"),
    (Primitive::Fold, "FOLD"),
    (Primitive::Unfold, "UNFOLD"),
    (Primitive::Screw, "SCREW"),
    (Primitive::Hang, "HANG"),
    (Primitive::Flip, "FLIP"),
];

/// How a primitive reacts to OmniGibson's `done` flag (docs/simulator.md#dispatch, step 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum OnDone {
    /// It acts and fails normally (GRASP, PLACE_INSIDE, PLACE_NEXT_TO; ghosts and FLIP).
    Ignores,
    /// SUCCESS without effect when the goal holds; FAILURE after a step-limit timeout
    /// (NAVIGATE_TO, PLACE_ON_TOP).
    SucceedsOnGoal,
    /// SUCCESS without effect on either (OPEN, CLOSE, TOGGLE_*, RELEASE, WIPE, CUT, SOAK_*,
    /// PLACE_NEAR_HEATING_ELEMENT).
    Succeeds,
}

impl Primitive {
    /// The primitive with action ID `id` (exact, upper case), if it is one of the 22.
    pub fn from_id(id: &str) -> Option<Primitive> {
        ALL.iter().find(|(_, n)| *n == id).map(|(p, _)| *p)
    }

    /// Its action ID, e.g. `PLACE_ON_TOP`.
    pub fn id(self) -> &'static str {
        ALL.iter().find(|(p, _)| *p == self).map_or("?", |(_, n)| n)
    }

    /// One of the 15 primitives the bridge implements.
    pub fn is_core(self) -> bool {
        !self.is_ghost() && self != Primitive::Flip
    }

    /// `PUSH POUR FOLD UNFOLD SCREW HANG`: listed by the bridge but "not implemented".
    pub fn is_ghost(self) -> bool {
        matches!(
            self,
            Primitive::Push
                | Primitive::Pour
                | Primitive::Fold
                | Primitive::Unfold
                | Primitive::Screw
                | Primitive::Hang
        )
    }

    /// Whether it needs an object parameter (all but RELEASE).
    pub fn needs_object(self) -> bool {
        self != Primitive::Release
    }

    /// Whether it is a PLACE_* (the `dest` spelling and the held-target fallback apply).
    pub fn is_place(self) -> bool {
        matches!(
            self,
            Primitive::PlaceOnTop
                | Primitive::PlaceInside
                | Primitive::PlaceNextTo
                | Primitive::PlaceNearHeatingElement
        )
    }

    /// Its reaction to `done`.
    pub fn on_done(self) -> OnDone {
        use Primitive::*;
        match self {
            NavigateTo | PlaceOnTop => OnDone::SucceedsOnGoal,
            Open
            | Close
            | ToggleOn
            | ToggleOff
            | Release
            | Wipe
            | Cut
            | SoakUnder
            | SoakInside
            | PlaceNearHeatingElement => OnDone::Succeeds,
            _ => OnDone::Ignores,
        }
    }
}

impl std::fmt::Display for Primitive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

/// The robot: one hand slot and the last NAVIGATE_TO target (its position is "near" it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Robot {
    /// The object in the hand.
    pub held: Option<ObjId>,
    /// The last NAVIGATE_TO target.
    pub last_nav: Option<ObjId>,
}

/// Why an action failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Reason {
    /// An action ID outside the 15 core ones and the 6 ghosts (FLIP included).
    #[error("Unknown primitive")]
    UnknownPrimitive,
    /// A ghost primitive.
    #[error("primitive not implemented")]
    NotImplemented,
    /// No object parameter (or the name could not be grounded).
    #[error("requires 'obj' parameter")]
    MissingObject,
    /// The object is not in the world (an id from another world, or `future`).
    #[error("object does not exist")]
    NoSuchObject,
    /// GRASP while holding another object.
    #[error("hand already full (holding {0})")]
    HandFull(String),
    /// An action that needs a held object, with an empty hand.
    #[error("requires holding an object")]
    HandEmpty,
    /// OPEN / CLOSE / TOGGLE_* while holding something.
    #[error("cannot do this while holding {0}")]
    Holding(String),
    /// OPEN / CLOSE on something not openable.
    #[error("object is not openable")]
    NotOpenable,
    /// TOGGLE_* on something not toggleable.
    #[error("object is not toggleable")]
    NotToggleable,
    /// PLACE_INSIDE onto something that is not a container.
    #[error("object is not a container")]
    NotContainer,
    /// PLACE_INSIDE into a closed container ([`ClosedPlace::Refuse`]).
    #[error("container is closed")]
    ContainerClosed,
    /// The object is enclosed by a closed container (`reach_into_closed` off).
    #[error("object is inside closed {0}")]
    InsideClosed(String),
    /// The robot has not navigated near the object (`require_navigation`).
    #[error("object is out of reach (navigate to it first)")]
    OutOfReach,
    /// GRASP of a fixed object ([`FixedGrasp::Fails`]).
    #[error("object is fixed in the scene")]
    Fixed,
    /// GRASP of a fixed object crashed the simulator ([`FixedGrasp::AbortsEpisode`]).
    #[error("simulator crashed grasping a fixed object (episode aborted)")]
    SimulatorCrash,
    /// A PLACE_* onto the held object itself (or onto something it carries).
    #[error("cannot place an object on or in itself")]
    OntoItself,
    /// SOAK_UNDER on something that is not producing a fluid.
    #[error("object is not a running particle source")]
    NotSource,
    /// SOAK_INSIDE on something that holds no fluid.
    #[error("object contains no fluid")]
    NoFluid,
    /// The held object cannot soak.
    #[error("held object cannot soak")]
    CannotSoak,
    /// WIPE without a particle remover in hand.
    #[error("held object is not a cleaning tool")]
    NotCleaner,
    /// WIPE with a dry tool (`wipe_needs_soaked`).
    #[error("cleaning tool is not soaked")]
    ToolDry,
    /// WIPE on something not covered.
    #[error("object is not covered by anything the tool removes")]
    NotCovered,
    /// CUT without a slicer in hand.
    #[error("held object cannot cut")]
    NotSlicer,
    /// CUT on something neither sliceable nor diceable.
    #[error("object is not sliceable")]
    NotSliceable,
    /// PLACE_NEAR_HEATING_ELEMENT on something without heating elements.
    #[error("object has no heating element")]
    NotHeatSource,
    /// The step limit raised `done` before the goal held ([`short_circuit`]).
    #[error("episode step limit reached")]
    Timeout,
}

/// A failed action: the primitive (its ID as written), the object (instance name, or the name
/// as written when grounding failed) and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{primitive}({}) failed: {reason}", .object.as_deref().unwrap_or(""))]
pub struct ActionFailure {
    /// The action ID.
    pub primitive: String,
    /// The object, if any.
    pub object: Option<String>,
    /// The reason.
    pub reason: Reason,
}

impl ActionFailure {
    /// A failure of `primitive` on `object` (named in `world`).
    pub fn new(world: &World, primitive: Primitive, object: Option<ObjId>, reason: Reason) -> ActionFailure {
        ActionFailure { primitive: primitive.id().to_owned(), object: object.map(|o| world.name(o).to_owned()), reason }
    }

    /// Whether the failure ends the episode (a simulator crash, as GRASP of a tree caused).
    pub fn aborts_episode(&self) -> bool {
        self.reason == Reason::SimulatorCrash
    }
}

/// Parses an action ID: an ID outside the 22 fails with [`Reason::UnknownPrimitive`].
pub fn parse_id(id: &str, object: Option<&str>) -> Result<Primitive, ActionFailure> {
    Primitive::from_id(id).ok_or_else(|| ActionFailure {
        primitive: id.to_owned(),
        object: object.map(str::to_owned),
        reason: Reason::UnknownPrimitive,
    })
}

/// The goal-reached / timeout short-circuit (docs/simulator.md#dispatch), decided before the primitive runs:
/// `Some(Ok(()))` = SUCCESS without effect, `Some(Err(_))` = FAILURE, `None` = run it. `done` is
/// OmniGibson's flag (all goal conditions hold, or the step limit was reached); `goal_holds`
/// says which. Off when `rules.goal_short_circuit` is false.
pub fn short_circuit(
    world: &World,
    primitive: Primitive,
    target: Option<ObjId>,
    rules: &Rules,
    done: bool,
    goal_holds: bool,
) -> Option<Result<(), ActionFailure>> {
    if !rules.goal_short_circuit || !done || !primitive.is_core() {
        return None;
    }
    match (primitive.on_done(), goal_holds) {
        (OnDone::Ignores, _) => None,
        (OnDone::Succeeds, _) | (OnDone::SucceedsOnGoal, true) => Some(Ok(())),
        (OnDone::SucceedsOnGoal, false) => Some(Err(ActionFailure::new(world, primitive, target, Reason::Timeout))),
    }
}

/// Applies `primitive` to `target` (the grounded object; `None` when the action had none):
/// preconditions, then effects, under `rules`. See the module docs.
pub fn apply(
    world: &mut World,
    robot: &mut Robot,
    primitive: Primitive,
    target: Option<ObjId>,
    rules: &Rules,
) -> Result<(), ActionFailure> {
    let fail = |world: &World, reason| Err(ActionFailure::new(world, primitive, target, reason));
    if primitive == Primitive::Flip {
        return fail(world, Reason::UnknownPrimitive);
    }
    if primitive.is_ghost() {
        return fail(world, Reason::NotImplemented);
    }
    if primitive == Primitive::Release {
        manipulate::release(world, robot, rules);
        return Ok(());
    }
    let Some(mut obj) = target else { return fail(world, Reason::MissingObject) };
    if !world.exists(obj) {
        return fail(world, Reason::NoSuchObject);
    }
    if primitive.is_place()
        && rules.place_target_fallback
        && robot.held == Some(obj)
        && let Some(nav) = robot.last_nav
    {
        obj = nav;
    }
    let ctx = kinematics::Ctx { obj, rules };
    use Primitive::*;
    let outcome = match primitive {
        NavigateTo => {
            robot.last_nav = Some(obj);
            Ok(())
        }
        Grasp => manipulate::grasp(world, robot, &ctx),
        PlaceOnTop => manipulate::place_on_top(world, robot, &ctx),
        PlaceInside => manipulate::place_inside(world, robot, &ctx),
        PlaceNextTo => manipulate::place_next_to(world, robot, &ctx),
        Open | Close => articulate::open_close(world, robot, &ctx, primitive == Open),
        ToggleOn | ToggleOff => articulate::toggle(world, robot, &ctx, primitive == ToggleOn),
        SoakUnder | SoakInside => particles::soak(world, robot, &ctx, primitive == SoakUnder),
        Wipe => particles::wipe(world, robot, &ctx),
        Cut => particles::cut(world, robot, &ctx),
        PlaceNearHeatingElement => particles::near_heating(world, robot, &ctx),
        Release | Push | Pour | Fold | Unfold | Screw | Hang | Flip => Ok(()),
    };
    outcome.map_err(|reason| ActionFailure::new(world, primitive, Some(obj), reason))
}

/// [`apply`] from an action ID as written (unknown IDs fail).
pub fn apply_id(
    world: &mut World,
    robot: &mut Robot,
    id: &str,
    target: Option<ObjId>,
    rules: &Rules,
) -> Result<(), ActionFailure> {
    let primitive = parse_id(id, target.map(|t| world.name(t)))?;
    apply(world, robot, primitive, target, rules)
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::{Primitive, Reason, Robot, Rules, apply};
    use crate::bddl::parse_problem;
    use crate::world::{Fact, ObjId, Pred, World};

    /// A world from `:objects` and `:init` text.
    pub fn world(objects: &str, init: &str) -> World {
        let p = parse_problem(&format!(
            "(define (problem t) (:domain omnigibson) (:objects {objects}) (:init {init}) (:goal (and)))"
        ))
        .expect("test problem parses");
        World::from_problem(&p).expect("test world builds")
    }

    /// The id of a declared instance.
    pub fn id(w: &World, name: &str) -> ObjId {
        w.object(name).expect("declared")
    }

    /// Whether `(pred a b)` holds, by names.
    pub fn rel(w: &World, pred: &str, a: &str, b: &str) -> bool {
        let p = Pred::from_name(pred).expect("known predicate");
        w.holds(&Fact::Binary(p, id(w, a), id(w, b)))
    }

    /// Whether `(pred a)` holds, by name.
    pub fn flag(w: &World, pred: &str, a: &str) -> bool {
        let p = Pred::from_name(pred).expect("known predicate");
        w.holds(&Fact::Unary(p, id(w, a)))
    }

    /// Applies `p` to the instance named `target` (absent: no object), keeping only the reason.
    pub fn run(w: &mut World, r: &mut Robot, p: Primitive, target: &str, rules: &Rules) -> Result<(), Reason> {
        let t = w.object(target);
        apply(w, r, p, t, rules).map_err(|e| e.reason)
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;

    #[test]
    fn ids_round_trip_and_unknown_ids_fail() {
        for (p, n) in ALL {
            assert_eq!(Primitive::from_id(n), Some(p));
            assert_eq!(p.to_string(), n);
        }
        assert_eq!(ALL.iter().filter(|(p, _)| p.is_core()).count(), 15);
        assert_eq!(ALL.iter().filter(|(p, _)| p.is_ghost()).count(), 6);
        for bad in ["GO_TO", "SET_ON", "STACK_ON_TOP", "RETURN_TO", "", "grasp"] {
            let e = parse_id(bad, Some("x")).unwrap_err();
            assert_eq!((e.reason, e.object.as_deref()), (Reason::UnknownPrimitive, Some("x")));
        }
        let mut w = world("a.n.01_1 - a.n.01", "");
        let a = w.object("a.n.01_1");
        let err = apply_id(&mut w, &mut Robot::default(), "GO_TO", a, &Rules::omnigibson()).unwrap_err();
        assert_eq!(err.to_string(), "GO_TO(a.n.01_1) failed: Unknown primitive");
    }

    #[test]
    fn ghosts_and_flip_fail_in_both_rule_sets_without_change() {
        for rules in [Rules::omnigibson(), Rules::strict()] {
            let mut w = world("a.n.01_1 - a.n.01 f.n.01_1 - floor.n.01", "(ontop a.n.01_1 f.n.01_1)");
            let before = w.clone();
            let a = w.object("a.n.01_1");
            for (p, _) in ALL.iter().filter(|(p, _)| !p.is_core()) {
                let e = apply(&mut w, &mut Robot::default(), *p, a, &rules).unwrap_err();
                let want = if *p == Primitive::Flip { Reason::UnknownPrimitive } else { Reason::NotImplemented };
                assert_eq!(e.reason, want);
            }
            assert_eq!(w, before);
        }
    }

    #[test]
    fn missing_or_foreign_objects_fail() {
        let mut w = world("a.n.01_1 - a.n.01", "(future a.n.01_1)");
        let rules = Rules::omnigibson();
        let mut r = Robot::default();
        for (p, _) in ALL.iter().filter(|(p, _)| p.is_core() && p.needs_object()) {
            assert_eq!(apply(&mut w, &mut r, *p, None, &rules).unwrap_err().reason, Reason::MissingObject);
            let future = w.object("a.n.01_1");
            assert_eq!(apply(&mut w, &mut r, *p, future, &rules).unwrap_err().reason, Reason::NoSuchObject);
        }
        assert_eq!(apply(&mut w, &mut r, Primitive::Release, None, &rules), Ok(()));
    }

    #[test]
    fn navigate_records_the_target_and_never_fails() {
        let mut w = world("a.n.01_1 - a.n.01 c.n.01_1 - cabinet.n.01", "(inside a.n.01_1 c.n.01_1)");
        let mut r = Robot::default();
        for rules in [Rules::omnigibson(), Rules::strict()] {
            let a = w.object("a.n.01_1");
            apply(&mut w, &mut r, Primitive::NavigateTo, a, &rules).expect("navigates into closed containers too");
            assert_eq!(r.last_nav, a);
        }
    }

    #[test]
    fn place_fallback_redirects_to_the_last_navigation_target() {
        let mut w = world("a.n.01_1 - a.n.01 t.n.01_1 - table.n.01", "");
        let (a, t) = (id(&w, "a.n.01_1"), id(&w, "t.n.01_1"));
        let rules = Rules::omnigibson();
        let mut r = Robot::default();
        apply(&mut w, &mut r, Primitive::NavigateTo, Some(t), &rules).expect("nav");
        apply(&mut w, &mut r, Primitive::Grasp, Some(a), &rules).expect("grasp");
        apply(&mut w, &mut r, Primitive::PlaceOnTop, Some(a), &rules).expect("redirected");
        assert!(rel(&w, "ontop", "a.n.01_1", "t.n.01_1"));
        // Strict: no redirection, placing an object on itself fails and it stays held.
        let mut r = Robot { held: None, last_nav: Some(a) };
        let strict = Rules::strict();
        apply(&mut w, &mut r, Primitive::Grasp, Some(a), &strict).expect("grasp near");
        let e = apply(&mut w, &mut r, Primitive::PlaceOnTop, Some(a), &strict).unwrap_err();
        assert_eq!((e.reason, r.held), (Reason::OntoItself, Some(a)));
    }

    #[test]
    fn every_primitive_on_every_object_never_panics_and_failures_change_nothing() {
        let w = world(
            "can.n.01_1 - can.n.01 cabinet.n.01_1 - cabinet.n.01 floor.n.01_1 - floor.n.01 rag.n.01_1 - rag.n.01
             sink.n.01_1 - sink.n.01 water.n.06_1 - water.n.06 knife.n.01_1 - knife.n.01 tree.n.01_1 - tree.n.01
             apple.n.01_1 - apple.n.01 half__apple.n.01_1 - half__apple.n.01 stove.n.01_1 - stove.n.01",
            "(inside can.n.01_1 cabinet.n.01_1) (ontop cabinet.n.01_1 floor.n.01_1) (toggled_on sink.n.01_1)
             (insource sink.n.01_1 water.n.06_1) (covered cabinet.n.01_1 water.n.06_1) (future half__apple.n.01_1)
             (ontop apple.n.01_1 cabinet.n.01_1) (inside cabinet.n.01_1 cabinet.n.01_1)",
        );
        let objects: Vec<Option<ObjId>> = std::iter::once(None).chain(w.instances().map(Some)).collect();
        for rules in [Rules::omnigibson(), Rules::strict(), Rules::omnigibson_for_task("13")] {
            for held in &objects {
                for nav in &objects {
                    for (p, _) in ALL {
                        for target in &objects {
                            let (mut w2, mut r) = (w.clone(), Robot { held: *held, last_nav: *nav });
                            let outcome = apply(&mut w2, &mut r, p, *target, &rules);
                            let released = matches!(&outcome, Err(e) if e.reason == Reason::NotContainer)
                                && rules.non_container_place == NonContainerPlace::ReleaseThenFail;
                            if outcome.is_err() && !released {
                                assert_eq!(w2, w, "{p} on {target:?} changed the world on failure");
                                assert_eq!(r, Robot { held: *held, last_nav: *nav });
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn short_circuit_follows_b1_7() {
        let w = world("a.n.01_1 - a.n.01", "");
        let a = w.object("a.n.01_1");
        let og = Rules::omnigibson();
        assert_eq!(short_circuit(&w, Primitive::PlaceOnTop, a, &og, true, true), Some(Ok(())));
        assert_eq!(
            short_circuit(&w, Primitive::NavigateTo, a, &og, true, false).map(|r| r.map_err(|e| e.reason)),
            Some(Err(Reason::Timeout))
        );
        assert_eq!(short_circuit(&w, Primitive::Open, a, &og, true, false), Some(Ok(())));
        assert_eq!(short_circuit(&w, Primitive::Grasp, a, &og, true, true), None);
        assert_eq!(short_circuit(&w, Primitive::PlaceInside, a, &og, true, true), None);
        assert_eq!(short_circuit(&w, Primitive::Push, a, &og, true, true), None);
        assert_eq!(short_circuit(&w, Primitive::Open, a, &og, false, false), None);
        assert_eq!(short_circuit(&w, Primitive::Open, a, &Rules::strict(), true, true), None);
    }
}
