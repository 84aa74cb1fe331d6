//! Heatmaps of sweep metrics over damping × step size, one panel per combination of the other
//! swept parameters.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::params::{Value, PARAMS};
use super::results::Row;
use super::table::{extras_of, varying_extras};
use crate::Error;

/// A metric that can be drawn: its file-name stem, title, unit scale and whether lower is
/// better on a log scale.
pub struct Metric {
    /// File stem and CSV column.
    pub name: &'static str,
    /// Panel title.
    pub title: &'static str,
    /// Value of a row, in the unit of the title; `None` when undefined (unstable, never).
    pub value: fn(&Row) -> Option<f64>,
    /// Colour on a log scale (errors spanning decades).
    pub log: bool,
}

/// The metrics drawn for every sweep.
pub(crate) const METRICS: [Metric; 4] = [
    Metric {
        name: "rms_error_after_1s",
        title: "RMS error after 1 s (mm)",
        value: |r| {
            r.finite
                .then_some(r.rms_error_after_1s * 1e3)
                .filter(|v| v.is_finite())
        },
        log: true,
    },
    Metric {
        name: "final_error",
        title: "final error (mm)",
        value: |r| r.finite.then_some(r.final_error * 1e3),
        log: true,
    },
    Metric {
        name: "time_to_tol",
        title: "time to reach tol (s)",
        value: |r| r.time_to_tol,
        log: false,
    },
    Metric {
        name: "fraction_within_tol",
        title: "fraction of ticks within tol (%)",
        value: |r| r.finite.then_some(r.fraction_within_tol * 100.0),
        log: false,
    },
];

/// Writes `heatmap-<metric>.png` into `dir` for every metric.
pub(crate) fn write_heatmaps(dir: &Path, rows: &[Row]) -> Result<(), Error> {
    crate::output::plot::ensure_font()?;
    let layout = Layout::new(rows);
    let (w, h) = layout.size;
    for metric in &METRICS {
        let path = dir.join(format!("heatmap-{}.png", metric.name));
        let mut rgb = vec![255u8; 3 * (w * h) as usize];
        draw(
            BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area(),
            &layout,
            metric,
        )
        .map_err(|e| Error::Output(format!("cannot draw {}: {e}", path.display())))?;
        crate::output::write_png(&path, &rgb, w, h)?;
    }
    Ok(())
}

/// Every metric's heatmap as an SVG document, for the sweep's page.
pub(crate) fn heatmap_svgs(rows: &[Row]) -> Result<Vec<(&'static Metric, String)>, Error> {
    crate::output::plot::ensure_font()?;
    let layout = Layout::new(rows);
    METRICS
        .iter()
        .map(|metric| {
            let mut svg = String::new();
            draw(
                SVGBackend::with_string(&mut svg, layout.size).into_drawing_area(),
                &layout,
                metric,
            )
            .map_err(|e| Error::Output(format!("cannot draw the {} heatmap: {e}", metric.name)))?;
            Ok((metric, crate::output::plot::tidy_svg(&svg)))
        })
        .collect()
}

type Panels<'a> = BTreeMap<String, Vec<&'a Row>>;

/// How the cells fall into panels and onto the axes, the same for every metric.
struct Layout<'a> {
    panels: Panels<'a>,
    x_axis: usize,
    y_axis: usize,
    dampings: Vec<Value>,
    steps: Vec<Value>,
    cols: u32,
    rows_n: u32,
    size: (u32, u32),
    all: &'a [Row],
}

impl<'a> Layout<'a> {
    fn new(rows: &'a [Row]) -> Layout<'a> {
        let mut panels: Panels = BTreeMap::new();
        // Panels: one per combination of the parameters with a table column (other than the
        // axes) and of the others that vary.
        let extras = varying_extras(rows);
        let (x_axis, y_axis) = (axis("damping"), axis("step-size"));
        // Only what varies names a panel: a value every cell shares says nothing there.
        let varies = |i: usize| {
            rows.iter()
                .any(|r| r.cell.values[i] != rows[0].cell.values[i])
        };
        let named: Vec<usize> = (0..PARAMS.len())
            .filter(|&i| PARAMS[i].column && i != x_axis && i != y_axis && varies(i))
            .collect();
        for r in rows {
            let c = &r.cell;
            let mut key: Vec<String> = named.iter().map(|&i| c.values[i].to_string()).collect();
            key.extend(extras_of(c, &extras));
            panels.entry(key.join(" · ")).or_default().push(r);
        }
        let axis_values = |i: usize| -> Vec<Value> {
            let mut v: Vec<Value> = rows.iter().map(|r| r.cell.values[i].clone()).collect();
            v.sort_by(|a, b| {
                a.number()
                    .unwrap_or(f64::NEG_INFINITY)
                    .total_cmp(&b.number().unwrap_or(f64::NEG_INFINITY))
            });
            v.dedup();
            v
        };
        let (dampings, steps) = (axis_values(x_axis), axis_values(y_axis));
        // Each panel as wide as its grid, and as its title (13 px, within the chart's margins).
        let widest_title = panels
            .keys()
            .map(|t| crate::output::plot::text_width(t, 13.0))
            .fold(0.0, f64::max);
        let (pw, ph) = (
            (90 + 70 * dampings.len() as u32).max(widest_title.ceil() as u32 + 40),
            90 + 40 * steps.len() as u32,
        );
        let cols = (panels.len() as u32).clamp(1, 3);
        let rows_n = (panels.len() as u32).div_ceil(cols).max(1);
        Layout {
            panels,
            x_axis,
            y_axis,
            dampings,
            steps,
            cols,
            rows_n,
            // Wide enough for the longest metric's title (18 px) too.
            size: (
                (pw * cols).max(
                    METRICS
                        .iter()
                        .map(|m| crate::output::plot::text_width(m.title, 18.0).ceil() as u32 + 20)
                        .max()
                        .unwrap_or(0),
                ),
                ph * rows_n + 40,
            ),
            all: rows,
        }
    }
}

/// Whether `a` is better than `b` for `metric`: a higher fraction within tol, else lower.
fn better(metric: &Metric, a: f64, b: f64) -> bool {
    if metric.name == "fraction_within_tol" {
        a > b
    } else {
        a < b
    }
}

/// The best cell of `cells` for `metric` (the first of equals); `None` when no cell has a
/// value.
pub fn best<'r>(metric: &Metric, cells: impl IntoIterator<Item = &'r Row>) -> Option<&'r Row> {
    let mut best: Option<(&Row, f64)> = None;
    for r in cells {
        if let Some(v) = (metric.value)(r).filter(|v| v.is_finite()) {
            if best.is_none_or(|(_, b)| better(metric, v, b)) {
                best = Some((r, v));
            }
        }
    }
    best.map(|(r, _)| r)
}

/// Where a metric's value falls between the grid's smallest and largest finite values, 0 to 1
/// (on a log scale for metrics that span decades).
struct ColourScale {
    lo: f64,
    hi: f64,
    log: bool,
}

impl ColourScale {
    fn of(layout: &Layout<'_>, metric: &Metric) -> ColourScale {
        let (lo, hi) = layout
            .all
            .iter()
            .filter_map(metric.value)
            .filter(|v| v.is_finite())
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        ColourScale {
            lo,
            hi,
            log: metric.log,
        }
    }

    fn at(&self, v: f64) -> f64 {
        let (lo, hi) = (self.lo, self.hi);
        if hi <= lo || hi.is_nan() || lo.is_nan() {
            return 0.5;
        }
        if self.log {
            let floor = lo.max(1e-6);
            ((v.max(floor).ln() - floor.ln()) / (hi.max(floor * 1.0001).ln() - floor.ln()))
                .clamp(0.0, 1.0)
        } else {
            ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
        }
    }
}

/// A cell's colour for its value's place `f` on the colour scale (0 to 1): good (low
/// error, early, many ticks in tol) is green, bad red; grey for a cell without a value.
fn cell_colour(metric: &Metric, f: Option<f64>) -> RGBAColor {
    match f {
        Some(f) => {
            // A fraction within tol is good high, every other metric good low.
            let bad = match metric.name == "fraction_within_tol" {
                true => 1.0 - f,
                false => f,
            };
            HSLColor(0.33 * (1.0 - bad), 0.75, 0.55).to_rgba()
        }
        None => RGBAColor(180, 180, 180, 1.0),
    }
}

/// A cell's value as written on it.
fn cell_text(v: f64) -> String {
    match v >= 100.0 {
        true => format!("{v:.0}"),
        false => format!("{v:.2}"),
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    layout: &Layout<'_>,
    metric: &Metric,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let Layout {
        panels,
        x_axis,
        y_axis,
        dampings,
        steps,
        cols,
        rows_n,
        ..
    } = layout;
    let (x_axis, y_axis) = (*x_axis, *y_axis);
    let scale = ColourScale::of(layout, metric);
    let scale = |v: f64| scale.at(v);
    root.fill(&WHITE)?;
    let root = root.titled(metric.title, ("sans-serif", 18))?;
    let areas = root.split_evenly((*rows_n as usize, *cols as usize));
    for ((title, cells), area) in panels.iter().zip(areas) {
        let mut chart = ChartBuilder::on(&area)
            .margin(8)
            .caption(title, ("sans-serif", 13))
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(
                segments(dampings.len()).into_segmented(),
                segments(steps.len()).into_segmented(),
            )?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("damping λ")
            .y_desc("step size")
            .x_labels(dampings.len())
            .y_labels(steps.len())
            .x_label_formatter(&|v| {
                centre(v)
                    .and_then(|i| dampings.get(i))
                    .map_or(String::new(), shown)
            })
            .y_label_formatter(&|v| {
                centre(v)
                    .and_then(|i| steps.get(i))
                    .map_or(String::new(), shown)
            })
            .label_style(("sans-serif", 12))
            .draw()?;
        let best = best(metric, cells.iter().copied());
        for r in cells {
            let x = dampings
                .iter()
                .position(|d| *d == r.cell.values[x_axis])
                .unwrap_or(0);
            let y = steps
                .iter()
                .position(|s| *s == r.cell.values[y_axis])
                .unwrap_or(0);
            let value = (metric.value)(r).filter(|v| v.is_finite());
            let colour = cell_colour(metric, value.map(scale));
            let corners = [
                (SegmentValue::Exact(x), SegmentValue::Exact(y)),
                (SegmentValue::Exact(x + 1), SegmentValue::Exact(y + 1)),
            ];
            chart.draw_series([Rectangle::new(corners.clone(), colour.filled())])?;
            if best.is_some_and(|b| std::ptr::eq(b, *r)) {
                chart.draw_series([Rectangle::new(corners, BLACK.stroke_width(4))])?;
            }
            let text = value.map_or("–".to_string(), cell_text);
            let style = TextStyle::from(("sans-serif", 12).into_font())
                .pos(Pos::new(HPos::Center, VPos::Center));
            chart.draw_series([Text::new(
                text,
                (SegmentValue::CenterOf(x), SegmentValue::CenterOf(y)),
                style,
            )])?;
        }
    }
    root.present()?;
    Ok(())
}

/// The range whose segments are `n` cells: plotters makes `a..b` into b − a + 1 segments,
/// and a range of one value (`0..0`) into none, so a single value gets two, one left empty.
fn segments(n: usize) -> std::ops::Range<usize> {
    0..n.saturating_sub(1).max(1)
}

fn centre(v: &SegmentValue<usize>) -> Option<usize> {
    match v {
        SegmentValue::CenterOf(i) => Some(*i),
        _ => None,
    }
}

/// The index of an axis parameter in [`PARAMS`].
fn axis(name: &str) -> usize {
    super::params::param(name).expect("an axis is a swept parameter")
}

/// An axis label: the value, or `-` when absent.
fn shown(v: &Value) -> String {
    match v {
        Value::Absent => "-".to_string(),
        v => v.to_string(),
    }
}
