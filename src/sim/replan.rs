//! Getting free during the run (`--approach detour`): where the simulated arm has been held
//! at the margin of what is in its way for [`HELD_FOR`], the goal pulling it in, the rest of
//! the path is planned again from where the arm is, as the detour before the run plans the
//! whole of it ([`super::detour`]), and the loop tracks that plan from this tick on. A plan
//! made before the run keeps clear on the arm's kinematics; the simulated arm lags it, and
//! a path with no detour planned may still bring the arm against something a moving goal
//! pulls it into. The arm does not wait pressed there for the goal to come round.

use super::approach::ApproachMode;
use super::detour::{self, DetourReport};
use super::params::simulated_duration;
use super::ClosedLoop;

/// How long (s) the arm is held at the margin before the rest of the path is planned again;
/// and again after a plan made then, while it is still held.
const HELD_FOR: f64 = 0.02;
/// The least of the path (s) left for a plan to be worth making.
const SHORTEST_REST: f64 = 0.2;
/// The most plans a run makes during the run.
const MOST: usize = 6;

/// One plan made during the run, for summary.json (`metrics.approach.replans`) and the
/// report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Replan {
    /// When it was made (s, the path's clock).
    pub at_s: f64,
    /// The geoms of the pair that held the arm then.
    pub held_by: [String; 2],
    /// What the planning found; `None` when no plan from there keeps the margin (the loop
    /// then goes on as before).
    pub detour: Option<DetourReport>,
}

impl ClosedLoop<'_> {
    /// Plans the rest of the path again from where the arm is, when it has been held at the
    /// margin for [`HELD_FOR`] since the spell began or since the last plan made in it; at
    /// most [`MOST`] times a run, and only with [`SHORTEST_REST`] or more of the path left.
    pub(super) fn get_free(&mut self, t: f64) {
        let params = self.params;
        if params.approach != ApproachMode::Detour || !self.monitor.measures {
            return;
        }
        let t_path = self.approach.path_time(t);
        let Some((geoms, since, _)) = (self.monitor.held_spell).filter(|s| s.2 == t_path) else {
            return;
        };
        let replans = &self.approach.plan.replans;
        let last = (replans.last()).map_or(f64::NEG_INFINITY, |r| r.at_s);
        let duration = simulated_duration(params.duration, self.model.timestep());
        if self.approach.moving(t)
            || t_path - since.max(last) < HELD_FOR
            || replans.len() >= MOST
            || duration - t_path < SHORTEST_REST
            || !detour::plannable(self.traj)
        {
            return;
        }
        let plan = detour::DetourPlanning {
            kin: &self.control.kin,
            clearance: &mut self.monitor.clearance,
            state: &self.plant.data,
            traj: self.traj,
            duration,
            from: Some(t_path),
            start: &self.plant.q,
            starts: &[],
            rates: &self.control.rates,
            move_rates: &self.control.rates,
        }
        .plan();
        let world = self.monitor.clearance.world();
        let held_by = geoms.map(|g| world.describe(g).0);
        self.approach.plan.replans.push(Replan {
            at_s: t_path,
            held_by,
            detour: plan.as_ref().map(|d| d.report.clone()),
        });
        if plan.is_some() {
            self.approach.detour = plan;
        }
    }
}
