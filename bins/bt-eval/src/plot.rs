//! `--plot DIR`: figures as PNG and SVG, drawn by [`metrics::plot`] (text in DejaVu Sans embedded
//! in the binary so that no system font is needed).
//!
//! * `sim` / `bench`: `sr.{png,svg}` — SR (first attempt) and Pass@k bars per model × prompting;
//!   `tasks.{png,svg}` — a per-task success heatmap (successes / attempts per cell).
//! * `offline`: `offline.{png,svg}` — XML validity, BT-CPP validity, structural compliance and both
//!   Jaccard averages, for all samples and per subset.

use crate::args::ClassesArg;
use crate::episodes::Episode;
use crate::report::{class_of, grouped};
use anyhow::Result;
use bddl_sim::benchmark::Suite;
use metrics::offline::{OfflineReport, OfflineSummary};
use metrics::plot::{Bars, Heatmap, PALETTE, RGBColor, write_both};
use metrics::sim::{AttemptOutcome, summarize_tasks};
use std::path::Path;

fn pct(r: metrics::stats::Ratio) -> Option<f64> {
    r.rate().map(|x| 100.0 * x)
}

/// The `sim` / `bench` figures.
pub fn sim(dir: &Path, suite: &Suite, episodes: &[Episode], k: u32, classes: ClassesArg) -> Result<()> {
    let groups = grouped(episodes, |e| Some(AttemptOutcome { success: e.success, bt_valid: e.bt_valid }));
    let labels: Vec<(String, String)> = groups.keys().map(|(m, p)| (m.clone(), p.to_string())).collect();
    let summaries: Vec<_> = groups.values().map(|g| summarize_tasks(g.values(), k)).collect();
    let bars = Bars {
        title: "Success rate per model × prompting".into(),
        y_label: "%".into(),
        groups: labels.clone(),
        series: vec![
            ("SR (% of tasks)".into(), PALETTE[0], summaries.iter().map(|s| pct(s.sr)).collect()),
            (
                format!("Pass@{k}, any of attempts 1–{k} (% of tasks)"),
                PALETTE[2],
                summaries.iter().map(|s| pct(s.pass_any)).collect(),
            ),
            ("BT-valid (% of attempts)".into(), PALETTE[3], summaries.iter().map(|s| pct(s.bt_valid)).collect()),
        ],
        size: ((140 * labels.len() as u32 + 200).max(720), 520),
    };
    write_both(&bars, dir, "sr")?;

    let tasks: Vec<&bddl_sim::benchmark::Task> =
        suite.tasks().iter().filter(|t| groups.values().any(|g| g.contains_key(&t.id))).collect();
    let heat = Heatmap {
        title: "Per-task success".into(),
        rows: tasks.iter().map(|t| format!("{} ({})", t.id, class_of(t, classes))).collect(),
        columns: labels,
        cells: tasks
            .iter()
            .map(|t| groups.values().map(|g| g.get(&t.id).map(|a| (a.successes(), a.len()))).collect())
            .collect(),
    };
    write_both(&heat, dir, "tasks")?;
    Ok(())
}

/// The `offline` figure.
pub fn offline(dir: &Path, report: &OfflineReport) -> Result<()> {
    let subsets: [(&str, &OfflineSummary); 3] =
        [("all", &report.all), ("linear", &report.linear), ("decorator", &report.decorator)];
    let series = |name: &str, color: RGBColor, f: &dyn Fn(&OfflineSummary) -> Option<f64>| {
        (name.to_owned(), color, subsets.iter().map(|(_, s)| f(s)).collect::<Vec<_>>())
    };
    let bars = Bars {
        title: "Offline structural metrics".into(),
        y_label: "% of samples (Jaccard × 100)".into(),
        groups: subsets.iter().map(|(name, s)| ((*name).to_owned(), format!("n = {}", s.n))).collect(),
        series: vec![
            series("XML valid", PALETTE[0], &|s| pct(s.xml_valid)),
            series("BT-CPP valid (mmbt)", PALETTE[1], &|s| pct(s.btcpp_valid)),
            series("BT-CPP valid (reference)", RGBColor(140, 86, 75), &|s| pct(s.btcpp_valid_reference)),
            series("structural compliance", PALETTE[2], &|s| pct(s.structural)),
            series("Jaccard (BT-CPP-valid (mmbt) only)", PALETTE[3], &|s| s.jaccard_valid.map(|m| 100.0 * m.mean)),
            series("Jaccard (all, invalid = 0)", PALETTE[4], &|s| s.jaccard_all.map(|m| 100.0 * m.mean)),
        ],
        size: (900, 540),
    };
    write_both(&bars, dir, "offline")?;
    Ok(())
}
