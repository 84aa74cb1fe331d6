//! The report's joint charts: each chain joint's position and target, and its actuator's force
//! against its range, over time.

use plotters::prelude::*;

use super::{svg, Drawn, SVG_SMALL};
use crate::sim::Tick;
use crate::Error;

/// Ticks the report's joint charts keep: more than their pixels across.
const JOINT_POINTS: usize = 600;

/// Each chain joint's position, target and actuator force over time, for the report: every
/// `stride`-th tick, so at most `JOINT_POINTS` of them however long the run, and the last.
#[derive(Debug, Clone)]
pub struct JointSeries {
    stride: usize,
    seen: usize,
    /// Time of each kept tick (s).
    pub t: Vec<f64>,
    /// Per joint: its position at each kept tick (rad or m).
    pub q: Vec<Vec<f64>>,
    /// Per joint: its target.
    pub target: Vec<Vec<f64>>,
    /// Per joint: its actuator's force.
    pub force: Vec<Vec<f64>>,
    /// The latest tick not kept, in case it is the last.
    pending: Option<(f64, Vec<f64>)>,
}

impl JointSeries {
    /// A series for a run of `ticks` ticks of `joints` joints.
    pub fn new(ticks: usize, joints: usize) -> JointSeries {
        let stride = ticks.div_ceil(JOINT_POINTS).max(1);
        let kept = ticks.div_ceil(stride) + 1;
        let per_joint = || vec![Vec::with_capacity(kept); joints];
        JointSeries {
            stride,
            seen: 0,
            t: Vec::with_capacity(kept),
            q: per_joint(),
            target: per_joint(),
            force: per_joint(),
            pending: None,
        }
    }

    /// Adds the next tick.
    pub fn add(&mut self, tick: &Tick<'_>) {
        let keep = self.seen.is_multiple_of(self.stride);
        self.seen += 1;
        if keep {
            self.pending = None;
            self.push(tick.t, tick.q, tick.target, tick.force);
        } else {
            let (t, values) = self.pending.get_or_insert_with(|| (0.0, Vec::new()));
            *t = tick.t;
            values.clear();
            values.extend(tick.q.iter().chain(tick.target).chain(tick.force));
        }
    }

    fn push(&mut self, t: f64, q: &[f64], target: &[f64], force: &[f64]) {
        self.t.push(t);
        for (series, values) in [
            (&mut self.q, q),
            (&mut self.target, target),
            (&mut self.force, force),
        ] {
            for (s, v) in series.iter_mut().zip(values) {
                s.push(*v);
            }
        }
    }

    /// The series, ending with the run's last tick.
    pub fn finish(mut self) -> JointSeries {
        if let Some((t, values)) = self.pending.take() {
            let n = self.q.len();
            let (q, rest) = values.split_at(n);
            let (target, force) = rest.split_at(n);
            self.push(t, q, target, force);
        }
        self
    }
}

/// One chain joint as its charts label it.
#[derive(Debug, Clone)]
pub struct JointAxis {
    /// Joint name.
    pub name: String,
    /// `rad` or `m`.
    pub unit: &'static str,
    /// Joint range, when limited.
    pub range: Option<(f64, f64)>,
    /// Actuator force range, when limited.
    pub force_range: Option<(f64, f64)>,
}

/// Per joint, two SVG charts: its position and target over time, and its actuator's force
/// against the force range.
pub fn joint_svgs(series: &JointSeries, joints: &[JointAxis]) -> Result<Vec<[String; 2]>, Error> {
    joints
        .iter()
        .enumerate()
        .map(|(k, joint)| {
            let position = svg(SVG_SMALL, |area| draw_joint(area, series, k, joint))?;
            let force = svg(SVG_SMALL, |area| draw_force(area, series, k, joint))?;
            Ok([position, force])
        })
        .collect()
}

/// A span around `values` (and `extra`), padded, never empty.
fn span(values: impl Iterator<Item = f64>, extra: &[f64]) -> (f64, f64) {
    let (lo, hi) = values
        .chain(extra.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

fn draw_joint<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    series: &JointSeries,
    k: usize,
    joint: &JointAxis,
) -> Drawn
where
    DB::ErrorType: 'static,
{
    let (q, target) = (&series.q[k], &series.target[k]);
    let (y0, y1) = span(q.iter().chain(target).copied(), &[]);
    let t_end = series.t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(58)
        .caption(
            format!("{} ({})", joint.name, joint.unit),
            ("sans-serif", 16),
        )
        .build_cartesian_2d(0.0..t_end, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .label_style(("sans-serif", 12))
        .x_labels(5)
        .y_labels(5)
        .draw()?;
    // A range end inside the chart means the joint came near it: draw it.
    if let Some((lo, hi)) = joint.range {
        for end in [lo, hi].into_iter().filter(|v| (y0..=y1).contains(v)) {
            chart.draw_series(LineSeries::new([(0.0, end), (t_end, end)], BLACK.mix(0.6)))?;
        }
    }
    chart
        .draw_series(LineSeries::new(
            series.t.iter().copied().zip(target.iter().copied()),
            BLUE.stroke_width(1),
        ))?
        .label("target")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(1)));
    chart
        .draw_series(LineSeries::new(
            series.t.iter().copied().zip(q.iter().copied()),
            RED.stroke_width(2),
        ))?
        .label("position")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .border_style(BLACK.mix(0.3))
        .background_style(WHITE.mix(0.8))
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

fn draw_force<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    series: &JointSeries,
    k: usize,
    joint: &JointAxis,
) -> Drawn
where
    DB::ErrorType: 'static,
{
    let force = &series.force[k];
    let limits: Vec<f64> = joint
        .force_range
        .map_or(Vec::new(), |(lo, hi)| vec![lo, hi]);
    let (y0, y1) = span(force.iter().copied(), &limits);
    let t_end = series.t.last().copied().unwrap_or(1.0).max(1e-3);
    let unit = if joint.unit == "m" { "N" } else { "N·m" };
    let caption = match joint.force_range {
        Some(_) => format!("{}: force ({unit}) and limits", joint.name),
        None => format!("{}: force ({unit}), unlimited", joint.name),
    };
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(58)
        .caption(caption, ("sans-serif", 16))
        .build_cartesian_2d(0.0..t_end, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .label_style(("sans-serif", 12))
        .x_labels(5)
        .y_labels(5)
        .draw()?;
    for end in limits {
        chart.draw_series(LineSeries::new(
            [(0.0, end), (t_end, end)],
            BLACK.stroke_width(2),
        ))?;
    }
    chart.draw_series(LineSeries::new(
        series.t.iter().copied().zip(force.iter().copied()),
        RED.stroke_width(2),
    ))?;
    Ok(())
}
