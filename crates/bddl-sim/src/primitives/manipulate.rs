//! GRASP, RELEASE and the three PLACE_* primitives (docs/simulator.md#per-primitive).

use super::affordance::lemma_of;
use super::kinematics::{Ctx, ancestors, check_reach, detach, drop_beside, floor_near};
use super::{ClosedPlace, FixedGrasp, NonContainerPlace, Reason, Robot, Rules, matches};
use crate::world::{Fact, ObjId, Pred, World};

/// GRASP: hand empty (or already holding the object: no-op); the object is detached and held.
pub(crate) fn grasp(world: &mut World, robot: &mut Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    match robot.held {
        Some(h) if h == ctx.obj => return Ok(()),
        Some(h) => return Err(Reason::HandFull(world.name(h).to_owned())),
        None => {}
    }
    if ctx.rules.affordances.fixed(world, ctx.obj) {
        match ctx.rules.fixed_grasp {
            FixedGrasp::Allowed => {}
            FixedGrasp::Fails => return Err(Reason::Fixed),
            FixedGrasp::AbortsEpisode => return Err(Reason::SimulatorCrash),
        }
    }
    check_reach(world, robot, ctx)?;
    detach(world, ctx.obj, ctx.rules.carry_contents);
    robot.held = Some(ctx.obj);
    Ok(())
}

/// RELEASE: drops the held object onto the floor near the robot (empty hand: no-op).
pub(crate) fn release(world: &mut World, robot: &mut Robot, rules: &Rules) {
    let Some(h) = robot.held.take() else { return };
    if let Some(f) = floor_near(world, rules, robot.last_nav)
        && f != h
    {
        world.set(&Fact::Binary(Pred::ONTOP, h, f), true);
    }
}

/// The held object, and the checks every PLACE_* makes: something is held, the target is not the
/// held object or carried by it.
pub(crate) fn held_for_place(world: &World, robot: &Robot, ctx: &Ctx<'_>) -> Result<ObjId, Reason> {
    let h = robot.held.ok_or(Reason::HandEmpty)?;
    if h == ctx.obj || ancestors(world, ctx.obj).contains(&h) {
        return Err(Reason::OntoItself);
    }
    Ok(h)
}

/// PLACE_ON_TOP: `ontop held obj`, hand empty.
pub(crate) fn place_on_top(world: &mut World, robot: &mut Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    let h = held_for_place(world, robot, ctx)?;
    check_reach(world, robot, ctx)?;
    robot.held = None;
    world.set(&Fact::Binary(Pred::ONTOP, h, ctx.obj), true);
    Ok(())
}

/// PLACE_INSIDE: `inside held obj` for a container; closed containers per
/// [`Rules::closed_place`], non-containers per [`Rules::non_container_place`]; then the joins.
pub(crate) fn place_inside(world: &mut World, robot: &mut Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    let h = held_for_place(world, robot, ctx)?;
    check_reach(world, robot, ctx)?;
    let rules = ctx.rules;
    if !rules.affordances.container(world, ctx.obj) {
        if rules.non_container_place == NonContainerPlace::ReleaseThenFail {
            robot.held = None;
            drop_beside(world, rules, h, ctx.obj);
        }
        return Err(Reason::NotContainer);
    }
    let closed = rules.affordances.openable(world, ctx.obj) && !world.holds(&Fact::Unary(Pred::OPEN, ctx.obj));
    let beside = match (&rules.closed_place, closed) {
        (_, false) | (ClosedPlace::Inside, true) => false,
        (ClosedPlace::BesideFor(list), true) => matches(list, &lemma_of(world, ctx.obj)),
        (ClosedPlace::Refuse, true) => return Err(Reason::ContainerClosed),
    };
    robot.held = None;
    if beside {
        drop_beside(world, rules, h, ctx.obj);
        return Ok(());
    }
    world.set(&Fact::Binary(Pred::INSIDE, h, ctx.obj), true);
    for join in &rules.joins {
        if world.name(h) != join.carrier {
            continue;
        }
        if let Some(p) = world.object(&join.passenger)
            && p != h
            && world.exists(p)
        {
            if robot.held == Some(p) {
                robot.held = None;
            }
            detach(world, p, rules.carry_contents);
            world.set(&Fact::Binary(Pred::INSIDE, p, h), true);
        }
    }
    Ok(())
}

/// PLACE_NEXT_TO: `nextto held obj` and on the floor under obj (or, with
/// [`Rules::next_to_places_under`], `under held obj` and on that floor).
pub(crate) fn place_next_to(world: &mut World, robot: &mut Robot, ctx: &Ctx<'_>) -> Result<(), Reason> {
    let h = held_for_place(world, robot, ctx)?;
    check_reach(world, robot, ctx)?;
    robot.held = None;
    if ctx.rules.next_to_places_under {
        world.set(&Fact::Binary(Pred::UNDER, h, ctx.obj), true);
        if let Some(f) = floor_near(world, ctx.rules, Some(ctx.obj))
            && f != h
        {
            world.set(&Fact::Binary(Pred::ONTOP, h, f), true);
        }
    } else {
        drop_beside(world, ctx.rules, h, ctx.obj);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::{Primitive, apply};
    use super::*;

    const OBJECTS: &str = "can.n.01_1 can.n.01_2 - can.n.01 ashcan.n.01_1 - ashcan.n.01 cabinet.n.01_1 - cabinet.n.01
        fridge.n.01_1 - electric_refrigerator.n.01 table.n.01_1 - table.n.01 floor.n.01_1 - floor.n.01
        tree.n.01_1 - tree.n.01 box.n.01_1 - box.n.01 camera.n.01_1 - digital_camera.n.01
        container.n.01_1 - container.n.01 car.n.01_1 - car.n.01 digital_camera.n.01_1 - digital_camera.n.01";
    const INIT: &str =
        "(ontop can.n.01_1 table.n.01_1) (ontop can.n.01_2 floor.n.01_1) (ontop table.n.01_1 floor.n.01_1)
        (ontop ashcan.n.01_1 floor.n.01_1) (not (open cabinet.n.01_1)) (not (open fridge.n.01_1))
        (ontop box.n.01_1 floor.n.01_1) (inside can.n.01_2 cabinet.n.01_1) (ontop container.n.01_1 floor.n.01_1)
        (ontop digital_camera.n.01_1 table.n.01_1) (not (open car.n.01_1))";

    fn holding(w: &World, name: &str) -> Robot {
        Robot { held: w.object(name), last_nav: None }
    }

    #[test]
    fn grasp_needs_an_empty_hand_and_detaches() {
        let mut w = world(OBJECTS, INIT);
        let og = Rules::omnigibson();
        let mut r = Robot::default();
        assert_eq!(run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &og), Ok(()));
        assert!(!rel(&w, "ontop", "can.n.01_1", "table.n.01_1"));
        assert_eq!(run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &og), Ok(()), "already held: no-op");
        let before = w.clone();
        assert_eq!(
            run(&mut w, &mut r, Primitive::Grasp, "box.n.01_1", &og),
            Err(Reason::HandFull("can.n.01_1".into()))
        );
        assert_eq!(w, before);
    }

    #[test]
    fn grasp_from_a_closed_cabinet_and_from_afar_only_in_omnigibson() {
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        assert_eq!(run(&mut w.clone(), &mut r, Primitive::Grasp, "can.n.01_2", &Rules::omnigibson()), Ok(()));
        let strict = Rules::strict();
        let mut r = Robot::default();
        assert_eq!(run(&mut w, &mut r, Primitive::Grasp, "can.n.01_2", &strict), Err(Reason::OutOfReach));
        r.last_nav = w.object("cabinet.n.01_1");
        assert_eq!(
            run(&mut w, &mut r, Primitive::Grasp, "can.n.01_2", &strict),
            Err(Reason::InsideClosed("cabinet.n.01_1".into()))
        );
        w.set(&Fact::Unary(Pred::OPEN, id(&w, "cabinet.n.01_1")), true);
        assert_eq!(run(&mut w, &mut r, Primitive::Grasp, "can.n.01_2", &strict), Ok(()));
    }

    #[test]
    fn grasp_of_a_fixed_object() {
        let w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        let tree = w.object("tree.n.01_1");
        let e = apply(&mut w.clone(), &mut r, Primitive::Grasp, tree, &Rules::omnigibson()).unwrap_err();
        assert!(e.aborts_episode());
        let mut strict = Rules::strict();
        strict.require_navigation = false;
        assert_eq!(run(&mut w.clone(), &mut r, Primitive::Grasp, "tree.n.01_1", &strict), Err(Reason::Fixed));
        strict.fixed_grasp = FixedGrasp::Allowed;
        assert_eq!(run(&mut w.clone(), &mut r, Primitive::Grasp, "tree.n.01_1", &strict), Ok(()));
    }

    #[test]
    fn release_drops_to_the_floor_and_is_a_no_op_when_empty() {
        let mut w = world(OBJECTS, INIT);
        let og = Rules::omnigibson();
        let mut r = Robot::default();
        assert_eq!(run(&mut w, &mut r, Primitive::Release, "", &og), Ok(()));
        run(&mut w, &mut r, Primitive::NavigateTo, "table.n.01_1", &og).expect("nav");
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &og).expect("grasp");
        assert_eq!(run(&mut w, &mut r, Primitive::Release, "", &og), Ok(()));
        assert_eq!(r.held, None);
        assert!(rel(&w, "ontop", "can.n.01_1", "floor.n.01_1"));
    }

    #[test]
    fn place_on_top_needs_a_held_object() {
        let mut w = world(OBJECTS, INIT);
        let og = Rules::omnigibson();
        let mut r = Robot::default();
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceOnTop, "table.n.01_1", &og), Err(Reason::HandEmpty));
        let mut r = holding(&w, "box.n.01_1");
        run(&mut w, &mut Robot::default(), Primitive::Grasp, "box.n.01_1", &og).expect("grasp");
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceOnTop, "fridge.n.01_1", &og), Ok(()));
        assert!(rel(&w, "ontop", "box.n.01_1", "fridge.n.01_1"));
        assert_eq!(r.held, None);
    }

    #[test]
    fn place_inside_a_non_container_releases_then_fails_in_omnigibson() {
        let mut w = world(OBJECTS, INIT);
        let og = Rules::omnigibson();
        let mut r = Robot::default();
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &og).expect("grasp");
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceInside, "table.n.01_1", &og), Err(Reason::NotContainer));
        assert_eq!(r.held, None);
        assert!(rel(&w, "nextto", "can.n.01_1", "table.n.01_1"));
        assert!(!rel(&w, "inside", "can.n.01_1", "table.n.01_1"));
        // Strict: refused, still held, nothing changed.
        let mut strict = Rules::strict();
        strict.require_navigation = false;
        let mut r = Robot::default();
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &strict).expect("grasp");
        let before = w.clone();
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceInside, "table.n.01_1", &strict), Err(Reason::NotContainer));
        assert_eq!((w, r.held.is_some()), (before, true));
    }

    #[test]
    fn place_inside_closed_containers_per_g2() {
        let og = Rules::omnigibson();
        for (target, inside) in
            [("cabinet.n.01_1", true), ("car.n.01_1", true), ("fridge.n.01_1", false), ("ashcan.n.01_1", true)]
        {
            let mut w = world(OBJECTS, INIT);
            let mut r = Robot::default();
            run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &og).expect("grasp");
            assert_eq!(run(&mut w, &mut r, Primitive::PlaceInside, target, &og), Ok(()), "{target}");
            assert_eq!(rel(&w, "inside", "can.n.01_1", target), inside, "{target}");
            assert_eq!(r.held, None);
        }
        let mut strict = Rules::strict();
        strict.require_navigation = false;
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &strict).expect("grasp");
        assert_eq!(
            run(&mut w, &mut r, Primitive::PlaceInside, "cabinet.n.01_1", &strict),
            Err(Reason::ContainerClosed)
        );
        w.set(&Fact::Unary(Pred::OPEN, id(&w, "cabinet.n.01_1")), true);
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceInside, "cabinet.n.01_1", &strict), Ok(()));
        let mut uniform = Rules::omnigibson();
        uniform.closed_place = ClosedPlace::Inside;
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &uniform).expect("grasp");
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceInside, "fridge.n.01_1", &uniform), Ok(()));
        assert!(rel(&w, "inside", "can.n.01_1", "fridge.n.01_1"));
    }

    #[test]
    fn task_13_join_reinserts_the_camera() {
        let rules = Rules::omnigibson_for_task("13_loading_the_car");
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        run(&mut w, &mut r, Primitive::Grasp, "container.n.01_1", &rules).expect("grasp");
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceInside, "car.n.01_1", &rules), Ok(()));
        assert!(rel(&w, "inside", "digital_camera.n.01_1", "container.n.01_1"));
        assert!(rel(&w, "inside", "digital_camera.n.01_1", "car.n.01_1"), "transitively");
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        let og = Rules::omnigibson();
        run(&mut w, &mut r, Primitive::Grasp, "container.n.01_1", &og).expect("grasp");
        run(&mut w, &mut r, Primitive::PlaceInside, "car.n.01_1", &og).expect("place");
        assert!(!rel(&w, "inside", "digital_camera.n.01_1", "container.n.01_1"), "no join without the override");
    }

    #[test]
    fn grasp_leaves_contents_behind_in_omnigibson_and_carries_them_in_strict() {
        for (rules, carried) in [(Rules::omnigibson(), false), (Rules::strict(), true)] {
            let mut w = world(OBJECTS, &format!("{INIT} (inside can.n.01_1 box.n.01_1)"));
            let mut r = Robot { held: None, last_nav: w.object("box.n.01_1") };
            run(&mut w, &mut r, Primitive::Grasp, "box.n.01_1", &rules).expect("grasp");
            assert_eq!(rel(&w, "inside", "can.n.01_1", "box.n.01_1"), carried);
            assert_eq!(rel(&w, "ontop", "can.n.01_1", "floor.n.01_1"), !carried);
            if carried {
                r.last_nav = w.object("table.n.01_1");
                assert_eq!(run(&mut w, &mut r, Primitive::PlaceOnTop, "can.n.01_1", &rules), Err(Reason::OntoItself));
            }
        }
    }

    #[test]
    fn place_next_to_and_the_task_05_under_override() {
        let og = Rules::omnigibson();
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceNextTo, "table.n.01_1", &og), Err(Reason::HandEmpty));
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &og).expect("grasp");
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceNextTo, "ashcan.n.01_1", &og), Ok(()));
        assert!(rel(&w, "nextto", "can.n.01_1", "ashcan.n.01_1"));
        assert!(rel(&w, "ontop", "can.n.01_1", "floor.n.01_1"));
        let five = Rules::omnigibson_for_task("05");
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &five).expect("grasp");
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceNextTo, "table.n.01_1", &five), Ok(()));
        assert!(rel(&w, "under", "can.n.01_1", "table.n.01_1"));
        assert!(rel(&w, "ontop", "can.n.01_1", "floor.n.01_1"));
        assert!(!rel(&w, "nextto", "can.n.01_1", "ashcan.n.01_1"), "grasp cleared the old relation");
    }

    #[test]
    fn strict_places_need_navigation() {
        let strict = Rules::strict();
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot { held: None, last_nav: w.object("can.n.01_1") };
        run(&mut w, &mut r, Primitive::Grasp, "can.n.01_1", &strict).expect("grasp near");
        let before = w.clone();
        for p in [Primitive::PlaceOnTop, Primitive::PlaceNextTo, Primitive::PlaceInside] {
            assert_eq!(run(&mut w, &mut r, p, "ashcan.n.01_1", &strict), Err(Reason::OutOfReach));
        }
        assert_eq!(w, before);
        run(&mut w, &mut r, Primitive::NavigateTo, "ashcan.n.01_1", &strict).expect("nav");
        assert_eq!(run(&mut w, &mut r, Primitive::PlaceInside, "ashcan.n.01_1", &strict), Ok(()));
    }
}
