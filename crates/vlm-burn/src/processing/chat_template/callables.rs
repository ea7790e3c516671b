//! The filters, functions, methods and tests a chat template may call, each metered.
//!
//! The environment starts empty, so only what is listed here exists. Before a filter, function
//! or method runs, an upper bound on what it makes is computed from its arguments ([`Bound`])
//! and refused when it passes the budget left; after it runs, its result is charged. Tests
//! only answer yes or no and run as minijinja's.

use minijinja::value::Rest;
use minijinja::{AutoEscape, Environment, Error, ErrorKind, State, Value, filters, functions, tests};

use super::budget::{Budget, NUMBER_TEXT_BYTES, VALUE_BYTES};
use super::metered::{CHECK_REPEAT, CONCAT, MEASURE, repeat_bytes};

/// How much a callable can make, from its arguments.
#[derive(Debug, Clone, Copy)]
enum Bound {
    /// A number, a flag, a lazy range or one of its arguments: nothing new to weigh before.
    Small,
    /// Text at most this many times as long as its arguments' text (case changes can grow a
    /// character from one byte to three, HTML escaping to six).
    Text(usize),
    /// Values at most this many times the weight of its arguments (a string split into
    /// characters is one value per byte).
    Items(usize),
    /// The `join` filter: its items' text, and a separator between each two.
    Join,
    /// `sep.join(items)`: the same, separator first.
    JoinMethod,
    /// `replace`: the text, and the replacement once per possible occurrence.
    Replace,
    /// `indent`: the text, and the indentation once per line.
    Indent,
    /// `format`: the format, the arguments' text, and every width or precision the format
    /// spells out (any run of digits in it) or takes from its arguments.
    Format,
}

impl Bound {
    /// An upper bound on the bytes a call with `args` makes, `None` when it passes what is left
    /// of `budget` (measuring spends its steps).
    fn bytes(self, args: &[Value], budget: &Budget) -> Option<usize> {
        let limit = budget.left();
        let text = |v: &Value| budget.text_len(v, limit);
        let weight = |v: &Value, limit: usize| budget.weight(v, limit);
        let arg = |i: usize| args.get(i).cloned().unwrap_or_default();
        let bytes = match self {
            Bound::Small => 0,
            Bound::Text(times) => sum(args.iter().map(|v| budget.text_len(v, limit / times)))?.checked_mul(times)?,
            Bound::Items(times) => sum(args.iter().map(|v| weight(v, limit / times)))?.checked_mul(times)?,
            Bound::Join | Bound::JoinMethod => {
                let (items, separator) = if matches!(self, Bound::Join) { (arg(0), arg(1)) } else { (arg(1), arg(0)) };
                let separators = weight(&items, limit)?.checked_mul(text(&separator)?)?;
                text(&items)?.checked_add(separators)?
            }
            Bound::Replace => {
                let (subject, pattern, replacement) = (text(&arg(0))?, text(&arg(1))?, text(&arg(2))?);
                let occurrences = subject.checked_div(pattern).unwrap_or(subject + 1);
                subject.checked_add(occurrences.checked_mul(replacement)?)?
            }
            Bound::Indent => {
                let subject = text(&arg(0))?;
                let width = sum(args.iter().skip(1).flat_map(scalars).map(|v| v.as_usize().or_else(|| text(&v))))?;
                subject.checked_add((subject + 1).checked_mul(width)?)?
            }
            Bound::Format => {
                let format = arg(0);
                text(&format)?;
                let format = format.to_string();
                let widths = sum(format
                    .split(|c: char| !c.is_ascii_digit())
                    .map(|run| if run.is_empty() { Some(0) } else { run.parse().ok() }))?;
                let values =
                    sum(args.iter().skip(1).flat_map(scalars).map(|v| {
                        text(&v)?.checked_add(NUMBER_TEXT_BYTES)?.checked_add(v.as_usize().unwrap_or_default())
                    }))?;
                format.len().checked_add(widths)?.checked_add(values)?
            }
        };
        let bytes = bytes.checked_add(VALUE_BYTES)?;
        (bytes <= limit).then_some(bytes)
    }
}

fn sum(mut parts: impl Iterator<Item = Option<usize>>) -> Option<usize> {
    parts.try_fold(0usize, |total, part| total.checked_add(part?))
}

/// A value, or each of the values of keyword arguments (where `indent(width=...)` puts them).
fn scalars(value: &Value) -> Vec<Value> {
    if value.is_kwargs() {
        value.try_iter().map(|keys| keys.filter_map(|key| value.get_item(&key).ok()).collect()).unwrap_or_default()
    } else {
        vec![value.clone()]
    }
}

/// The filters a chat template may use, with their bounds; the others minijinja has (`batch`,
/// `slice`, `groupby`, `chain`, `zip`, `pprint`, and minijinja-contrib's) are left out.
fn filters() -> Vec<(&'static str, Bound, Value)> {
    use Bound::*;
    vec![
        ("length", Small, Value::from_function(filters::length)),
        ("count", Small, Value::from_function(filters::length)),
        ("first", Small, Value::from_function(filters::first)),
        ("last", Small, Value::from_function(filters::last)),
        ("default", Small, Value::from_function(filters::default)),
        ("d", Small, Value::from_function(filters::default)),
        ("attr", Small, Value::from_function(filters::attr)),
        ("int", Small, Value::from_function(filters::int)),
        ("float", Small, Value::from_function(filters::float)),
        ("abs", Small, Value::from_function(filters::abs)),
        ("round", Small, Value::from_function(filters::round)),
        ("bool", Small, Value::from_function(filters::bool)),
        ("min", Small, Value::from_function(filters::min)),
        ("max", Small, Value::from_function(filters::max)),
        ("trim", Text(1), Value::from_function(filters::trim)),
        ("safe", Text(1), Value::from_function(filters::safe)),
        ("string", Text(1), Value::from_function(filters::string)),
        ("lower", Text(3), Value::from_function(filters::lower)),
        ("upper", Text(3), Value::from_function(filters::upper)),
        ("title", Text(3), Value::from_function(filters::title)),
        ("capitalize", Text(3), Value::from_function(filters::capitalize)),
        ("escape", Text(6), Value::from_function(filters::escape)),
        ("e", Text(6), Value::from_function(filters::escape)),
        ("list", Items(VALUE_BYTES + 1), Value::from_function(filters::list)),
        ("reverse", Items(VALUE_BYTES + 1), Value::from_function(filters::reverse)),
        ("sort", Items(VALUE_BYTES + 1), Value::from_function(filters::sort)),
        ("unique", Items(VALUE_BYTES + 1), Value::from_function(filters::unique)),
        ("split", Items(VALUE_BYTES + 1), Value::from_function(filters::split)),
        ("lines", Items(VALUE_BYTES + 1), Value::from_function(filters::lines)),
        ("items", Items(3), Value::from_function(filters::items)),
        ("dictsort", Items(3), Value::from_function(filters::dictsort)),
        ("select", Items(1), Value::from_function(filters::select)),
        ("reject", Items(1), Value::from_function(filters::reject)),
        ("selectattr", Items(1), Value::from_function(filters::selectattr)),
        ("rejectattr", Items(1), Value::from_function(filters::rejectattr)),
        ("map", Items(1), Value::from_function(filters::map)),
        ("sum", Items(1), Value::from_function(filters::sum)),
        ("join", Join, Value::from_function(filters::join)),
        ("replace", Replace, Value::from_function(filters::replace)),
        ("indent", Indent, Value::from_function(filters::indent)),
        ("format", Format, Value::from_function(filters::format)),
    ]
}

/// The bound of a Python string, map or list method (minijinja-contrib's `pycompat`).
fn method_bound(method: &str) -> Bound {
    match method {
        "replace" => Bound::Replace,
        "format" => Bound::Format,
        "join" => Bound::JoinMethod,
        "split" | "splitlines" => Bound::Items(VALUE_BYTES + 1),
        "keys" | "values" | "items" => Bound::Items(3),
        "upper" | "lower" | "title" | "capitalize" => Bound::Text(3),
        "strip" | "lstrip" | "rstrip" => Bound::Text(1),
        _ => Bound::Small,
    }
}

/// Runs `call` if `bound` fits what is left of `budget`, then charges its result.
fn metered_call(
    budget: &Budget,
    bound: Bound,
    args: &[Value],
    call: impl FnOnce() -> Result<Value, Error>,
) -> Result<Value, Error> {
    budget.admit(bound.bytes(args, budget))?;
    let value = call()?;
    budget.charge_value(&value)?;
    Ok(value)
}

/// The environment a chat template renders in, charging `budget`: the listed filters, `range`,
/// `dict`, `namespace`, `raise_exception`, Python's string, map and list methods, minijinja's
/// tests, and the hidden filters of [`super::metered`].
pub(super) fn environment<'s>(budget: &Budget) -> Environment<'s> {
    let mut env = Environment::empty();
    for (name, bound, filter) in filters() {
        let budget = budget.clone();
        env.add_filter(name, move |state: &State, args: Rest<Value>| {
            metered_call(&budget, bound, &args, || filter.call(state, &args))
        });
    }
    let globals = [
        ("range", Bound::Small, Value::from_function(functions::range)),
        ("dict", Bound::Items(1), Value::from_function(functions::dict)),
        ("namespace", Bound::Items(1), Value::from_function(functions::namespace)),
        ("raise_exception", Bound::Text(1), Value::from_function(raise_exception)),
    ];
    for (name, bound, function) in globals {
        let budget = budget.clone();
        env.add_function(name, move |state: &State, args: Rest<Value>| {
            metered_call(&budget, bound, &args, || function.call(state, &args))
        });
    }
    let methods = budget.clone();
    env.set_unknown_method_callback(move |state, value, method, args| {
        let all: Vec<Value> = std::iter::once(value.clone()).chain(args.iter().cloned()).collect();
        metered_call(&methods, method_bound(method), &all, || {
            minijinja_contrib::pycompat::unknown_method_callback(state, value, method, args)
        })
    });
    add_operator_filters(&mut env, budget);
    add_tests(&mut env);
    let writes = budget.clone();
    env.set_formatter(move |out, state, value| {
        // HTML escaping (inside `{% autoescape true %}`) writes at most six bytes per byte.
        let escaping = if value.is_safe() || state.auto_escape() == AutoEscape::None { 1 } else { 6 };
        let len = writes.text_len(value, writes.left() / escaping).map(|len| len * escaping);
        writes.admit(len)?;
        writes.charge(len.unwrap_or_default())?;
        minijinja::escape_formatter(out, state, value)
    });
    env
}

fn raise_exception(message: String) -> Result<Value, Error> {
    Err(Error::new(ErrorKind::InvalidOperation, message))
}

/// The hidden filters that `~`, `*`, `+`, slices and literals are rewritten to.
fn add_operator_filters(env: &mut Environment<'_>, budget: &Budget) {
    let concat = budget.clone();
    env.add_filter(CONCAT, move |left: Value, right: Value| -> Result<Value, Error> {
        let left_len = concat.text_len(&left, concat.left());
        let right_len = left_len.and_then(|len| concat.text_len(&right, concat.left() - len).map(|r| r + len));
        concat.admit(right_len.and_then(|len| len.checked_add(VALUE_BYTES)))?;
        let text = Value::from(format!("{left}{right}"));
        concat.charge_value(&text)?;
        Ok(text)
    });
    let repeat = budget.clone();
    env.add_filter(CHECK_REPEAT, move |pair: Vec<Value>| -> Result<Value, Error> {
        let [a, b] = <[Value; 2]>::try_from(pair).map_err(|_| Error::from(ErrorKind::InvalidOperation))?;
        repeat.admit(repeat_bytes(&a, &b))?;
        Ok(Value::from(vec![b, a]))
    });
    let measure = budget.clone();
    env.add_filter(MEASURE, move |value: Value| -> Result<Value, Error> {
        measure.charge_value(&value)?;
        Ok(value)
    });
}

/// minijinja's tests, under their names.
fn add_tests(env: &mut Environment<'_>) {
    env.add_test("undefined", tests::is_undefined);
    env.add_test("defined", tests::is_defined);
    env.add_test("none", tests::is_none);
    env.add_test("safe", tests::is_safe);
    env.add_test("escaped", tests::is_safe);
    env.add_test("boolean", tests::is_boolean);
    env.add_test("odd", tests::is_odd);
    env.add_test("even", tests::is_even);
    env.add_test("divisibleby", tests::is_divisibleby);
    env.add_test("number", tests::is_number);
    env.add_test("integer", tests::is_integer);
    env.add_test("int", tests::is_integer);
    env.add_test("float", tests::is_float);
    env.add_test("string", tests::is_string);
    env.add_test("sequence", tests::is_sequence);
    env.add_test("iterable", tests::is_iterable);
    env.add_test("mapping", tests::is_mapping);
    env.add_test("startingwith", tests::is_startingwith);
    env.add_test("endingwith", tests::is_endingwith);
    env.add_test("lower", tests::is_lower);
    env.add_test("upper", tests::is_upper);
    env.add_test("sameas", tests::is_sameas);
    for name in ["eq", "equalto", "=="] {
        env.add_test(name, tests::is_eq);
    }
    for name in ["ne", "!="] {
        env.add_test(name, tests::is_ne);
    }
    for name in ["lt", "lessthan", "<"] {
        env.add_test(name, tests::is_lt);
    }
    for name in ["le", "<="] {
        env.add_test(name, tests::is_le);
    }
    for name in ["gt", "greaterthan", ">"] {
        env.add_test(name, tests::is_gt);
    }
    for name in ["ge", ">="] {
        env.add_test(name, tests::is_ge);
    }
    env.add_test("in", tests::is_in);
    env.add_test("true", tests::is_true);
    env.add_test("false", tests::is_false);
    env.add_test("filter", tests::is_filter);
    env.add_test("test", tests::is_test);
}
