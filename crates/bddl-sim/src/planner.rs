//! A symbolic planner over the primitive action model: a weighted best-first search on cloned
//! [`World`]s with [`apply`] as the transition function, until the goal holds
//! ([`evaluate_goal`]`.success` under the rules' [`Rules::eval_options`]).
//!
//! - **Actions**: GRASP, PLACE_ON_TOP, PLACE_INSIDE, PLACE_NEXT_TO, OPEN, CLOSE, TOGGLE_ON and
//!   TOGGLE_OFF on the *relevant* objects: the instances the goal names or quantifies over, and
//!   their supports and containers in `:init` (transitively). PLACE_* only target objects the
//!   goal mentions, GRASP by default only the first arguments of its binary atoms
//!   ([`PlanOptions::movable_only`]); with a held object only PLACE_* are tried, with an empty hand only the others.
//!   SOAK_*, WIPE, CUT, PLACE_NEAR_HEATING_ELEMENT and the ghosts are not searched.
//! - **Navigation**: every action is preceded by `NAVIGATE_TO` its object unless that was the
//!   last navigation target, so plans also satisfy [`Rules::require_navigation`]. An action that
//!   fails is not expanded (the tree would stop there).
//! - **Ordering**: `f = g + weight·h`, `g` = actions so far (navigation not counted), `h` = the goal
//!   atoms still false, quantifier instances counted one by one; ties go to the smaller `h`.
//! - **Duplicates**: states are keyed by [`World::facts`], the held object and (only when
//!   navigation matters) the last navigation target.
//!
//! ```
//! use bddl_sim::bddl::parse_problem;
//! use bddl_sim::planner::{PlanOptions, plan};
//! use bddl_sim::primitives::Rules;
//!
//! let problem = parse_problem("(define (problem p) (:domain omnigibson)
//!     (:objects can.n.01_1 - can.n.01 ashcan.n.01_1 - ashcan.n.01 floor.n.01_1 - floor.n.01)
//!     (:init (ontop can.n.01_1 floor.n.01_1) (ontop ashcan.n.01_1 floor.n.01_1))
//!     (:goal (and (inside ?can.n.01_1 ?ashcan.n.01_1))))").expect("parses");
//! let found = plan(&problem, &Rules::strict(), &PlanOptions::default()).expect("solvable");
//! let ids: Vec<&str> = found.steps.iter().map(|(p, _)| p.id()).collect();
//! assert_eq!(ids, ["NAVIGATE_TO", "GRASP", "NAVIGATE_TO", "PLACE_INSIDE"]);
//! assert!(found.to_xml().contains(r#"<Action ID="PLACE_INSIDE" obj="ashcan.n.01_1"/>"#));
//! ```

mod heuristic;
mod xml;

use crate::bddl::{Binder, Formula, Problem};
use crate::goal::{GoalError, evaluate_goal};
use crate::primitives::{Primitive, Robot, Rules, apply};
use crate::world::{Fact, ObjId, World, WorldError};
use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap, HashSet};

/// Search limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// At most this many states are stored (generated and kept); then [`PlanError::BudgetExhausted`].
    pub max_nodes: usize,
    /// At most this many actions (navigation not counted) on a path.
    pub max_depth: usize,
    /// The heuristic's weight (1 = A*-like, larger = greedier).
    pub weight: u32,
    /// GRASP only the objects that are the first argument of one of the goal's binary atoms (the
    /// things the goal puts somewhere), so that no plan carries a bed or a fridge around; off:
    /// any relevant object.
    pub movable_only: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions { max_nodes: 100_000, max_depth: 60, weight: 2, movable_only: true }
    }
}

/// A plan: primitives with the BDDL instance names they act on (empty for none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// The steps in order, navigation included.
    pub steps: Vec<(Primitive, String)>,
    /// States expanded by the search that found it.
    pub expanded: usize,
}

impl Plan {
    /// The plan as a linear BehaviorTree.CPP tree (one `Sequence` of `Action` nodes), the
    /// dataset's v3 layout; object names are BDDL instance names.
    pub fn to_xml(&self) -> String {
        xml::linear_tree(&self.steps)
    }
}

/// Why no plan came back.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// The problem's world could not be built.
    #[error("world: {0}")]
    World(WorldError),
    /// The goal could not be evaluated.
    #[error("goal: {0}")]
    Goal(GoalError),
    /// Every reachable state (within the depth limit) was searched without reaching the goal.
    #[error("no plan found after expanding {expanded} states")]
    NotFound {
        /// States expanded.
        expanded: usize,
    },
    /// The node budget ran out first.
    #[error("node budget of {max_nodes} states exhausted after expanding {expanded}")]
    BudgetExhausted {
        /// The budget.
        max_nodes: usize,
        /// States expanded.
        expanded: usize,
    },
}

/// The primitives searched with an empty hand.
const HAND_EMPTY: [Primitive; 5] =
    [Primitive::Grasp, Primitive::Open, Primitive::Close, Primitive::ToggleOn, Primitive::ToggleOff];
/// The primitives searched while holding something.
const HOLDING: [Primitive; 3] = [Primitive::PlaceOnTop, Primitive::PlaceInside, Primitive::PlaceNextTo];

/// One stored search state.
struct Node {
    world: World,
    robot: Robot,
    parent: Option<usize>,
    /// The action that led here (its object).
    action: Option<(Primitive, ObjId)>,
    depth: usize,
}

/// Searches for a sequence of primitives that reaches `problem`'s goal under `rules` (see the
/// [module docs](self)).
pub fn plan(problem: &Problem, rules: &Rules, options: &PlanOptions) -> Result<Plan, PlanError> {
    let world = World::from_problem(problem)?;
    let eval = rules.eval_options();
    let objects = relevant_objects(problem, &world);
    let nav_matters = rules.require_navigation;
    let key = |w: &World, r: &Robot| (w.facts(), r.held, if nav_matters { r.last_nav } else { None });

    let mut seen: HashSet<(Vec<Fact>, Option<ObjId>, Option<ObjId>)> = HashSet::new();
    let robot = Robot::default();
    seen.insert(key(&world, &robot));
    let h0 = heuristic::estimate(problem, &world, &eval)?;
    let mut nodes = vec![Node { world, robot, parent: None, action: None, depth: 0 }];
    let mut open = BinaryHeap::new();
    open.push(Reverse((h0.saturating_mul(options.weight), h0, 0usize)));
    let mut expanded = 0usize;
    while let Some(Reverse((_, _, index))) = open.pop() {
        if evaluate_goal(problem, &nodes[index].world, &eval)?.success {
            return Ok(Plan { steps: steps(&nodes, index), expanded });
        }
        expanded += 1;
        let depth = nodes[index].depth;
        if depth >= options.max_depth {
            continue;
        }
        let held = nodes[index].robot.held;
        let primitives: &[Primitive] = if held.is_some() { &HOLDING } else { &HAND_EMPTY };
        for &primitive in primitives {
            let targets = match primitive {
                Primitive::Grasp if options.movable_only => &objects.movable,
                Primitive::Grasp | Primitive::Open | Primitive::Close | Primitive::ToggleOn | Primitive::ToggleOff => {
                    &objects.relevant
                }
                _ => &objects.goal,
            };
            for &target in targets {
                if held == Some(target) {
                    continue;
                }
                let (mut world, mut robot) = (nodes[index].world.clone(), nodes[index].robot);
                if robot.last_nav != Some(target) {
                    robot.last_nav = Some(target);
                }
                if apply(&mut world, &mut robot, primitive, Some(target), rules).is_err() {
                    continue;
                }
                if !seen.insert(key(&world, &robot)) {
                    continue;
                }
                if nodes.len() >= options.max_nodes {
                    return Err(PlanError::BudgetExhausted { max_nodes: options.max_nodes, expanded });
                }
                let h = heuristic::estimate(problem, &world, &eval)?;
                let g = u32::try_from(depth + 1).unwrap_or(u32::MAX);
                open.push(Reverse((g.saturating_add(h.saturating_mul(options.weight)), h, nodes.len())));
                nodes.push(Node {
                    world,
                    robot,
                    parent: Some(index),
                    action: Some((primitive, target)),
                    depth: depth + 1,
                });
            }
        }
    }
    Err(PlanError::NotFound { expanded })
}

/// The steps from the root to `index`, each action preceded by `NAVIGATE_TO` its object unless
/// that was already the last navigation target.
fn steps(nodes: &[Node], index: usize) -> Vec<(Primitive, String)> {
    let mut chain = Vec::new();
    let mut at = Some(index);
    while let Some(i) = at {
        chain.extend(nodes[i].action);
        at = nodes[i].parent;
    }
    chain.reverse();
    let world = &nodes[0].world;
    let mut out = Vec::new();
    let mut last_nav = None;
    for (primitive, target) in chain {
        if last_nav != Some(target) {
            out.push((Primitive::NavigateTo, world.name(target).to_owned()));
            last_nav = Some(target);
        }
        out.push((primitive, world.name(target).to_owned()));
    }
    out
}

/// What the search acts on (see [`relevant_objects`]).
struct Objects {
    /// Every object the goal mentions: the PLACE_* targets.
    goal: BTreeSet<ObjId>,
    /// The goal objects plus their `:init` supports and containers, transitively: the OPEN,
    /// CLOSE, TOGGLE_* (and, without [`PlanOptions::movable_only`], GRASP) targets.
    relevant: BTreeSet<ObjId>,
    /// The first arguments of the goal's binary atoms: the GRASP targets under
    /// [`PlanOptions::movable_only`].
    movable: BTreeSet<ObjId>,
}

/// The objects the goal mentions (named, or in a quantified category), those plus their
/// `:init` supports and containers (transitively), and the goal's binary-atom subjects.
fn relevant_objects(problem: &Problem, world: &World) -> Objects {
    let (mut goal, mut movable) = (BTreeSet::new(), BTreeSet::new());
    let live = |objs: &[ObjId]| objs.iter().copied().filter(|&o| world.exists(o)).collect::<Vec<_>>();
    let mut stack: Vec<(&Formula, Vec<&Binder>)> = problem.goal_conditions().iter().map(|f| (f, Vec::new())).collect();
    while let Some((f, scope)) = stack.pop() {
        match f {
            Formula::Atom(atom) => {
                for (i, arg) in atom.args.iter().enumerate() {
                    let objs = match scope.iter().rev().find(|b| b.variable == *arg) {
                        Some(b) => live(world.instances_of(&b.category)),
                        None => world.object(arg).filter(|&o| world.exists(o)).into_iter().collect(),
                    };
                    if i == 0 && atom.args.len() == 2 {
                        movable.extend(objs.iter().copied());
                    }
                    goal.extend(objs);
                }
            }
            Formula::Not(e) => stack.push((e, scope)),
            Formula::And(v) | Formula::Or(v) => stack.extend(v.iter().map(|e| (e, scope.clone()))),
            Formula::Imply(a, b) => stack.extend([(a.as_ref(), scope.clone()), (b.as_ref(), scope)]),
            Formula::ForAll { binder, body }
            | Formula::Exists { binder, body }
            | Formula::ForN { binder, body, .. } => {
                goal.extend(live(world.instances_of(&binder.category)));
                let mut inner = scope.clone();
                inner.push(binder);
                stack.push((body, inner));
            }
            Formula::ForPairs { first, second, body } | Formula::ForNPairs { first, second, body, .. } => {
                goal.extend(live(world.instances_of(&first.category)));
                goal.extend(live(world.instances_of(&second.category)));
                let mut inner = scope.clone();
                inner.extend([first, second]);
                stack.push((body, inner));
            }
        }
    }
    let mut relevant = goal.clone();
    let mut frontier: Vec<ObjId> = goal.iter().copied().collect();
    while let Some(o) = frontier.pop() {
        for next in [world.support(o), world.container(o)].into_iter().flatten() {
            if relevant.insert(next) {
                frontier.push(next);
            }
        }
    }
    Objects { goal, relevant, movable }
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<WorldError> for PlanError {
    fn from(e: WorldError) -> Self {
        PlanError::World(e)
    }
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<GoalError> for PlanError {
    fn from(e: GoalError) -> Self {
        PlanError::Goal(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bddl::parse_problem;

    fn problem(objects: &str, init: &str, goal: &str) -> Problem {
        parse_problem(&format!(
            "(define (problem t) (:domain omnigibson) (:objects {objects}) (:init {init}) (:goal (and {goal})))"
        ))
        .expect("test problem parses")
    }

    #[test]
    fn a_satisfied_goal_needs_no_steps() {
        let p = problem(
            "a.n.01_1 - a.n.01 f.n.01_1 - floor.n.01",
            "(ontop a.n.01_1 f.n.01_1)",
            "(ontop ?a.n.01_1 ?f.n.01_1)",
        );
        let found = plan(&p, &Rules::strict(), &PlanOptions::default()).expect("trivial");
        assert!(found.steps.is_empty());
        assert!(found.to_xml().contains("<Sequence>"));
    }

    #[test]
    fn closed_containers_are_opened_and_closed_under_strict_rules() {
        let p = problem(
            "can.n.01_1 - can.n.01 cabinet.n.01_1 - cabinet.n.01 floor.n.01_1 - floor.n.01",
            "(ontop can.n.01_1 floor.n.01_1) (ontop cabinet.n.01_1 floor.n.01_1)",
            "(inside ?can.n.01_1 ?cabinet.n.01_1) (not (open ?cabinet.n.01_1))",
        );
        let found = plan(&p, &Rules::strict(), &PlanOptions::default()).expect("solvable");
        let ids: Vec<&str> =
            found.steps.iter().filter(|(p, _)| *p != Primitive::NavigateTo).map(|(p, _)| p.id()).collect();
        assert_eq!(ids, ["OPEN", "GRASP", "PLACE_INSIDE", "CLOSE"]);
    }

    #[test]
    fn unreachable_goals_and_small_budgets_fail_without_hanging() {
        let p = problem(
            "tree.n.01_1 - tree.n.01 f.n.01_1 - floor.n.01",
            "(ontop tree.n.01_1 f.n.01_1)",
            "(inside ?tree.n.01_1 ?f.n.01_1)",
        );
        assert!(matches!(plan(&p, &Rules::strict(), &PlanOptions::default()), Err(PlanError::NotFound { .. })));
        let p = problem(
            "can.n.01_1 can.n.01_2 - can.n.01 ashcan.n.01_1 - ashcan.n.01 floor.n.01_1 - floor.n.01",
            "(ontop can.n.01_1 floor.n.01_1) (ontop can.n.01_2 floor.n.01_1) (ontop ashcan.n.01_1 floor.n.01_1)",
            "(forall (?can.n.01 - can.n.01) (inside ?can.n.01 ?ashcan.n.01_1))",
        );
        let tiny = PlanOptions { max_nodes: 2, ..PlanOptions::default() };
        assert!(matches!(plan(&p, &Rules::strict(), &tiny), Err(PlanError::BudgetExhausted { max_nodes: 2, .. })));
        let shallow = PlanOptions { max_depth: 3, ..PlanOptions::default() };
        assert!(matches!(plan(&p, &Rules::strict(), &shallow), Err(PlanError::NotFound { .. })));
        assert_eq!(plan(&p, &Rules::strict(), &PlanOptions::default()).expect("solvable").steps.len(), 8);
    }

    #[test]
    fn names_are_escaped_in_the_tree() {
        let found = Plan {
            steps: vec![(Primitive::Grasp, "a\"<b>&".into()), (Primitive::Release, String::new())],
            expanded: 0,
        };
        let xml = found.to_xml();
        assert!(xml.contains(r#"<Action ID="GRASP" obj="a&quot;&lt;b&gt;&amp;"/>"#));
        assert!(xml.contains(r#"<Action ID="RELEASE"/>"#));
    }
}
