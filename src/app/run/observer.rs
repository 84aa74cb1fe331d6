//! What a run does with each tick and frame as the loop hands them out, and what it says of
//! the approach's plan.

use crate::output::plot::{JointSeries, PlotSeries};
use crate::output::MetricsCsv;
use crate::sim::{self, FrameState, Observer, Tick};
use crate::Error;

/// Where a run's ticks and frames go: `metrics.csv` row by row, the thinned plot series, and
/// the frame states when rendering.
pub(super) struct RunObserver {
    pub(super) csv: MetricsCsv,
    pub(super) plot: PlotSeries,
    pub(super) joints: JointSeries,
    pub(super) frames: Option<Vec<FrameState>>,
    /// `-v` and `-q`, for what the plan found.
    pub(super) verbose: bool,
    pub(super) quiet: bool,
}

/// Branch breaks `-v` lists before it says how many more there were.
const BREAKS_LISTED: usize = 8;

impl Observer for RunObserver {
    fn planned(&mut self, plan: &sim::PlanReport) -> Result<(), Error> {
        if self.quiet || plan.mode == sim::ApproachMode::Direct {
            return Ok(());
        }
        if let Some(d) = &plan.detour {
            eprintln!(
                "simrun: no branch of the path keeps the collision margin; planned a detour around what is in the way in {:.2} s: it leaves the path by up to {:.1} mm for {:.2} s",
                d.plan_s,
                d.max_deviation * 1e3,
                d.off_path_s
            );
        } else if !plan.branch_found {
            eprintln!(
                "simrun: warning: no branch of the path stays inside the joint ranges and keeps the collision margin ({} start solutions, {} followed); tracking from the start pose{}",
                plan.solutions,
                plan.followed,
                if self.verbose { "" } else { " (-v says where each breaks)" }
            );
        }
        if !self.verbose {
            return Ok(());
        }
        if let Some(why) = &plan.local_break {
            eprintln!("simrun: approach: the local step's branch breaks {why}");
        }
        for why in plan.breaks.iter().take(BREAKS_LISTED) {
            eprintln!("simrun: approach: {why}");
        }
        if plan.breaks.len() > BREAKS_LISTED {
            eprintln!(
                "simrun: approach: … and {} more",
                plan.breaks.len() - BREAKS_LISTED
            );
        }
        match (&plan.branch_start, plan.branch_found) {
            (Some(q), _) => eprintln!(
                "simrun: approach: {:.3} s in joint space{} to ({}), then the path",
                plan.duration_s,
                if plan.via { " through a via configuration" } else { "" },
                q.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(", ")
            ),
            (None, true) => eprintln!(
                "simrun: approach: the local step's branch stays in range and clear along the whole path; tracking from the start pose"
            ),
            (None, false) => {}
        }
        Ok(())
    }

    fn tick(&mut self, tick: &Tick<'_>) -> Result<(), Error> {
        self.plot.add(tick);
        self.joints.add(tick);
        self.csv.row(tick)
    }

    fn frame(&mut self, frame: FrameState) -> Result<(), Error> {
        if let Some(frames) = &mut self.frames {
            frames.push(frame);
        }
        Ok(())
    }
}
