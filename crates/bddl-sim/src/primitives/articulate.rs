//! OPEN, CLOSE, TOGGLE_ON and TOGGLE_OFF: hand empty, the right affordance, then a flag.

use super::kinematics::{Ctx, check_reach};
use super::{Reason, Robot};
use crate::world::{Fact, Pred, World};

/// The empty-hand precondition.
fn hand_empty(world: &World, robot: &Robot) -> Result<(), Reason> {
    match robot.held {
        Some(h) => Err(Reason::Holding(world.name(h).to_owned())),
        None => Ok(()),
    }
}

/// OPEN (`open = true`) or CLOSE; already in that state → no-op SUCCESS. A CLOSE under
/// [`super::Rules::close_all_matching`] also closes every instance whose name contains the pattern.
pub(crate) fn open_close(world: &mut World, robot: &Robot, ctx: &Ctx<'_>, open: bool) -> Result<(), Reason> {
    hand_empty(world, robot)?;
    if !ctx.rules.affordances.openable(world, ctx.obj) {
        return Err(Reason::NotOpenable);
    }
    check_reach(world, robot, ctx)?;
    world.set(&Fact::Unary(Pred::OPEN, ctx.obj), open);
    if !open && let Some(pattern) = &ctx.rules.close_all_matching {
        let all: Vec<_> = world.instances().filter(|&o| world.name(o).contains(pattern.as_str())).collect();
        for o in all {
            world.set(&Fact::Unary(Pred::OPEN, o), false);
        }
    }
    Ok(())
}

/// TOGGLE_ON (`on = true`) or TOGGLE_OFF; already in that state → no-op SUCCESS.
pub(crate) fn toggle(world: &mut World, robot: &Robot, ctx: &Ctx<'_>, on: bool) -> Result<(), Reason> {
    hand_empty(world, robot)?;
    if !ctx.rules.affordances.toggleable(world, ctx.obj) {
        return Err(Reason::NotToggleable);
    }
    check_reach(world, robot, ctx)?;
    world.set(&Fact::Unary(Pred::TOGGLED_ON, ctx.obj), on);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::{Primitive, Rules};
    use super::*;

    const OBJECTS: &str = "cabinet.n.01_1 cabinet.n.01_2 - cabinet.n.01 toy_box.n.01_1 - toy_box.n.01
        radio_receiver.n.01_1 - radio_receiver.n.01 apple.n.01_1 - apple.n.01 table.n.02_1 - table.n.02";
    const INIT: &str = "(open cabinet.n.01_2) (not (toggled_on radio_receiver.n.01_1))
        (ontop radio_receiver.n.01_1 table.n.02_1)";

    #[test]
    fn open_and_close_need_an_empty_hand_and_an_openable() {
        for rules in [Rules::omnigibson(), Rules::strict()] {
            let mut w = world(OBJECTS, INIT);
            let mut r = Robot { held: None, last_nav: w.object("cabinet.n.01_1") };
            assert_eq!(run(&mut w, &mut r, Primitive::Open, "cabinet.n.01_1", &rules), Ok(()));
            assert!(flag(&w, "open", "cabinet.n.01_1"));
            assert_eq!(run(&mut w, &mut r, Primitive::Open, "cabinet.n.01_1", &rules), Ok(()), "no-op");
            assert_eq!(run(&mut w, &mut r, Primitive::Close, "cabinet.n.01_1", &rules), Ok(()));
            assert!(!flag(&w, "open", "cabinet.n.01_1"));
            assert!(flag(&w, "open", "cabinet.n.01_2"), "no close-all by default");
            r.last_nav = w.object("toy_box.n.01_1");
            assert_eq!(run(&mut w, &mut r, Primitive::Open, "toy_box.n.01_1", &rules), Err(Reason::NotOpenable));
            let mut holding = Robot { held: w.object("apple.n.01_1"), last_nav: w.object("cabinet.n.01_1") };
            let before = w.clone();
            assert_eq!(
                run(&mut w, &mut holding, Primitive::Open, "cabinet.n.01_1", &rules),
                Err(Reason::Holding("apple.n.01_1".into()))
            );
            assert_eq!(w, before);
        }
    }

    #[test]
    fn strict_open_needs_navigation() {
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        assert_eq!(run(&mut w, &mut r, Primitive::Open, "cabinet.n.01_1", &Rules::strict()), Err(Reason::OutOfReach));
        assert_eq!(run(&mut w, &mut r, Primitive::Open, "cabinet.n.01_1", &Rules::omnigibson()), Ok(()));
    }

    #[test]
    fn close_all_cabinets_override() {
        let rules = Rules::omnigibson_for_task("02_putting_away_Halloween_decorations");
        let mut w = world(OBJECTS, INIT);
        let mut r = Robot::default();
        run(&mut w, &mut r, Primitive::Open, "cabinet.n.01_1", &rules).expect("open");
        assert_eq!(run(&mut w, &mut r, Primitive::Close, "cabinet.n.01_1", &rules), Ok(()));
        assert!(!flag(&w, "open", "cabinet.n.01_2"));
    }

    #[test]
    fn toggles() {
        for rules in [Rules::omnigibson(), Rules::strict()] {
            let mut w = world(OBJECTS, INIT);
            let mut r = Robot { held: None, last_nav: w.object("table.n.02_1") };
            assert_eq!(run(&mut w, &mut r, Primitive::ToggleOn, "radio_receiver.n.01_1", &rules), Ok(()));
            assert!(flag(&w, "toggled_on", "radio_receiver.n.01_1"));
            assert_eq!(run(&mut w, &mut r, Primitive::ToggleOn, "radio_receiver.n.01_1", &rules), Ok(()));
            assert_eq!(run(&mut w, &mut r, Primitive::ToggleOff, "radio_receiver.n.01_1", &rules), Ok(()));
            assert!(!flag(&w, "toggled_on", "radio_receiver.n.01_1"));
            r.last_nav = w.object("apple.n.01_1");
            assert_eq!(run(&mut w, &mut r, Primitive::ToggleOn, "apple.n.01_1", &rules), Err(Reason::NotToggleable));
            r.held = w.object("apple.n.01_1");
            assert_eq!(
                run(&mut w, &mut r, Primitive::ToggleOff, "radio_receiver.n.01_1", &rules),
                Err(Reason::Holding("apple.n.01_1".into()))
            );
        }
    }
}
