//! The predicates a [`World`](super::World) knows: bddl 3.6.0's `domain_omnigibson.bddl` list plus
//! `sliced` / `diced` (which bddl's goal evaluation also knows), each with its arity.

use serde::{Deserialize, Serialize};

/// What a predicate's arguments are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Arity {
    /// `(pred obj)`.
    Unary,
    /// `(pred obj obj)`.
    Binary,
    /// `(inroom obj ROOM)`: an object and a bare room type such as `kitchen`.
    Room,
}

impl Arity {
    /// How many arguments an atom of this arity takes.
    pub fn count(self) -> usize {
        match self {
            Arity::Unary => 1,
            Arity::Binary | Arity::Room => 2,
        }
    }
}

/// A known predicate, by its index in the table (cheap to copy, compare and store).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Pred(u8);

/// Name and arity of every known predicate; [`Pred`] indexes this table.
const TABLE: [(&str, Arity); 28] = [
    ("ontop", Arity::Binary),
    ("inside", Arity::Binary),
    ("nextto", Arity::Binary),
    ("under", Arity::Binary),
    ("inroom", Arity::Room),
    ("open", Arity::Unary),
    ("toggled_on", Arity::Unary),
    ("cooked", Arity::Unary),
    ("frozen", Arity::Unary),
    ("folded", Arity::Unary),
    ("unfolded", Arity::Unary),
    ("hot", Arity::Unary),
    ("on_fire", Arity::Unary),
    ("future", Arity::Unary),
    ("real", Arity::Unary),
    ("broken", Arity::Unary),
    ("sliced", Arity::Unary),
    ("diced", Arity::Unary),
    ("saturated", Arity::Binary),
    ("covered", Arity::Binary),
    ("filled", Arity::Binary),
    ("contains", Arity::Binary),
    ("touching", Arity::Binary),
    ("overlaid", Arity::Binary),
    ("attached", Arity::Binary),
    ("draped", Arity::Binary),
    ("insource", Arity::Binary),
    ("grasped", Arity::Binary),
];

impl Pred {
    /// `ontop a b`: a rests on b (one support per object).
    pub const ONTOP: Pred = Pred(0);
    /// `inside a b`: a is in container b (one direct container per object; queries are transitive).
    pub const INSIDE: Pred = Pred(1);
    /// `nextto a b`: symmetric.
    pub const NEXTTO: Pred = Pred(2);
    /// `under a b`: a is below b (one per object).
    pub const UNDER: Pred = Pred(3);
    /// `inroom a ROOM`.
    pub const INROOM: Pred = Pred(4);
    /// `open a`.
    pub const OPEN: Pred = Pred(5);
    /// `toggled_on a`.
    pub const TOGGLED_ON: Pred = Pred(6);
    /// `future a`: a does not exist yet (it is made by a transition).
    pub const FUTURE: Pred = Pred(13);
    /// `real a`: a exists (derived, never stored).
    pub const REAL: Pred = Pred(14);

    /// The predicate called `name` (lower case, as the parser stores it), if known.
    pub fn from_name(name: &str) -> Option<Pred> {
        TABLE.iter().position(|(n, _)| *n == name).and_then(|i| u8::try_from(i).ok()).map(Pred)
    }

    /// Its name, e.g. `ontop`.
    pub fn name(self) -> &'static str {
        TABLE.get(usize::from(self.0)).map_or("?", |(n, _)| n)
    }

    /// Its arity.
    pub fn arity(self) -> Arity {
        TABLE.get(usize::from(self.0)).map_or(Arity::Unary, |(_, a)| *a)
    }

    /// Every known predicate, in table order.
    pub fn all() -> impl Iterator<Item = Pred> {
        (0..TABLE.len()).filter_map(|i| u8::try_from(i).ok()).map(Pred)
    }
}

impl std::fmt::Display for Pred {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_constants_match() {
        for p in Pred::all() {
            assert_eq!(Pred::from_name(p.name()), Some(p));
        }
        assert_eq!(Pred::all().count(), TABLE.len());
        let named = [
            (Pred::ONTOP, "ontop"),
            (Pred::INSIDE, "inside"),
            (Pred::NEXTTO, "nextto"),
            (Pred::UNDER, "under"),
            (Pred::INROOM, "inroom"),
            (Pred::OPEN, "open"),
            (Pred::TOGGLED_ON, "toggled_on"),
            (Pred::FUTURE, "future"),
            (Pred::REAL, "real"),
        ];
        for (p, n) in named {
            assert_eq!(p.name(), n);
        }
        assert_eq!(Pred::from_name("levitating"), None);
    }

    #[test]
    fn arities_follow_the_domain_file() {
        assert_eq!(Pred::ONTOP.arity(), Arity::Binary);
        assert_eq!(Pred::OPEN.arity(), Arity::Unary);
        assert_eq!(Pred::INROOM.arity(), Arity::Room);
        assert_eq!(Pred::from_name("covered").map(Pred::arity), Some(Arity::Binary));
        assert_eq!(Arity::Room.count(), 2);
    }
}
