//! The one thing minijinja evaluates while compiling: constant expressions.
//!
//! minijinja folds an expression whose operands are all constants into its value when it
//! compiles the template, before any budget applies. Folding `+`, `~`, comparisons and
//! arithmetic makes values no longer than the literals they join (numbers write at most a few
//! hundred digits), but `*` repeats a string up to 100 MB, or a list without limit, so that a few
//! bytes of template would allocate gigabytes. A template that multiplies two constants is
//! refused when it is loaded; one that multiplies a variable is metered when it renders.

use minijinja::machinery::{WhitespaceConfig, parse};
use minijinja::syntax::SyntaxConfig;
use serde_json::Value as Json;

/// Whether `source`, read with this crate's whitespace rules, multiplies two constants; `Err`
/// holds minijinja's syntax error.
pub(super) fn multiplies_constants(source: &str) -> Result<bool, minijinja::Error> {
    let whitespace = WhitespaceConfig { keep_trailing_newline: false, lstrip_blocks: true, trim_blocks: true };
    let ast = parse(source, "chat", SyntaxConfig, whitespace)?;
    let ast = serde_json::to_value(&ast)
        .map_err(|e| minijinja::Error::new(minijinja::ErrorKind::BadSerialization, e.to_string()))?;
    Ok(has_constant_product(&ast))
}

/// Expression kinds minijinja never folds (so an operand holding one is not constant).
const VARYING: [&str; 8] = ["Var", "Call", "Filter", "Test", "GetAttr", "GetItem", "Slice", "IfExpr"];

/// Whether any `*` node in `ast` has two operands without a varying part.
fn has_constant_product(ast: &Json) -> bool {
    match ast {
        Json::Object(node) => {
            let product = (node.get("expr") == Some(&Json::from("BinOp")))
                .then(|| &node["inner"][0])
                .filter(|op| op["op"] == "Mul");
            if let Some(op) = product
                && !varies(&op["left"])
                && !varies(&op["right"])
            {
                return true;
            }
            node.values().any(has_constant_product)
        }
        Json::Array(items) => items.iter().any(has_constant_product),
        _ => false,
    }
}

/// Whether an expression (as JSON, its kind under `expr`) holds a part minijinja does not fold.
/// Constants' own values are not looked into.
fn varies(expr: &Json) -> bool {
    match expr {
        Json::Object(node) => match node.get("expr").and_then(Json::as_str) {
            Some("Const") => false,
            Some(kind) if VARYING.contains(&kind) => true,
            _ => node.values().any(varies),
        },
        Json::Array(items) => items.iter().any(varies),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_products_of_constants_are_found() {
        for constant in ["{{ 'x' * 3 }}", "{{ ('a' ~ 'b') * (2 ** 10) }}", "{% set s = [1] * 9 %}", "{{ -(2 * 3) }}"] {
            assert!(multiplies_constants(constant).unwrap(), "{constant}");
        }
        for varying in ["{{ s * 3 }}", "{{ 'x' * n }}", "{{ 'x' * (messages | length) }}", "{{ 'Var' ~ 'x' }}"] {
            assert!(!multiplies_constants(varying).unwrap(), "{varying}");
        }
        assert!(multiplies_constants("{% for %}").is_err());
    }
}
