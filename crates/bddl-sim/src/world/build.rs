//! Building a [`World`] from a problem's `:objects` and `:init`.

use super::{Arity, Catalog, Fact, ObjId, Placement, Pred, RoomId, Wildcard, World};
use crate::bddl::{Literal, Problem, instance_synset, is_wildcard};
use std::collections::BTreeSet;
use std::sync::Arc;

/// Why a world could not be built from a problem (or an atom could not be grounded).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WorldError {
    /// A predicate outside bddl's `domain_omnigibson.bddl` (plus `sliced`, `diced`).
    #[error("unknown predicate `{0}`")]
    UnknownPredicate(String),
    /// A known predicate with the wrong number of arguments.
    #[error("`{predicate}` takes {expected} argument(s), found {found}")]
    Arity {
        /// The predicate.
        predicate: Pred,
        /// What it takes.
        expected: usize,
        /// What the atom had.
        found: usize,
    },
    /// An `:init` literal names an object that `:objects` does not declare.
    #[error("`:init` literal {literal} names `{name}`, which `:objects` does not declare")]
    Undeclared {
        /// 0-based index of the literal in `:init`.
        literal: usize,
        /// The name.
        name: String,
    },
    /// One instance declared under two categories.
    #[error("`{name}` is declared as both `{first}` and `{second}`")]
    TwoCategories {
        /// The instance.
        name: String,
        /// Its first category.
        first: String,
        /// The other one.
        second: String,
    },
    /// A scope name that is neither declared nor an expansion of a declared wildcard.
    #[error("scope name `{0}` is neither declared in `:objects` nor matched by a `synset_*` wildcard")]
    NotInProblem(String),
    /// More instances or rooms than ids can number.
    #[error("too many instances or rooms")]
    TooLarge,
}

impl World {
    /// The world of `problem`'s `:init`, over the declared instances. Wildcards (`table.n.02_*`)
    /// expand to nothing here (see [`World::from_problem_with_scope`]), so their facts vanish.
    pub fn from_problem(problem: &Problem) -> Result<World, WorldError> {
        build(problem, &[])
    }

    /// The world of `problem`'s `:init` over an explicit scope, e.g. the key set of a run's
    /// `mapping.json` (OmniGibson's `inst_to_name`). Declared instances are always in the scope;
    /// every other scope name must be an expansion of a wildcard (`tree.n.01_7` for `tree.n.01_*`):
    /// it gets the wildcard's category and every `:init` fact stated about the wildcard. Names
    /// ending in `_*` are skipped.
    pub fn from_problem_with_scope<'a>(
        problem: &Problem,
        scope: impl IntoIterator<Item = &'a str>,
    ) -> Result<World, WorldError> {
        let scope: Vec<&str> = scope.into_iter().collect();
        build(problem, &scope)
    }
}

/// An object argument of an `:init` literal: one instance, or a wildcard's expansions.
enum Resolved {
    One(ObjId),
    Wildcard(usize),
}

fn build(problem: &Problem, scope: &[&str]) -> Result<World, WorldError> {
    let mut catalog = Catalog::default();
    for (name, category) in problem.instances() {
        if is_wildcard(name) {
            if !catalog.wildcards.iter().any(|w| w.name == name) {
                catalog.wildcards.push(Wildcard {
                    name: name.to_owned(),
                    category: category.to_owned(),
                    instances: Vec::new(),
                });
            }
        } else {
            add_instance(&mut catalog, name, category)?;
        }
    }
    for &name in scope {
        if is_wildcard(name) || catalog.by_name.contains_key(name) {
            continue;
        }
        let synset = instance_synset(name);
        let Some(w) = catalog.wildcards.iter().position(|w| instance_synset(&w.name) == synset) else {
            return Err(WorldError::NotInProblem(name.to_owned()));
        };
        let category = catalog.wildcards[w].category.clone();
        let id = add_instance(&mut catalog, name, &category)?;
        catalog.wildcards[w].instances.push(id);
    }

    let mut world = World {
        placements: vec![Placement::default(); catalog.names.len()],
        catalog: Arc::new(Catalog::default()),
        flags: BTreeSet::new(),
        relations: BTreeSet::new(),
    };
    for (index, literal) in problem.init.iter().enumerate() {
        apply(&mut world, &mut catalog, index, literal)?;
    }
    world.catalog = Arc::new(catalog);
    Ok(world)
}

fn add_instance(catalog: &mut Catalog, name: &str, category: &str) -> Result<ObjId, WorldError> {
    if let Some(&id) = catalog.by_name.get(name) {
        let first = &catalog.categories[id.index()];
        if first != category {
            return Err(WorldError::TwoCategories {
                name: name.to_owned(),
                first: first.clone(),
                second: category.to_owned(),
            });
        }
        return Ok(id);
    }
    let id = ObjId(u32::try_from(catalog.names.len()).map_err(|_| WorldError::TooLarge)?);
    catalog.names.push(name.to_owned());
    catalog.categories.push(category.to_owned());
    catalog.by_name.insert(name.to_owned(), id);
    catalog.by_category.entry(category.to_owned()).or_default().push(id);
    Ok(id)
}

fn intern_room(catalog: &mut Catalog, name: &str) -> Result<RoomId, WorldError> {
    if let Some(&id) = catalog.room_by_name.get(name) {
        return Ok(id);
    }
    let id = RoomId(u32::try_from(catalog.rooms.len()).map_err(|_| WorldError::TooLarge)?);
    catalog.rooms.push(name.to_owned());
    catalog.room_by_name.insert(name.to_owned(), id);
    Ok(id)
}

fn resolve(catalog: &Catalog, literal: usize, name: &str) -> Result<Resolved, WorldError> {
    if let Some(&id) = catalog.by_name.get(name) {
        return Ok(Resolved::One(id));
    }
    if let Some(w) = catalog.wildcards.iter().position(|w| w.name == name) {
        return Ok(Resolved::Wildcard(w));
    }
    Err(WorldError::Undeclared { literal, name: name.to_owned() })
}

fn expand(catalog: &Catalog, r: &Resolved) -> Vec<ObjId> {
    match r {
        Resolved::One(id) => vec![*id],
        Resolved::Wildcard(w) => catalog.wildcards[*w].instances.clone(),
    }
}

/// Applies one `:init` literal (to every expansion of a wildcard argument).
fn apply(world: &mut World, catalog: &mut Catalog, index: usize, literal: &Literal) -> Result<(), WorldError> {
    let atom = &literal.atom;
    let pred = Pred::from_name(&atom.predicate).ok_or_else(|| WorldError::UnknownPredicate(atom.predicate.clone()))?;
    let arity = pred.arity();
    if atom.args.len() != arity.count() {
        return Err(WorldError::Arity { predicate: pred, expected: arity.count(), found: atom.args.len() });
    }
    let first = resolve(catalog, index, &atom.args[0])?;
    let facts: Vec<Fact> = match arity {
        Arity::Unary => expand(catalog, &first).into_iter().map(|o| Fact::Unary(pred, o)).collect(),
        Arity::Room => {
            let room = intern_room(catalog, &atom.args[1])?;
            expand(catalog, &first).into_iter().map(|o| Fact::InRoom(o, room)).collect()
        }
        Arity::Binary => {
            let second = expand(catalog, &resolve(catalog, index, &atom.args[1])?);
            let firsts = expand(catalog, &first);
            firsts.iter().flat_map(|&a| second.iter().map(move |&b| Fact::Binary(pred, a, b))).collect()
        }
    };
    if facts.is_empty() {
        catalog.notes.push(format!(
            "`:init` literal {index} `({} {})` names a wildcard with no scope instances; dropped",
            atom.predicate,
            atom.args.join(" ")
        ));
    }
    for fact in facts {
        if literal.positive {
            if let Fact::Binary(p @ (Pred::ONTOP | Pred::INSIDE | Pred::UNDER), a, b) = fact {
                let slot = match p {
                    Pred::ONTOP => world.placements[a.index()].ontop,
                    Pred::INSIDE => world.placements[a.index()].inside,
                    _ => world.placements[a.index()].under,
                };
                if let Some(old) = slot.filter(|&old| old != b) {
                    catalog.notes.push(format!(
                        "`:init` literal {index}: `({p} {} {})` replaces `({p} {} {})` (one target per object)",
                        catalog.names[a.index()],
                        catalog.names[b.index()],
                        catalog.names[a.index()],
                        catalog.names[old.index()],
                    ));
                }
            }
        } else {
            catalog.negated_init.push(fact);
        }
        set_during_build(world, catalog, &fact, literal.positive);
    }
    Ok(())
}

/// [`World::set`] while the catalog is still being built (the world's own catalog is a placeholder,
/// so room ids are checked against the one being built).
fn set_during_build(world: &mut World, catalog: &Catalog, fact: &Fact, value: bool) {
    match *fact {
        Fact::InRoom(obj, room) if (room.0 as usize) < catalog.rooms.len() => {
            if let Some(p) = world.placements.get_mut(obj.index()) {
                super::set_slot(&mut p.room, room, value);
            }
        }
        _ => {
            world.set(fact, value);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bddl::parse_problem;

    fn problem(objects: &str, init: &str) -> Problem {
        parse_problem(&format!(
            "(define (problem t) (:domain omnigibson) (:objects {objects}) (:init {init}) (:goal (and)))"
        ))
        .expect("test problem parses")
    }

    #[test]
    fn declared_instances_get_their_category() {
        let p = problem("a.n.01_1 a.n.01_2 - a.n.01 b.n.01_1 - b.n.01", "(ontop a.n.01_1 b.n.01_1)");
        let w = World::from_problem(&p).unwrap();
        assert_eq!(w.len(), 3);
        assert_eq!(w.instances_of("a.n.01").len(), 2);
        assert_eq!(w.category(w.object("b.n.01_1").unwrap()), "b.n.01");
        assert!(w.instances_of("c.n.01").is_empty());
    }

    #[test]
    fn wildcards_vanish_without_a_scope_and_expand_with_one() {
        let p = problem(
            "tree.n.01_1 tree.n.01_* - tree.n.01 egg.n.01_1 - egg.n.01",
            "(inroom tree.n.01_1 garden) (inroom tree.n.01_* garden) (nextto egg.n.01_1 tree.n.01_*)",
        );
        let w = World::from_problem(&p).unwrap();
        assert_eq!(w.instances_of("tree.n.01").len(), 1);
        assert_eq!(w.notes().len(), 2, "{:?}", w.notes());
        assert!(w.object("tree.n.01_*").is_none());

        let w =
            World::from_problem_with_scope(&p, ["tree.n.01_1", "tree.n.01_2", "tree.n.01_3", "egg.n.01_1"]).unwrap();
        assert_eq!(w.instances_of("tree.n.01").len(), 3);
        assert_eq!(w.wildcards()[0].instances.len(), 2);
        let (t2, egg) = (w.object("tree.n.01_2").unwrap(), w.object("egg.n.01_1").unwrap());
        assert!(w.holds_atom(&crate::bddl::Atom {
            predicate: "inroom".into(),
            args: vec!["tree.n.01_3".into(), "garden".into()]
        }));
        assert!(w.holds(&Fact::Binary(Pred::NEXTTO, t2, egg)));
        assert!(!w.holds(&Fact::Binary(Pred::NEXTTO, w.object("tree.n.01_1").unwrap(), egg)));
        assert!(w.notes().is_empty());
    }

    #[test]
    fn scope_names_must_come_from_the_problem() {
        let p = problem("tree.n.01_1 tree.n.01_* - tree.n.01", "(inroom tree.n.01_1 garden)");
        assert_eq!(
            World::from_problem_with_scope(&p, ["rock.n.01_1"]),
            Err(WorldError::NotInProblem("rock.n.01_1".into()))
        );
        assert!(World::from_problem_with_scope(&p, ["tree.n.01_*", "tree.n.01_1"]).is_ok());
    }

    #[test]
    fn bad_init_literals_are_errors() {
        let unknown = problem("a.n.01_1 - a.n.01", "(levitating a.n.01_1)");
        assert_eq!(World::from_problem(&unknown), Err(WorldError::UnknownPredicate("levitating".into())));
        let arity = problem("a.n.01_1 - a.n.01", "(ontop a.n.01_1)");
        assert!(matches!(World::from_problem(&arity), Err(WorldError::Arity { expected: 2, found: 1, .. })));
        let undeclared = problem("a.n.01_1 - a.n.01", "(open a.n.01_1) (open b.n.01_1)");
        assert_eq!(
            World::from_problem(&undeclared),
            Err(WorldError::Undeclared { literal: 1, name: "b.n.01_1".into() })
        );
        let twice = problem("a.n.01_1 - a.n.01 a.n.01_1 - b.n.01", "(open a.n.01_1)");
        assert!(matches!(World::from_problem(&twice), Err(WorldError::TwoCategories { .. })));
        let same_twice = problem("a.n.01_1 - a.n.01 a.n.01_1 - a.n.01", "(open a.n.01_1)");
        assert_eq!(World::from_problem(&same_twice).map(|w| w.len()), Ok(1));
    }

    #[test]
    fn a_second_support_replaces_the_first_with_a_note() {
        let p = problem(
            "steak.n.01_1 steak.n.01_2 - steak.n.01 shelf.n.01_1 - shelf.n.01",
            "(ontop steak.n.01_1 shelf.n.01_1) (ontop steak.n.01_1 steak.n.01_2)",
        );
        let w = World::from_problem(&p).unwrap();
        let (s1, s2) = (w.object("steak.n.01_1").unwrap(), w.object("steak.n.01_2").unwrap());
        assert_eq!(w.support(s1), Some(s2));
        assert_eq!(w.notes().len(), 1);
    }

    #[test]
    fn negative_literals_are_kept_and_false() {
        let p = problem("radio.n.01_1 - radio.n.01", "(not (toggled_on radio.n.01_1)) (inroom radio.n.01_1 kitchen)");
        let w = World::from_problem(&p).unwrap();
        let radio = w.object("radio.n.01_1").unwrap();
        assert_eq!(w.negated_init(), [Fact::Unary(Pred::TOGGLED_ON, radio)]);
        assert!(!w.holds(&w.negated_init()[0]));
        assert_eq!(w.room_of(radio).map(|r| w.room_name(r)), Some("kitchen"));
    }
}
