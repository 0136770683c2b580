//! Colour maps of run-ups (rpm × frequency) with order lines and a colour bar.

use super::*;

/// One colour map of an rpm map: a value per (rpm bin, frequency or order).
#[derive(Debug, Clone)]
pub struct MapPanel {
    /// Caption above the map.
    pub title: String,
    /// Label of the colour bar, with its unit.
    pub colour_label: String,
    /// `values[b][k]`: rpm bin `b`, frequency (or order) bin `k`; NaN cells are drawn grey.
    pub values: Vec<Vec<f64>>,
    /// Values mapped to the two ends of the colour scale (clamped beyond them).
    pub range: (f64, f64),
}

/// What [`rpm_map_plot`] draws: colour maps on a common rpm × frequency (or order) grid,
/// with order lines over them.
#[derive(Debug, Clone)]
pub struct RpmMapPlot {
    /// Centres of the rpm bins, increasing.
    pub rpm: Vec<f64>,
    /// Width of an rpm bin, rpm.
    pub rpm_step: f64,
    /// Frequencies (Hz) or orders of the rows, increasing and evenly spaced.
    pub frequencies: Vec<f64>,
    /// Top of the vertical axis (Hz or orders): rows above it are not drawn.
    pub max_frequency: f64,
    /// The vertical axis is in orders (an order line is horizontal) rather than Hz (order
    /// `k` is the line `f = k · rpm / 60`).
    pub order_domain: bool,
    /// Orders to draw over the maps.
    pub order_lines: Vec<f64>,
    /// The maps, stacked vertically.
    pub panels: Vec<MapPanel>,
}

/// Height of one colour map of [`rpm_map_plot`], pixels.
pub const MAP_HEIGHT: u32 = 520;

/// Most rows of cells a colour map draws: rows of frequency bins finer than this are merged
/// (the largest value of the merged bins is drawn, so a narrow tone stays visible).
const MAP_ROWS: usize = 300;

/// Colour of the order lines.
pub const ORDER_LINE: RGBColor = RGBColor(255, 255, 255);

/// Colour of a cell without a value (a bin with too few segments).
const NO_VALUE: RGBColor = RGBColor(215, 215, 215);

/// A perceptually uniform colour scale (dark blue → green → yellow, after matplotlib's
/// viridis) at `t` in `[0, 1]`, linear between nine anchors.
pub fn colour_scale(t: f64) -> RGBColor {
    const ANCHORS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 45, 123),
        (59, 82, 139),
        (44, 114, 142),
        (33, 145, 140),
        (40, 174, 128),
        (94, 201, 98),
        (173, 220, 48),
        (253, 231, 37),
    ];
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let position = t * (ANCHORS.len() - 1) as f64;
    let i = (position.floor() as usize).min(ANCHORS.len() - 2);
    let f = position - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |u: u8, v: u8| (f64::from(u) + f * (f64::from(v) - f64::from(u))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The chart of a run-up figure: engine speed on x, the given quantity on y, with the
/// house's caption, fonts and grid. Both the colour maps of [`rpm_map_plot`] and the line
/// charts of a run-up ([`runup_panel`]) put speed on x this way.
fn runup_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x_range: (f64, f64),
    y_range: (f64, f64),
    y_label: &str,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    let fail = |e: &dyn std::fmt::Display| anyhow!("{e}");
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
        .map_err(|e| fail(&e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(RPM_LABEL)
        .y_desc(y_label)
        .x_label_formatter(&|v: &f64| tick(*v))
        .y_label_formatter(&|v: &f64| tick(*v))
        .axis_desc_style(("sans-serif", 19))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| fail(&e))?;
    Ok(chart)
}

/// The speed axis label of every run-up figure.
pub const RPM_LABEL: &str = "engine speed (rpm)";

/// A line chart against engine speed (for [`line_plot`]): the x label of every run-up
/// figure, linear axes, the speed range of the bins `rpm` (centres, increasing) and their
/// width `step`.
pub fn runup_panel(
    title: impl Into<String>,
    y_label: impl Into<String>,
    rpm: &[f64],
    step: f64,
) -> Panel {
    let x_range = match (rpm.first(), rpm.last()) {
        (Some(&lo), Some(&hi)) => Some((lo - 0.5 * step, hi + 0.5 * step)),
        _ => None,
    };
    Panel {
        title: title.into(),
        x_label: RPM_LABEL.into(),
        y_label: y_label.into(),
        x_range,
        ..Panel::default()
    }
}

/// Colour maps of an rpm map, SVG: one panel per [`MapPanel`], each with engine speed on x,
/// frequency (or order) on y, a cell per (rpm bin, frequency bin) coloured by
/// [`colour_scale`], a colour bar with its label on the right, and the order lines of
/// `order_lines` drawn over it in white and labelled.
pub fn rpm_map_plot(path: &Path, plot: &RpmMapPlot) -> Result<()> {
    if plot.panels.is_empty() || plot.rpm.is_empty() {
        bail!("{}: nothing to plot", path.display());
    }
    let size = (SIZE.0, MAP_HEIGHT * plot.panels.len() as u32);
    write_svg(path, size, |root| draw_maps(root, plot))
}

/// The rows of cells of a map: `(first bin, last bin, y0, y1)`, at most [`MAP_ROWS`], covering
/// the frequency bins up to `max_frequency`.
fn map_rows(frequencies: &[f64], max_frequency: f64) -> Vec<(usize, usize, f64, f64)> {
    let shown = frequencies
        .iter()
        .take_while(|&&f| f <= max_frequency)
        .count()
        .max(1)
        .min(frequencies.len());
    let spacing = if frequencies.len() > 1 {
        frequencies[1] - frequencies[0]
    } else {
        1.0
    };
    let per_row = shown.div_ceil(MAP_ROWS).max(1);
    (0..shown)
        .step_by(per_row)
        .map(|first| {
            let last = (first + per_row - 1).min(shown - 1);
            let y0 = (frequencies[first] - 0.5 * spacing).max(0.0);
            let y1 = (frequencies[last] + 0.5 * spacing).min(max_frequency);
            (first, last, y0, y1)
        })
        .collect()
}

fn draw_maps<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &RpmMapPlot) -> Result<()> {
    let fail = |e: &dyn std::fmt::Display| anyhow!("{e}");
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let half = 0.5 * plot.rpm_step;
    let x_range = (plot.rpm[0] - half, plot.rpm[plot.rpm.len() - 1] + half);
    let y_range = (0.0, plot.max_frequency);
    let rows = map_rows(&plot.frequencies, plot.max_frequency);
    let y_label = if plot.order_domain {
        "order (cycles per revolution)"
    } else {
        "frequency (Hz)"
    };
    for (area, panel) in root
        .split_evenly((plot.panels.len(), 1))
        .iter()
        .zip(&plot.panels)
    {
        let (map_area, bar_area) = area.split_horizontally(SIZE.0 - 150);
        let mut chart = runup_chart(&map_area, &panel.title, x_range, y_range, y_label)?;
        let (lo, hi) = panel.range;
        let span = if hi > lo { hi - lo } else { 1.0 };
        let mut cells = Vec::with_capacity(plot.rpm.len() * rows.len());
        for (b, &rpm) in plot.rpm.iter().enumerate() {
            let values = &panel.values[b];
            for &(first, last, y0, y1) in &rows {
                let value = values[first..=last]
                    .iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .reduce(f64::max);
                let colour = match value {
                    Some(v) => colour_scale((v - lo) / span),
                    None => NO_VALUE,
                };
                cells.push(Rectangle::new(
                    [(rpm - half, y0), (rpm + half, y1)],
                    colour.filled(),
                ));
            }
        }
        chart.draw_series(cells).map_err(|e| fail(&e))?;
        for &order in &plot.order_lines {
            let line = if plot.order_domain {
                vec![(x_range.0, order), (x_range.1, order)]
            } else {
                // f = order · rpm / 60, clipped to the axes.
                let top = if order > 0.0 {
                    (60.0 * plot.max_frequency / order).min(x_range.1)
                } else {
                    x_range.1
                };
                vec![
                    (x_range.0, order * x_range.0 / 60.0),
                    (top, order * top / 60.0),
                ]
            };
            let end = line[1];
            if end.1 > plot.max_frequency || line[0].1 > plot.max_frequency {
                continue;
            }
            chart
                .draw_series(LineSeries::new(line, ORDER_LINE.stroke_width(2)))
                .map_err(|e| fail(&e))?;
            let label_at = (end.0 - 0.12 * (x_range.1 - x_range.0), end.1);
            let label_y = if plot.order_domain {
                end.1 + 0.01 * plot.max_frequency
            } else {
                order * label_at.0 / 60.0 + 0.02 * plot.max_frequency
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("order {}", tick(order)),
                    (label_at.0, label_y.min(0.97 * plot.max_frequency)),
                    ("sans-serif", 16).into_font().color(&ORDER_LINE),
                )))
                .map_err(|e| fail(&e))?;
        }
        colour_bar(&bar_area, panel)?;
    }
    Ok(())
}

/// A vertical colour bar of `panel`'s scale with its label.
fn colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &MapPanel) -> Result<()> {
    let fail = |e: &dyn std::fmt::Display| anyhow!("{e}");
    let (lo, hi) = panel.range;
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin_top(48)
        .margin_bottom(57)
        .margin_right(12)
        .y_label_area_size(0)
        .right_y_label_area_size(90)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(|e| fail(&e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(&panel.colour_label)
        .y_label_formatter(&|v: &f64| tick(*v))
        .axis_desc_style(("sans-serif", 17))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| fail(&e))?;
    const STEPS: usize = 64;
    let height = (hi - lo) / STEPS as f64;
    chart
        .draw_series((0..STEPS).map(|i| {
            let y0 = lo + i as f64 * height;
            Rectangle::new(
                [(0.0, y0), (1.0, y0 + height)],
                colour_scale((i as f64 + 0.5) / STEPS as f64).filled(),
            )
        }))
        .map_err(|e| fail(&e))?;
    Ok(())
}
