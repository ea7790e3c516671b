//! The typed form of a BDDL problem file.
//!
//! Names are stored lower-cased, as bddl reads them. A leading `?` is dropped from quantifier
//! variables and from atom arguments (bddl's `strip("?")` / `lstrip("?")`), so `?ashcan.n.01_1` and
//! `ashcan.n.01_1` are the same argument; whether an argument is a bound variable or an instance is
//! decided when it is evaluated, by looking it up in the scope.

use super::lexer::Pos;
use serde::{Deserialize, Serialize};

/// A parsed problem file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Problem {
    /// The name in `(problem NAME)`, e.g. `loading_the_car-0`.
    pub name: String,
    /// The name in `(:domain DOMAIN)`, normally `omnigibson`.
    pub domain: String,
    /// The `:objects` groups in source order.
    pub objects: Vec<ObjectGroup>,
    /// The `:init` literals in source order.
    pub init: Vec<Literal>,
    /// The first expression after `:goal` (bddl reads no other).
    pub goal: Formula,
    /// What the parser skipped the way bddl does (see [`Ignored`]), in source order.
    pub ignored: Vec<Ignored>,
}

impl Problem {
    /// The goal conditions bddl reports on (`satisfied` / `unsatisfied` indices): the children of
    /// a top-level `(and …)`, otherwise the goal itself.
    pub fn goal_conditions(&self) -> &[Formula] {
        match &self.goal {
            Formula::And(children) => children,
            other => std::slice::from_ref(other),
        }
    }

    /// Every declared instance with its category, in source order (wildcards included).
    pub fn instances(&self) -> impl Iterator<Item = (&str, &str)> {
        self.objects.iter().flat_map(|g| g.instances.iter().map(|i| (i.as_str(), g.category.as_str())))
    }
}

/// `inst_1 inst_2 - category`: instances that share a category.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObjectGroup {
    /// The synset after `-`, e.g. `can__of__soda.n.01`.
    pub category: String,
    /// The names before `-`, e.g. `can__of__soda.n.01_1`, or a wildcard `table.n.02_*`.
    pub instances: Vec<String>,
}

/// A ground fact of `:init`: an atom or its negation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Literal {
    /// `false` for `(not (…))`.
    pub positive: bool,
    /// The fact.
    pub atom: Atom,
}

/// `(predicate arg…)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Atom {
    /// The predicate, e.g. `ontop`.
    pub predicate: String,
    /// The arguments with any leading `?` dropped (at least one).
    pub args: Vec<String>,
}

/// `(?variable - category)`: a quantified variable and the synset it ranges over.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Binder {
    /// The variable without its `?`, e.g. `can__of__soda.n.01`.
    pub variable: String,
    /// The synset whose instances it ranges over.
    pub category: String,
}

/// A goal formula.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Formula {
    /// `(predicate arg…)`.
    Atom(Atom),
    /// `(not e)`.
    Not(Box<Formula>),
    /// `(and e…)`: all hold (empty: true).
    And(Vec<Formula>),
    /// `(or e…)`: one holds (empty: false).
    Or(Vec<Formula>),
    /// `(imply a b)` = `not a or b`.
    Imply(Box<Formula>, Box<Formula>),
    /// `(forall (?v - S) e)`.
    ForAll {
        /// The variable.
        binder: Binder,
        /// The body.
        body: Box<Formula>,
    },
    /// `(exists (?v - S) e)`.
    Exists {
        /// The variable.
        binder: Binder,
        /// The body.
        body: Box<Formula>,
    },
    /// `(forn (N) (?v - S) e)`: the body holds for exactly `count` instances.
    ForN {
        /// N.
        count: u32,
        /// The variable.
        binder: Binder,
        /// The body.
        body: Box<Formula>,
    },
    /// `(forpairs (?a - S1) (?b - S2) e)`.
    ForPairs {
        /// The first variable (rows).
        first: Binder,
        /// The second variable (columns).
        second: Binder,
        /// The body.
        body: Box<Formula>,
    },
    /// `(fornpairs (N) (?a - S1) (?b - S2) e)`.
    ForNPairs {
        /// N.
        count: u32,
        /// The first variable (rows).
        first: Binder,
        /// The second variable (columns).
        second: Binder,
        /// The body.
        body: Box<Formula>,
    },
}

/// Something bddl reads past without a word, kept so callers can flag it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ignored {
    /// Where it starts.
    pub pos: Pos,
    /// What it is, e.g. "goal expression after the first" or "top-level item `\`".
    pub what: String,
}

/// The synset of an instance name: everything before the last `_` (`can__of__soda.n.01_2` →
/// `can__of__soda.n.01`, `table.n.02_*` → `table.n.02`); a name without `_` is returned whole.
pub fn instance_synset(instance: &str) -> &str {
    instance.rsplit_once('_').map_or(instance, |(synset, _)| synset)
}

/// Whether an instance name is a wildcard `synset_*` ("any further scene objects of this synset").
pub fn is_wildcard(instance: &str) -> bool {
    instance.ends_with("_*")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn atom(p: &str, args: &[&str]) -> Formula {
        Formula::Atom(Atom { predicate: p.into(), args: args.iter().map(|s| (*s).into()).collect() })
    }

    fn problem(goal: Formula) -> Problem {
        Problem { name: "p".into(), domain: "d".into(), objects: vec![], init: vec![], goal, ignored: vec![] }
    }

    #[test]
    fn synset_is_everything_before_the_last_underscore() {
        assert_eq!(instance_synset("can__of__soda.n.01_2"), "can__of__soda.n.01");
        assert_eq!(instance_synset("radio_receiver.n.01_1"), "radio_receiver.n.01");
        assert_eq!(instance_synset("table.n.02_*"), "table.n.02");
        assert_eq!(instance_synset("kitchen"), "kitchen");
    }

    #[test]
    fn wildcards_end_in_underscore_star() {
        assert!(is_wildcard("tree.n.01_*"));
        assert!(!is_wildcard("tree.n.01_1"));
    }

    #[test]
    fn goal_conditions_split_a_top_level_and_only() {
        let a = atom("open", &["x"]);
        assert_eq!(problem(Formula::And(vec![a.clone(), a.clone()])).goal_conditions().len(), 2);
        assert_eq!(problem(a.clone()).goal_conditions(), std::slice::from_ref(&a));
        let nested = Formula::Not(Box::new(Formula::And(vec![a.clone(), a])));
        assert_eq!(problem(nested).goal_conditions().len(), 1);
    }

    #[test]
    fn instances_pair_names_with_categories() {
        let mut p = problem(Formula::And(vec![]));
        p.objects = vec![
            ObjectGroup {
                category: "floor.n.01".into(),
                instances: vec!["floor.n.01_1".into(), "floor.n.01_2".into()],
            },
            ObjectGroup { category: "agent.n.01".into(), instances: vec!["agent.n.01_1".into()] },
        ];
        let all: Vec<_> = p.instances().collect();
        assert_eq!(
            all,
            [("floor.n.01_1", "floor.n.01"), ("floor.n.01_2", "floor.n.01"), ("agent.n.01_1", "agent.n.01")]
        );
    }
}
