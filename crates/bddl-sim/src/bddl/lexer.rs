//! Tokens of a BDDL file, as bddl's `scan_tokens` sees them.
//!
//! Everything from `;` to the end of the line (`\n`) is a comment; tokens are `(`, `)` and maximal
//! runs of other non-space characters, lower-cased. The lexer cannot fail: every character is
//! whitespace, a parenthesis, part of a comment or part of a word.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A 1-based line and column in the source text; the column counts characters, not bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Pos {
    /// 1-based line number (lines end at `\n`).
    pub line: u32,
    /// 1-based column, in characters.
    pub column: u32,
}

impl Pos {
    /// The position `line:column`.
    pub const fn new(line: u32, column: u32) -> Self {
        Self { line, column }
    }
}

impl fmt::Display for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// What a token is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum TokenKind {
    /// `(`.
    Open,
    /// `)`.
    Close,
    /// A run of non-space, non-parenthesis characters, lower-cased.
    Word(String),
}

/// One token and where it starts.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Token {
    /// The token.
    pub kind: TokenKind,
    /// Position of its first character.
    pub pos: Pos,
}

/// Whitespace as Python's `\s` (= `str.isspace`) sees it: Unicode White_Space plus the ASCII
/// information separators U+001C..U+001F.
fn is_space(c: char) -> bool {
    c.is_whitespace() || ('\u{1c}'..='\u{1f}').contains(&c)
}

/// Splits `text` into tokens, dropping whitespace and comments. Never fails.
pub fn tokenize(text: &str) -> Vec<Token> {
    let mut tokens = Vec::new();
    let (mut line, mut column) = (1u32, 1u32);
    let mut word: Option<(String, Pos)> = None;
    let mut in_comment = false;
    for c in text.chars() {
        let here = Pos::new(line, column);
        if c == '\n' {
            line = line.saturating_add(1);
            column = 1;
        } else {
            column = column.saturating_add(1);
        }
        if in_comment {
            in_comment = c != '\n';
            continue;
        }
        let breaks_word = c == ';' || c == '(' || c == ')' || is_space(c);
        if breaks_word && let Some((text, pos)) = word.take() {
            tokens.push(Token { kind: TokenKind::Word(text), pos });
        }
        match c {
            ';' => in_comment = true,
            '(' => tokens.push(Token { kind: TokenKind::Open, pos: here }),
            ')' => tokens.push(Token { kind: TokenKind::Close, pos: here }),
            _ if breaks_word => {}
            _ => word.get_or_insert_with(|| (String::new(), here)).0.extend(c.to_lowercase()),
        }
    }
    if let Some((text, pos)) = word {
        tokens.push(Token { kind: TokenKind::Word(text), pos });
    }
    tokens
}

/// The position just past the last character of `text` (where "end of input" is reported).
pub fn end_pos(text: &str) -> Pos {
    let line = text.bytes().filter(|&b| b == b'\n').count();
    let last_line = text.rsplit('\n').next().unwrap_or("");
    let column = last_line.chars().count();
    Pos::new(sat_u32(line).saturating_add(1), sat_u32(column).saturating_add(1))
}

fn sat_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(text: &str) -> Vec<TokenKind> {
        tokenize(text).into_iter().map(|t| t.kind).collect()
    }

    fn word(s: &str) -> TokenKind {
        TokenKind::Word(s.to_owned())
    }

    #[test]
    fn splits_parens_and_words() {
        assert_eq!(
            kinds("(ontop a.n.01_1\tb.n.01_*)"),
            [TokenKind::Open, word("ontop"), word("a.n.01_1"), word("b.n.01_*"), TokenKind::Close]
        );
    }

    #[test]
    fn lower_cases_words() {
        assert_eq!(kinds("putting_away_Halloween_DECORATIONS"), [word("putting_away_halloween_decorations")]);
    }

    #[test]
    fn comments_run_to_end_of_line_and_cut_words() {
        assert_eq!(kinds("a;b (c)\nd ; e\r\nf"), [word("a"), word("d"), word("f")]);
    }

    #[test]
    fn positions_are_one_based_and_count_characters() {
        let tokens = tokenize("(é x\n  y)");
        let pos: Vec<Pos> = tokens.iter().map(|t| t.pos).collect();
        assert_eq!(pos, [Pos::new(1, 1), Pos::new(1, 2), Pos::new(1, 4), Pos::new(2, 3), Pos::new(2, 4)]);
    }

    #[test]
    fn end_position_is_past_the_last_character() {
        assert_eq!(end_pos(""), Pos::new(1, 1));
        assert_eq!(end_pos("ab\ncé"), Pos::new(2, 3));
        assert_eq!(end_pos("ab\n"), Pos::new(2, 1));
    }

    #[test]
    fn empty_and_comment_only_inputs_have_no_tokens() {
        assert!(tokenize("").is_empty());
        assert!(tokenize("  ; nothing (here\n\t").is_empty());
    }

    #[test]
    fn python_whitespace_separates_words() {
        assert_eq!(kinds("a\u{1f}b\u{a0}c"), [word("a"), word("b"), word("c")]);
    }
}
