//! A compiled template rewritten so that every step that makes a value or writes text goes
//! through the render's [`Budget`](super::budget::Budget).
//!
//! minijinja's operators (`~`, `+`, `*`, slices, list and map literals) and raw text have no
//! hooks, so the rewrite routes them through filters with names no template can write
//! (filters are looked up by name, never in the template's variables):
//! - `a ~ b` becomes the [`CONCAT`] filter, which checks the length of both texts first;
//! - `a * b` first hands both operands to [`CHECK_REPEAT`], which refuses a repetition longer
//!   than the budget left;
//! - the results of `+`, `*`, slices and literals are handed to [`MEASURE`], which charges them;
//! - raw text becomes a constant written by `Emit`, whose formatter charges every write.
//!
//! Jumps are renumbered for the inserted instructions; each keeps its source's span.

use minijinja::Value;
use minijinja::machinery::{Instruction, Instructions};

/// The filter `~` becomes: `format!("{a}{b}")`, as minijinja's own, once both fit.
pub(super) const CONCAT: &str = "#concat";
/// The filter that charges the value on top of the stack and leaves it there.
pub(super) const MEASURE: &str = "#measure";
/// The filter that checks the operands of `*` (as a pair) and gives them back reversed, since
/// `UnpackList` leaves a list's first item on top of the stack.
pub(super) const CHECK_REPEAT: &str = "#check-repeat";

/// No filter cache slot (minijinja's `!0`): the hidden filters are looked up each time.
const UNCACHED: u8 = !0;

/// `instructions` with every value-making step metered.
pub(super) fn meter<'s>(instructions: &Instructions<'s>) -> Instructions<'s> {
    let old: Vec<&Instruction<'s>> = (0..instructions.len() as u32).filter_map(|i| instructions.get(i)).collect();
    // Where each old instruction starts in the new list (and one past the end).
    let mut starts = Vec::with_capacity(old.len() + 1);
    let mut next = 0u32;
    for instruction in &old {
        starts.push(next);
        next += metered(instruction).len() as u32;
    }
    starts.push(next);
    let target = |t: &u32| starts[*t as usize];
    let mut out = Instructions::new(instructions.name(), instructions.source());
    for (i, instruction) in old.iter().enumerate() {
        for replacement in metered(instruction) {
            let replacement = match replacement {
                Instruction::Jump(t) => Instruction::Jump(target(&t)),
                Instruction::JumpIfFalse(t) => Instruction::JumpIfFalse(target(&t)),
                Instruction::JumpIfFalseOrPop(t) => Instruction::JumpIfFalseOrPop(target(&t)),
                Instruction::JumpIfTrueOrPop(t) => Instruction::JumpIfTrueOrPop(target(&t)),
                Instruction::Iterate(t) => Instruction::Iterate(target(&t)),
                Instruction::BuildMacro(name, t, flags) => Instruction::BuildMacro(name, target(&t), flags),
                other => other,
            };
            match (instructions.get_span(i as u32), instructions.get_line(i as u32)) {
                (Some(span), _) => out.add_with_span(replacement, span),
                (None, Some(line)) => out.add_with_line(replacement, line as u16),
                (None, None) => out.add(replacement),
            };
        }
    }
    out
}

/// What one instruction becomes.
fn metered<'s>(instruction: &Instruction<'s>) -> Vec<Instruction<'s>> {
    let filter = |name: &'static str, args: u16| Instruction::ApplyFilter(name, Some(args), UNCACHED);
    match instruction {
        Instruction::EmitRaw(text) => {
            vec![Instruction::LoadConst(Value::from_safe_string(text.to_string())), Instruction::Emit]
        }
        Instruction::StringConcat => vec![filter(CONCAT, 2)],
        Instruction::Mul => vec![
            Instruction::BuildList(Some(2)),
            filter(CHECK_REPEAT, 1),
            Instruction::UnpackList(2),
            Instruction::Mul,
            filter(MEASURE, 1),
        ],
        Instruction::Add | Instruction::Slice | Instruction::BuildList(_) | Instruction::BuildMap(_) => {
            vec![instruction.clone(), filter(MEASURE, 1)]
        }
        other => vec![other.clone()],
    }
}

/// The most bytes `a * b` can make before it is charged: a string's repetition; numbers and
/// repeated lists (which minijinja keeps lazy, measured once made) make none yet.
pub(super) fn repeat_bytes(a: &Value, b: &Value) -> Option<usize> {
    let repeated = |text: &Value, times: &Value| Some(text.as_str()?.len().checked_mul(times.as_usize()?));
    repeated(a, b).or_else(|| repeated(b, a)).unwrap_or(Some(0))
}
