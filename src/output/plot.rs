//! `plot.png`: tracking error over time, and the goal's and end effector's paths from above.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::sim::TickRecord;
use crate::Error;

/// The font plots are labelled with (Debian's fonts-dejavu-core).
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

const WIDTH: u32 = 1200;
const HEIGHT: u32 = 520;

/// Loads and registers the plot font once. Checked before a run starts, so a missing font is
/// an error up front and not after the simulation.
pub fn ensure_font() -> Result<(), Error> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let bytes = std::fs::read(FONT_PATH).map_err(|e| {
            format!("plot.png needs the font {FONT_PATH} ({e}): install Debian's fonts-dejavu-core")
        })?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{FONT_PATH} is not a usable TrueType font"))
    })
    .clone()
    .map_err(Error::Setup)
}

/// Draws the plot for `ticks` (tolerance `tol`, m) and writes it to `path` atomically.
pub fn write_plot(path: &Path, ticks: &[TickRecord], tol: f64, title: &str) -> Result<(), Error> {
    ensure_font()?;
    let mut rgb = vec![255u8; 3 * WIDTH as usize * HEIGHT as usize];
    draw(&mut rgb, ticks, tol, title)
        .map_err(|e| Error::Output(format!("cannot draw {}: {e}", path.display())))?;
    super::write_png(path, &rgb, WIDTH, HEIGHT)
}

fn draw(
    rgb: &mut [u8],
    ticks: &[TickRecord],
    tol: f64,
    title: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(rgb, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let (left, right) = root.split_horizontally(WIDTH * 11 / 20);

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
    let mut chart = ChartBuilder::on(&left)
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
    chart
        .draw_series(LineSeries::new(
            ticks.iter().map(|r| (r.t, (r.error * 1e3).max(floor_mm))),
            RED.stroke_width(2),
        ))?
        .label("‖goal − end effector‖")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            [(0.0, tol * 1e3), (t_end, tol * 1e3)],
            BLACK.mix(0.5),
        ))?
        .label("tol")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
    chart
        .configure_series_labels()
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 14))
        .draw()?;

    // Paths seen from above, equal scale on both axes (m).
    let points = ticks
        .iter()
        .flat_map(|r| [(r.goal.x, r.goal.y), (r.ee.x, r.ee.y)]);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let half = ((x1 - x0).max(y1 - y0) / 2.0 * 1.15).max(0.02);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut top = ChartBuilder::on(&right)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .caption("paths from above", ("sans-serif", 18))
        .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))?;
    top.configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 14))
        .draw()?;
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
    top.configure_series_labels()
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}
