//! `plot.png`: tracking error over time, and the goal's and end effector's paths from above.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

use nalgebra::Vector3;

use crate::sim::{TaskSample, Tick};
use crate::Error;

mod joints;

pub use joints::{joint_svgs, JointAxis, JointSeries};

const WIDTH: u32 = 1200;
const HEIGHT: u32 = 520;

/// The font plots, heatmaps and contact sheets are labelled with: DejaVu Sans, built into
/// the binary (its licence, which allows this, is `fonts/DejaVuSans-LICENSE` beside this
/// file), so a picture never depends on a font being installed.
const FONT: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

/// Registers the built-in plot font once.
pub(crate) fn ensure_font() -> Result<(), Error> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let usable = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if usable {
        Ok(())
    } else {
        Err(Error::Setup("the built-in plot font does not load".into()))
    }
}

/// The width (px) of `text` in the plot font at `size` px, as its glyphs' advances and kerning
/// lay it out.
pub(crate) fn text_width(text: &str, size: f64) -> f64 {
    use ab_glyph::{Font, ScaleFont};
    let Ok(font) = ab_glyph::FontRef::try_from_slice(FONT) else {
        return 0.6 * size * text.chars().count() as f64;
    };
    let font = font.as_scaled(size as f32);
    let mut width = 0.0;
    let mut prev = None;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            width += font.kern(p, id);
        }
        width += font.h_advance(id);
        prev = Some(id);
    }
    f64::from(width)
}

/// Draws `text` with its top-left corner at `at`, glyph by glyph. plotters' ab_glyph backend
/// puts each glyph's ink box at the pen position, dropping its left side bearing: narrow
/// glyphs are drawn too far left, which reads as a gap after them ("0. 05", "fi xed"). Each
/// glyph is drawn on its own here, shifted right by its bearing, so that the text is spaced as
/// the font says.
pub(crate) fn draw_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    at: (i32, i32),
    size: f64,
    colour: &RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    use ab_glyph::{Font, ScaleFont};
    let Ok(font) = ab_glyph::FontRef::try_from_slice(FONT) else {
        return area.draw(&Text::new(
            text.to_string(),
            at,
            ("sans-serif", size).into_font().color(colour),
        ));
    };
    let scaled = font.as_scaled(size as f32);
    let style = ("sans-serif", size).into_font().color(colour);
    let mut pen = 0.0f32;
    let mut prev = None;
    let mut buf = [0u8; 4];
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            pen += scaled.kern(p, id);
        }
        prev = Some(id);
        let bearing = scaled
            .outline_glyph(scaled.scaled_glyph(c))
            .map_or(0.0, |g| g.px_bounds().min.x);
        let x = at.0 + (pen + bearing).round() as i32;
        area.draw(&Text::new(
            c.encode_utf8(&mut buf).to_string(),
            (x, at.1),
            style.clone(),
        ))?;
        pen += scaled.h_advance(id);
    }
    Ok(())
}

/// One tick as the plot draws it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotPoint {
    /// Simulated time (s).
    pub t: f64,
    /// Tracking error (m).
    pub error: f64,
    /// End-effector position (m).
    pub ee: Vector3<f64>,
    /// Goal position (m).
    pub goal: Vector3<f64>,
    /// The nearest pair's distance (m), where the run measures it ([`Tick::clearance`]).
    pub clearance: Option<f64>,
    /// Each task's end effector, goal and error, in a run of several ([`Tick::tasks`]).
    pub tasks: Vec<TaskSample>,
}

impl From<&Tick<'_>> for PlotPoint {
    fn from(t: &Tick<'_>) -> PlotPoint {
        PlotPoint {
            t: t.t,
            error: t.error,
            ee: t.ee,
            goal: t.goal,
            clearance: t.clearance,
            tasks: t.tasks.to_vec(),
        }
    }
}

/// Buckets a run's ticks are thinned to for the error chart: far more than its pixels.
const BUCKETS: usize = 1500;
/// Ticks drawn in full in the path chart (12 s at the default 2 ms timestep): thinning a path
/// would alias with its laps, so a longer run shows its first `PATH_TICKS` ticks.
const PATH_TICKS: usize = 6000;

/// What [`write_plot`] draws.
#[derive(Debug, Clone, Default)]
pub struct PlotData {
    /// The error chart's points, thinned (see [`PlotSeries`]).
    pub error: Vec<PlotPoint>,
    /// The path chart's points: every tick, up to `PATH_TICKS`.
    pub path: Vec<PlotPoint>,
    /// Whether the run had ticks beyond `path`.
    pub path_cut: bool,
    /// The tasks' names, in a run of several: each gets its own lines.
    pub task_names: Vec<String>,
}

/// The points `plot.png` draws, collected as the run goes and thinned so that their number does
/// not grow with the run's length: ticks fall into at most `BUCKETS` buckets of equal length,
/// and each bucket keeps its first and last tick and those with its lowest and highest error,
/// so no spike is lost. A run of up to 2 × `BUCKETS` ticks keeps every tick.
#[derive(Debug)]
pub struct PlotSeries {
    bucket_len: usize,
    in_bucket: usize,
    bucket: [Option<(usize, PlotPoint)>; 4],
    seen: usize,
    data: PlotData,
}

impl PlotSeries {
    /// A series for a run of `ticks` ticks.
    pub fn new(ticks: usize) -> PlotSeries {
        let bucket_len = ticks.div_ceil(BUCKETS).max(1);
        PlotSeries {
            bucket_len,
            in_bucket: 0,
            bucket: Default::default(),
            seen: 0,
            data: PlotData {
                error: Vec::with_capacity(4 * ticks.div_ceil(bucket_len)),
                path: Vec::with_capacity(ticks.min(PATH_TICKS)),
                path_cut: false,
                task_names: Vec::new(),
            },
        }
    }

    /// Adds the next tick.
    pub fn add(&mut self, tick: &Tick<'_>) {
        let p = (self.seen, PlotPoint::from(tick));
        self.seen += 1;
        if self.data.path.len() < PATH_TICKS {
            self.data.path.push(p.1.clone());
        } else {
            self.data.path_cut = true;
        }
        let [first, low, high, last] = &mut self.bucket;
        if first.is_none() {
            *first = Some(p.clone());
        }
        if low.as_ref().is_none_or(|(_, l)| p.1.error < l.error) {
            *low = Some(p.clone());
        }
        if high.as_ref().is_none_or(|(_, h)| p.1.error > h.error) {
            *high = Some(p.clone());
        }
        *last = Some(p);
        self.in_bucket += 1;
        if self.in_bucket == self.bucket_len {
            self.flush();
        }
    }

    fn flush(&mut self) {
        let mut kept: Vec<(usize, PlotPoint)> =
            self.bucket.iter_mut().filter_map(Option::take).collect();
        kept.sort_by_key(|(i, _)| *i);
        kept.dedup_by_key(|(i, _)| *i);
        self.data.error.extend(kept.into_iter().map(|(_, p)| p));
        self.in_bucket = 0;
    }

    /// The points, in time order.
    pub fn finish(mut self) -> PlotData {
        self.flush();
        self.data
    }
}

/// Draws the plot for `ticks` (tolerance `tol`, m) and writes it to `path` atomically.
pub fn write_plot(path: &Path, plot: &PlotData, tol: f64, title: &str) -> Result<(), Error> {
    ensure_font()?;
    let mut rgb = vec![255u8; 3 * WIDTH as usize * HEIGHT as usize];
    draw(&mut rgb, plot, tol, title)
        .map_err(|e| Error::Output(format!("cannot draw {}: {e}", path.display())))?;
    super::write_png(path, &rgb, WIDTH, HEIGHT)
}

type Drawn = Result<(), Box<dyn std::error::Error>>;

fn draw(rgb: &mut [u8], plot: &PlotData, tol: f64, title: &str) -> Drawn {
    let root = BitMapBackend::with_buffer(rgb, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let (left, right) = root.split_horizontally(WIDTH * 11 / 20);
    draw_error(&left, plot, tol)?;
    draw_paths(&right, plot)?;
    root.present()?;
    Ok(())
}

/// Size of the report's large charts (px at 100 %; SVG scales to its box).
const SVG_CHART: (u32, u32) = (640, 440);
/// Size of the report's per-joint charts.
const SVG_SMALL: (u32, u32) = (420, 240);

/// Draws one chart as an SVG document: `draw` fills a white area of `size`.
fn svg(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, plotters::coord::Shift>) -> Drawn,
) -> Result<String, Error> {
    ensure_font()?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|_| draw(&root).map_err(|e| e.to_string()))
            .and_then(|_| root.present().map_err(|e| e.to_string()))
            .map_err(|e| Error::Output(format!("cannot draw a report chart: {e}")))?;
    }
    Ok(tidy_svg(&text))
}

/// `svg` with the numbers inside its attribute values cut to two decimals: plotters writes
/// font sizes and coordinates with up to 17 digits, a third of a large chart's bytes.
pub(crate) fn tidy_svg(svg: &str) -> String {
    let mut out = String::with_capacity(svg.len());
    let mut in_value = false;
    let mut decimals: Option<usize> = None;
    let mut prev = '\0';
    for c in svg.chars() {
        if c == '"' {
            in_value = !in_value && prev == '=';
            decimals = None;
        } else if in_value {
            match (c, decimals) {
                ('.', None) if prev.is_ascii_digit() => decimals = Some(0),
                (d, Some(n)) if d.is_ascii_digit() => {
                    decimals = Some(n + 1);
                    prev = c;
                    if n >= 2 {
                        continue;
                    }
                }
                _ => decimals = None,
            }
        }
        prev = c;
        out.push(c);
    }
    out
}

/// The tracking-error chart as SVG.
pub(crate) fn error_svg(plot: &PlotData, tol: f64) -> Result<String, Error> {
    svg(SVG_CHART, |area| draw_error(area, plot, tol))
}

/// The nearest pair's distance over time as SVG, with the collision margin; `None` when no
/// pair came within the margin plus [`crate::world::DETECTION`].
pub(crate) fn clearance_svg(plot: &PlotData, margin: f64) -> Result<Option<String>, Error> {
    if !plot
        .error
        .iter()
        .any(|p| p.clearance.is_some_and(f64::is_finite))
    {
        return Ok(None);
    }
    svg(SVG_CHART, |area| draw_clearance(area, plot, margin)).map(Some)
}

fn draw_clearance<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    plot: &PlotData,
    margin: f64,
) -> Drawn
where
    DB::ErrorType: 'static,
{
    let ticks = &plot.error;
    let t_end = ticks.last().map_or(1.0, |r| r.t).max(1e-3);
    let finite = |p: &PlotPoint| p.clearance.filter(|d| d.is_finite());
    // Up to the detection distance above the margin: a pair farther away is not measured.
    let top_mm = (margin + crate::world::DETECTION) * 1e3;
    let low_mm = ticks
        .iter()
        .filter_map(finite)
        .map(|d| d * 1e3)
        .fold(0.0, f64::min);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .caption("nearest pair", ("sans-serif", 18))
        .build_cartesian_2d(0.0..t_end, low_mm..top_mm)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("distance (mm)")
        .label_style(("sans-serif", 14))
        .draw()?;
    // One line per stretch of ticks with a pair near; gaps where none was.
    let mut stretches: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for p in ticks {
        match finite(p) {
            Some(d) => stretches
                .last_mut()
                .expect("one stretch")
                .push((p.t, d * 1e3)),
            None if !stretches.last().expect("one stretch").is_empty() => {
                stretches.push(Vec::new())
            }
            None => {}
        }
    }
    let color = RGBColor(0x1f, 0x77, 0xb4);
    for (k, stretch) in stretches.into_iter().filter(|s| !s.is_empty()).enumerate() {
        let series = chart.draw_series(LineSeries::new(stretch, color.stroke_width(2)))?;
        if k == 0 {
            series
                .label("distance of the nearest pair")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
    }
    reference_and_legend(&mut chart, t_end, margin * 1e3, "collision margin")
}

/// The paths from above as SVG.
pub(crate) fn paths_svg(plot: &PlotData) -> Result<String, Error> {
    svg(SVG_CHART, |area| draw_paths(area, plot))
}

fn draw_error<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    plot: &PlotData,
    tol: f64,
) -> Drawn
where
    DB::ErrorType: 'static,
{
    let ticks = &plot.error;
    // Tracking error (mm) over time (s).
    let t_end = ticks.last().map_or(1.0, |r| r.t).max(1e-3);
    // Log scale: the approach (tens of cm) and the tracking (a millimetre) both stay readable.
    let floor_mm = 1e-3;
    let max_mm = ticks
        .iter()
        .map(|r| r.error * 1e3)
        .fold(tol * 1e3, f64::max)
        * 1.5;
    let min_mm = ticks
        .iter()
        .map(|r| r.error * 1e3)
        .fold(tol * 1e3, f64::min)
        .max(floor_mm)
        / 1.5;
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .caption("tracking error", ("sans-serif", 18))
        .build_cartesian_2d(0.0..t_end, (min_mm..max_mm).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("error (mm, log scale)")
        .label_style(("sans-serif", 14))
        .draw()?;
    if plot.task_names.is_empty() {
        chart
            .draw_series(LineSeries::new(
                ticks.iter().map(|r| (r.t, (r.error * 1e3).max(floor_mm))),
                RED.stroke_width(2),
            ))?
            .label("‖goal − end effector‖")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    // Several tasks: one line each, in its own colour.
    for (k, name) in plot.task_names.iter().enumerate() {
        let colour = task_colour(k);
        chart
            .draw_series(LineSeries::new(
                (ticks.iter())
                    .filter_map(|r| r.tasks.get(k).map(|s| (r.t, (s.error * 1e3).max(floor_mm)))),
                colour.stroke_width(2),
            ))?
            .label(name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    reference_and_legend(&mut chart, t_end, tol * 1e3, "tol")
}

/// Task `k`'s colour in the charts of a run of several.
fn task_colour(k: usize) -> RGBColor {
    const COLOURS: [RGBColor; 4] = [
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
    ];
    COLOURS[k % COLOURS.len()]
}

/// A chart's grey reference line at `y` across `0..t_end`, labelled `label`, then the legend.
fn reference_and_legend<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    t_end: f64,
    y: f64,
    label: &str,
) -> Drawn
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .draw_series(LineSeries::new([(0.0, y), (t_end, y)], BLACK.mix(0.5)))?
        .label(label)
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
    chart
        .configure_series_labels()
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

fn draw_paths<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    plot: &PlotData,
) -> Drawn
where
    DB::ErrorType: 'static,
{
    // Paths seen from above, equal scale on both axes (m).
    let ticks = &plot.path;
    let caption = match (plot.path_cut, ticks.last()) {
        (true, Some(last)) => format!("paths from above, t ≤ {:.1} s", last.t),
        _ => "paths from above".to_string(),
    };
    let points = ticks.iter().flat_map(|r| {
        let tasks = r
            .tasks
            .iter()
            .flat_map(|s| [(s.goal.x, s.goal.y), (s.ee.x, s.ee.y)]);
        [(r.goal.x, r.goal.y), (r.ee.x, r.ee.y)]
            .into_iter()
            .chain(tasks)
    });
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let half = ((x1 - x0).max(y1 - y0) / 2.0 * 1.15).max(0.02);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut top = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .caption(caption, ("sans-serif", 18))
        .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))?;
    top.configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 14))
        .draw()?;
    if plot.task_names.is_empty() {
        top.draw_series(LineSeries::new(
            ticks.iter().map(|r| (r.goal.x, r.goal.y)),
            BLUE.stroke_width(2),
        ))?
        .label("goal")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        top.draw_series(LineSeries::new(
            ticks.iter().map(|r| (r.ee.x, r.ee.y)),
            RED.stroke_width(1),
        ))?
        .label("end effector")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(1)));
        if let Some(first) = ticks.first() {
            top.draw_series([Circle::new((first.ee.x, first.ee.y), 4, RED.filled())])?;
        }
    }
    // Several tasks: each one's goal (light) and end effector (dark), in its colour.
    for (k, name) in plot.task_names.iter().enumerate() {
        let colour = task_colour(k);
        let of = |r: &PlotPoint| r.tasks.get(k).copied();
        top.draw_series(LineSeries::new(
            ticks.iter().filter_map(of).map(|s| (s.goal.x, s.goal.y)),
            colour.mix(0.35).stroke_width(4),
        ))?
        .label(format!("{name}: goal"))
        .legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], colour.mix(0.35).stroke_width(4))
        });
        top.draw_series(LineSeries::new(
            ticks.iter().filter_map(of).map(|s| (s.ee.x, s.ee.y)),
            colour.stroke_width(1),
        ))?
        .label(format!("{name}: end effector"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(1)));
        if let Some(first) = ticks.first().and_then(of) {
            top.draw_series([Circle::new((first.ee.x, first.ee.y), 4, colour.filled())])?;
        }
    }
    top.configure_series_labels()
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(t: f64, error: f64) -> Tick<'static> {
        Tick {
            t,
            q: &[],
            qpos: &[],
            ctrl: &[],
            target: &[],
            force: &[],
            ee: Vector3::zeros(),
            goal: Vector3::zeros(),
            tasks: &[],
            error,
            rot_error: None,
            clearance: None,
        }
    }

    #[test]
    fn tidy_svg_cuts_attribute_numbers_only() {
        let svg = r#"<text x="12.345678" y="3" font-size="9.67741935483871">tol=0.0010000000000000002</text><polyline points="1.25,2.5 3.125,4"/>"#;
        assert_eq!(
            tidy_svg(svg),
            r#"<text x="12.34" y="3" font-size="9.67">tol=0.0010000000000000002</text><polyline points="1.25,2.5 3.12,4"/>"#
        );
    }

    #[test]
    fn a_short_run_keeps_every_tick() {
        let mut s = PlotSeries::new(2001);
        for k in 0..2001 {
            s.add(&tick(k as f64, (k % 7) as f64));
        }
        let plot = s.finish();
        let points = plot.error;
        assert_eq!(points.len(), 2001);
        assert_eq!(plot.path.len(), 2001);
        assert!(!plot.path_cut);
        assert!(points.windows(2).all(|w| w[0].t < w[1].t));
    }

    #[test]
    fn a_long_run_is_thinned_but_keeps_its_spikes_and_ends() {
        let n = 300_001;
        let mut s = PlotSeries::new(n);
        for k in 0..n {
            let error = if k == 123_457 {
                9.0
            } else if k == 200_003 {
                -1.0
            } else {
                1.0
            };
            s.add(&tick(k as f64, error));
        }
        let plot = s.finish();
        assert_eq!(plot.path.len(), PATH_TICKS);
        assert!(plot.path_cut);
        let points = plot.error;
        assert!(points.len() <= 4 * BUCKETS, "{} points", points.len());
        assert!(points.windows(2).all(|w| w[0].t < w[1].t));
        assert_eq!(points.first().unwrap().t, 0.0);
        assert_eq!(points.last().unwrap().t, (n - 1) as f64);
        assert!(points.iter().any(|p| p.t == 123_457.0 && p.error == 9.0));
        assert!(points.iter().any(|p| p.t == 200_003.0 && p.error == -1.0));
    }

    /// The inked columns of `text` drawn at 13 px by `draw` (white on black), as separate
    /// runs: one per glyph when the glyphs stand apart as the font spaces them.
    fn ink_runs(draw: impl Fn(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>)) -> usize {
        let (w, h) = (120u32, 24u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let area = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw(&area);
            area.present().unwrap();
        }
        let inked: Vec<bool> = (0..w as usize)
            .map(|x| (0..h as usize).any(|y| buf[(y * w as usize + x) * 3] > 60))
            .collect();
        inked.windows(2).filter(|p| p[1] && !p[0]).count() + usize::from(inked[0])
    }

    /// Labels keep their glyphs where the font puts them. plotters alone
    /// draws each glyph's ink at the pen, without its left bearing, so a narrow glyph sits
    /// against the one before it and leaves a gap after ("0. 05"); drawn glyph by glyph at
    /// their bearings, every glyph of these numbers stands apart.
    #[test]
    fn labels_are_spaced_as_the_font_says() {
        ensure_font().unwrap();
        for text in ["0.05", "0.25", "20.5"] {
            let glyphs = text.chars().count();
            let ours = ink_runs(|a| draw_text(a, text, (2, 4), 13.0, &WHITE).unwrap());
            let plain = ink_runs(|a| {
                a.draw(&Text::new(
                    text,
                    (2, 4),
                    ("sans-serif", 13).into_font().color(&WHITE),
                ))
                .unwrap()
            });
            assert_eq!(ours, glyphs, "{text:?}: glyphs run together");
            if text == "0.05" {
                assert!(
                    plain < glyphs,
                    "plotters now spaces \"0.05\" itself; draw_text may go"
                );
            }
        }
    }
}
