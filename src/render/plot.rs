//! Plots: coherence against frequency, time series, generic line charts, colour maps of
//! run-ups (rpm × frequency).
//!
//! SVG only: text is written as SVG `<text>` and laid out by the viewer, so no font and no
//! system library is needed. (plotters' bitmap backend would need a TrueType font at run time
//! for its text; a `.png` path is refused with a one-line error rather than drawing a PNG
//! without labels. Convert with e.g. `rsvg-convert -o plot.png plot.svg`.) Every file is
//! rendered completely in memory and then written through a temporary file that is renamed
//! into place, so a failure never leaves a partial plot.
//!
//! Long series are reduced to their envelope (the minimum and maximum of the points falling
//! into each pixel column), so a plot of half a million samples stays a small SVG and still
//! shows every excursion. Non-finite values (for example the NaN of a degenerate bin) break a
//! line instead of being drawn.

use crate::render::analysis::Analysis;
use anyhow::{anyhow, bail, Context, Result};
use miso_spectral::Miso;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

mod coherence;
mod runup;
pub use coherence::{
    coherence_plot, coherence_plot_with, sources_plot, CoherenceOptions, SourcesPlot,
};
pub use runup::{rpm_map_plot, runup_panel, MapPanel, RpmMapPlot};

/// Width and height of a single-panel plot, pixels.
pub const SIZE: (u32, u32) = (1000, 600);

/// Line colours, in series order (colour-blind friendly, Okabe–Ito, then greys).
const COLOURS: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(120, 120, 120),
];

/// Colour of the `index`-th series.
pub fn colour(index: usize) -> RGBColor {
    COLOURS[index % COLOURS.len()]
}

/// One named line of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points in x order; non-finite `y` break the line.
    pub points: Vec<(f64, f64)>,
    /// Line colour.
    pub colour: RGBColor,
    /// Draw dashed (thresholds, reference levels).
    pub dashed: bool,
}

impl Series {
    /// A solid line.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, colour: RGBColor) -> Self {
        Self {
            label: label.into(),
            points,
            colour,
            dashed: false,
        }
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, points: Vec<(f64, f64)>, colour: RGBColor) -> Self {
        Self {
            dashed: true,
            ..Self::new(label, points, colour)
        }
    }
}

/// One chart: axes, labels with units, series.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Caption above the chart.
    pub title: String,
    /// x-axis label, with its unit, e.g. `frequency (Hz)`.
    pub x_label: String,
    /// y-axis label, with its unit.
    pub y_label: String,
    /// Logarithmic x axis (points with x ≤ 0 are left out).
    pub x_log: bool,
    /// Logarithmic y axis (points with y ≤ 0 are left out).
    pub y_log: bool,
    /// Fixed x range; default: the data's range.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; default: the data's range with a margin.
    pub y_range: Option<(f64, f64)>,
    /// The lines, drawn in order; each gets a legend entry.
    pub series: Vec<Series>,
}

/// Write `panels` stacked vertically into one SVG or PNG file (by the extension of `path`).
///
/// Each panel gets `height / panels.len()` of the picture.
pub fn line_plot(path: &Path, size: (u32, u32), panels: &[Panel]) -> Result<()> {
    if panels.is_empty() {
        bail!("{}: nothing to plot", path.display());
    }
    write_svg(path, size, |root| draw_panels(root, size, panels))
}

/// Draw a picture of `size` with `draw` and write it to `path` atomically, as SVG (PNG is
/// refused with the reason).
fn write_svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    match Format::of(path)? {
        Format::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                draw(&root).with_context(|| format!("{}: cannot draw the plot", path.display()))?;
                root.present()
                    .map_err(|e| anyhow!("{}: cannot draw the plot: {e}", path.display()))?;
            }
            crate::render::output::write_atomically(path, |out| {
                out.write_all(text.as_bytes())
                    .with_context(|| format!("{}: cannot write the plot", path.display()))
            })
        }
        Format::Png => Err(png_unavailable(path)),
    }
}

/// Refuse, before anything is computed or written, a plot path this module cannot write.
pub fn check_plot_path(path: &Path) -> Result<()> {
    crate::render::output::check_output_path(path)?;
    match Format::of(path)? {
        Format::Svg => Ok(()),
        Format::Png => Err(png_unavailable(path)),
    }
}

fn png_unavailable(path: &Path) -> anyhow::Error {
    anyhow!(
        "{}: PNG plots are not available in this build (their text would need system \
         fonts): write .svg instead, and convert it with e.g. rsvg-convert",
        path.display()
    )
}

/// The output format chosen by a plot path's extension.
enum Format {
    Svg,
    Png,
}

impl Format {
    fn of(path: &Path) -> Result<Self> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match extension.as_deref() {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            _ => bail!(
                "{}: unknown plot format: the file name must end in .svg or .png",
                path.display()
            ),
        }
    }
}

/// Draw the panels stacked on `root`.
fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (width, _height): (u32, u32),
    panels: &[Panel],
) -> Result<()> {
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, width, panel)?;
    }
    Ok(())
}

/// Axis range of the data in `values` (finite, and positive for a log axis), with a margin.
fn data_range(values: impl Iterator<Item = f64>, log: bool, margin: bool) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() && (!log || v > 0.0) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        return None;
    }
    if log {
        if lo == hi {
            return Some((lo / 2.0, hi * 2.0));
        }
        if margin {
            let factor = (hi / lo).powf(0.03);
            return Some((lo / factor, hi * factor));
        }
        return Some((lo, hi));
    }
    if lo == hi {
        let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return Some((lo - pad, hi + pad));
    }
    if margin {
        let pad = (hi - lo) * 0.03;
        return Some((lo - pad, hi + pad));
    }
    Some((lo, hi))
}

/// Pixel column (0..columns) of `x` in the range `(lo, hi)`.
fn column_of(x: f64, (lo, hi): (f64, f64), log: bool, columns: usize) -> usize {
    let fraction = if log {
        (x.ln() - lo.ln()) / (hi.ln() - lo.ln())
    } else {
        (x - lo) / (hi - lo)
    };
    ((fraction.clamp(0.0, 1.0) * columns as f64) as usize).min(columns.saturating_sub(1))
}

/// The runs of drawable points of `points` (breaks at non-finite or, on a log axis,
/// non-positive values and outside the x range), each reduced to at most two points per pixel
/// column (the first-occurring of the column's minimum and maximum, then the other).
fn drawable_runs(
    points: &[(f64, f64)],
    x_range: (f64, f64),
    x_log: bool,
    y_log: bool,
    columns: usize,
) -> Vec<Vec<(f64, f64)>> {
    let ok = |&(x, y): &(f64, f64)| {
        x.is_finite()
            && y.is_finite()
            && (!x_log || x > 0.0)
            && (!y_log || y > 0.0)
            && x >= x_range.0
            && x <= x_range.1
    };
    let mut runs = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut bucket: Option<Bucket> = None;
    let flush = |bucket: &mut Option<Bucket>, run: &mut Vec<(f64, f64)>| {
        if let Some(b) = bucket.take() {
            if b.min_at == b.max_at {
                run.push(b.min);
            } else if b.min_at < b.max_at {
                run.push(b.min);
                run.push(b.max);
            } else {
                run.push(b.max);
                run.push(b.min);
            }
        }
    };
    for (index, point) in points.iter().enumerate() {
        if !ok(point) {
            flush(&mut bucket, &mut run);
            if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
            continue;
        }
        let column = column_of(point.0, x_range, x_log, columns);
        match &mut bucket {
            Some(b) if b.column == column => {
                if point.1 < b.min.1 {
                    b.min = *point;
                    b.min_at = index;
                }
                if point.1 > b.max.1 {
                    b.max = *point;
                    b.max_at = index;
                }
            }
            _ => {
                flush(&mut bucket, &mut run);
                bucket = Some(Bucket {
                    column,
                    min: *point,
                    max: *point,
                    min_at: index,
                    max_at: index,
                });
            }
        }
    }
    flush(&mut bucket, &mut run);
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// The points of one pixel column of a series: its lowest and highest point and where they
/// occur.
struct Bucket {
    column: usize,
    min: (f64, f64),
    max: (f64, f64),
    min_at: usize,
    max_at: usize,
}

/// Tick label: plain for moderate magnitudes, scientific otherwise.
fn tick(value: f64) -> String {
    let magnitude = value.abs();
    if value == 0.0 {
        "0".to_string()
    } else if !(1e-3..1e5).contains(&magnitude) {
        let text = format!("{value:.1e}");
        text.replace(".0e", "e")
    } else {
        let text = format!("{value:.4}");
        let text = text.trim_end_matches('0').trim_end_matches('.');
        text.to_string()
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    width: u32,
    panel: &Panel,
) -> Result<()> {
    let all = || panel.series.iter().flat_map(|s| s.points.iter());
    let x_range = panel
        .x_range
        .or_else(|| data_range(all().map(|p| p.0), panel.x_log, false))
        .unwrap_or((1.0, 10.0));
    let in_x = |p: &&(f64, f64)| p.0 >= x_range.0 && p.0 <= x_range.1;
    let y_range = panel
        .y_range
        .or_else(|| data_range(all().filter(in_x).map(|p| p.1), panel.y_log, true))
        .unwrap_or((1.0, 10.0));
    let (x0, x1) = x_range;
    let (y0, y1) = y_range;
    match (panel.x_log, panel.y_log) {
        (false, false) => draw_chart(area, width, panel, x_range, y_range, x0..x1, y0..y1),
        (true, false) => draw_chart(
            area,
            width,
            panel,
            x_range,
            y_range,
            (x0..x1).log_scale(),
            y0..y1,
        ),
        (false, true) => draw_chart(
            area,
            width,
            panel,
            x_range,
            y_range,
            x0..x1,
            (y0..y1).log_scale(),
        ),
        (true, true) => draw_chart(
            area,
            width,
            panel,
            x_range,
            y_range,
            (x0..x1).log_scale(),
            (y0..y1).log_scale(),
        ),
    }
}

fn draw_chart<DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    width: u32,
    panel: &Panel,
    x_range: (f64, f64),
    y_range: (f64, f64),
    x: X,
    y: Y,
) -> Result<()>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let fail = |e: &dyn std::fmt::Display| anyhow!("{e}");
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y)
        .map_err(|e| fail(&e))?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&|v: &f64| tick(*v))
        .y_label_formatter(&|v: &f64| tick(*v))
        .axis_desc_style(("sans-serif", 19))
        .label_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| fail(&e))?;
    // About one bucket per pixel of the plotting area.
    let columns = width.saturating_sub(110).max(100) as usize;
    for series in &panel.series {
        let style =
            ShapeStyle::from(&series.colour).stroke_width(if series.dashed { 1 } else { 2 });
        let runs = drawable_runs(&series.points, x_range, panel.x_log, panel.y_log, columns);
        let mut labelled = false;
        for run in runs {
            if run.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(run[0], 2, style.filled())))
                    .map_err(|e| fail(&e))?;
                continue;
            }
            let annotation = if series.dashed {
                chart
                    .draw_series(DashedLineSeries::new(run, 8, 5, style))
                    .map_err(|e| fail(&e))?
            } else {
                chart
                    .draw_series(LineSeries::new(run, style))
                    .map_err(|e| fail(&e))?
            };
            if !labelled {
                let colour = series.colour;
                annotation
                    .label(series.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                labelled = true;
            }
        }
    }
    if panel.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(legend_position(panel, x_range, y_range))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 17))
            .draw()
            .map_err(|e| fail(&e))?;
    }
    Ok(())
}

/// The legend corner with the fewest data points behind it.
fn legend_position(panel: &Panel, x_range: (f64, f64), y_range: (f64, f64)) -> SeriesLabelPosition {
    let fraction = |v: f64, (lo, hi): (f64, f64), log: bool| {
        if log {
            (v.ln() - lo.ln()) / (hi.ln() - lo.ln())
        } else {
            (v - lo) / (hi - lo)
        }
    };
    // Upper right, lower right, upper left, lower left.
    let mut counts = [0usize; 4];
    for series in &panel.series {
        for &(x, y) in &series.points {
            let (fx, fy) = (
                fraction(x, x_range, panel.x_log),
                fraction(y, y_range, panel.y_log),
            );
            if !(fx.is_finite() && fy.is_finite()) {
                continue;
            }
            let right = fx > 0.6;
            let left = fx < 0.4;
            let top = fy > 0.65;
            let bottom = fy < 0.35;
            counts[0] += usize::from(right && top);
            counts[1] += usize::from(right && bottom);
            counts[2] += usize::from(left && top);
            counts[3] += usize::from(left && bottom);
        }
    }
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerLeft,
    ][best]
        .clone()
}

/// Streaming envelope of a long series for plotting: the minimum and maximum of every block
/// of `block` consecutive samples, so memory is `O(samples / block)`.
#[derive(Debug, Clone)]
pub struct Envelope {
    block: usize,
    count: usize,
    start_x: f64,
    min: f64,
    max: f64,
    last: f64,
    /// Finished blocks: `(x of the block's first sample, min, max, last value)`.
    pub blocks: Vec<(f64, f64, f64, f64)>,
}

impl Envelope {
    /// An envelope of about `columns` blocks of a series of `samples` samples.
    pub fn new(samples: u64, columns: usize) -> Self {
        let block = (samples as usize).div_ceil(columns.max(1)).max(1);
        Self {
            block,
            count: 0,
            start_x: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            last: f64::NAN,
            blocks: Vec::with_capacity(columns + 1),
        }
    }

    /// Add the next sample `(x, y)`.
    pub fn push(&mut self, x: f64, y: f64) {
        if self.count == 0 {
            self.start_x = x;
        }
        self.min = self.min.min(y);
        self.max = self.max.max(y);
        self.last = y;
        self.count += 1;
        if self.count == self.block {
            self.close();
        }
    }

    fn close(&mut self) {
        if self.count > 0 {
            self.blocks
                .push((self.start_x, self.min, self.max, self.last));
        }
        self.count = 0;
        self.min = f64::INFINITY;
        self.max = f64::NEG_INFINITY;
    }

    /// Close the last, partial block.
    pub fn finish(&mut self) {
        self.close();
    }

    /// Samples per block.
    pub fn block(&self) -> usize {
        self.block
    }

    /// The envelope as a line through each block's minimum and maximum.
    pub fn points(&self) -> Vec<(f64, f64)> {
        let mut points = Vec::with_capacity(2 * self.blocks.len());
        for &(x, min, max, _) in &self.blocks {
            points.push((x, min));
            points.push((x, max));
        }
        points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_break_at_nan_and_reduce_to_two_points_per_column() {
        let mut points: Vec<(f64, f64)> = (0..1000).map(|i| (i as f64, (i % 7) as f64)).collect();
        points[500].1 = f64::NAN;
        let runs = drawable_runs(&points, (0.0, 999.0), false, false, 10);
        assert_eq!(runs.len(), 2);
        // 10 columns, each reduced to its min and max.
        let total: usize = runs.iter().map(|r| r.len()).sum();
        assert!(total <= 2 * 11, "{total}");
        for run in &runs {
            assert!(run.iter().all(|p| p.1 == 0.0 || p.1 == 6.0));
        }
    }

    #[test]
    fn log_axis_drops_non_positive_values() {
        let points = vec![(1.0, 1.0), (2.0, 0.0), (3.0, 2.0), (4.0, 3.0)];
        let runs = drawable_runs(&points, (1.0, 4.0), false, true, 1000);
        assert_eq!(runs, vec![vec![(1.0, 1.0)], vec![(3.0, 2.0), (4.0, 3.0)]]);
    }

    #[test]
    fn envelope_keeps_extremes() {
        let mut envelope = Envelope::new(1000, 10);
        for i in 0..1000 {
            envelope.push(i as f64, if i == 123 { 99.0 } else { 0.0 });
        }
        envelope.finish();
        assert_eq!(envelope.blocks.len(), 10);
        assert_eq!(envelope.blocks[1], (100.0, 0.0, 99.0, 0.0));
    }

    #[test]
    fn ticks() {
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(1000.0), "1000");
        assert_eq!(tick(5e8), "5e8");
        assert_eq!(tick(2.5e10), "2.5e10");
    }
}
