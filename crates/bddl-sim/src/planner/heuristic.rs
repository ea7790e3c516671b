//! The search heuristic: how many goal atoms (counting quantifier instances) are still false.

use crate::bddl::{Binder, Formula, Problem};
use crate::goal::{EvalOptions, GoalError, evaluate};
use crate::world::World;

/// A lower-ish estimate of the actions still needed: the sum over the goal conditions of
/// [`distance`].
pub(super) fn estimate(problem: &Problem, world: &World, options: &EvalOptions) -> Result<u32, GoalError> {
    let mut total = 0u32;
    for c in problem.goal_conditions() {
        total = total.saturating_add(distance(c, world, options)?);
    }
    Ok(total)
}

/// 0 when `f` holds; otherwise `and` / `forall` sum their parts, `or` / `exists` take the
/// cheapest, `forn` the `count` cheapest, `imply` its consequent, anything else 1.
fn distance(f: &Formula, world: &World, options: &EvalOptions) -> Result<u32, GoalError> {
    if evaluate(f, world, options)? {
        return Ok(0);
    }
    let sum = |parts: &[Formula]| -> Result<u32, GoalError> {
        parts.iter().try_fold(0u32, |acc, p| Ok(acc.saturating_add(distance(p, world, options)?)))
    };
    Ok(match f {
        Formula::And(parts) => sum(parts)?.max(1),
        Formula::Or(parts) => {
            let mut best = u32::MAX;
            for p in parts {
                best = best.min(distance(p, world, options)?);
            }
            best.max(1)
        }
        Formula::Imply(_, b) => distance(b, world, options)?.max(1),
        Formula::ForAll { binder, body } => sum(&instances(world, binder, body))?.max(1),
        Formula::Exists { binder, body } => {
            let mut best = u32::MAX;
            for p in instances(world, binder, body) {
                best = best.min(distance(&p, world, options)?);
            }
            if best == u32::MAX { 1 } else { best.max(1) }
        }
        Formula::ForN { count, binder, body } => {
            let mut costs = Vec::new();
            for p in instances(world, binder, body) {
                costs.push(distance(&p, world, options)?);
            }
            costs.sort_unstable();
            costs.iter().take(*count as usize).fold(0u32, |a, c| a.saturating_add(*c)).max(1)
        }
        _ => 1,
    })
}

/// `body` with `binder`'s variable replaced by each instance of its category.
fn instances(world: &World, binder: &Binder, body: &Formula) -> Vec<Formula> {
    world.instances_of(&binder.category).iter().map(|&o| substitute(body, &binder.variable, world.name(o))).collect()
}

/// `f` with the free occurrences of `var` replaced by `name`.
fn substitute(f: &Formula, var: &str, name: &str) -> Formula {
    let sub = |e: &Formula| Box::new(substitute(e, var, name));
    let bound = |b: &Binder| b.variable == var;
    match f {
        Formula::Atom(atom) => {
            let mut atom = atom.clone();
            for arg in &mut atom.args {
                if arg == var {
                    name.clone_into(arg);
                }
            }
            Formula::Atom(atom)
        }
        Formula::Not(e) => Formula::Not(sub(e)),
        Formula::And(v) => Formula::And(v.iter().map(|e| substitute(e, var, name)).collect()),
        Formula::Or(v) => Formula::Or(v.iter().map(|e| substitute(e, var, name)).collect()),
        Formula::Imply(a, b) => Formula::Imply(sub(a), sub(b)),
        Formula::ForAll { binder, body } if !bound(binder) => {
            Formula::ForAll { binder: binder.clone(), body: sub(body) }
        }
        Formula::Exists { binder, body } if !bound(binder) => {
            Formula::Exists { binder: binder.clone(), body: sub(body) }
        }
        Formula::ForN { count, binder, body } if !bound(binder) => {
            Formula::ForN { count: *count, binder: binder.clone(), body: sub(body) }
        }
        Formula::ForPairs { first, second, body } if !bound(first) && !bound(second) => {
            Formula::ForPairs { first: first.clone(), second: second.clone(), body: sub(body) }
        }
        Formula::ForNPairs { count, first, second, body } if !bound(first) && !bound(second) => {
            Formula::ForNPairs { count: *count, first: first.clone(), second: second.clone(), body: sub(body) }
        }
        other => other.clone(),
    }
}
