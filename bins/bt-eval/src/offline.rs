//! `bt-eval offline`: structural metrics of predictions against reference trees.

use crate::args::{MissingArg, OfflineArgs, TagsArg};
use crate::input::{Field, Issues, id_field, records, seconds, text_field};
use crate::output;
use anyhow::{Context, Result};
use bt_cli::Exit;
use bt_cli::input::{display_name, read_text};
use bt_core::{PrimitiveLibrary, Registry};
use bt_validate::Validator;
use metrics::offline::{GoldTree, OfflineReport, OfflineScorer, OfflineSummary, SampleScore, Subset, summarize};
use metrics::structure::TagSet;
use metrics::table::{Cell, Table};
use serde_json::{Map, Value, json};
use std::collections::HashMap;

/// Gold tree fields, in the order they are looked up.
const GOLD_TREE: [&str; 3] = ["xml", "bt_xml", "tree"];
/// Prediction fields.
const PRED_OUTPUT: [&str; 6] = ["output", "text", "raw", "vlm_output", "xml", "bt_xml"];
/// Time fields.
const TIME: [&str; 3] = ["time", "inference_time", "seconds"];

/// The validator of `--library` (PAL v1 by default), every primitive allowed.
pub fn validator(library: Option<&std::path::Path>) -> Result<Validator> {
    let library = match library {
        Some(path) => PrimitiveLibrary::from_path(path)?,
        None => PrimitiveLibrary::pal_v1(),
    };
    let registry = Registry::new(library).context("the primitive library clashes with BehaviorTree.CPP's builtins")?;
    Ok(Validator::new(registry, Default::default()))
}

struct GoldLine {
    line: usize,
    id: String,
    xml: String,
    tree: GoldTree,
}

struct PredLine {
    line: usize,
    output: Option<String>,
    time: Option<f64>,
}

fn read_gold(text: &str, file: &str, scorer: &OfflineScorer, issues: &mut Issues) -> Vec<GoldLine> {
    let mut gold: Vec<GoldLine> = Vec::new();
    let mut seen: HashMap<String, usize> = HashMap::new();
    for (line, record) in records(text) {
        let parsed = record.and_then(|r| {
            let id = id_field(&r, "id")?;
            let xml = match text_field(&r, &GOLD_TREE)? {
                Field::Text(xml) => xml.to_owned(),
                Field::Null(name) => return Err(format!("`{name}` is null: a reference needs a tree")),
                Field::Absent => return Err("no reference tree (`xml`)".into()),
            };
            let subset = match text_field(&r, &["subset"])? {
                Field::Text(label) => Some(
                    Subset::parse(label)
                        .ok_or_else(|| format!("unknown subset `{label}` (expected linear or decorator)"))?,
                ),
                Field::Null(_) | Field::Absent => None,
            };
            Ok((id, xml, subset))
        });
        match parsed {
            Err(message) => issues.skip(file, line, message),
            Ok((id, xml, subset)) => {
                if let Some(first) = seen.get(&id) {
                    issues.skip(file, line, format!("duplicate id `{id}` (first on line {first})"));
                    continue;
                }
                let tree = scorer.gold(&xml, subset);
                if tree.shape.is_none() {
                    issues.warn(
                        file,
                        line,
                        format!("id `{id}`: the reference tree is not well-formed XML (scored with empty tag and action sets)"),
                    );
                }
                seen.insert(id.clone(), line);
                gold.push(GoldLine { line, id, xml, tree });
            }
        }
    }
    gold
}

fn read_pred(text: &str, file: &str, issues: &mut Issues) -> (HashMap<String, PredLine>, Vec<(String, usize)>) {
    let mut preds: HashMap<String, PredLine> = HashMap::new();
    let mut order = Vec::new();
    for (line, record) in records(text) {
        let parsed = record.and_then(|r| {
            let id = id_field(&r, "id")?;
            let output = match text_field(&r, &PRED_OUTPUT)? {
                Field::Text(s) => Some(s.to_owned()),
                Field::Null(_) => None,
                Field::Absent => return Err("no prediction (`output`)".into()),
            };
            Ok((id, output, seconds(&r, &TIME)))
        });
        match parsed {
            Err(message) => issues.skip(file, line, message),
            Ok((id, output, time)) => {
                if let Some(first) = preds.get(&id) {
                    issues.skip(file, line, format!("duplicate id `{id}` (first on line {})", first.line));
                    continue;
                }
                order.push((id.clone(), line));
                preds.insert(id, PredLine { line, output, time });
            }
        }
    }
    (preds, order)
}

/// `bt-eval offline`.
pub fn run(args: &OfflineArgs) -> Result<Exit> {
    let tags = match args.tags {
        TagsArg::Paper => TagSet::Paper,
        TagsArg::Reference => TagSet::Reference,
    };
    let scorer = OfflineScorer::new(validator(args.library.as_deref())?, tags);
    let (gold_file, pred_file) = (display_name(&args.gold), display_name(&args.pred));
    let gold_text = read_text(&args.gold)?;
    let pred_text = read_text(&args.pred)?;
    let mut issues = Issues::new(args.output.quiet);
    let gold = read_gold(&gold_text, &gold_file, &scorer, &mut issues);
    let (mut preds, order) = read_pred(&pred_text, &pred_file, &mut issues);
    let gold_ids: HashMap<&str, usize> = gold.iter().map(|g| (g.id.as_str(), g.line)).collect();
    for (id, line) in &order {
        if !gold_ids.contains_key(id.as_str()) {
            issues.skip(&pred_file, *line, format!("id `{id}` has no reference in {gold_file}"));
        }
    }

    let bar = output::progress(gold.len(), args.output.quiet, "offline");
    let mut scores: Vec<(String, SampleScore)> = Vec::new();
    for g in &gold {
        bar.inc(1);
        let score = match preds.remove(&g.id) {
            Some(p) => {
                let mut s = scorer.score(&g.tree, p.output.as_deref());
                s.time = p.time;
                s
            }
            None => match args.missing {
                MissingArg::Skip => {
                    issues.skip(&gold_file, g.line, format!("id `{}` has no prediction in {pred_file}", g.id));
                    continue;
                }
                MissingArg::Invalid => {
                    issues.warn(&gold_file, g.line, format!("id `{}` has no prediction: scored as invalid", g.id));
                    scorer.score(&g.tree, None)
                }
            },
        };
        scores.push((g.id.clone(), score));
    }
    bar.finish_and_clear();
    if scores.is_empty() {
        anyhow::bail!("no sample could be scored ({} input line(s) skipped)", issues.skipped());
    }

    let only: Vec<SampleScore> = scores.iter().map(|(_, s)| s.clone()).collect();
    let report = OfflineReport::new(&only);
    // The ceiling of every column: each reference tree scored as its own prediction.
    let ceiling: Vec<SampleScore> = gold.iter().map(|g| scorer.score(&g.tree, Some(&g.xml))).collect();
    let ceiling = summarize(&ceiling);
    let tables = vec![table(&report, &ceiling, tags, &issues)];
    if let Some(dir) = &args.output.plot {
        crate::plot::offline(dir, &report)?;
    }
    let mut extra = Map::new();
    extra.insert("command".into(), json!("offline"));
    extra.insert("tags".into(), json!(tags));
    extra.insert("scored".into(), json!(scores.len()));
    extra.insert("skipped".into(), issues.to_json());
    extra.insert(
        "samples".into(),
        Value::Array(
            scores
                .iter()
                .map(|(id, s)| {
                    json!({"id": id, "subset": s.subset, "xml_valid": s.xml_valid, "btcpp_valid": s.btcpp_valid,
                           "btcpp_valid_reference": s.btcpp_valid_reference, "structural_match": s.structural_match,
                           "jaccard": s.jaccard, "time": s.time})
                })
                .collect(),
        ),
    );
    output::emit(&tables, &args.output, extra)?;
    issues.summary(scores.len(), "sample(s)");
    output::finish(scores.len(), issues.skipped(), "sample")
}

fn row(name: &str, s: &OfflineSummary) -> Vec<Cell> {
    vec![
        Cell::text(name),
        Cell::Int(s.n),
        Cell::Ratio(s.xml_valid),
        Cell::Ratio(s.btcpp_valid),
        Cell::Ratio(s.btcpp_valid_reference),
        Cell::Ratio(s.structural),
        Cell::Ratio(s.structural_of_btcpp),
        Cell::Ratio(s.structural_of_btcpp_reference),
        Cell::MeanStd(s.jaccard_valid, 3),
        Cell::MeanStd(s.jaccard_valid_reference, 3),
        Cell::MeanStd(s.jaccard_all, 3),
        Cell::MeanStd(s.time, 2),
    ]
}

/// The row of each reference tree scored as its own prediction.
const GOLD_ROW: &str = "gold as prediction";

fn table(report: &OfflineReport, ceiling: &OfflineSummary, tags: TagSet, issues: &Issues) -> Table {
    let mut t = Table::new(
        "Offline structural metrics",
        [
            "subset",
            "n",
            "XML valid",
            "BT-CPP valid (mmbt)",
            "BT-CPP valid (reference)",
            "structural compliance",
            "structural, of BT-CPP valid (mmbt)",
            "structural, of BT-CPP valid (reference)",
            "action Jaccard, BT-CPP-valid (mmbt) only",
            "action Jaccard, BT-CPP-valid (reference) only",
            "action Jaccard, all outputs (invalid = 0)",
            "time (s)",
        ],
    );
    t.push(row("all", &report.all));
    t.push(row("linear", &report.linear));
    t.push(row("decorator", &report.decorator));
    t.push(row(GOLD_ROW, ceiling));
    let count = |r: metrics::stats::Ratio| format!("{}/{}", r.count, r.total);
    t.note(format!(
        "Structural compliance: the output is well-formed XML and has the reference tree's set of decorator tags \
         among {{{}}}: {} of all samples (linear {}, decorator {}).",
        tags.tags().join(", "),
        count(report.all.structural),
        count(report.linear.structural),
        count(report.decorator.structural),
    ));
    t.note(
        "BT-CPP valid (mmbt): BehaviorTree.CPP 4.8.2 would load the tree with the primitive library registered \
         (bt-validate). BT-CPP valid (reference): the reference benchmark's check, well-formed with at least one \
         BehaviorTree, each with an ID and exactly one child element (node types and ports unchecked).",
    );
    t.note(
        "Action Jaccard over distinct primitives (structural tags excluded), mean ± population std: over the \
         outputs valid in each BT-CPP reading only (the reference reports the second; its n is that valid count), \
         then over all outputs with every output that is not BT-CPP valid (mmbt) counted as 0.",
    );
    t.note(format!(
        "{GOLD_ROW}: every reference tree read ({}) scored against itself, the ceiling of each column.",
        ceiling.n
    ));
    if let Some(note) = issues.note() {
        t.note(note);
    }
    t
}
