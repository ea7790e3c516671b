//! Kinematic helpers shared by the primitives: what holds an object up, reach, detaching an
//! object from everything (what was on or in it stays behind), and where a dropped object lands.

use super::{Reason, Robot, Rules};
use crate::world::{Fact, ObjId, Pred, World};

/// What a primitive is working on.
pub(crate) struct Ctx<'r> {
    /// Its (grounded, possibly redirected) target.
    pub obj: ObjId,
    /// The rules in force.
    pub rules: &'r Rules,
}

/// The object directly holding `obj` up: its container, else its support.
pub(crate) fn parent(world: &World, obj: ObjId) -> Option<ObjId> {
    world.container(obj).or_else(|| world.support(obj))
}

/// `obj`'s parents, nearest first (bounded, so a cycle ends).
pub(crate) fn ancestors(world: &World, obj: ObjId) -> Vec<ObjId> {
    let mut out = Vec::new();
    let mut cur = obj;
    while let Some(p) = parent(world, cur) {
        if p == obj || out.contains(&p) || out.len() > world.len() {
            break;
        }
        out.push(p);
        cur = p;
    }
    out
}

/// The closed openable container enclosing `obj` (through `inside` links; a support link passes
/// through, so an apple on a plate in a closed fridge is enclosed).
pub(crate) fn enclosing_closed(world: &World, rules: &Rules, obj: ObjId) -> Option<ObjId> {
    let mut cur = obj;
    for _ in 0..=world.len() {
        if let Some(c) = world.container(cur) {
            if rules.affordances.openable(world, c) && !world.holds(&Fact::Unary(Pred::OPEN, c)) {
                return Some(c);
            }
            cur = c;
        } else if let Some(s) = world.support(cur) {
            cur = s;
        } else {
            return None;
        }
    }
    None
}

/// Whether the robot is near `obj` (see [`Rules::require_navigation`]).
pub(crate) fn near(world: &World, rules: &Rules, robot: &Robot, obj: ObjId) -> bool {
    if robot.held == Some(obj) {
        return true;
    }
    let Some(nav) = robot.last_nav else { return false };
    if nav == obj
        || world.neighbours(nav).contains(&obj)
        || world.above(obj) == Some(nav)
        || world.above(nav) == Some(obj)
    {
        return true;
    }
    let (up_obj, up_nav) = (ancestors(world, obj), ancestors(world, nav));
    up_obj.contains(&nav)
        || up_nav.contains(&obj)
        || up_obj.iter().any(|a| up_nav.contains(a) && !rules.affordances.floor(world, *a))
}

/// The reach checks of a manipulation: near the object when navigation is required, and not
/// enclosed by a closed container unless the rules reach into closed ones.
pub(crate) fn check_reach(world: &World, robot: &Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    if ctx.rules.require_navigation && !near(world, ctx.rules, robot, ctx.obj) {
        return Err(Reason::OutOfReach);
    }
    if !ctx.rules.reach_into_closed
        && let Some(c) = enclosing_closed(world, ctx.rules, ctx.obj)
    {
        return Err(Reason::InsideClosed(world.name(c).to_owned()));
    }
    Ok(())
}

/// Clears every kinematic relation of `obj` (support, container, under, next-to). What rested on
/// it falls to its former support or container; what was inside it does too unless
/// `carry_contents`; what was under it is no longer under anything.
pub(crate) fn detach(world: &mut World, obj: ObjId, carry_contents: bool) {
    let (support, container) = (world.support(obj), world.container(obj));
    if let Some(s) = support {
        world.set(&Fact::Binary(Pred::ONTOP, obj, s), false);
    }
    if let Some(c) = container {
        world.set(&Fact::Binary(Pred::INSIDE, obj, c), false);
    }
    if let Some(u) = world.above(obj) {
        world.set(&Fact::Binary(Pred::UNDER, obj, u), false);
    }
    for n in world.neighbours(obj).to_vec() {
        world.set(&Fact::Binary(Pred::NEXTTO, obj, n), false);
    }
    let others: Vec<ObjId> = world.instances().filter(|&o| o != obj).collect();
    for y in others {
        let on = world.support(y) == Some(obj);
        let within = world.container(y) == Some(obj) && !carry_contents;
        if on {
            world.set(&Fact::Binary(Pred::ONTOP, y, obj), false);
        }
        if within {
            world.set(&Fact::Binary(Pred::INSIDE, y, obj), false);
        }
        if on || within {
            if let Some(c) = container {
                world.set(&Fact::Binary(Pred::INSIDE, y, c), true);
            }
            if let Some(s) = support {
                world.set(&Fact::Binary(Pred::ONTOP, y, s), true);
            }
        }
        if world.above(y) == Some(obj) {
            world.set(&Fact::Binary(Pred::UNDER, y, obj), false);
        }
    }
}

/// The floor an object dropped near `obj` lands on: `obj` itself or the nearest floor it rests
/// on or in, else a floor in the same room as `obj` (or its outermost parent), else the first
/// floor of the world.
pub(crate) fn floor_near(world: &World, rules: &Rules, obj: Option<ObjId>) -> Option<ObjId> {
    let floors: Vec<ObjId> = world.instances().filter(|&o| rules.affordances.floor(world, o)).collect();
    if let Some(obj) = obj {
        let chain: Vec<ObjId> = std::iter::once(obj).chain(ancestors(world, obj)).collect();
        if let Some(f) = chain.iter().find(|o| floors.contains(o)) {
            return Some(*f);
        }
        let room = chain.iter().find_map(|&o| world.room_of(o));
        if let Some(f) = floors.iter().find(|&&f| room.is_some() && world.room_of(f) == room) {
            return Some(*f);
        }
    }
    floors.first().copied()
}

/// Puts `obj` (already detached) beside `target`: `nextto obj target` and on the floor under
/// `target`.
pub(crate) fn drop_beside(world: &mut World, rules: &Rules, obj: ObjId, target: ObjId) {
    world.set(&Fact::Binary(Pred::NEXTTO, obj, target), true);
    if let Some(f) = floor_near(world, rules, Some(target))
        && f != obj
        && f != target
    {
        world.set(&Fact::Binary(Pred::ONTOP, obj, f), true);
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::*;

    #[test]
    fn detaching_leaves_dependents_on_the_former_support() {
        let mut w = world(
            "box.n.01_1 - box.n.01 toy.n.01_1 toy.n.01_2 - toy.n.01 table.n.01_1 - table.n.01 floor.n.01_1 - floor.n.01",
            "(ontop box.n.01_1 table.n.01_1) (inside toy.n.01_1 box.n.01_1) (ontop toy.n.01_2 box.n.01_1)
             (nextto box.n.01_1 floor.n.01_1) (ontop table.n.01_1 floor.n.01_1)",
        );
        let bx = id(&w, "box.n.01_1");
        detach(&mut w, bx, false);
        assert_eq!((w.support(bx), w.container(bx)), (None, None));
        assert!(w.neighbours(bx).is_empty());
        assert!(rel(&w, "ontop", "toy.n.01_1", "table.n.01_1"));
        assert!(rel(&w, "ontop", "toy.n.01_2", "table.n.01_1"));
        assert!(!rel(&w, "inside", "toy.n.01_1", "box.n.01_1"));
    }

    #[test]
    fn carried_contents_stay_inside() {
        let mut w = world(
            "box.n.01_1 - box.n.01 toy.n.01_1 - toy.n.01 table.n.01_1 - table.n.01",
            "(ontop box.n.01_1 table.n.01_1) (inside toy.n.01_1 box.n.01_1)",
        );
        let bx = id(&w, "box.n.01_1");
        detach(&mut w, bx, true);
        assert!(rel(&w, "inside", "toy.n.01_1", "box.n.01_1"));
    }

    #[test]
    fn floors_are_found_by_chain_then_room_then_first() {
        let w = world(
            "cup.n.01_1 - cup.n.01 table.n.01_1 - table.n.01 floor.n.01_1 floor.n.01_2 - floor.n.01 tv.n.01_1 - tv.n.01",
            "(ontop cup.n.01_1 table.n.01_1) (inroom table.n.01_1 kitchen) (inroom floor.n.01_1 hall)
             (inroom floor.n.01_2 kitchen)",
        );
        let rules = Rules::omnigibson();
        let (cup, f2, f1) = (id(&w, "cup.n.01_1"), id(&w, "floor.n.01_2"), id(&w, "floor.n.01_1"));
        assert_eq!(floor_near(&w, &rules, Some(cup)), Some(f2));
        assert_eq!(floor_near(&w, &rules, Some(id(&w, "tv.n.01_1"))), Some(f1));
        assert_eq!(floor_near(&w, &rules, None), Some(f1));
    }

    #[test]
    fn nearness_and_enclosure() {
        let w = world(
            "apple.n.01_1 - apple.n.01 plate.n.01_1 - plate.n.01 fridge.n.01_1 - refrigerator.n.01
             cup.n.01_1 - cup.n.01 floor.n.01_1 - floor.n.01",
            "(ontop apple.n.01_1 plate.n.01_1) (inside plate.n.01_1 fridge.n.01_1) (ontop fridge.n.01_1 floor.n.01_1)
             (ontop cup.n.01_1 floor.n.01_1)",
        );
        let rules = Rules::strict();
        let (apple, fridge, cup) = (id(&w, "apple.n.01_1"), id(&w, "fridge.n.01_1"), id(&w, "cup.n.01_1"));
        assert_eq!(enclosing_closed(&w, &rules, apple), Some(fridge));
        assert_eq!(enclosing_closed(&w, &rules, cup), None);
        let at_fridge = Robot { held: None, last_nav: Some(fridge) };
        assert!(near(&w, &rules, &at_fridge, apple));
        assert!(!near(&w, &rules, &at_fridge, cup), "sharing only the floor is not near");
        assert!(!near(&w, &rules, &Robot::default(), cup));
    }
}
