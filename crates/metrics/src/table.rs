//! Result tables and their three renderings: markdown, CSV and JSON.
//!
//! A [`Table`] is a title, column names, rows of typed [`Cell`]s and notes (the definitions a
//! reader needs: which Jaccard convention, which attempts count). The renderings:
//!
//! * **Markdown** ([`Table::to_markdown`]): a `### title` heading, a pipe table, the notes as a
//!   list. A [`Cell::Ratio`] prints as `86.7 % (13/15)`, a [`Cell::MeanStd`] as `0.971 ± 0.080`,
//!   a missing value as `–`.
//! * **CSV** ([`Table::to_csv`], RFC 4180 quoting): a `# title` line, then the header and the
//!   rows. Compound cells are spread over several columns so that every field is one number: a
//!   ratio column `SR` becomes `SR`, `SR_count`, `SR_total` (the first is the rate in [0, 1]); a
//!   mean ± std column `J` becomes `J`, `J_std`, `J_n`. Missing values are empty fields.
//! * **JSON** ([`Table::to_json`]): `{"title", "columns", "rows": [{column: value}], "notes"}`
//!   with a ratio as `{"rate", "count", "total"}` (`rate` null when `total` is 0), a mean ± std
//!   as `{"mean", "std", "n"}` and a missing value as `null`.
//!
//! ```
//! use metrics::stats::Ratio;
//! use metrics::table::{Cell, Table};
//!
//! let mut t = Table::new("Simulation", ["model", "SR"]);
//! t.push([Cell::text("symbolic"), Cell::Ratio(Ratio::new(15, 15))]);
//! assert!(t.to_markdown().contains("| symbolic | 100.0 % (15/15) |"));
//! assert!(t.to_csv().contains("model,SR,SR_count,SR_total\nsymbolic,1.0000,15,15\n"));
//! assert_eq!(t.to_json()["rows"][0]["SR"]["count"], 15);
//! ```

use crate::stats::{MeanStd, Ratio};
use serde_json::{Value, json};
use std::fmt::Write as _;

/// One table cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// Text.
    Text(String),
    /// A whole number.
    Int(usize),
    /// A number printed with `decimals` places.
    Float(f64, usize),
    /// A share with its counts.
    Ratio(Ratio),
    /// A mean ± std, printed with `decimals` places; `None` prints as missing.
    MeanStd(Option<MeanStd>, usize),
    /// No value.
    Missing,
}

impl Cell {
    /// A text cell.
    pub fn text(s: impl Into<String>) -> Cell {
        Cell::Text(s.into())
    }

    fn markdown(&self) -> String {
        match self {
            Cell::Text(s) => s.replace('|', "\\|"),
            Cell::Int(n) => n.to_string(),
            Cell::Float(x, d) => format!("{x:.d$}"),
            Cell::Ratio(r) => match r.rate() {
                Some(rate) => format!("{:.1} % ({}/{})", 100.0 * rate, r.count, r.total),
                None => "–".into(),
            },
            Cell::MeanStd(Some(m), d) => format!("{:.d$} ± {:.d$}", m.mean, m.std),
            Cell::MeanStd(None, _) | Cell::Missing => "–".into(),
        }
    }

    /// The CSV fields of this cell (one, or three for compound cells).
    fn csv(&self, compound: Compound) -> Vec<String> {
        match (self, compound) {
            (Cell::Ratio(r), _) => {
                vec![r.rate().map_or_else(String::new, |x| format!("{x:.4}")), r.count.to_string(), r.total.to_string()]
            }
            (Cell::MeanStd(Some(m), d), _) => {
                vec![format!("{:.d$}", m.mean, d = d + 1), format!("{:.d$}", m.std, d = d + 1), m.n.to_string()]
            }
            (Cell::MeanStd(None, _), _) => vec![String::new(); 3],
            (Cell::Missing, Compound::Ratio | Compound::MeanStd) => vec![String::new(); 3],
            (Cell::Text(s), _) => vec![s.clone()],
            (Cell::Int(n), _) => vec![n.to_string()],
            (Cell::Float(x, d), _) => vec![format!("{x:.d$}")],
            (Cell::Missing, Compound::Single) => vec![String::new()],
        }
    }

    fn json(&self) -> Value {
        match self {
            Cell::Text(s) => json!(s),
            Cell::Int(n) => json!(n),
            Cell::Float(x, _) => json!(x),
            Cell::Ratio(r) => json!({"rate": r.rate(), "count": r.count, "total": r.total}),
            Cell::MeanStd(Some(m), _) => json!({"mean": m.mean, "std": m.std, "n": m.n}),
            Cell::MeanStd(None, _) | Cell::Missing => Value::Null,
        }
    }
}

/// How a column spreads over CSV fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Compound {
    Single,
    Ratio,
    MeanStd,
}

/// A titled table.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// The title.
    pub title: String,
    /// The column names.
    pub columns: Vec<String>,
    /// The rows, each as long as `columns`.
    pub rows: Vec<Vec<Cell>>,
    /// Notes printed under the table.
    pub notes: Vec<String>,
}

impl Table {
    /// An empty table.
    pub fn new<S: Into<String>>(title: impl Into<String>, columns: impl IntoIterator<Item = S>) -> Table {
        Table { title: title.into(), columns: columns.into_iter().map(Into::into).collect(), ..Table::default() }
    }

    /// Appends a row (padded with missing cells, or cut, to the number of columns).
    pub fn push(&mut self, row: impl IntoIterator<Item = Cell>) {
        let mut row: Vec<Cell> = row.into_iter().collect();
        row.resize(self.columns.len(), Cell::Missing);
        self.rows.push(row);
    }

    /// Appends a note.
    pub fn note(&mut self, note: impl Into<String>) -> &mut Table {
        self.notes.push(note.into());
        self
    }

    /// The markdown rendering.
    pub fn to_markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "### {}\n", self.title);
        let header: Vec<String> = self.columns.iter().map(|c| c.replace('|', "\\|")).collect();
        let _ = writeln!(out, "| {} |", header.join(" | "));
        let _ = writeln!(out, "|{}|", self.columns.iter().map(|_| "---").collect::<Vec<_>>().join("|"));
        for row in &self.rows {
            let cells: Vec<String> = row.iter().map(Cell::markdown).collect();
            let _ = writeln!(out, "| {} |", cells.join(" | "));
        }
        if !self.notes.is_empty() {
            out.push('\n');
            for note in &self.notes {
                let _ = writeln!(out, "- {note}");
            }
        }
        out
    }

    fn compound(&self, column: usize) -> Compound {
        let mut kinds = self.rows.iter().filter_map(|r| match r.get(column) {
            Some(Cell::Ratio(_)) => Some(Compound::Ratio),
            Some(Cell::MeanStd(..)) => Some(Compound::MeanStd),
            Some(Cell::Missing) | None => None,
            Some(_) => Some(Compound::Single),
        });
        kinds.next().unwrap_or(Compound::Single)
    }

    /// The CSV rendering (see the [module docs](self)).
    pub fn to_csv(&self) -> String {
        let compounds: Vec<Compound> = (0..self.columns.len()).map(|i| self.compound(i)).collect();
        let mut out = String::new();
        let _ = writeln!(out, "# {}", self.title.replace('\n', " "));
        let mut header = Vec::new();
        for (name, compound) in self.columns.iter().zip(&compounds) {
            header.push(name.clone());
            match compound {
                Compound::Ratio => header.extend([format!("{name}_count"), format!("{name}_total")]),
                Compound::MeanStd => header.extend([format!("{name}_std"), format!("{name}_n")]),
                Compound::Single => {}
            }
        }
        let _ = writeln!(out, "{}", header.iter().map(|f| csv_field(f)).collect::<Vec<_>>().join(","));
        for row in &self.rows {
            let fields: Vec<String> = row
                .iter()
                .zip(&compounds)
                .flat_map(|(cell, &compound)| cell.csv(compound))
                .map(|f| csv_field(&f))
                .collect();
            let _ = writeln!(out, "{}", fields.join(","));
        }
        out
    }

    /// The JSON rendering (see the [module docs](self)).
    pub fn to_json(&self) -> Value {
        let rows: Vec<Value> = self
            .rows
            .iter()
            .map(|row| Value::Object(self.columns.iter().cloned().zip(row.iter().map(Cell::json)).collect()))
            .collect();
        json!({"title": self.title, "columns": self.columns, "rows": rows, "notes": self.notes})
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_owned()
    }
}

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    /// Markdown tables.
    #[default]
    Markdown,
    /// CSV, one block per table.
    Csv,
    /// One JSON document.
    Json,
}

/// Renders `tables` in `format`; for JSON, `extra` fields are added to the top-level object
/// (`{"tables": [...], ...extra}`), for markdown and CSV they are ignored.
pub fn render(tables: &[Table], format: Format, extra: serde_json::Map<String, Value>) -> String {
    match format {
        Format::Markdown => tables.iter().map(Table::to_markdown).collect::<Vec<_>>().join("\n"),
        Format::Csv => tables.iter().map(Table::to_csv).collect::<Vec<_>>().join("\n"),
        Format::Json => {
            let mut top = serde_json::Map::new();
            top.insert("tables".into(), Value::Array(tables.iter().map(Table::to_json).collect()));
            top.extend(extra);
            let mut s = serde_json::to_string_pretty(&Value::Object(top)).unwrap_or_default();
            s.push('\n');
            s
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::mean_std;

    fn table() -> Table {
        let mut t = Table::new("Offline, all samples", ["subset", "n", "BT-CPP", "Jaccard", "x"]);
        t.push([
            Cell::text("linear"),
            Cell::Int(4),
            Cell::Ratio(Ratio::new(3, 4)),
            Cell::MeanStd(mean_std([1.0, 0.5]), 3),
            Cell::Float(0.126, 2),
        ]);
        t.push([Cell::text("a, \"b\" | c"), Cell::Int(0), Cell::Ratio(Ratio::new(0, 0)), Cell::MeanStd(None, 3)]);
        t.note("Jaccard over BT-CPP-valid outputs only");
        t
    }

    #[test]
    fn markdown() {
        let md = table().to_markdown();
        assert_eq!(
            md,
            "### Offline, all samples\n\n| subset | n | BT-CPP | Jaccard | x |\n|---|---|---|---|---|\n\
             | linear | 4 | 75.0 % (3/4) | 0.750 ± 0.250 | 0.13 |\n| a, \"b\" \\| c | 0 | – | – | – |\n\n\
             - Jaccard over BT-CPP-valid outputs only\n"
        );
    }

    #[test]
    fn csv_spreads_compound_cells() {
        let csv = table().to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "# Offline, all samples");
        assert_eq!(lines[1], "subset,n,BT-CPP,BT-CPP_count,BT-CPP_total,Jaccard,Jaccard_std,Jaccard_n,x");
        assert_eq!(lines[2], "linear,4,0.7500,3,4,0.7500,0.2500,2,0.13");
        assert_eq!(lines[3], "\"a, \"\"b\"\" | c\",0,,0,0,,,,");
    }

    #[test]
    fn json_keeps_numbers() {
        let v = table().to_json();
        assert_eq!(v["rows"][0]["BT-CPP"], json!({"rate": 0.75, "count": 3, "total": 4}));
        assert_eq!(v["rows"][0]["Jaccard"]["n"], 2);
        assert_eq!(v["rows"][1]["BT-CPP"]["rate"], Value::Null);
        assert_eq!(v["rows"][1]["x"], Value::Null);
        let mut extra = serde_json::Map::new();
        extra.insert("skipped".into(), json!(2));
        let all: Value = serde_json::from_str(&render(&[table()], Format::Json, extra)).expect("JSON");
        assert_eq!((all["skipped"].as_u64(), all["tables"].as_array().map(Vec::len)), (Some(2), Some(1)));
    }
}
