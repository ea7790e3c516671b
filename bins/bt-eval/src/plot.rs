//! `--plot DIR`: figures as PNG and SVG (plotters), text in DejaVu Sans embedded in the binary so
//! that no system font is needed.
//!
//! * `sim` / `bench`: `sr.{png,svg}` — SR (first attempt) and Pass@k bars per model × prompting;
//!   `tasks.{png,svg}` — a per-task success heatmap (successes / attempts per cell).
//! * `offline`: `offline.{png,svg}` — XML validity, BT-CPP validity, structural compliance and both
//!   Jaccard averages, for all samples and per subset.

use crate::episodes::Episode;
use crate::report::grouped;
use anyhow::{Context, Result, anyhow};
use bddl_sim::benchmark::Suite;
use metrics::offline::{OfflineReport, OfflineSummary};
use metrics::sim::{AttemptOutcome, summarize_tasks};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;
use std::sync::OnceLock;

const FONT: &str = "sans-serif";

fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok { Ok(()) } else { Err(anyhow!("the embedded DejaVu Sans font could not be read")) }
}

/// Grouped bars: one group per label, one bar per series, values in percent.
struct Bars {
    title: String,
    y_label: String,
    groups: Vec<(String, String)>,
    series: Vec<(String, RGBColor, Vec<Option<f64>>)>,
}

/// A heatmap: rows × columns of (successes, attempts).
struct Heatmap {
    title: String,
    rows: Vec<String>,
    columns: Vec<(String, String)>,
    cells: Vec<Vec<Option<(usize, usize)>>>,
}

const PALETTE: [RGBColor; 5] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x8c, 0x56, 0x4b),
];

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e}")
}

fn draw_bars<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, bars: &Bars) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let n = bars.groups.len().max(1);
    let mut chart = ChartBuilder::on(root)
        .caption(&bars.title, (FONT, 22))
        .margin(16)
        .margin_right(24)
        .x_label_area_size(84)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..n as f64, 0f64..108f64)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_labels(12)
        .max_light_lines(1)
        .bold_line_style(BLACK.mix(0.12))
        .y_label_formatter(&|v| if *v <= 100.0 { format!("{v:.0}") } else { String::new() })
        .y_desc(bars.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .draw()
        .map_err(err)?;
    let per_group = bars.series.len().max(1) as f64;
    let width = 0.8 / per_group;
    for (s, (_, color, values)) in bars.series.iter().enumerate() {
        let color = *color;
        let rects = values.iter().enumerate().filter_map(move |(g, v)| {
            let v = (*v)?;
            let x0 = g as f64 + 0.1 + s as f64 * width;
            Some(Rectangle::new([(x0, 0.0), (x0 + width * 0.92, v)], color.filled()))
        });
        chart.draw_series(rects).map_err(err)?;
        let labels = values.iter().enumerate().filter_map(move |(g, v)| {
            let v = (*v)?;
            let x = g as f64 + 0.1 + (s as f64 + 0.46) * width;
            let style = TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom));
            Some(Text::new(format!("{v:.0}"), (x, v + 1.0), style))
        });
        chart.draw_series(labels).map_err(err)?;
    }
    // Group labels under the axis, two lines each, then the legend in one row.
    let area = chart.plotting_area();
    let mut bottom = 0;
    for (g, (first, second)) in bars.groups.iter().enumerate() {
        let (x, y) = area.map_coordinate(&(g as f64 + 0.5, 0.0));
        let style = TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
        root.draw(&Text::new(first.clone(), (x, y + 8), style.clone())).map_err(err)?;
        root.draw(&Text::new(second.clone(), (x, y + 26), style)).map_err(err)?;
        bottom = y;
    }
    let entry = TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let widths: Vec<i32> = bars
        .series
        .iter()
        .map(|(name, _, _)| root.estimate_text_size(name, &entry).map_or(120, |(w, _)| w as i32) + 40)
        .collect();
    let (x0, x1) = (area.get_pixel_range().0.start, area.get_pixel_range().0.end);
    let mut x = x0 + ((x1 - x0) - widths.iter().sum::<i32>()).max(0) / 2;
    let y = bottom + 62;
    for ((name, color, _), w) in bars.series.iter().zip(&widths) {
        root.draw(&Rectangle::new([(x, y - 7), (x + 14, y + 7)], color.filled())).map_err(err)?;
        root.draw(&Text::new(name.clone(), (x + 20, y), entry.clone())).map_err(err)?;
        x += w;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Red (0) through yellow to green (1).
fn ramp(share: f64) -> RGBColor {
    let s = share.clamp(0.0, 1.0);
    let lerp = |a: u8, b: u8, t: f64| (f64::from(a) + (f64::from(b) - f64::from(a)) * t).round() as u8;
    let (red, yellow, green) = ((0xd7, 0x30, 0x27), (0xfe, 0xe0, 0x8b), (0x1a, 0x98, 0x50));
    let (from, to, t) = if s < 0.5 { (red, yellow, s * 2.0) } else { (yellow, green, s * 2.0 - 1.0) };
    RGBColor(lerp(from.0, to.0, t), lerp(from.1, to.1, t), lerp(from.2, to.2, t))
}

const ROW_H: i32 = 30;
const COL_W: i32 = 110;
const LABEL_W: i32 = 360;
const TOP: i32 = 100;

fn heatmap_size(h: &Heatmap) -> (u32, u32) {
    let w = LABEL_W + COL_W * h.columns.len() as i32 + 30;
    let ht = TOP + ROW_H * h.rows.len() as i32 + 60;
    (w.max(LABEL_W + 520) as u32, ht as u32)
}

fn draw_heatmap<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, h: &Heatmap) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let center = |size: u32| TextStyle::from((FONT, size).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    let left = TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Right, VPos::Center));
    let width = root.dim_in_pixel().0 as i32;
    root.draw(&Text::new(h.title.clone(), (width / 2, 24), center(20))).map_err(err)?;
    for (c, (first, second)) in h.columns.iter().enumerate() {
        let x = LABEL_W + COL_W * c as i32 + COL_W / 2;
        root.draw(&Text::new(first.clone(), (x, TOP - 38), center(14))).map_err(err)?;
        root.draw(&Text::new(second.clone(), (x, TOP - 18), center(14))).map_err(err)?;
    }
    for (r, label) in h.rows.iter().enumerate() {
        let y = TOP + ROW_H * r as i32;
        root.draw(&Text::new(label.clone(), (LABEL_W - 10, y + ROW_H / 2), left.clone())).map_err(err)?;
        for (c, cell) in h.cells[r].iter().enumerate() {
            let x = LABEL_W + COL_W * c as i32;
            let (fill, text) = match cell {
                Some((s, n)) if *n > 0 => (ramp(*s as f64 / *n as f64), format!("{s}/{n}")),
                _ => (RGBColor(0xe0, 0xe0, 0xe0), "–".to_owned()),
            };
            root.draw(&Rectangle::new([(x + 1, y + 1), (x + COL_W - 1, y + ROW_H - 1)], fill.filled())).map_err(err)?;
            root.draw(&Text::new(text, (x + COL_W / 2, y + ROW_H / 2), center(14))).map_err(err)?;
        }
    }
    let y = TOP + ROW_H * h.rows.len() as i32 + 30;
    let legend = TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    root.draw(&Text::new("cell: successful attempts / attempts".to_owned(), (LABEL_W, y), legend.clone()))
        .map_err(err)?;
    for (i, share) in [0.0, 0.5, 1.0].iter().enumerate() {
        let x = LABEL_W + 280 + 70 * i as i32;
        root.draw(&Rectangle::new([(x, y - 8), (x + 16, y + 8)], ramp(*share).filled())).map_err(err)?;
        root.draw(&Text::new(format!("{:.0} %", share * 100.0), (x + 20, y), legend.clone())).map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws `name.png` and `name.svg` in `dir`.
macro_rules! both {
    ($dir:expr, $name:expr, $size:expr, $draw:ident, $data:expr) => {{
        let png = $dir.join(format!("{}.png", $name));
        $draw(&BitMapBackend::new(&png, $size).into_drawing_area(), $data)
            .with_context(|| format!("writing {}", png.display()))?;
        let svg = $dir.join(format!("{}.svg", $name));
        $draw(&SVGBackend::new(&svg, $size).into_drawing_area(), $data)
            .with_context(|| format!("writing {}", svg.display()))?;
    }};
}

fn prepare(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    register_font()
}

fn pct(r: metrics::stats::Ratio) -> Option<f64> {
    r.rate().map(|x| 100.0 * x)
}

/// The `sim` / `bench` figures.
pub fn sim(dir: &Path, suite: &Suite, episodes: &[Episode], k: u32) -> Result<()> {
    prepare(dir)?;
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
    };
    let width = (140 * labels.len() as u32 + 200).max(720);
    both!(dir, "sr", (width, 520), draw_bars, &bars);

    let tasks: Vec<&bddl_sim::benchmark::Task> =
        suite.tasks().iter().filter(|t| groups.values().any(|g| g.contains_key(&t.id))).collect();
    let heat = Heatmap {
        title: "Per-task success".into(),
        rows: tasks.iter().map(|t| format!("{} ({})", t.id, t.difficulty)).collect(),
        columns: labels,
        cells: tasks
            .iter()
            .map(|t| groups.values().map(|g| g.get(&t.id).map(|a| (a.successes(), a.len()))).collect())
            .collect(),
    };
    let size = heatmap_size(&heat);
    both!(dir, "tasks", size, draw_heatmap, &heat);
    Ok(())
}

/// The `offline` figure.
pub fn offline(dir: &Path, report: &OfflineReport) -> Result<()> {
    prepare(dir)?;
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
            series("BT-CPP valid", PALETTE[1], &|s| pct(s.btcpp_valid)),
            series("structural compliance", PALETTE[2], &|s| pct(s.structural)),
            series("Jaccard (BT-CPP-valid only)", PALETTE[3], &|s| s.jaccard_valid.map(|m| 100.0 * m.mean)),
            series("Jaccard (all, invalid = 0)", PALETTE[4], &|s| s.jaccard_all.map(|m| 100.0 * m.mean)),
        ],
    };
    both!(dir, "offline", (900, 540), draw_bars, &bars);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_ends() {
        assert_eq!(ramp(0.0), RGBColor(0xd7, 0x30, 0x27));
        assert_eq!(ramp(1.0), RGBColor(0x1a, 0x98, 0x50));
        assert_eq!(ramp(0.5), RGBColor(0xfe, 0xe0, 0x8b));
    }
}
