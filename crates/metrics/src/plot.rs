//! Figures as PNG and SVG (plotters), text in DejaVu Sans embedded in the binary so that no
//! system font is needed: grouped bars ([`Bars`]), a success heatmap ([`Heatmap`]) and a
//! training loss curve ([`LossCurve`]). Every figure implements [`Figure`] and is written with
//! [`write_png`], [`write_svg`] or [`write_both`]; these are the crate's only functions that
//! touch the file system.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The colour type of [`Bars`] series and [`PALETTE`].
pub use plotters::style::RGBColor;

/// The font family every figure's text uses (DejaVu Sans, registered by [`register_font`]).
pub const FONT: &str = "sans-serif";

/// Series colours, in order (matplotlib's first five).
pub const PALETTE: [RGBColor; 5] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x8c, 0x56, 0x4b),
];

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font could not be registered.
    #[error("the embedded DejaVu Sans font could not be read")]
    Font,
    /// The output directory could not be created.
    #[error("cannot create {path}: {cause}")]
    Io {
        /// The directory.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// Drawing or encoding failed.
    #[error("writing {path}: {message}")]
    Draw {
        /// The figure file.
        path: PathBuf,
        /// What plotters reported.
        message: String,
    },
}

/// Registers DejaVu Sans (regular and bold) as [`FONT`]; idempotent.
pub fn register_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// A drawing failure, before the file it concerns is known.
#[derive(Debug)]
pub struct DrawError(String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

/// Something that draws itself on any plotters backend.
pub trait Figure {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the whole figure on `root` (and presents it).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static;
}

fn with_path(path: &Path, result: Result<(), DrawError>) -> Result<(), PlotError> {
    result.map_err(|DrawError(message)| PlotError::Draw { path: path.to_path_buf(), message })
}

/// Writes `figure` as a PNG at `path`.
pub fn write_png(figure: &impl Figure, path: &Path) -> Result<(), PlotError> {
    register_font()?;
    with_path(path, figure.draw(&BitMapBackend::new(path, figure.size()).into_drawing_area()))
}

/// Writes `figure` as an SVG at `path`.
pub fn write_svg(figure: &impl Figure, path: &Path) -> Result<(), PlotError> {
    register_font()?;
    with_path(path, figure.draw(&SVGBackend::new(path, figure.size()).into_drawing_area()))
}

/// Writes `dir/name.png` and `dir/name.svg`, creating `dir` if needed.
pub fn write_both(figure: &impl Figure, dir: &Path, name: &str) -> Result<(), PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io { path: dir.to_path_buf(), cause: source })?;
    write_png(figure, &dir.join(format!("{name}.png")))?;
    write_svg(figure, &dir.join(format!("{name}.svg")))
}

/// Grouped bars: one group per label, one bar per series, values in percent.
#[derive(Debug, Clone)]
pub struct Bars {
    /// The caption.
    pub title: String,
    /// The y-axis description.
    pub y_label: String,
    /// Two label lines under each group.
    pub groups: Vec<(String, String)>,
    /// Name, colour and one value per group (`None`: no bar) of each series.
    pub series: Vec<(String, RGBColor, Vec<Option<f64>>)>,
    /// Width and height in pixels.
    pub size: (u32, u32),
}

impl Figure for Bars {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let n = self.groups.len().max(1);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(16)
            .margin_right(24)
            .x_label_area_size(84)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..n as f64, 0f64..108f64)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_labels(12)
            .max_light_lines(1)
            .bold_line_style(BLACK.mix(0.12))
            .y_label_formatter(&|v| if *v <= 100.0 { format!("{v:.0}") } else { String::new() })
            .y_desc(self.y_label.as_str())
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .draw()?;
        let per_group = self.series.len().max(1) as f64;
        let width = 0.8 / per_group;
        for (s, (_, color, values)) in self.series.iter().enumerate() {
            let color = *color;
            let rects = values.iter().enumerate().filter_map(move |(g, v)| {
                let v = (*v)?;
                let x0 = g as f64 + 0.1 + s as f64 * width;
                Some(Rectangle::new([(x0, 0.0), (x0 + width * 0.92, v)], color.filled()))
            });
            chart.draw_series(rects)?;
            let labels = values.iter().enumerate().filter_map(move |(g, v)| {
                let v = (*v)?;
                let x = g as f64 + 0.1 + (s as f64 + 0.46) * width;
                let style = TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom));
                Some(Text::new(format!("{v:.0}"), (x, v + 1.0), style))
            });
            chart.draw_series(labels)?;
        }
        // Group labels under the axis, two lines each, then the legend in one row.
        let area = chart.plotting_area();
        let mut bottom = 0;
        for (g, (first, second)) in self.groups.iter().enumerate() {
            let (x, y) = area.map_coordinate(&(g as f64 + 0.5, 0.0));
            let style = TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
            root.draw(&Text::new(first.clone(), (x, y + 8), style.clone()))?;
            root.draw(&Text::new(second.clone(), (x, y + 26), style))?;
            bottom = y;
        }
        let entry = TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
        let widths: Vec<i32> = self
            .series
            .iter()
            .map(|(name, _, _)| root.estimate_text_size(name, &entry).map_or(120, |(w, _)| w as i32) + 40)
            .collect();
        let (x0, x1) = (area.get_pixel_range().0.start, area.get_pixel_range().0.end);
        let mut x = x0 + ((x1 - x0) - widths.iter().sum::<i32>()).max(0) / 2;
        let y = bottom + 62;
        for ((name, color, _), w) in self.series.iter().zip(&widths) {
            root.draw(&Rectangle::new([(x, y - 7), (x + 14, y + 7)], color.filled()))?;
            root.draw(&Text::new(name.clone(), (x + 20, y), entry.clone()))?;
            x += w;
        }
        root.present()?;
        Ok(())
    }
}

/// A heatmap: rows × columns of (successes, attempts).
#[derive(Debug, Clone)]
pub struct Heatmap {
    /// The caption.
    pub title: String,
    /// One label per row.
    pub rows: Vec<String>,
    /// Two label lines over each column.
    pub columns: Vec<(String, String)>,
    /// `cells[row][column]`: (successes, attempts), `None` when not run.
    pub cells: Vec<Vec<Option<(usize, usize)>>>,
}

/// Red (0) through yellow to green (1).
pub fn ramp(share: f64) -> RGBColor {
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

impl Figure for Heatmap {
    fn size(&self) -> (u32, u32) {
        let w = LABEL_W + COL_W * self.columns.len() as i32 + 30;
        let ht = TOP + ROW_H * self.rows.len() as i32 + 60;
        (w.max(LABEL_W + 520) as u32, ht as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let center = |size: u32| TextStyle::from((FONT, size).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
        let left = TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Right, VPos::Center));
        let width = root.dim_in_pixel().0 as i32;
        root.draw(&Text::new(self.title.clone(), (width / 2, 24), center(20)))?;
        for (c, (first, second)) in self.columns.iter().enumerate() {
            let x = LABEL_W + COL_W * c as i32 + COL_W / 2;
            root.draw(&Text::new(first.clone(), (x, TOP - 38), center(14)))?;
            root.draw(&Text::new(second.clone(), (x, TOP - 18), center(14)))?;
        }
        for (r, label) in self.rows.iter().enumerate() {
            let y = TOP + ROW_H * r as i32;
            root.draw(&Text::new(label.clone(), (LABEL_W - 10, y + ROW_H / 2), left.clone()))?;
            for (c, cell) in self.cells[r].iter().enumerate() {
                let x = LABEL_W + COL_W * c as i32;
                let (fill, text) = match cell {
                    Some((s, n)) if *n > 0 => (ramp(*s as f64 / *n as f64), format!("{s}/{n}")),
                    _ => (RGBColor(0xe0, 0xe0, 0xe0), "–".to_owned()),
                };
                root.draw(&Rectangle::new([(x + 1, y + 1), (x + COL_W - 1, y + ROW_H - 1)], fill.filled()))?;
                root.draw(&Text::new(text, (x + COL_W / 2, y + ROW_H / 2), center(14)))?;
            }
        }
        let y = TOP + ROW_H * self.rows.len() as i32 + 30;
        let legend = TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
        root.draw(&Text::new("cell: successful attempts / attempts".to_owned(), (LABEL_W, y), legend.clone()))?;
        for (i, share) in [0.0, 0.5, 1.0].iter().enumerate() {
            let x = LABEL_W + 280 + 70 * i as i32;
            root.draw(&Rectangle::new([(x, y - 8), (x + 16, y + 8)], ramp(*share).filled()))?;
            root.draw(&Text::new(format!("{:.0} %", share * 100.0), (x + 20, y), legend.clone()))?;
        }
        root.present()?;
        Ok(())
    }
}

/// A training run's loss per optimiser step, with the eval loss where it was measured.
#[derive(Debug, Clone, Default)]
pub struct LossCurve {
    /// The caption.
    pub title: String,
    /// (step, mean token loss of the batch), in step order.
    pub train: Vec<(f64, f64)>,
    /// (step, mean token loss on the eval set).
    pub eval: Vec<(f64, f64)>,
}

impl LossCurve {
    /// The y range: every finite loss with 5 % headroom either side (a unit range when there
    /// is none, a widened one when all losses are equal).
    fn y_range(&self) -> (f64, f64) {
        let finite = || self.train.iter().chain(&self.eval).map(|p| p.1).filter(|v| v.is_finite());
        let (lo, hi) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if lo > hi {
            return (0.0, 1.0);
        }
        let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.05 * hi.abs().max(1.0) };
        ((lo - pad).max(if lo >= 0.0 { 0.0 } else { f64::NEG_INFINITY }), hi + pad)
    }
}

impl Figure for LossCurve {
    fn size(&self) -> (u32, u32) {
        (900, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let last = self.train.iter().chain(&self.eval).map(|p| p.0).fold(1.0, f64::max);
        let (lo, hi) = self.y_range();
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(16)
            .margin_right(24)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(0f64..last, lo..hi)?;
        chart
            .configure_mesh()
            .max_light_lines(1)
            .bold_line_style(BLACK.mix(0.12))
            .x_desc("optimiser step")
            .y_desc("mean token loss")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .draw()?;
        let finite = |points: &[(f64, f64)]| points.iter().copied().filter(|p| p.1.is_finite()).collect::<Vec<_>>();
        let (train, eval) = (finite(&self.train), finite(&self.eval));
        let (train_colour, eval_colour) = (PALETTE[0], PALETTE[1]);
        chart
            .draw_series(std::iter::once(PathElement::new(train.clone(), train_colour.stroke_width(2))))?
            .label("train (batch)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], train_colour.stroke_width(2)));
        if train.len() <= 60 {
            chart.draw_series(train.iter().map(|&p| Circle::new(p, 3, train_colour.filled())))?;
        }
        if !eval.is_empty() {
            chart.draw_series(std::iter::once(PathElement::new(eval.clone(), eval_colour.stroke_width(2))))?;
            chart
                .draw_series(eval.iter().map(|&p| Circle::new(p, 5, eval_colour.filled())))?
                .label("eval")
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, eval_colour.filled()));
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        root.present()?;
        Ok(())
    }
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

    #[test]
    fn the_loss_range_covers_every_finite_loss() {
        let curve = LossCurve {
            train: vec![(1.0, 4.0), (2.0, f64::NAN), (3.0, 2.0)],
            eval: vec![(3.0, 5.0)],
            ..Default::default()
        };
        let (lo, hi) = curve.y_range();
        assert!((0.0..2.0).contains(&lo) && hi > 5.0, "{lo}..{hi}");
        let flat = LossCurve { train: vec![(1.0, 3.0)], ..Default::default() };
        let (lo, hi) = flat.y_range();
        assert!(lo < 3.0 && hi > 3.0);
        assert_eq!(LossCurve::default().y_range(), (0.0, 1.0));
    }

    #[test]
    fn a_loss_curve_is_written_as_png_and_svg() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("figures");
        let curve = LossCurve {
            title: "loss".into(),
            train: (1..=20).map(|s| (s as f64, 3.0 / s as f64)).collect(),
            eval: vec![(10.0, 0.5), (20.0, 0.3)],
        };
        write_both(&curve, &dir, "loss").unwrap();
        let png = std::fs::read(dir.join("loss.png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(dir.join("loss.svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("optimiser step"));
    }
}
