//! SOAK_UNDER, SOAK_INSIDE, WIPE, CUT and PLACE_NEAR_HEATING_ELEMENT. Fluids and
//! stains are BDDL system instances (`water.n.06_1`, `dust.n.01_1`): a running source has
//! `insource SOURCE SYS`, a vessel `filled` / `contains VESSEL SYS`, a dirty object
//! `covered OBJ SYS`, a soaked one `saturated OBJ SYS`.

use super::kinematics::{Ctx, check_reach, detach};
use super::manipulate::held_for_place;
use super::{Reason, Robot, lemma_of};
use crate::world::{Fact, ObjId, Pred, World};

/// The instances `s` for which `(pred obj s)` holds.
fn related(world: &World, pred: &str, obj: ObjId) -> Vec<ObjId> {
    let Some(p) = Pred::from_name(pred) else { return Vec::new() };
    world.instances().filter(|&s| world.holds(&Fact::Binary(p, obj, s))).collect()
}

fn set_rel(world: &mut World, pred: &str, a: ObjId, b: ObjId, value: bool) {
    if let Some(p) = Pred::from_name(pred) {
        world.set(&Fact::Binary(p, a, b), value);
    }
}

/// SOAK_UNDER (`under = true`: the target is a toggled-on source of the fluids it is `insource`
/// of) or SOAK_INSIDE (the target is `filled` with / `contains` fluids); the held object must be
/// absorbent and becomes `saturated` with each fluid.
pub(crate) fn soak(world: &mut World, robot: &Robot, ctx: &Ctx<'_>, under: bool) -> Result<(), Reason> {
    let h = robot.held.ok_or(Reason::HandEmpty)?;
    let fluids = if under {
        let running = world.holds(&Fact::Unary(Pred::TOGGLED_ON, ctx.obj));
        let fluids = related(world, "insource", ctx.obj);
        if !running || fluids.is_empty() {
            return Err(Reason::NotSource);
        }
        fluids
    } else {
        let mut fluids = related(world, "filled", ctx.obj);
        fluids.extend(related(world, "contains", ctx.obj));
        fluids.sort();
        fluids.dedup();
        if fluids.is_empty() {
            return Err(Reason::NoFluid);
        }
        fluids
    };
    if !ctx.rules.affordances.absorbent(world, h) {
        return Err(Reason::CannotSoak);
    }
    check_reach(world, robot, ctx)?;
    for f in fluids {
        set_rel(world, "saturated", h, f, true);
    }
    Ok(())
}

/// WIPE: the held object is a cleaner (soaked, under [`super::Rules::wipe_needs_soaked`]); the
/// target's `covered` systems are removed.
pub(crate) fn wipe(world: &mut World, robot: &Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    let h = robot.held.ok_or(Reason::HandEmpty)?;
    if !ctx.rules.affordances.cleaner(world, h) {
        return Err(Reason::NotCleaner);
    }
    let dirt = related(world, "covered", ctx.obj);
    if dirt.is_empty() {
        return Err(Reason::NotCovered);
    }
    if ctx.rules.wipe_needs_soaked && related(world, "saturated", h).is_empty() {
        return Err(Reason::ToolDry);
    }
    check_reach(world, robot, ctx)?;
    for d in dirt {
        set_rel(world, "covered", ctx.obj, d, false);
    }
    Ok(())
}

/// The `future` instances that cutting `obj` makes real: its `half__` parts, else its `diced__`
/// ones (by category lemma, e.g. `half__apple.n.01` for `apple.n.01`), with the flag they get.
fn parts(world: &World, obj: ObjId) -> (Vec<ObjId>, &'static str) {
    let lemma = lemma_of(world, obj);
    let of = |prefix: &str| -> Vec<ObjId> {
        let want = format!("{prefix}{lemma}");
        world
            .instances()
            .filter(|&o| world.holds(&Fact::Unary(Pred::FUTURE, o)) && lemma_of(world, o) == want)
            .collect()
    };
    let halves = of("half_");
    if halves.is_empty() { (of("diced_"), "diced") } else { (halves, "sliced") }
}

/// CUT: the held object is a slicer; the target is sliceable (listed, or it has parts). The target
/// becomes `sliced`; if the problem has `future` parts for it, they become real where the target
/// was (flagged `sliced` / `diced`) and the target stops existing.
pub(crate) fn cut(world: &mut World, robot: &Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    let h = robot.held.ok_or(Reason::HandEmpty)?;
    if !ctx.rules.affordances.slicer(world, h) {
        return Err(Reason::NotSlicer);
    }
    let (new, flag) = parts(world, ctx.obj);
    if new.is_empty() && !ctx.rules.affordances.sliceable(world, ctx.obj) {
        return Err(Reason::NotSliceable);
    }
    check_reach(world, robot, ctx)?;
    let sliced = Pred::from_name("sliced");
    if let Some(p) = sliced {
        world.set(&Fact::Unary(p, ctx.obj), true);
    }
    if new.is_empty() {
        return Ok(());
    }
    let (support, container) = (world.support(ctx.obj), world.container(ctx.obj));
    detach(world, ctx.obj, false);
    world.set(&Fact::Unary(Pred::FUTURE, ctx.obj), true);
    let flag = Pred::from_name(flag);
    for part in new {
        world.set(&Fact::Unary(Pred::FUTURE, part), false);
        if let Some(f) = flag {
            world.set(&Fact::Unary(f, part), true);
        }
        if let Some(s) = support {
            world.set(&Fact::Binary(Pred::ONTOP, part, s), true);
        }
        if let Some(c) = container {
            world.set(&Fact::Binary(Pred::INSIDE, part, c), true);
        }
    }
    Ok(())
}

/// PLACE_NEAR_HEATING_ELEMENT: the target has heating elements; the held object goes on top of it
/// (cooking is not waited for).
pub(crate) fn near_heating(world: &mut World, robot: &mut Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    let h = held_for_place(world, robot, ctx)?;
    if !ctx.rules.affordances.heating(world, ctx.obj) {
        return Err(Reason::NotHeatSource);
    }
    check_reach(world, robot, ctx)?;
    robot.held = None;
    world.set(&Fact::Binary(Pred::ONTOP, h, ctx.obj), true);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::{Primitive, Rules};
    use super::*;

    const OBJECTS: &str = "sink.n.01_1 - sink.n.01 water.n.06_1 - water.n.06 rag.n.01_1 - rag.n.01
        apple.n.01_1 - apple.n.01 half__apple.n.01_1 half__apple.n.01_2 - half__apple.n.01 knife.n.01_1 - carving_knife.n.01
        bucket.n.01_1 - bucket.n.01 table.n.02_1 - table.n.02 dust.n.01_1 - dust.n.01 stove.n.01_1 - stove.n.01
        pan.n.01_1 - frying_pan.n.01 rock.n.01_1 - rock.n.01";
    const INIT: &str = "(insource sink.n.01_1 water.n.06_1) (filled bucket.n.01_1 water.n.06_1)
        (ontop apple.n.01_1 table.n.02_1) (future half__apple.n.01_1) (future half__apple.n.01_2)
        (covered table.n.02_1 dust.n.01_1)";

    fn robot(w: &World, held: &str, at: &str) -> Robot {
        Robot { held: w.object(held), last_nav: w.object(at) }
    }

    #[test]
    fn soak_under_a_running_source() {
        for rules in [Rules::omnigibson(), Rules::strict()] {
            let mut w = world(OBJECTS, INIT);
            let mut r = robot(&w, "rag.n.01_1", "sink.n.01_1");
            assert_eq!(run(&mut w, &mut r, Primitive::SoakUnder, "sink.n.01_1", &rules), Err(Reason::NotSource));
            w.set(&Fact::Unary(Pred::TOGGLED_ON, id(&w, "sink.n.01_1")), true);
            assert_eq!(run(&mut w, &mut r, Primitive::SoakUnder, "sink.n.01_1", &rules), Ok(()));
            assert!(rel(&w, "saturated", "rag.n.01_1", "water.n.06_1"));
            let mut r = robot(&w, "apple.n.01_1", "sink.n.01_1");
            assert_eq!(run(&mut w, &mut r, Primitive::SoakUnder, "sink.n.01_1", &rules), Err(Reason::CannotSoak));
            let mut r = robot(&w, "", "sink.n.01_1");
            assert_eq!(run(&mut w, &mut r, Primitive::SoakUnder, "sink.n.01_1", &rules), Err(Reason::HandEmpty));
        }
    }

    #[test]
    fn soak_inside_a_filled_vessel() {
        let rules = Rules::omnigibson();
        let mut w = world(OBJECTS, INIT);
        let mut r = robot(&w, "rag.n.01_1", "");
        assert_eq!(run(&mut w, &mut r, Primitive::SoakInside, "table.n.02_1", &rules), Err(Reason::NoFluid));
        assert_eq!(run(&mut w, &mut r, Primitive::SoakInside, "bucket.n.01_1", &rules), Ok(()));
        assert!(rel(&w, "saturated", "rag.n.01_1", "water.n.06_1"));
    }

    #[test]
    fn wipe_removes_cover_and_strict_needs_a_soaked_tool() {
        let mut w = world(OBJECTS, INIT);
        let mut r = robot(&w, "rag.n.01_1", "table.n.02_1");
        let strict = Rules::strict();
        assert_eq!(run(&mut w, &mut r, Primitive::Wipe, "table.n.02_1", &strict), Err(Reason::ToolDry));
        assert_eq!(run(&mut w, &mut r, Primitive::Wipe, "sink.n.01_1", &strict), Err(Reason::NotCovered));
        let mut og = w.clone();
        assert_eq!(run(&mut og, &mut r, Primitive::Wipe, "table.n.02_1", &Rules::omnigibson()), Ok(()));
        assert!(!rel(&og, "covered", "table.n.02_1", "dust.n.01_1"));
        w.set(
            &Fact::Binary(Pred::from_name("saturated").expect("known"), id(&w, "rag.n.01_1"), id(&w, "water.n.06_1")),
            true,
        );
        assert_eq!(run(&mut w, &mut r, Primitive::Wipe, "table.n.02_1", &strict), Ok(()));
        let mut r = robot(&w, "apple.n.01_1", "table.n.02_1");
        assert_eq!(run(&mut w, &mut r, Primitive::Wipe, "table.n.02_1", &strict), Err(Reason::NotCleaner));
    }

    #[test]
    fn cut_makes_the_halves_real() {
        let rules = Rules::omnigibson();
        let mut w = world(OBJECTS, INIT);
        let mut r = robot(&w, "apple.n.01_1", "");
        assert_eq!(run(&mut w, &mut r, Primitive::Cut, "apple.n.01_1", &rules), Err(Reason::NotSlicer));
        let mut r = robot(&w, "knife.n.01_1", "");
        assert_eq!(run(&mut w, &mut r, Primitive::Cut, "rock.n.01_1", &rules), Err(Reason::NotSliceable));
        assert_eq!(run(&mut w, &mut r, Primitive::Cut, "apple.n.01_1", &rules), Ok(()));
        assert!(!w.exists(id(&w, "apple.n.01_1")));
        for half in ["half__apple.n.01_1", "half__apple.n.01_2"] {
            assert!(w.exists(id(&w, half)));
            assert!(flag(&w, "sliced", half));
            assert!(rel(&w, "ontop", half, "table.n.02_1"));
        }
    }

    #[test]
    fn near_heating_element() {
        let rules = Rules::omnigibson();
        let mut w = world(OBJECTS, INIT);
        let mut r = robot(&w, "pan.n.01_1", "");
        assert_eq!(
            run(&mut w, &mut r, Primitive::PlaceNearHeatingElement, "table.n.02_1", &rules),
            Err(Reason::NotHeatSource)
        );
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceNearHeatingElement, "stove.n.01_1", &rules), Ok(()));
        assert!(rel(&w, "ontop", "pan.n.01_1", "stove.n.01_1"));
        assert_eq!(r.held, None);
        assert_eq!(
            run(&mut w, &mut r, Primitive::PlaceNearHeatingElement, "stove.n.01_1", &rules),
            Err(Reason::HandEmpty)
        );
    }
}
