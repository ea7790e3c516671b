//! The bytes one render may produce, and how values are weighed against them.
//!
//! Every value a rendering step makes is charged its expanded size (its text, and for lists and
//! maps each item's size again for every place it appears), and every piece of text written is
//! charged its length. Once the charges pass [`RENDER_BUDGET_BYTES`] the render stops with an
//! error. Measuring is work too, and is not charged as bytes (a filter's arguments are measured
//! before it runs, and may be the same large value each time), so a render may also take at
//! most [`MEASURE_STEPS`] steps measuring.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use minijinja::value::ObjectRepr;
use minijinja::{Error, ErrorKind, Value};

/// The bytes of values and text one render may produce, all charges together (freed values are
/// not given back). The repository's templates use a few kilobytes for a thousand messages.
pub const RENDER_BUDGET_BYTES: usize = 32 << 20;

/// The values one render may visit, and the pieces of text it may count, while measuring: a
/// fraction of a second of work, and thousands of times what the repository's templates take.
pub const MEASURE_STEPS: usize = 10_000_000;

/// What one value costs besides its text: about the size of minijinja's `Value`, so that a list
/// of empty strings is not free.
pub(super) const VALUE_BYTES: usize = 24;

/// The longest text a number displays as (an `f64` such as `1e308` writes every digit).
pub(super) const NUMBER_TEXT_BYTES: usize = 330;

/// The charges of one render, shared by the steps that make values.
#[derive(Clone, Default)]
pub(super) struct Budget(Arc<Charges>);

#[derive(Default)]
struct Charges {
    used: AtomicUsize,
    steps: AtomicUsize,
    exceeded: AtomicBool,
}

impl Budget {
    /// Bytes not charged yet.
    pub fn left(&self) -> usize {
        RENDER_BUDGET_BYTES.saturating_sub(self.0.used.load(Ordering::Relaxed))
    }

    /// Whether a step was refused for the budget.
    pub fn exceeded(&self) -> bool {
        self.0.exceeded.load(Ordering::Relaxed)
    }

    /// Whether the steps of measuring ran out (which refuses like the budget).
    pub fn out_of_steps(&self) -> bool {
        self.0.steps.load(Ordering::Relaxed) >= MEASURE_STEPS
    }

    /// The weight of `value` ([`Shape::weight`]), or `None` once it passes `limit` or the steps
    /// run out.
    pub fn weight(&self, value: &Value, limit: usize) -> Option<usize> {
        let (shape, steps) = Shape::measure(value, limit, self.steps_left());
        self.spend(steps);
        shape.map(|shape| shape.weight())
    }

    /// [`text_len`] of `value`, spending a step per piece of text counted.
    pub fn text_len(&self, value: &Value, limit: usize) -> Option<usize> {
        let mut counter = LengthCounter { len: 0, limit, pieces: 0, max_pieces: self.steps_left() };
        let counted = fmt::write(&mut counter, format_args!("{value}"));
        self.spend(counter.pieces);
        counted.ok().map(|_| counter.len)
    }

    fn steps_left(&self) -> usize {
        MEASURE_STEPS.saturating_sub(self.0.steps.load(Ordering::Relaxed))
    }

    fn spend(&self, steps: usize) {
        self.0.steps.fetch_add(steps, Ordering::Relaxed);
    }

    /// Refuses a step that would make `bytes` more (`None`: more than can be counted).
    pub fn admit(&self, bytes: Option<usize>) -> Result<(), Error> {
        match bytes {
            Some(bytes) if bytes <= self.left() => Ok(()),
            _ => Err(self.refuse()),
        }
    }

    /// Charges `bytes`, refusing them once the budget would pass.
    pub fn charge(&self, bytes: usize) -> Result<(), Error> {
        self.admit(Some(bytes))?;
        self.0.used.fetch_add(bytes, Ordering::Relaxed);
        Ok(())
    }

    /// Charges a value just made its expanded size.
    pub fn charge_value(&self, value: &Value) -> Result<(), Error> {
        let weight = self.weight(value, self.left());
        self.admit(weight)?;
        self.charge(weight.unwrap_or_default())
    }

    fn refuse(&self) -> Error {
        self.0.exceeded.store(true, Ordering::Relaxed);
        Error::new(ErrorKind::InvalidOperation, format!("the render passes its budget of {RENDER_BUDGET_BYTES} bytes"))
    }
}

/// The expanded size of a value: every string and item, counted once per place it appears.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct Shape {
    /// Bytes of text.
    pub text: usize,
    /// Values, the value itself included.
    pub values: usize,
    /// How deep lists and maps nest (1 for a value that holds none).
    pub depth: usize,
}

impl Shape {
    /// The bytes this shape is charged.
    pub fn weight(&self) -> usize {
        self.text.saturating_add(self.values.saturating_mul(VALUE_BYTES))
    }

    /// The shape of `value`, or `None` once its weight passes `limit` or it holds more than
    /// `max_values` values (so measuring a value that expands without end, such as a list that
    /// holds itself, stops there); and the values visited.
    fn measure(value: &Value, limit: usize, max_values: usize) -> (Option<Shape>, usize) {
        let mut shape = Shape::default();
        let measured = shape.measure_into(value, limit, max_values);
        (measured.map(|_| shape), shape.values)
    }

    fn measure_into(&mut self, value: &Value, limit: usize, max_values: usize) -> Option<()> {
        let mut pending = Vec::new();
        self.add(value, 1, limit, &mut pending)?;
        while let Some((value, depth)) = pending.pop() {
            if self.values > max_values {
                return None;
            }
            let Some(object) = value.as_object() else { continue };
            let children = match object.repr() {
                ObjectRepr::Seq | ObjectRepr::Iterable | ObjectRepr::Map => object.try_iter(),
                _ => None,
            };
            for child in children.into_iter().flatten() {
                if matches!(object.repr(), ObjectRepr::Map) {
                    let item = object.get_value(&child).unwrap_or_default();
                    self.add(&item, depth + 1, limit, &mut pending)?;
                }
                self.add(&child, depth + 1, limit, &mut pending)?;
            }
        }
        (self.values <= max_values).then_some(())
    }

    /// Counts `value` itself, leaving its items to be counted once it is taken from `pending`.
    fn add(&mut self, value: &Value, depth: usize, limit: usize, pending: &mut Vec<(Value, usize)>) -> Option<()> {
        let text = value.as_str().map(str::len).or_else(|| value.as_bytes().map(<[u8]>::len)).unwrap_or_default();
        self.text = self.text.checked_add(text)?;
        self.values += 1;
        self.depth = self.depth.max(depth);
        if self.weight() > limit {
            return None;
        }
        if value.as_object().is_some() {
            pending.push((value.clone(), depth));
        }
        Some(())
    }
}

/// A writer that only counts the length of the text written (as `{{ value }}` writes it without
/// escaping), and fails once past its limit or its pieces: nothing is allocated to find it.
struct LengthCounter {
    len: usize,
    limit: usize,
    pieces: usize,
    max_pieces: usize,
}

impl fmt::Write for LengthCounter {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.len = self.len.checked_add(s.len()).ok_or(fmt::Error)?;
        self.pieces += 1;
        if self.len > self.limit || self.pieces > self.max_pieces { Err(fmt::Error) } else { Ok(()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shared_item_is_weighed_once_per_place() {
        let text = Value::from("x".repeat(100));
        let list = Value::from(vec![text.clone(), text.clone(), Value::from(vec![text])]);
        let shape = Shape::measure(&list, usize::MAX, usize::MAX).0.unwrap();
        assert_eq!(shape, Shape { text: 300, values: 5, depth: 3 });
        assert_eq!(shape.weight(), 300 + 5 * VALUE_BYTES);
        assert_eq!(Shape::measure(&list, shape.weight() - 1, usize::MAX).0, None);
        assert_eq!(Shape::measure(&list, usize::MAX, 4).0, None);
    }

    #[test]
    fn text_len_counts_without_passing_its_limit() {
        let list = Value::from(vec![Value::from("ab"), Value::from(1)]);
        let budget = Budget::default();
        assert_eq!(budget.text_len(&list, 100), Some(list.to_string().len()));
        assert_eq!(budget.text_len(&list, 3), None);
    }

    #[test]
    fn measuring_spends_steps_until_none_are_left() {
        let list = Value::from(vec![Value::from(1); 1000]);
        let budget = Budget::default();
        let rounds = MEASURE_STEPS / 1001;
        for _ in 0..rounds {
            assert_eq!(budget.weight(&list, usize::MAX), Some(1001 * VALUE_BYTES));
        }
        assert!(!budget.out_of_steps());
        assert_eq!(budget.weight(&list, usize::MAX), None);
        assert!(budget.out_of_steps());
    }

    #[test]
    fn charges_stop_at_the_budget() {
        let budget = Budget::default();
        budget.charge(RENDER_BUDGET_BYTES - 10).unwrap();
        assert!(!budget.exceeded());
        budget.charge(10).unwrap();
        assert!(budget.charge(1).is_err());
        assert!(budget.exceeded());
    }
}
