//! Arbitrary text through the BDDL problem reader: the tokenizer and `parse_problem`. Beyond "no
//! panic": every token's position lies inside the text (1-based line and column, a column at
//! most one past its line's last character).

#![no_main]

use bddl_sim::bddl::{parse_problem, tokenize};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let line_chars: Vec<usize> = text.split('\n').map(|l| l.chars().count()).collect();
    for token in tokenize(text) {
        let (line, column) = (token.pos.line as usize, token.pos.column as usize);
        assert!(line >= 1 && line <= line_chars.len(), "token {token:?} on no line of {text:?}");
        assert!(column >= 1 && column <= line_chars[line - 1] + 1, "token {token:?} past its line in {text:?}");
    }
    let _ = parse_problem(text);
});
