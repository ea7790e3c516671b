//! Tokens → S-expressions (iterative, at most [`MAX_DEPTH`] nested lists) → [`Problem`].
//!
//! The second stage recurses over the S-expression tree, whose depth the first stage has bounded,
//! so no input can overflow the stack.

use super::ast::{Atom, Binder, Formula, Ignored, Literal, ObjectGroup, Problem};
use super::lexer::{Pos, TokenKind, end_pos, tokenize};

/// The deepest list nesting accepted. The shipped problem files nest at most about a dozen levels.
pub const MAX_DEPTH: usize = 128;

/// A syntax error: where, what the parser expected there, and what it found instead.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{pos}: expected {expected}, found {found}")]
pub struct BddlError {
    /// 1-based line and column of the offending token (or of the end of input).
    pub pos: Pos,
    /// What would have been accepted, e.g. "`)` closing the `(` at 3:5".
    pub expected: String,
    /// What was there, e.g. "end of input", "`forall`", "a list".
    pub found: String,
}

fn err<T>(pos: Pos, expected: impl Into<String>, found: impl Into<String>) -> Result<T, BddlError> {
    Err(BddlError { pos, expected: expected.into(), found: found.into() })
}

/// Parses a BDDL problem file (see the [module docs](super) for what is accepted).
pub fn parse_problem(text: &str) -> Result<Problem, BddlError> {
    problem(read(text)?)
}

// ---------------------------------------------------------------------------------------------
// Stage 1: S-expressions

/// A word or a parenthesised list.
#[derive(Debug)]
enum Sexp {
    Word { text: String, pos: Pos },
    List { items: Vec<Sexp>, pos: Pos, end: Pos },
}

impl Sexp {
    fn pos(&self) -> Pos {
        match self {
            Sexp::Word { pos, .. } | Sexp::List { pos, .. } => *pos,
        }
    }

    fn word(&self) -> Option<&str> {
        match self {
            Sexp::Word { text, .. } => Some(text),
            Sexp::List { .. } => None,
        }
    }

    /// How an error message names this item.
    fn describe(&self) -> String {
        match self {
            Sexp::Word { text, .. } => quote(text),
            Sexp::List { items, .. } => match items.first().and_then(Sexp::word) {
                Some(head) => format!("a list `({head} …)`"),
                None => "a list".to_owned(),
            },
        }
    }
}

/// A word in backticks, cut to 40 characters.
fn quote(text: &str) -> String {
    if text.chars().count() > 40 {
        format!("`{}…`", text.chars().take(40).collect::<String>())
    } else {
        format!("`{text}`")
    }
}

/// Reads the one top-level list.
fn read(text: &str) -> Result<Sexp, BddlError> {
    let mut stack: Vec<(Vec<Sexp>, Pos)> = Vec::new();
    let mut root: Option<Sexp> = None;
    for token in tokenize(text) {
        if root.is_some() {
            return err(token.pos, "end of input after the `(define …)` list", describe_token(&token.kind));
        }
        match token.kind {
            TokenKind::Open if stack.len() >= MAX_DEPTH => {
                return err(token.pos, format!("at most {MAX_DEPTH} nested lists"), "a deeper `(`");
            }
            TokenKind::Open => stack.push((Vec::new(), token.pos)),
            TokenKind::Close => {
                let Some((items, pos)) = stack.pop() else {
                    return err(token.pos, "`(` starting `(define …)`", "`)`");
                };
                let list = Sexp::List { items, pos, end: token.pos };
                match stack.last_mut() {
                    Some((parent, _)) => parent.push(list),
                    None => root = Some(list),
                }
            }
            TokenKind::Word(text) => match stack.last_mut() {
                Some((parent, _)) => parent.push(Sexp::Word { text, pos: token.pos }),
                None => return err(token.pos, "`(` starting `(define …)`", quote(&text)),
            },
        }
    }
    match (root, stack.last()) {
        (Some(root), _) => Ok(root),
        (None, Some((_, open))) => err(end_pos(text), format!("`)` closing the `(` at {open}"), "end of input"),
        (None, None) => err(end_pos(text), "`(` starting `(define …)`", "end of input"),
    }
}

fn describe_token(kind: &TokenKind) -> String {
    match kind {
        TokenKind::Open => "`(`".to_owned(),
        TokenKind::Close => "`)`".to_owned(),
        TokenKind::Word(w) => quote(w),
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 2: the problem

/// The items of a list whose first item is a word: `(head, rest, list position, list end)`.
struct Form<'a> {
    head: &'a str,
    rest: &'a [Sexp],
    pos: Pos,
    end: Pos,
}

/// Splits a list `(head rest…)`; `what` names the expected form in the error.
fn form<'a>(sexp: &'a Sexp, what: &str) -> Result<Form<'a>, BddlError> {
    match sexp {
        Sexp::List { items, pos, end } => match items.split_first() {
            Some((Sexp::Word { text, .. }, rest)) => Ok(Form { head: text, rest, pos: *pos, end: *end }),
            Some((first, _)) => err(first.pos(), format!("a keyword or predicate starting {what}"), first.describe()),
            None => err(*end, format!("a keyword or predicate starting {what}"), "`)`"),
        },
        Sexp::Word { text, pos } => err(*pos, what, quote(text)),
    }
}

/// Expects `form` to hold exactly `n` items after its head.
fn arity<'a>(form: &Form<'a>, n: usize, what: &str) -> Result<&'a [Sexp], BddlError> {
    match form.rest.get(n) {
        Some(extra) => err(extra.pos(), format!("`)` closing `({}`", form.head), extra.describe()),
        None if form.rest.len() < n => err(form.end, what, "`)`"),
        None => Ok(form.rest),
    }
}

fn word<'a>(sexp: &'a Sexp, what: &str) -> Result<&'a str, BddlError> {
    sexp.word().map_or_else(|| err(sexp.pos(), what, sexp.describe()), Ok)
}

/// Which section of the problem a keyword names.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Section {
    Problem,
    Domain,
    Objects,
    Init,
    Goal,
}

const SECTIONS: [(Section, &str); 5] = [
    (Section::Problem, "problem"),
    (Section::Domain, ":domain"),
    (Section::Objects, ":objects"),
    (Section::Init, ":init"),
    (Section::Goal, ":goal"),
];

fn problem(root: Sexp) -> Result<Problem, BddlError> {
    let define = form(&root, "`(define …)`")?;
    if define.head != "define" {
        return err(root_head_pos(&root), "`define`", quote(define.head));
    }
    let mut seen: [Option<Pos>; 5] = [None; 5];
    let (mut name, mut domain, mut objects, mut init, mut goal) = (None, None, None, None, None);
    let mut ignored = Vec::new();
    for item in define.rest {
        if item.word().is_some() {
            ignored.push(Ignored { pos: item.pos(), what: format!("top-level word {}", item.describe()) });
            continue;
        }
        let section = form(item, "a section such as `(:objects …)`")?;
        let Some(index) = SECTIONS.iter().position(|(_, k)| *k == section.head) else {
            ignored.push(Ignored { pos: item.pos(), what: format!("unknown section `({} …)`", section.head) });
            continue;
        };
        if let Some(first) = seen[index] {
            return err(
                item.pos(),
                format!("one `({}` section only (the first is at {first})", section.head),
                "a second one",
            );
        }
        seen[index] = Some(item.pos());
        match SECTIONS[index].0 {
            Section::Problem => name = Some(single_name(&section)?),
            Section::Domain => domain = Some(single_name(&section)?),
            Section::Objects => objects = Some(object_groups(&section)?),
            Section::Init => init = Some(section.rest.iter().map(literal).collect::<Result<Vec<_>, _>>()?),
            Section::Goal => {
                let Some((first, extra)) = section.rest.split_first() else {
                    return err(section.end, "a goal formula", "`)`");
                };
                goal = Some(formula(first)?);
                ignored.extend(extra.iter().map(|e| Ignored {
                    pos: e.pos(),
                    what: format!("goal expression after the first ({}), dropped as bddl does", e.describe()),
                }));
            }
        }
    }
    let missing = |what: &str| BddlError {
        pos: define.end,
        expected: format!("a `{what}` section"),
        found: "`)` closing `(define`".to_owned(),
    };
    Ok(Problem {
        name: name.ok_or_else(|| missing("(problem NAME)"))?,
        domain: domain.ok_or_else(|| missing("(:domain NAME)"))?,
        objects: objects.ok_or_else(|| missing("(:objects …)"))?,
        init: init.ok_or_else(|| missing("(:init …)"))?,
        goal: goal.ok_or_else(|| missing("(:goal …)"))?,
        ignored,
    })
}

fn root_head_pos(root: &Sexp) -> Pos {
    match root {
        Sexp::List { items, .. } => items.first().map_or(root.pos(), Sexp::pos),
        Sexp::Word { pos, .. } => *pos,
    }
}

/// `(problem NAME)` / `(:domain NAME)`.
fn single_name(section: &Form<'_>) -> Result<String, BddlError> {
    let rest = arity(section, 1, "a name")?;
    Ok(word(&rest[0], "a name")?.to_owned())
}

/// `(:objects a b - T  c - U …)`.
fn object_groups(section: &Form<'_>) -> Result<Vec<ObjectGroup>, BddlError> {
    let mut groups = Vec::new();
    let mut pending: Vec<String> = Vec::new();
    let mut items = section.rest.iter();
    while let Some(item) = items.next() {
        let name = word(item, "an instance name or `-`")?;
        if name != "-" {
            pending.push(name.to_owned());
            continue;
        }
        if pending.is_empty() {
            return err(item.pos(), "an instance name before `-`", "`-`");
        }
        let category = match items.next() {
            None => return err(section.end, "a category after `-`", "`)`"),
            Some(c) => match word(c, "a category after `-`")? {
                "-" => return err(c.pos(), "a category after `-`", "`-`"),
                category => category.to_owned(),
            },
        };
        groups.push(ObjectGroup { category, instances: std::mem::take(&mut pending) });
    }
    match pending.last() {
        Some(last) => err(section.end, format!("`- CATEGORY` after {}", quote(last)), "`)`"),
        None => Ok(groups),
    }
}

/// `(pred a…)` or `(not (pred a…))` in `:init`.
fn literal(sexp: &Sexp) -> Result<Literal, BddlError> {
    const WHAT: &str = "a literal `(predicate arg…)` or `(not (predicate arg…))`";
    let f = form(sexp, WHAT)?;
    if f.head == "not" {
        let rest = arity(&f, 1, "a negated atom `(predicate arg…)`")?;
        let inner = form(&rest[0], "a negated atom `(predicate arg…)`")?;
        return Ok(Literal { positive: false, atom: atom(&inner)? });
    }
    Ok(Literal { positive: true, atom: atom(&f)? })
}

/// The connectives of goal formulas; none of them may be used as a predicate.
const CONNECTIVES: [&str; 9] = ["and", "or", "not", "imply", "forall", "exists", "forn", "forpairs", "fornpairs"];

/// `(predicate arg…)` with at least one argument.
fn atom(f: &Form<'_>) -> Result<Atom, BddlError> {
    if CONNECTIVES.contains(&f.head) {
        return err(f.pos, "a ground atom `(predicate arg…)` here", format!("`({}`", f.head));
    }
    if f.rest.is_empty() {
        return err(f.end, format!("an argument of `{}`", f.head), "`)`");
    }
    let args = f
        .rest
        .iter()
        .map(|a| {
            let name = word(a, "an argument name")?.trim_start_matches('?');
            if name.is_empty() { err(a.pos(), "a name after `?`", a.describe()) } else { Ok(name.to_owned()) }
        })
        .collect::<Result<_, _>>()?;
    Ok(Atom { predicate: f.head.to_owned(), args })
}

/// A goal formula.
fn formula(sexp: &Sexp) -> Result<Formula, BddlError> {
    let f = form(sexp, "a formula `(…)`")?;
    let boxed = |s: &Sexp| formula(s).map(Box::new);
    Ok(match f.head {
        "and" => Formula::And(f.rest.iter().map(formula).collect::<Result<_, _>>()?),
        "or" => Formula::Or(f.rest.iter().map(formula).collect::<Result<_, _>>()?),
        "not" => Formula::Not(boxed(&arity(&f, 1, "the negated formula")?[0])?),
        "imply" => {
            let r = arity(&f, 2, "an antecedent and a consequent")?;
            Formula::Imply(boxed(&r[0])?, boxed(&r[1])?)
        }
        "forall" | "exists" => {
            let r = arity(&f, 2, "`(?variable - category)` and a body")?;
            let (binder, body) = (binder(&r[0])?, boxed(&r[1])?);
            if f.head == "forall" { Formula::ForAll { binder, body } } else { Formula::Exists { binder, body } }
        }
        "forn" => {
            let r = arity(&f, 3, "`(N)`, `(?variable - category)` and a body")?;
            Formula::ForN { count: count(&r[0])?, binder: binder(&r[1])?, body: boxed(&r[2])? }
        }
        "forpairs" => {
            let r = arity(&f, 3, "two `(?variable - category)` and a body")?;
            Formula::ForPairs { first: binder(&r[0])?, second: binder(&r[1])?, body: boxed(&r[2])? }
        }
        "fornpairs" => {
            let r = arity(&f, 4, "`(N)`, two `(?variable - category)` and a body")?;
            let (count, first, second) = (count(&r[0])?, binder(&r[1])?, binder(&r[2])?);
            Formula::ForNPairs { count, first, second, body: boxed(&r[3])? }
        }
        _ => Formula::Atom(atom(&f)?),
    })
}

/// `(?variable - category)`.
fn binder(sexp: &Sexp) -> Result<Binder, BddlError> {
    const WHAT: &str = "a binder `(?variable - category)`";
    let Sexp::List { items, end, .. } = sexp else { return err(sexp.pos(), WHAT, sexp.describe()) };
    let [var, dash, category] = items.as_slice() else {
        return match items.get(3) {
            Some(extra) => err(extra.pos(), "`)` closing the binder", extra.describe()),
            None => err(*end, WHAT, "`)`"),
        };
    };
    let variable = word(var, "a variable `?name`")?.trim_matches('?');
    if variable.is_empty() || variable == "-" {
        return err(var.pos(), "a variable `?name`", var.describe());
    }
    if word(dash, "`-`")? != "-" {
        return err(dash.pos(), "`-`", dash.describe());
    }
    let category = word(category, "a category")?;
    if category == "-" {
        return err(items[2].pos(), "a category", "`-`");
    }
    Ok(Binder { variable: variable.to_owned(), category: category.to_owned() })
}

/// `(N)` of `forn` / `fornpairs`.
fn count(sexp: &Sexp) -> Result<u32, BddlError> {
    const WHAT: &str = "a count `(N)`";
    let Sexp::List { items, end, .. } = sexp else { return err(sexp.pos(), WHAT, sexp.describe()) };
    let [n] = items.as_slice() else {
        return match items.get(1) {
            Some(extra) => err(extra.pos(), "`)` closing the count", extra.describe()),
            None => err(*end, "a number", "`)`"),
        };
    };
    let text = word(n, "a number")?;
    if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
        return err(n.pos(), "a number of decimal digits", n.describe());
    }
    text.parse().map_or_else(|_| err(n.pos(), "a count below 2^32", n.describe()), Ok)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A problem with the given goal (and fixed other sections).
    fn with_goal(goal: &str) -> String {
        format!(
            "(define (problem t-0) (:domain omnigibson) (:objects a.n.01_1 - a.n.01) (:init (open a.n.01_1)) (:goal {goal}))"
        )
    }

    fn goal(text: &str) -> Formula {
        parse_problem(&with_goal(text)).unwrap_or_else(|e| panic!("{e}")).goal
    }

    fn goal_err(text: &str) -> BddlError {
        parse_problem(&with_goal(text)).expect_err("must be rejected")
    }

    fn atom(p: &str, args: &[&str]) -> Formula {
        Formula::Atom(Atom { predicate: p.into(), args: args.iter().map(|s| (*s).into()).collect() })
    }

    fn b(v: &str, c: &str) -> Binder {
        Binder { variable: v.into(), category: c.into() }
    }

    const FULL: &str = "; a comment line
(define (problem Loading_The_Car-0)
    (:domain omnigibson)
    (:objects
        car.n.01_1 - car.n.01
        floor.n.01_1 floor.n.01_2 - floor.n.01
        table.n.02_* - table.n.02 ; wildcard
        agent.n.01_1 - agent.n.01
    )
    (:init
        (inroom car.n.01_1 garage)
        (not (open car.n.01_1))
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (inside ?container.n.01_1 ?car.n.01_1) (open car.n.01_1))
        (not (open ?car.n.01_1)))
)";

    #[test]
    fn parses_a_full_problem() {
        let p = parse_problem(FULL).unwrap();
        assert_eq!(p.name, "loading_the_car-0");
        assert_eq!(p.domain, "omnigibson");
        let cats: Vec<_> = p.objects.iter().map(|g| (g.category.as_str(), g.instances.len())).collect();
        assert_eq!(cats, [("car.n.01", 1), ("floor.n.01", 2), ("table.n.02", 1), ("agent.n.01", 1)]);
        assert_eq!(p.objects[2].instances, ["table.n.02_*"]);
        assert_eq!(p.init.len(), 3);
        assert!(p.init[0].positive && !p.init[1].positive);
        assert_eq!(p.init[1].atom, Atom { predicate: "open".into(), args: vec!["car.n.01_1".into()] });
        assert_eq!(
            p.goal_conditions(),
            [atom("inside", &["container.n.01_1", "car.n.01_1"]), atom("open", &["car.n.01_1"])]
        );
    }

    #[test]
    fn extra_goal_expressions_are_dropped_and_noted() {
        let p = parse_problem(FULL).unwrap();
        assert_eq!(p.ignored.len(), 1);
        assert_eq!(p.ignored[0].pos, Pos::new(16, 9));
        assert!(p.ignored[0].what.contains("goal expression after the first"), "{}", p.ignored[0].what);
    }

    #[test]
    fn sections_may_come_in_any_order() {
        let p = parse_problem("(define (:goal (open x)) (:init) (:objects) (:domain d) (problem p))").unwrap();
        assert_eq!((p.name.as_str(), p.domain.as_str()), ("p", "d"));
        assert!(p.objects.is_empty() && p.init.is_empty());
    }

    #[test]
    fn unknown_sections_and_stray_words_are_noted() {
        let p = parse_problem(
            "(define (problem p) (:domain d) (:requirements :strips) \\ (:objects) (:init) (:goal (open x)))",
        )
        .unwrap();
        let what: Vec<_> = p.ignored.iter().map(|i| i.what.as_str()).collect();
        assert_eq!(what, ["unknown section `(:requirements …)`", "top-level word `\\`"]);
    }

    #[test]
    fn question_marks_are_dropped_from_arguments_and_variables() {
        assert_eq!(goal("(ontop ?a.n.01_1 a.n.01_2)"), atom("ontop", &["a.n.01_1", "a.n.01_2"]));
        assert_eq!(
            goal("(forall (?a.n.01 - a.n.01) (open ?a.n.01))"),
            Formula::ForAll { binder: b("a.n.01", "a.n.01"), body: Box::new(atom("open", &["a.n.01"])) }
        );
    }

    #[test]
    fn connectives() {
        let o = || atom("open", &["x"]);
        assert_eq!(goal("(and)"), Formula::And(vec![]));
        assert_eq!(goal("(or (open x) (open x))"), Formula::Or(vec![o(), o()]));
        assert_eq!(goal("(not (open x))"), Formula::Not(Box::new(o())));
        assert_eq!(goal("(imply (open x) (open x))"), Formula::Imply(Box::new(o()), Box::new(o())));
    }

    #[test]
    fn quantifiers() {
        let body = || Box::new(atom("inside", &["c", "b"]));
        assert_eq!(
            goal("(exists (?c - c.n.01) (inside ?c ?b))"),
            Formula::Exists { binder: b("c", "c.n.01"), body: body() }
        );
        assert_eq!(
            goal("(forn (2) (?c - c.n.01) (inside ?c ?b))"),
            Formula::ForN { count: 2, binder: b("c", "c.n.01"), body: body() }
        );
        assert_eq!(
            goal("(forpairs (?b - b.n.01) (?c - c.n.01) (inside ?c ?b))"),
            Formula::ForPairs { first: b("b", "b.n.01"), second: b("c", "c.n.01"), body: body() }
        );
        assert_eq!(
            goal("(fornpairs (10) (?b - b.n.01) (?c - c.n.01) (inside ?c ?b))"),
            Formula::ForNPairs { count: 10, first: b("b", "b.n.01"), second: b("c", "c.n.01"), body: body() }
        );
    }

    #[test]
    fn nested_formulas() {
        let g =
            goal("(forall (?x - x.n.01) (imply (cooked ?x) (or (exists (?y - y.n.01) (ontop ?x ?y)) (not (hot ?x)))))");
        let Formula::ForAll { body, .. } = g else { panic!("not forall") };
        let Formula::Imply(_, then) = *body else { panic!("not imply") };
        assert!(matches!(*then, Formula::Or(ref v) if v.len() == 2));
    }

    fn at(e: &BddlError) -> (u32, u32) {
        (e.pos.line, e.pos.column)
    }

    #[test]
    fn unbalanced_parentheses() {
        let e = parse_problem("(define (problem p)\n  (:domain d)").unwrap_err();
        assert_eq!((at(&e), e.found.as_str()), ((2, 14), "end of input"));
        assert_eq!(e.expected, "`)` closing the `(` at 1:1");
        let e = parse_problem("(define (problem p)))").unwrap_err();
        assert_eq!((at(&e), e.expected.as_str()), ((1, 21), "end of input after the `(define …)` list"));
        let e = parse_problem(")").unwrap_err();
        assert_eq!((at(&e), e.found.as_str()), ((1, 1), "`)`"));
    }

    #[test]
    fn empty_and_non_list_inputs() {
        let e = parse_problem("  ; only a comment\n").unwrap_err();
        assert_eq!((at(&e), e.found.as_str()), ((2, 1), "end of input"));
        let e = parse_problem("define").unwrap_err();
        assert_eq!((at(&e), e.found.as_str()), ((1, 1), "`define`"));
        let e = parse_problem("()").unwrap_err();
        assert_eq!(at(&e), (1, 2));
        let e = parse_problem("(domain (problem p))").unwrap_err();
        assert_eq!((at(&e), e.expected.as_str()), ((1, 2), "`define`"));
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let e = parse_problem(&"(".repeat(100_000)).unwrap_err();
        assert_eq!((at(&e), e.found.as_str()), ((1, MAX_DEPTH as u32 + 1), "a deeper `(`"));
        let deep = format!("{}(open x){}", "(not ".repeat(MAX_DEPTH), ")".repeat(MAX_DEPTH));
        assert!(goal_err(&deep).expected.contains("nested lists"));
        let ok = format!("{}(open x){}", "(not ".repeat(MAX_DEPTH - 8), ")".repeat(MAX_DEPTH - 8));
        assert!(matches!(goal(&ok), Formula::Not(_)));
    }

    #[test]
    fn missing_and_duplicate_sections() {
        let e = parse_problem("(define (problem p) (:domain d) (:objects) (:init))").unwrap_err();
        assert_eq!((at(&e), e.expected.as_str()), ((1, 51), "a `(:goal …)` section"));
        let e = parse_problem("(define (problem p) (problem q))").unwrap_err();
        assert_eq!((at(&e), e.found.as_str()), ((1, 21), "a second one"));
        let e = parse_problem("(define (problem) (:domain d) (:objects) (:init) (:goal (open x)))").unwrap_err();
        assert_eq!((at(&e), e.expected.as_str()), ((1, 17), "a name"));
        let e = parse_problem("(define (problem p q))").unwrap_err();
        assert_eq!((at(&e), e.found.as_str()), ((1, 20), "`q`"));
        let e = parse_problem("(define (problem p) (:goal))").unwrap_err();
        assert_eq!((at(&e), e.expected.as_str()), ((1, 27), "a goal formula"));
        let e = parse_problem("(define (problem p) ((x)))").unwrap_err();
        assert_eq!(at(&e), (1, 22));
    }

    fn objects_err(objects: &str) -> BddlError {
        parse_problem(&format!("(define (problem p) (:domain d) (:objects {objects}) (:init) (:goal (open x)))"))
            .unwrap_err()
    }

    #[test]
    fn object_errors() {
        assert_eq!(objects_err("- a.n.01").expected, "an instance name before `-`");
        assert_eq!(objects_err("a.n.01_1 -").expected, "a category after `-`");
        assert_eq!(objects_err("a.n.01_1 - -").expected, "a category after `-`");
        assert_eq!(objects_err("a.n.01_1 b.n.01_1").expected, "`- CATEGORY` after `b.n.01_1`");
        let e = objects_err("a.n.01_1 (x) - a.n.01");
        assert_eq!((e.found.as_str(), at(&e)), ("a list `(x …)`", (1, 52)));
    }

    fn init_err(init: &str) -> BddlError {
        parse_problem(&format!("(define (problem p) (:domain d) (:objects) (:init {init}) (:goal (open x)))"))
            .unwrap_err()
    }

    #[test]
    fn init_errors() {
        assert_eq!(init_err("open").found, "`open`");
        assert_eq!(init_err("(open)").expected, "an argument of `open`");
        assert_eq!(init_err("(open (x))").expected, "an argument name");
        assert_eq!(init_err("(not (open x) (open y))").found, "a list `(open …)`");
        assert_eq!(init_err("(not)").expected, "a negated atom `(predicate arg…)`");
        assert_eq!(init_err("(forall (?x - y) (open ?x))").found, "`(forall`");
        assert_eq!(init_err("(not (not (open x)))").found, "`(not`");
        assert_eq!(init_err("(open ?)").expected, "a name after `?`");
    }

    #[test]
    fn goal_errors() {
        assert_eq!(goal_err("open").found, "`open`");
        assert_eq!(goal_err("(not)").expected, "the negated formula");
        assert_eq!(goal_err("(not (open x) (open y))").expected, "`)` closing `(not`");
        assert_eq!(goal_err("(imply (open x))").expected, "an antecedent and a consequent");
        assert_eq!(goal_err("(forall (open x))").expected, "`(?variable - category)` and a body");
        assert_eq!(goal_err("(forall x (open x))").expected, "a binder `(?variable - category)`");
        assert_eq!(goal_err("(forall (?x y) (open x))").expected, "a binder `(?variable - category)`");
        assert_eq!(goal_err("(forall (?x - y z) (open x))").found, "`z`");
        assert_eq!(goal_err("(forall (?x + y) (open x))").expected, "`-`");
        assert_eq!(goal_err("(forall (? - y) (open x))").expected, "a variable `?name`");
        assert_eq!(goal_err("(forall (?x - -) (open x))").expected, "a category");
        assert_eq!(goal_err("(forn 2 (?x - y) (open x))").expected, "a count `(N)`");
        assert_eq!(goal_err("(forn (two) (?x - y) (open x))").expected, "a number of decimal digits");
        assert_eq!(goal_err("(forn (-1) (?x - y) (open x))").found, "`-1`");
        assert_eq!(goal_err("(forn (99999999999) (?x - y) (open x))").expected, "a count below 2^32");
        assert_eq!(goal_err("(forn () (?x - y) (open x))").expected, "a number");
        assert_eq!(goal_err("(forn (1 2) (?x - y) (open x))").found, "`2`");
        assert_eq!(
            goal_err("(fornpairs (1) (?x - y) (open x))").expected,
            "`(N)`, two `(?variable - category)` and a body"
        );
        assert_eq!(goal_err("(forpairs (?x - y) (?z - w) (open x) (open y))").expected, "`)` closing `(forpairs`");
        assert_eq!(goal_err("((open x))").expected, "a keyword or predicate starting a formula `(…)`");
        assert_eq!(goal_err("(open)").expected, "an argument of `open`");
    }

    #[test]
    fn error_positions_point_at_the_token() {
        let e = parse_problem(&format!("\n\n{}", with_goal("(forall (?x - y)\n   (open))"))).unwrap_err();
        assert_eq!(at(&e), (4, 9));
        assert_eq!(e.to_string(), "4:9: expected an argument of `open`, found `)`");
    }

    #[test]
    fn long_words_are_cut_in_messages() {
        let e = goal_err(&"x".repeat(100));
        assert_eq!(e.found, format!("`{}…`", "x".repeat(40)));
    }
}
