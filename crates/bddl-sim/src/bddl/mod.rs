//! BDDL problem files: [`lexer`] (tokens with 1-based positions), [`ast`] (the typed problem) and
//! [`parse`] (tokens → bounded-depth S-expressions → [`Problem`]).
//!
//! What is read follows bddl 3.6.0's parser (docs/simulator.md#bddl-problems): the text
//! is lower-cased, `;` starts a comment to the end of the line, section order is free, only the
//! first expression after `:goal` is the goal. Where bddl silently skips something (extra goal
//! expressions, unknown top-level items) the parser skips it too and lists it in
//! [`Problem::ignored`]; everything else that bddl would choke on, or would read in a way the
//! AST cannot represent, is a [`BddlError`] with a line, a column and what was expected.

pub mod ast;
pub mod lexer;
pub mod parse;

pub use ast::{Atom, Binder, Formula, Ignored, Literal, ObjectGroup, Problem, instance_synset, is_wildcard};
pub use lexer::{Pos, Token, TokenKind, end_pos, tokenize};
pub use parse::{BddlError, MAX_DEPTH, parse_problem};
