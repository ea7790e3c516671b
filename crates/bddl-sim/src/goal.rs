//! Evaluating a BDDL goal [`Formula`] on a [`World`] the way bddl 3.6.0's
//! goal evaluation does, and the per-condition report the recorded runs carry.
//!
//! - `and` / `or` / `not` / `imply` as usual (`(and)` is true, `(or)` false).
//! - Quantifiers range over the scope instances *declared with* the binder's category
//!   ([`World::instances_of`]); an empty domain makes `forall` true and `exists` false.
//! - `forn (N)` counts the instances for which the body holds: exactly N by default, at least N
//!   with [`ForN::AtLeast`] (what the recorded runs need, docs/simulator.md#calibration).
//! - `forpairs` is bddl's cover test on the matrix `M[a][b]` (a ≠ b): the rows with a true entry
//!   and the columns with a true entry must both number at least L = min(rows, length of the first
//!   row); `fornpairs (N)` uses N for L.
//! - An atom argument is a bound variable (innermost binding first) or else an instance name; an
//!   argument that is neither, or an object that does not exist (`future`), makes the atom false.
//!
//! Where bddl itself crashes, a total answer is chosen: `forpairs` with an empty first domain is
//! true (L = 0) and `fornpairs (N)` with one is true only for N = 0; when both binders range over
//! the same category, columns are matched by object (bddl's numpy matrix matches them by position;
//! no shipped problem does this); `inroom` in a goal compares rooms (bddl cannot compile it).
//! Random states cross-checked against bddl's evaluator agree on every condition
//! (`tests/goal_oracle.rs`).
//!
//! Evaluation recurses over the formula, whose depth is checked first (at most [`MAX_EVAL_DEPTH`]),
//! and counts every node it visits against [`EvalOptions::budget`], so nested quantifiers over large
//! domains end in [`GoalError::BudgetExceeded`] instead of running for ever.
//!
//! ```
//! use bddl_sim::bddl::parse_problem;
//! use bddl_sim::goal::{EvalOptions, evaluate_goal};
//! use bddl_sim::world::World;
//!
//! let problem = parse_problem("(define (problem p) (:domain omnigibson)
//!     (:objects can.n.01_1 can.n.01_2 - can.n.01  bin.n.01_1 - bin.n.01)
//!     (:init (inside can.n.01_1 bin.n.01_1))
//!     (:goal (and (forall (?can.n.01 - can.n.01) (inside ?can.n.01 ?bin.n.01_1))
//!                 (not (open ?bin.n.01_1)))))")?;
//! let world = World::from_problem(&problem).expect("world");
//! let report = evaluate_goal(&problem, &world, &EvalOptions::default()).expect("evaluates");
//! assert_eq!((report.satisfied, report.unsatisfied, report.success), (vec![1], vec![0], false));
//! # Ok::<(), bddl_sim::bddl::BddlError>(())
//! ```

use crate::bddl::{Atom, Binder, Formula, MAX_DEPTH, Problem};
use crate::world::{ObjId, World, WorldError};
use serde::{Deserialize, Serialize};

/// The deepest formula nesting evaluated (the parser accepts no deeper goal).
pub const MAX_EVAL_DEPTH: usize = MAX_DEPTH;

/// The default [`EvalOptions::budget`]: formula nodes visited per evaluation.
pub const DEFAULT_BUDGET: u64 = 10_000_000;

/// How `forn (N)` counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ForN {
    /// The body holds for exactly N instances (bddl's code).
    #[default]
    Exactly,
    /// For N or more (what the recorded mousetrap runs imply).
    AtLeast,
}

/// Evaluation settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EvalOptions {
    /// `forn` semantics.
    pub forn: ForN,
    /// At most this many formula nodes are visited in one call (atoms, connectives, and each
    /// quantifier instance's body count one each).
    pub budget: u64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions { forn: ForN::Exactly, budget: DEFAULT_BUDGET }
    }
}

/// Why a goal could not be evaluated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GoalError {
    /// An atom with an unknown predicate or the wrong number of arguments (bddl rejects these
    /// when it compiles the goal, so they are checked everywhere, reachable or not).
    #[error("goal atom `({predicate} …)`: {source}")]
    Atom {
        /// The atom's predicate.
        predicate: String,
        /// What is wrong with it.
        source: WorldError,
    },
    /// The formula nests deeper than [`MAX_EVAL_DEPTH`].
    #[error("goal formula nests deeper than {0} levels")]
    TooDeep(usize),
    /// Evaluation needed more than the budget of formula nodes.
    #[error("goal evaluation exceeded its budget of {0} formula nodes (nested quantifiers over large domains?)")]
    BudgetExceeded(u64),
}

/// The verdict on each goal condition ([`Problem::goal_conditions`]), as bddl's `evaluate_state`
/// reports it: indices in increasing order, every condition in exactly one list.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalReport {
    /// Indices of the conditions that hold.
    pub satisfied: Vec<usize>,
    /// Indices of the conditions that do not.
    pub unsatisfied: Vec<usize>,
    /// Whether every condition holds (`unsatisfied` is empty; true for an empty goal).
    pub success: bool,
    /// Formula nodes visited (the budget's unit).
    pub steps: u64,
}

/// Evaluates `problem`'s goal conditions on `world` (see [`evaluate_conditions`]).
pub fn evaluate_goal(problem: &Problem, world: &World, options: &EvalOptions) -> Result<GoalReport, GoalError> {
    evaluate_conditions(problem.goal_conditions(), world, options)
}

/// Evaluates each condition on `world`; the budget covers all of them together.
pub fn evaluate_conditions(
    conditions: &[Formula],
    world: &World,
    options: &EvalOptions,
) -> Result<GoalReport, GoalError> {
    for c in conditions {
        check(c)?;
    }
    let mut eval = Evaluator { world, options, steps: 0, env: Vec::new() };
    let mut report = GoalReport::default();
    for (i, c) in conditions.iter().enumerate() {
        if eval.eval(c)? {
            report.satisfied.push(i);
        } else {
            report.unsatisfied.push(i);
        }
    }
    report.success = report.unsatisfied.is_empty();
    report.steps = eval.steps;
    Ok(report)
}

/// Evaluates one formula on `world`.
pub fn evaluate(formula: &Formula, world: &World, options: &EvalOptions) -> Result<bool, GoalError> {
    check(formula)?;
    Evaluator { world, options, steps: 0, env: Vec::new() }.eval(formula)
}

/// Checks, without recursion, that `f` nests at most [`MAX_EVAL_DEPTH`] levels and that every atom
/// names a known predicate with its arity.
fn check(f: &Formula) -> Result<(), GoalError> {
    let mut stack: Vec<(&Formula, usize)> = vec![(f, 1)];
    while let Some((f, depth)) = stack.pop() {
        if depth > MAX_EVAL_DEPTH {
            return Err(GoalError::TooDeep(MAX_EVAL_DEPTH));
        }
        match f {
            Formula::Atom(atom) => check_atom(atom)?,
            Formula::And(v) | Formula::Or(v) => stack.extend(v.iter().map(|c| (c, depth + 1))),
            Formula::Imply(a, b) => stack.extend([(a.as_ref(), depth + 1), (b.as_ref(), depth + 1)]),
            Formula::Not(e)
            | Formula::ForAll { body: e, .. }
            | Formula::Exists { body: e, .. }
            | Formula::ForN { body: e, .. }
            | Formula::ForPairs { body: e, .. }
            | Formula::ForNPairs { body: e, .. } => stack.push((e, depth + 1)),
        }
    }
    Ok(())
}

fn check_atom(atom: &Atom) -> Result<(), GoalError> {
    let fail = |source| GoalError::Atom { predicate: atom.predicate.clone(), source };
    let pred = crate::world::Pred::from_name(&atom.predicate)
        .ok_or_else(|| fail(WorldError::UnknownPredicate(atom.predicate.clone())))?;
    let expected = pred.arity().count();
    if atom.args.len() != expected {
        return Err(fail(WorldError::Arity { predicate: pred, expected, found: atom.args.len() }));
    }
    Ok(())
}

/// The state of one evaluation: the world, the bindings in scope, the nodes visited so far.
struct Evaluator<'a> {
    world: &'a World,
    options: &'a EvalOptions,
    steps: u64,
    /// Bound variables, innermost last.
    env: Vec<(&'a str, ObjId)>,
}

impl<'a> Evaluator<'a> {
    fn tick(&mut self) -> Result<(), GoalError> {
        self.steps += 1;
        if self.steps > self.options.budget {
            return Err(GoalError::BudgetExceeded(self.options.budget));
        }
        Ok(())
    }

    fn lookup(&self, name: &str) -> Option<ObjId> {
        match self.env.iter().rev().find(|(v, _)| *v == name) {
            Some(&(_, obj)) => Some(obj),
            None => self.world.object(name),
        }
    }

    fn domain(&self, binder: &Binder) -> &'a [ObjId] {
        self.world.instances_of(&binder.category)
    }

    /// Evaluates `body` with `binder` bound to `obj`.
    fn with(&mut self, binder: &'a Binder, obj: ObjId, body: &'a Formula) -> Result<bool, GoalError> {
        self.env.push((&binder.variable, obj));
        let result = self.eval(body);
        self.env.pop();
        result
    }

    /// Recursion depth is bounded by the formula depth, which [`check`] has limited.
    fn eval(&mut self, f: &'a Formula) -> Result<bool, GoalError> {
        self.tick()?;
        match f {
            Formula::Atom(atom) => {
                let fact = self
                    .world
                    .ground_with(&atom.predicate, &atom.args, |name| self.lookup(name))
                    .map_err(|source| GoalError::Atom { predicate: atom.predicate.clone(), source })?;
                Ok(fact.is_some_and(|fact| self.world.holds(&fact)))
            }
            Formula::Not(e) => Ok(!self.eval(e)?),
            Formula::And(children) => {
                for c in children {
                    if !self.eval(c)? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            Formula::Or(children) => {
                for c in children {
                    if self.eval(c)? {
                        return Ok(true);
                    }
                }
                Ok(false)
            }
            Formula::Imply(a, b) => Ok(!self.eval(a)? || self.eval(b)?),
            Formula::ForAll { binder, body } => {
                for &obj in self.domain(binder) {
                    if !self.with(binder, obj, body)? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            Formula::Exists { binder, body } => {
                for &obj in self.domain(binder) {
                    if self.with(binder, obj, body)? {
                        return Ok(true);
                    }
                }
                Ok(false)
            }
            Formula::ForN { count, binder, body } => {
                let n = u64::from(*count);
                let mut holds = 0u64;
                for &obj in self.domain(binder) {
                    if self.with(binder, obj, body)? {
                        holds += 1;
                        match self.options.forn {
                            ForN::AtLeast if holds >= n => return Ok(true),
                            ForN::Exactly if holds > n => return Ok(false),
                            _ => {}
                        }
                    }
                }
                Ok(match self.options.forn {
                    ForN::Exactly => holds == n,
                    ForN::AtLeast => holds >= n,
                })
            }
            Formula::ForPairs { first, second, body } => self.pairs(first, second, body, None),
            Formula::ForNPairs { count, first, second, body } => self.pairs(first, second, body, Some(*count)),
        }
    }

    /// bddl's cover test: rows (first instances) with a true entry and columns (second instances)
    /// with a true entry both number at least the threshold (`count`, or for `forpairs`
    /// min(rows, length of the first row)).
    fn pairs(
        &mut self,
        first: &'a Binder,
        second: &'a Binder,
        body: &'a Formula,
        count: Option<u32>,
    ) -> Result<bool, GoalError> {
        let (rows, columns) = (self.domain(first), self.domain(second));
        let threshold = match (count, rows.first()) {
            (Some(n), _) => n as usize,
            (None, None) => 0,
            (None, Some(&a0)) => rows.len().min(columns.iter().filter(|&&b| b != a0).count()),
        };
        let mut column_hit = vec![false; columns.len()];
        let mut rows_hit = 0usize;
        for &a in rows {
            let mut row_hit = false;
            for (j, &b) in columns.iter().enumerate() {
                if a == b {
                    continue;
                }
                self.env.push((&first.variable, a));
                let value = self.with(second, b, body);
                self.env.pop();
                if value? {
                    row_hit = true;
                    column_hit[j] = true;
                }
            }
            rows_hit += usize::from(row_hit);
        }
        let columns_hit = column_hit.iter().filter(|&&h| h).count();
        Ok(rows_hit >= threshold && columns_hit >= threshold)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bddl::parse_problem;

    /// A problem over `objects` and `init` with `goal`, its world and its report.
    fn run(objects: &str, init: &str, goal: &str, options: EvalOptions) -> Result<GoalReport, GoalError> {
        let text =
            format!("(define (problem t) (:domain omnigibson) (:objects {objects}) (:init {init}) (:goal {goal}))");
        let problem = parse_problem(&text).expect("test problem parses");
        let world = World::from_problem(&problem).expect("test world builds");
        evaluate_goal(&problem, &world, &options)
    }

    /// Whether the single-condition goal holds.
    fn holds(objects: &str, init: &str, goal: &str) -> bool {
        holds_with(objects, init, goal, EvalOptions::default())
    }

    fn holds_with(objects: &str, init: &str, goal: &str, options: EvalOptions) -> bool {
        let report = run(objects, init, goal, options).expect("evaluates");
        assert_eq!(report.satisfied.len() + report.unsatisfied.len(), 1, "one condition");
        report.success
    }

    const CANS: &str =
        "can.n.01_1 can.n.01_2 can.n.01_3 - can.n.01 bin.n.01_1 bin.n.01_2 - bin.n.01 floor.n.01_1 - floor.n.01";

    #[test]
    fn report_lists_indices_of_top_level_conditions() {
        let r = run(
            CANS,
            "(inside can.n.01_1 bin.n.01_1) (open bin.n.01_2)",
            "(and (inside ?can.n.01_1 ?bin.n.01_1) (inside can.n.01_2 bin.n.01_1) (open bin.n.01_2) (open bin.n.01_1))",
            EvalOptions::default(),
        )
        .unwrap();
        assert_eq!((r.satisfied, r.unsatisfied, r.success), (vec![0, 2], vec![1, 3], false));
        let r = run(CANS, "(open bin.n.01_2)", "(and)", EvalOptions::default()).unwrap();
        assert!(r.success && r.satisfied.is_empty() && r.unsatisfied.is_empty());
        let r =
            run(CANS, "(open bin.n.01_2)", "(or (open bin.n.01_1) (open bin.n.01_2))", EvalOptions::default()).unwrap();
        assert_eq!((r.satisfied, r.success), (vec![0], true), "a goal that is not an `and` is one condition");
    }

    #[test]
    fn connectives() {
        let init = "(open bin.n.01_1)";
        assert!(holds(CANS, init, "(not (open bin.n.01_2))"));
        assert!(!holds(CANS, init, "(not (open bin.n.01_1))"));
        assert!(holds(CANS, init, "(or (open bin.n.01_2) (open bin.n.01_1))"));
        assert!(!holds(CANS, init, "(or)"));
        assert!(!holds(CANS, init, "(or (open bin.n.01_2))"));
        assert!(holds(CANS, init, "(imply (open bin.n.01_2) (open can.n.01_1))"), "false antecedent");
        assert!(holds(CANS, init, "(imply (open bin.n.01_1) (open bin.n.01_1))"));
        assert!(!holds(CANS, init, "(imply (open bin.n.01_1) (open bin.n.01_2))"));
        assert!(holds(CANS, init, "(not (and (open bin.n.01_1) (open bin.n.01_2)))"));
    }

    #[test]
    fn forall_and_exists_bind_variables_over_the_category() {
        let some = "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_1)";
        let all = "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_1) (inside can.n.01_3 bin.n.01_1)";
        let forall = "(forall (?can.n.01 - can.n.01) (inside ?can.n.01 ?bin.n.01_1))";
        assert!(!holds(CANS, some, forall));
        assert!(holds(CANS, all, forall));
        assert!(holds(CANS, some, "(exists (?can.n.01 - can.n.01) (inside ?can.n.01 ?bin.n.01_1))"));
        assert!(!holds(CANS, some, "(exists (?can.n.01 - can.n.01) (inside ?can.n.01 ?bin.n.01_2))"));
        // Nested quantifiers: every can is in some bin.
        let nested = "(forall (?can.n.01 - can.n.01) (exists (?bin.n.01 - bin.n.01) (inside ?can.n.01 ?bin.n.01)))";
        assert!(!holds(CANS, some, nested));
        assert!(holds(CANS, &format!("{some} (inside can.n.01_3 bin.n.01_2)"), nested));
    }

    #[test]
    fn empty_domains() {
        let init = "(open bin.n.01_1)";
        assert!(holds(CANS, init, "(forall (?x - rock.n.01) (open ?x))"));
        assert!(!holds(CANS, init, "(exists (?x - rock.n.01) (open ?x))"));
        assert!(holds(CANS, init, "(forn (0) (?x - rock.n.01) (open ?x))"));
        assert!(!holds(CANS, init, "(forn (1) (?x - rock.n.01) (open ?x))"));
        assert!(holds(CANS, init, "(forpairs (?x - rock.n.01) (?b - bin.n.01) (inside ?x ?b))"));
        assert!(holds(CANS, init, "(forpairs (?b - bin.n.01) (?x - rock.n.01) (inside ?x ?b))"));
        assert!(holds(CANS, init, "(fornpairs (0) (?x - rock.n.01) (?b - bin.n.01) (inside ?x ?b))"));
        assert!(!holds(CANS, init, "(fornpairs (1) (?b - bin.n.01) (?x - rock.n.01) (inside ?x ?b))"));
    }

    #[test]
    fn inner_bindings_shadow_outer_ones_and_constants() {
        // The inner ?can.n.01 ranges over bins here; the atom sees the inner binding.
        let goal = "(exists (?can.n.01 - can.n.01) (exists (?can.n.01 - bin.n.01) (open ?can.n.01)))";
        assert!(holds(CANS, "(open bin.n.01_2)", goal));
        assert!(!holds(CANS, "(open can.n.01_1)", goal));
        // A variable named like an instance shadows the instance.
        assert!(!holds(CANS, "(open can.n.01_1)", "(forall (?can.n.01_1 - bin.n.01) (open ?can.n.01_1))"));
    }

    #[test]
    fn forn_exactly_by_default_at_least_on_request() {
        let two = "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_1)";
        let three = "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_1) (inside can.n.01_3 bin.n.01_1)";
        let goal = "(forn (2) (?can.n.01 - can.n.01) (inside ?can.n.01 ?bin.n.01_1))";
        let at_least = EvalOptions { forn: ForN::AtLeast, ..EvalOptions::default() };
        assert!(holds(CANS, two, goal));
        assert!(!holds(CANS, three, goal), "exactly 2, not 3");
        assert!(holds_with(CANS, three, goal, at_least));
        assert!(holds_with(CANS, two, goal, at_least));
        assert!(!holds_with(CANS, "(inside can.n.01_1 bin.n.01_1)", goal, at_least));
        assert_eq!(EvalOptions::default().forn, ForN::Exactly);
    }

    /// Two cans, two bins: forpairs asks for a cover, not a perfect matching.
    #[test]
    fn forpairs_is_a_cover_test() {
        let objects = "can.n.01_1 can.n.01_2 - can.n.01 bin.n.01_1 bin.n.01_2 - bin.n.01";
        let goal = "(forpairs (?can.n.01 - can.n.01) (?bin.n.01 - bin.n.01) (inside ?can.n.01 ?bin.n.01))";
        assert!(holds(objects, "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_2)", goal));
        assert!(!holds(objects, "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_1)", goal), "bin 2 empty");
        assert!(!holds(objects, "(inside can.n.01_1 bin.n.01_1)", goal));
        // Unequal sizes: 3 cans and 2 bins need 2 rows and 2 columns covered.
        let three = "can.n.01_1 can.n.01_2 can.n.01_3 - can.n.01 bin.n.01_1 bin.n.01_2 - bin.n.01";
        assert!(holds(three, "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_3 bin.n.01_2)", goal));
        assert!(!holds(three, "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_3 bin.n.01_1)", goal));
        // A cover with no perfect matching (cans 2 and 3 are both only next to bin 1) passes.
        let square = "can.n.01_1 can.n.01_2 can.n.01_3 - can.n.01 bin.n.01_1 bin.n.01_2 bin.n.01_3 - bin.n.01";
        let next = "(forpairs (?can.n.01 - can.n.01) (?bin.n.01 - bin.n.01) (nextto ?can.n.01 ?bin.n.01))";
        let star = "(nextto can.n.01_1 bin.n.01_1) (nextto can.n.01_1 bin.n.01_2) (nextto can.n.01_1 bin.n.01_3) \
                    (nextto can.n.01_2 bin.n.01_1) (nextto can.n.01_3 bin.n.01_1)";
        assert!(holds(square, star, next));
        // The cans' nextto among themselves are outside the can × bin matrix.
        assert!(!holds(square, "(nextto can.n.01_1 can.n.01_2) (nextto can.n.01_3 can.n.01_1)", next));
    }

    #[test]
    fn fornpairs_uses_its_own_threshold() {
        let goal = |n: u32| {
            format!("(fornpairs ({n}) (?can.n.01 - can.n.01) (?bin.n.01 - bin.n.01) (inside ?can.n.01 ?bin.n.01))")
        };
        let init = "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_2)";
        assert!(holds(CANS, init, &goal(2)));
        assert!(holds(CANS, init, &goal(1)));
        assert!(!holds(CANS, init, &goal(3)));
        assert!(!holds(CANS, "(inside can.n.01_1 bin.n.01_1) (inside can.n.01_2 bin.n.01_1)", &goal(2)));
    }

    #[test]
    fn pairs_skip_the_diagonal() {
        let objects = "box.n.01_1 box.n.01_2 - box.n.01";
        let goal = "(forpairs (?a - box.n.01) (?b - box.n.01) (nextto ?a ?b))";
        assert!(holds(objects, "(nextto box.n.01_1 box.n.01_2)", goal));
        // min(rows 2, first row 1) = 1: one pair covering a row and a column suffices.
        assert!(holds(
            objects,
            "(inside box.n.01_1 box.n.01_2)",
            "(forpairs (?a - box.n.01) (?b - box.n.01) (inside ?a ?b))"
        ));
        assert!(!holds(objects, "(open box.n.01_1)", goal));
    }

    #[test]
    fn transitive_inside_and_symmetric_nextto_in_goals() {
        let objects = "egg.n.01_1 - egg.n.01 box.n.01_1 - box.n.01 fridge.n.01_1 - fridge.n.01";
        let init = "(inside egg.n.01_1 box.n.01_1) (inside box.n.01_1 fridge.n.01_1) (nextto fridge.n.01_1 egg.n.01_1)";
        assert!(holds(objects, init, "(inside ?egg.n.01_1 ?fridge.n.01_1)"));
        assert!(!holds(objects, init, "(inside ?fridge.n.01_1 ?egg.n.01_1)"));
        assert!(holds(objects, init, "(nextto egg.n.01_1 fridge.n.01_1)"));
        assert!(holds(objects, init, "(nextto ?fridge.n.01_1 ?egg.n.01_1)"));
        assert!(!holds(objects, init, "(nextto egg.n.01_1 box.n.01_1)"));
    }

    #[test]
    fn atoms_on_missing_objects_are_false() {
        let init = "(open bin.n.01_1) (future can.n.01_3) (inside can.n.01_3 bin.n.01_1)";
        assert!(!holds(CANS, init, "(open bin.n.01_9)"), "undeclared");
        assert!(holds(CANS, init, "(not (open bin.n.01_9))"));
        assert!(!holds(CANS, init, "(inside ?x ?bin.n.01_1)"), "unbound variable");
        assert!(!holds(CANS, init, "(inside can.n.01_3 bin.n.01_1)"), "future object");
        assert!(!holds(CANS, init, "(real can.n.01_3)"));
        assert!(holds(CANS, init, "(real can.n.01_1)"));
        assert!(
            !holds(CANS, init, "(forall (?can.n.01 - can.n.01) (real ?can.n.01))"),
            "the domain includes future objects"
        );
        assert!(!holds(CANS, init, "(inroom bin.n.01_1 attic)"), "unknown room");
    }

    #[test]
    fn bad_atoms_are_errors_even_when_unreachable() {
        let init = "(open bin.n.01_1)";
        let unknown = run(CANS, init, "(or (open bin.n.01_1) (levitating bin.n.01_1))", EvalOptions::default());
        assert!(
            matches!(unknown, Err(GoalError::Atom { ref predicate, .. }) if predicate == "levitating"),
            "{unknown:?}"
        );
        let arity = run(CANS, init, "(forall (?x - rock.n.01) (ontop ?x))", EvalOptions::default());
        assert!(matches!(arity, Err(GoalError::Atom { source: WorldError::Arity { .. }, .. })), "{arity:?}");
    }

    /// Four traps under the sink fail `forn (2)` exactly but pass at least (recorded: success).
    #[test]
    fn mousetraps_under_a_wildcard_sink() {
        let text = "(define (problem traps) (:domain omnigibson)
            (:objects trap.n.01_1 trap.n.01_2 trap.n.01_3 trap.n.01_4 - trap.n.01
                      floor.n.01_1 floor.n.01_* - floor.n.01  sink.n.01_1 sink.n.01_* - sink.n.01)
            (:init (inroom sink.n.01_* bathroom) (inroom floor.n.01_1 bathroom))
            (:goal (and (exists (?floor.n.01 - floor.n.01) (forall (?trap.n.01 - trap.n.01) (ontop ?trap.n.01 ?floor.n.01)))
                        (exists (?sink.n.01 - sink.n.01)
                            (forn (2) (?trap.n.01 - trap.n.01) (or (under ?trap.n.01 ?sink.n.01) (nextto ?trap.n.01 ?sink.n.01)))))))";
        let problem = parse_problem(text).unwrap();
        let scope =
            ["trap.n.01_1", "trap.n.01_2", "trap.n.01_3", "trap.n.01_4", "floor.n.01_1", "sink.n.01_1", "sink.n.01_2"];
        let mut world = World::from_problem_with_scope(&problem, scope).unwrap();
        let (floor, sink2) = (world.object("floor.n.01_1").unwrap(), world.object("sink.n.01_2").unwrap());
        assert_eq!(world.instances_of("sink.n.01").len(), 2, "the wildcard expanded");
        for i in 1..=4 {
            let trap = world.object(&format!("trap.n.01_{i}")).unwrap();
            world.set(&crate::world::Fact::Binary(crate::world::Pred::ONTOP, trap, floor), true);
            world.set(&crate::world::Fact::Binary(crate::world::Pred::UNDER, trap, sink2), true);
        }
        let exact = evaluate_goal(&problem, &world, &EvalOptions::default()).unwrap();
        assert_eq!((exact.satisfied, exact.unsatisfied, exact.success), (vec![0], vec![1], false));
        let at_least = EvalOptions { forn: ForN::AtLeast, ..EvalOptions::default() };
        assert!(evaluate_goal(&problem, &world, &at_least).unwrap().success);
        // Without the scope the wildcard sink does not exist and the traps under it count for nothing.
        let bare = World::from_problem(&problem).unwrap();
        assert_eq!(bare.instances_of("sink.n.01").len(), 1);
    }

    #[test]
    fn the_budget_stops_combinatorial_goals() {
        let objects: String = (1..=30).map(|i| format!("a.n.01_{i} ")).collect::<String>() + "- a.n.01";
        let goal = "(forall (?x - a.n.01) (forall (?y - a.n.01) (forall (?z - a.n.01) (not (ontop ?x ?y)))))";
        let small = EvalOptions { budget: 1_000, ..EvalOptions::default() };
        assert_eq!(run(&objects, "(open a.n.01_1)", goal, small), Err(GoalError::BudgetExceeded(1_000)));
        let r = run(&objects, "(open a.n.01_1)", goal, EvalOptions::default()).unwrap();
        assert!(r.success);
        assert_eq!(r.steps, 1 + 30 + 30 * 30 + 2 * 30 * 30 * 30);
    }

    #[test]
    fn hand_built_formulas_deeper_than_the_limit_are_errors() {
        let problem = parse_problem("(define (problem t) (:domain d) (:objects a.n.01_1 - a.n.01) (:init (open a.n.01_1)) (:goal (open a.n.01_1)))").unwrap();
        let world = World::from_problem(&problem).unwrap();
        let mut f = problem.goal.clone();
        for _ in 0..MAX_EVAL_DEPTH {
            f = Formula::Not(Box::new(f));
        }
        assert_eq!(evaluate(&f, &world, &EvalOptions::default()), Err(GoalError::TooDeep(MAX_EVAL_DEPTH)));
        let mut ok = problem.goal.clone();
        for _ in 0..MAX_EVAL_DEPTH - 1 {
            ok = Formula::Not(Box::new(ok));
        }
        assert_eq!(evaluate(&ok, &world, &EvalOptions::default()), Ok(MAX_EVAL_DEPTH % 2 == 1));
        let wide = Formula::Imply(Box::new(f), Box::new(problem.goal.clone()));
        assert!(evaluate(&wide, &world, &EvalOptions::default()).is_err());
    }
}
