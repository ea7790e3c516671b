//! The symbolic world state (docs/simulator.md#state): scope instances with their category, the kinematic
//! relations `ontop` / `inside` / `nextto` / `under`, the room of each object, unary flags and the
//! other binary relations, built from a problem's `:init` ([`World::from_problem`]).
//!
//! A `World` is closed-world: a fact that `:init` does not state is false. Names, categories and
//! what was read from `:init` live behind an [`Arc`], so cloning a world (once per
//! episode) copies only the mutable state: one small record per object and two sorted fact sets.
//!
//! ```
//! use bddl_sim::bddl::parse_problem;
//! use bddl_sim::world::{Fact, Pred, World};
//!
//! let problem = parse_problem("(define (problem p) (:domain omnigibson)
//!     (:objects apple.n.01_1 - apple.n.01  box.n.01_1 - box.n.01  fridge.n.01_1 - fridge.n.01)
//!     (:init (inside apple.n.01_1 box.n.01_1) (inside box.n.01_1 fridge.n.01_1)
//!            (not (open fridge.n.01_1)))
//!     (:goal (and (inside ?apple.n.01_1 ?fridge.n.01_1))))")?;
//! let world = World::from_problem(&problem).expect("a consistent init");
//! let (apple, fridge) = (world.object("apple.n.01_1").unwrap(), world.object("fridge.n.01_1").unwrap());
//! assert!(world.holds(&Fact::Binary(Pred::INSIDE, apple, fridge)), "inside is transitive");
//! assert!(!world.holds(&Fact::Unary(Pred::OPEN, fridge)));
//! # Ok::<(), bddl_sim::bddl::BddlError>(())
//! ```

mod build;
mod predicate;

pub use build::WorldError;
pub use predicate::{Arity, Pred};

use crate::bddl::Atom;
use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;

/// An instance of the scope, by index (valid for the world it came from and its clones).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ObjId(u32);

impl ObjId {
    /// The index into the world's instance list.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A room type named by `inroom` (e.g. `kitchen`), by index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RoomId(u32);

/// A ground atom over a world's ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Fact {
    /// `(pred obj)` for a [`Arity::Unary`] predicate.
    Unary(Pred, ObjId),
    /// `(pred a b)` for a [`Arity::Binary`] predicate.
    Binary(Pred, ObjId, ObjId),
    /// `(inroom obj ROOM)`.
    InRoom(ObjId, RoomId),
}

/// A wildcard instance `synset_*` of `:objects` and the scope instances it stands for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Wildcard {
    /// The declared name, e.g. `table.n.02_*`.
    pub name: String,
    /// The category of its group, e.g. `table.n.02`.
    pub category: String,
    /// The scope instances it was expanded to (empty without a scope: the wildcard disappears).
    pub instances: Vec<ObjId>,
}

/// What does not change while an episode runs: names, categories, rooms, and what `:init` said.
#[derive(Debug, Default, PartialEq, Eq)]
struct Catalog {
    names: Vec<String>,
    categories: Vec<String>,
    by_name: HashMap<String, ObjId>,
    by_category: HashMap<String, Vec<ObjId>>,
    rooms: Vec<String>,
    room_by_name: HashMap<String, RoomId>,
    wildcards: Vec<Wildcard>,
    negated_init: Vec<Fact>,
    notes: Vec<String>,
}

/// The kinematic state of one object: its support, container, `under` target, `nextto` partners
/// and room.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct Placement {
    ontop: Option<ObjId>,
    inside: Option<ObjId>,
    under: Option<ObjId>,
    /// Sorted, no duplicates; the relation is stored on both partners.
    nextto: Vec<ObjId>,
    room: Option<RoomId>,
}

/// The symbolic state (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct World {
    catalog: Arc<Catalog>,
    placements: Vec<Placement>,
    /// Unary facts other than `real` (which is "not `future`").
    flags: BTreeSet<(Pred, ObjId)>,
    /// Binary facts other than the four kinematic relations.
    relations: BTreeSet<(Pred, ObjId, ObjId)>,
}

impl World {
    /// How many scope instances there are.
    pub fn len(&self) -> usize {
        self.catalog.names.len()
    }

    /// Whether the scope is empty.
    pub fn is_empty(&self) -> bool {
        self.catalog.names.is_empty()
    }

    /// Every scope instance, in declaration order (wildcard expansions last).
    pub fn instances(&self) -> impl Iterator<Item = ObjId> + '_ {
        (0..self.catalog.names.len()).filter_map(|i| u32::try_from(i).ok()).map(ObjId)
    }

    /// The scope instance called `name` (`?` already dropped), if any.
    pub fn object(&self, name: &str) -> Option<ObjId> {
        self.catalog.by_name.get(name).copied()
    }

    /// The scope instances declared with `category` (a quantifier's domain); empty if none.
    pub fn instances_of(&self, category: &str) -> &[ObjId] {
        self.catalog.by_category.get(category).map_or(&[], Vec::as_slice)
    }

    /// The name of `obj` (`"?"` for an id from another world).
    pub fn name(&self, obj: ObjId) -> &str {
        self.catalog.names.get(obj.index()).map_or("?", String::as_str)
    }

    /// The declared category of `obj` (`"?"` for an id from another world).
    pub fn category(&self, obj: ObjId) -> &str {
        self.catalog.categories.get(obj.index()).map_or("?", String::as_str)
    }

    /// The room type called `name`, if `:init` mentions it.
    pub fn room(&self, name: &str) -> Option<RoomId> {
        self.catalog.room_by_name.get(name).copied()
    }

    /// The name of a room (`"?"` for an id from another world).
    pub fn room_name(&self, room: RoomId) -> &str {
        self.catalog.rooms.get(room.0 as usize).map_or("?", String::as_str)
    }

    /// The wildcards of `:objects` with what they were expanded to.
    pub fn wildcards(&self) -> &[Wildcard] {
        &self.catalog.wildcards
    }

    /// The negative literals of `:init` (`(not (open fridge))`), as facts; they are false at start.
    pub fn negated_init(&self) -> &[Fact] {
        &self.catalog.negated_init
    }

    /// What building the world resolved silently (a second support replacing the first, a wildcard
    /// fact that expanded to nothing), in `:init` order.
    pub fn notes(&self) -> &[String] {
        &self.catalog.notes
    }

    /// Whether `obj` exists now: it is in the scope and not `future`.
    pub fn exists(&self, obj: ObjId) -> bool {
        obj.index() < self.len() && !self.flags.contains(&(Pred::FUTURE, obj))
    }

    /// What `obj` rests on.
    pub fn support(&self, obj: ObjId) -> Option<ObjId> {
        self.placements.get(obj.index()).and_then(|p| p.ontop)
    }

    /// The container `obj` is directly inside.
    pub fn container(&self, obj: ObjId) -> Option<ObjId> {
        self.placements.get(obj.index()).and_then(|p| p.inside)
    }

    /// What `obj` is under.
    pub fn above(&self, obj: ObjId) -> Option<ObjId> {
        self.placements.get(obj.index()).and_then(|p| p.under)
    }

    /// The objects `obj` is next to (sorted).
    pub fn neighbours(&self, obj: ObjId) -> &[ObjId] {
        self.placements.get(obj.index()).map_or(&[], |p| p.nextto.as_slice())
    }

    /// The room `obj` is in.
    pub fn room_of(&self, obj: ObjId) -> Option<RoomId> {
        self.placements.get(obj.index()).and_then(|p| p.room)
    }

    /// Whether a ground fact holds. False when an object does not exist (unknown id or `future`;
    /// `future` itself is the exception), or when the fact's shape does not match the predicate's
    /// arity. `inside a b` holds when b is a's container, its container's container, and so on.
    pub fn holds(&self, fact: &Fact) -> bool {
        match *fact {
            Fact::Unary(pred, obj) if pred.arity() == Arity::Unary => match pred {
                Pred::REAL => self.exists(obj),
                Pred::FUTURE => obj.index() < self.len() && self.flags.contains(&(pred, obj)),
                _ => self.exists(obj) && self.flags.contains(&(pred, obj)),
            },
            Fact::Binary(pred, a, b) if pred.arity() == Arity::Binary => {
                if !self.exists(a) || !self.exists(b) {
                    return false;
                }
                match pred {
                    Pred::ONTOP => self.support(a) == Some(b),
                    Pred::UNDER => self.above(a) == Some(b),
                    Pred::NEXTTO => self.neighbours(a).binary_search(&b).is_ok(),
                    Pred::INSIDE => self.inside_transitively(a, b),
                    _ => self.relations.contains(&(pred, a, b)),
                }
            }
            Fact::InRoom(obj, room) => self.exists(obj) && self.room_of(obj) == Some(room),
            _ => false,
        }
    }

    /// Follows the container chain from `a` (at most one step per object, so a cycle ends).
    fn inside_transitively(&self, a: ObjId, b: ObjId) -> bool {
        let mut current = a;
        for _ in 0..self.len() {
            match self.container(current) {
                Some(c) if c == b => return true,
                Some(c) => current = c,
                None => return false,
            }
        }
        false
    }

    /// Grounds an atom whose arguments are instance names (and a room name for `inroom`):
    /// `Ok(None)` when an object or room is not in the world (so the atom is false).
    pub fn ground(&self, atom: &Atom) -> Result<Option<Fact>, WorldError> {
        self.ground_with(&atom.predicate, &atom.args, |name| self.object(name))
    }

    /// [`World::ground`] with a caller-supplied object lookup (the goal evaluator resolves bound
    /// variables first).
    pub(crate) fn ground_with(
        &self,
        predicate: &str,
        args: &[String],
        lookup: impl Fn(&str) -> Option<ObjId>,
    ) -> Result<Option<Fact>, WorldError> {
        let pred = Pred::from_name(predicate).ok_or_else(|| WorldError::UnknownPredicate(predicate.to_owned()))?;
        let arity = pred.arity();
        if args.len() != arity.count() {
            return Err(WorldError::Arity { predicate: pred, expected: arity.count(), found: args.len() });
        }
        let Some(first) = lookup(&args[0]) else { return Ok(None) };
        Ok(match arity {
            Arity::Unary => Some(Fact::Unary(pred, first)),
            Arity::Binary => lookup(&args[1]).map(|second| Fact::Binary(pred, first, second)),
            Arity::Room => self.room(&args[1]).map(|room| Fact::InRoom(first, room)),
        })
    }

    /// [`World::holds`] of a ground atom by names; an unknown predicate, a wrong arity or a missing
    /// object make it false.
    pub fn holds_atom(&self, atom: &Atom) -> bool {
        matches!(self.ground(atom), Ok(Some(fact)) if self.holds(&fact))
    }

    /// Makes `fact` true or false; returns whether it applied (ids from this world, matching arity).
    ///
    /// `ontop`, `inside` and `under` keep one target per object, so setting one replaces the
    /// previous target; making one false clears it only if it is that target (for `inside`, only the
    /// direct container). `nextto` is changed on both partners. `real` is "not `future`".
    pub fn set(&mut self, fact: &Fact, value: bool) -> bool {
        let valid = |o: ObjId| o.index() < self.placements.len();
        match *fact {
            Fact::Unary(pred, obj) if pred.arity() == Arity::Unary && valid(obj) => {
                let (pred, value) = if pred == Pred::REAL { (Pred::FUTURE, !value) } else { (pred, value) };
                if value {
                    self.flags.insert((pred, obj));
                } else {
                    self.flags.remove(&(pred, obj));
                }
                true
            }
            Fact::Binary(pred, a, b) if pred.arity() == Arity::Binary && valid(a) && valid(b) => {
                match pred {
                    Pred::ONTOP => set_slot(&mut self.placements[a.index()].ontop, b, value),
                    Pred::INSIDE => set_slot(&mut self.placements[a.index()].inside, b, value),
                    Pred::UNDER => set_slot(&mut self.placements[a.index()].under, b, value),
                    Pred::NEXTTO => {
                        set_member(&mut self.placements[a.index()].nextto, b, value);
                        set_member(&mut self.placements[b.index()].nextto, a, value);
                    }
                    _ if value => {
                        self.relations.insert((pred, a, b));
                    }
                    _ => {
                        self.relations.remove(&(pred, a, b));
                    }
                }
                true
            }
            Fact::InRoom(obj, room) if valid(obj) && (room.0 as usize) < self.catalog.rooms.len() => {
                set_slot(&mut self.placements[obj.index()].room, room, value);
                true
            }
            _ => false,
        }
    }

    /// Every stored fact, in a fixed order (kinematic relations and rooms per object, then flags,
    /// then the other relations; `nextto` once per pair, `inside` direct only, no `real`).
    pub fn facts(&self) -> Vec<Fact> {
        let mut out = Vec::new();
        for (obj, p) in self.instances().zip(&self.placements) {
            out.extend(p.ontop.map(|t| Fact::Binary(Pred::ONTOP, obj, t)));
            out.extend(p.inside.map(|t| Fact::Binary(Pred::INSIDE, obj, t)));
            out.extend(p.under.map(|t| Fact::Binary(Pred::UNDER, obj, t)));
            out.extend(p.nextto.iter().filter(|&&t| t > obj).map(|&t| Fact::Binary(Pred::NEXTTO, obj, t)));
            out.extend(p.room.map(|r| Fact::InRoom(obj, r)));
        }
        out.extend(self.flags.iter().map(|&(p, o)| Fact::Unary(p, o)));
        out.extend(self.relations.iter().map(|&(p, a, b)| Fact::Binary(p, a, b)));
        out
    }

    /// A fact in BDDL syntax, e.g. `(ontop apple.n.01_1 table.n.02_1)`.
    pub fn describe(&self, fact: &Fact) -> String {
        match *fact {
            Fact::Unary(p, o) => format!("({p} {})", self.name(o)),
            Fact::Binary(p, a, b) => format!("({p} {} {})", self.name(a), self.name(b)),
            Fact::InRoom(o, r) => format!("(inroom {} {})", self.name(o), self.room_name(r)),
        }
    }
}

fn set_slot<T: PartialEq>(slot: &mut Option<T>, target: T, value: bool) {
    if value {
        *slot = Some(target);
    } else if slot.as_ref() == Some(&target) {
        *slot = None;
    }
}

fn set_member(list: &mut Vec<ObjId>, item: ObjId, value: bool) {
    match (list.binary_search(&item), value) {
        (Err(at), true) => list.insert(at, item),
        (Ok(at), false) => {
            list.remove(at);
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bddl::parse_problem;

    fn world(objects: &str, init: &str) -> World {
        let p = parse_problem(&format!(
            "(define (problem t) (:domain omnigibson) (:objects {objects}) (:init {init}) (:goal (and)))"
        ))
        .expect("test problem parses");
        World::from_problem(&p).expect("test world builds")
    }

    fn id(w: &World, name: &str) -> ObjId {
        w.object(name).expect("declared")
    }

    #[test]
    fn inside_is_transitive_through_nested_containers_only() {
        let w = world(
            "egg.n.01_1 - egg.n.01 box.n.01_1 - box.n.01 fridge.n.01_1 - fridge.n.01 table.n.01_1 - table.n.01",
            "(inside egg.n.01_1 box.n.01_1) (inside box.n.01_1 fridge.n.01_1) (ontop fridge.n.01_1 table.n.01_1)",
        );
        let (egg, bx, fridge, table) =
            (id(&w, "egg.n.01_1"), id(&w, "box.n.01_1"), id(&w, "fridge.n.01_1"), id(&w, "table.n.01_1"));
        assert!(w.holds(&Fact::Binary(Pred::INSIDE, egg, bx)));
        assert!(w.holds(&Fact::Binary(Pred::INSIDE, egg, fridge)));
        assert!(!w.holds(&Fact::Binary(Pred::INSIDE, fridge, egg)));
        assert!(!w.holds(&Fact::Binary(Pred::INSIDE, egg, table)), "ontop does not chain");
        assert!(!w.holds(&Fact::Binary(Pred::ONTOP, egg, table)), "ontop is not transitive");
    }

    #[test]
    fn an_inside_cycle_terminates() {
        let w = world("a.n.01_1 a.n.01_2 a.n.01_3 - a.n.01", "(inside a.n.01_1 a.n.01_2) (inside a.n.01_2 a.n.01_1)");
        assert!(w.holds(&Fact::Binary(Pred::INSIDE, id(&w, "a.n.01_1"), id(&w, "a.n.01_1"))));
        assert!(!w.holds(&Fact::Binary(Pred::INSIDE, id(&w, "a.n.01_1"), id(&w, "a.n.01_3"))));
    }

    #[test]
    fn nextto_is_symmetric_and_set_keeps_it_so() {
        let mut w = world("a.n.01_1 a.n.01_2 a.n.01_3 - a.n.01", "(nextto a.n.01_1 a.n.01_2)");
        let (a, b, c) = (id(&w, "a.n.01_1"), id(&w, "a.n.01_2"), id(&w, "a.n.01_3"));
        assert!(w.holds(&Fact::Binary(Pred::NEXTTO, b, a)));
        assert!(!w.holds(&Fact::Binary(Pred::NEXTTO, a, c)));
        assert!(w.set(&Fact::Binary(Pred::NEXTTO, c, a), true));
        assert_eq!(w.neighbours(a), [b, c]);
        assert!(w.set(&Fact::Binary(Pred::NEXTTO, b, a), false));
        assert!(!w.holds(&Fact::Binary(Pred::NEXTTO, a, b)));
        assert_eq!(w.facts(), [Fact::Binary(Pred::NEXTTO, a, c)]);
    }

    #[test]
    fn one_support_per_object_and_clearing_only_the_named_target() {
        let mut w = world("a.n.01_1 - a.n.01 t.n.01_1 t.n.01_2 - t.n.01", "(ontop a.n.01_1 t.n.01_1)");
        let (a, t1, t2) = (id(&w, "a.n.01_1"), id(&w, "t.n.01_1"), id(&w, "t.n.01_2"));
        w.set(&Fact::Binary(Pred::ONTOP, a, t2), true);
        assert!(!w.holds(&Fact::Binary(Pred::ONTOP, a, t1)));
        w.set(&Fact::Binary(Pred::ONTOP, a, t1), false);
        assert_eq!(w.support(a), Some(t2));
        w.set(&Fact::Binary(Pred::ONTOP, a, t2), false);
        assert_eq!(w.support(a), None);
    }

    #[test]
    fn flags_relations_and_rooms() {
        let mut w = world(
            "cab.n.01_1 - cab.n.01 plate.n.01_1 - plate.n.01 stain.n.01_1 - stain.n.01",
            "(open cab.n.01_1) (covered plate.n.01_1 stain.n.01_1) (inroom cab.n.01_1 kitchen)",
        );
        let (cab, plate, stain) = (id(&w, "cab.n.01_1"), id(&w, "plate.n.01_1"), id(&w, "stain.n.01_1"));
        assert!(w.holds(&Fact::Unary(Pred::OPEN, cab)));
        let covered = Pred::from_name("covered").unwrap();
        assert!(w.holds(&Fact::Binary(covered, plate, stain)));
        assert!(!w.holds(&Fact::Binary(covered, stain, plate)));
        let kitchen = w.room("kitchen").unwrap();
        assert!(w.holds(&Fact::InRoom(cab, kitchen)));
        assert!(!w.holds(&Fact::InRoom(plate, kitchen)));
        let snapshot = w.clone();
        w.set(&Fact::Unary(Pred::OPEN, cab), false);
        assert!(!w.holds(&Fact::Unary(Pred::OPEN, cab)));
        assert!(snapshot.holds(&Fact::Unary(Pred::OPEN, cab)), "clones are independent");
        assert_eq!(w.describe(&Fact::InRoom(cab, kitchen)), "(inroom cab.n.01_1 kitchen)");
    }

    #[test]
    fn future_objects_do_not_exist_and_real_says_so() {
        let mut w = world(
            "pie.n.01_1 - pie.n.01 oven.n.01_1 - oven.n.01",
            "(future pie.n.01_1) (inside pie.n.01_1 oven.n.01_1)",
        );
        let (pie, oven) = (id(&w, "pie.n.01_1"), id(&w, "oven.n.01_1"));
        assert!(!w.exists(pie));
        assert!(!w.holds(&Fact::Unary(Pred::REAL, pie)));
        assert!(w.holds(&Fact::Unary(Pred::FUTURE, pie)));
        assert!(!w.holds(&Fact::Binary(Pred::INSIDE, pie, oven)), "atoms on missing objects are false");
        w.set(&Fact::Unary(Pred::REAL, pie), true);
        assert!(w.holds(&Fact::Binary(Pred::INSIDE, pie, oven)));
        assert!(w.holds(&Fact::Unary(Pred::REAL, oven)));
    }

    #[test]
    fn malformed_queries_are_false_not_panics() {
        let mut w = world("a.n.01_1 - a.n.01", "(open a.n.01_1)");
        let a = id(&w, "a.n.01_1");
        let ghost = ObjId(99);
        assert!(!w.holds(&Fact::Unary(Pred::ONTOP, a)), "arity mismatch");
        assert!(!w.holds(&Fact::Binary(Pred::OPEN, a, a)));
        assert!(!w.holds(&Fact::Unary(Pred::OPEN, ghost)));
        assert!(!w.holds(&Fact::Binary(Pred::ONTOP, a, ghost)));
        assert!(!w.set(&Fact::Binary(Pred::ONTOP, a, ghost), true));
        assert!(!w.set(&Fact::InRoom(a, RoomId(7)), true));
        assert_eq!(w.name(ghost), "?");
        let atom =
            |p: &str, args: &[&str]| Atom { predicate: p.into(), args: args.iter().map(|s| (*s).into()).collect() };
        assert!(w.holds_atom(&atom("open", &["a.n.01_1"])));
        assert!(!w.holds_atom(&atom("open", &["b.n.01_1"])));
        assert!(!w.holds_atom(&atom("levitating", &["a.n.01_1"])));
        assert!(!w.holds_atom(&atom("inroom", &["a.n.01_1", "attic"])));
        assert_eq!(
            w.ground(&atom("open", &["a.n.01_1", "a.n.01_1"])).map(|_| ()),
            Err(WorldError::Arity { predicate: Pred::OPEN, expected: 1, found: 2 })
        );
    }
}
