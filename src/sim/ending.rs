//! How a run ended: whether its goals were within reach, judged by static IK from where the
//! arm ended, what held it, and each task's own figures.

use super::metrics::{Ending, HeldBack, Offset, TaskMetrics, Unreachable, WatchedPairs};
use super::{ClosedLoop, TaskState};
use crate::ik::Target;
use crate::kin::ArmKinematics;
use crate::mj::GeomId;
use crate::world::PairReport;
use crate::Error;

/// Whether a run's final goals are within reach ([`ClosedLoop::reach`]).
struct Reach {
    /// The largest of the tasks' closest errors (position m, rotation rad).
    closest: (f64, Option<f64>),
    /// Each task's, for a trajectory of tasks; empty for one end effector.
    tasks: Vec<(f64, Option<f64>)>,
    /// Why the goals are out of reach, when they are.
    because: Option<Unreachable>,
}

/// How recently (s) a joint must have been held at its range end for the run's status to call
/// the arm held there.
const HELD_WINDOW: f64 = 0.5;

/// How many of the nearest pairs a run's summary names.
const CLOSEST_PAIRS: usize = 5;

/// The distance (m) at or below which the arm's nearest pair counts as in contact.
const TOUCHING: f64 = 1e-4;

impl ClosedLoop<'_> {
    /// How the run ended at time `t`: unless it reached the goal, the closest static IK gets
    /// to the final goal inside the joint ranges (LM with restarts, from where the arm ended),
    /// and what held the arm.
    pub(super) fn ending(&mut self, t: f64) -> Result<Ending, Error> {
        let world = self.monitor.clearance.world();
        self.monitor.closest.sort_by(|a, b| a.1.total_cmp(&b.1));
        let closest_pairs: Vec<_> = (self.monitor.closest.iter().take(CLOSEST_PAIRS))
            .map(|&(g, d, at)| world.report(g, d, at))
            .collect();
        let pairs = match self.monitor.measures {
            true => {
                let report = |pairs: &[([GeomId; 2], f64)]| -> Vec<PairReport> {
                    pairs
                        .iter()
                        .map(|(g, d)| world.report(*g, *d, 0.0))
                        .collect()
                };
                WatchedPairs {
                    count: world.pairs().len(),
                    overlapping: report(&self.monitor.start_overlaps),
                    inside_margin: report(self.monitor.clearance.started_inside()),
                }
            }
            false => WatchedPairs::default(),
        };
        if let Some(closest) = self.monitor.summary.reached() {
            return Ok(Ending {
                closest,
                task_closest: Vec::new(),
                unreachable_because: None,
                held_by: None,
                blocked_by: None,
                closest_pairs,
                pairs,
            });
        }
        // Held back by a pair: the step was kept clear of it at the last tick, or the arm's
        // nearest pair is in contact (avoidance off, or a pair it leaves alone).
        let touching = (self.monitor.clearance)
            .measure(&self.plant.data, &self.plant.q)
            .first()
            .map(|p| (p.geoms, p.distance))
            .filter(|n| n.1 <= TOUCHING);
        // An actuator at its force limit at the end held the arm first: a pair it then came
        // to (the arm sagging onto the floor) is what it met, not what held it.
        let blocked_by = match self.monitor.at_force_now {
            Some(_) => None,
            None => (self.monitor.blocked_now.or(touching)).or_else(|| self.detour_kept(t)),
        }
        .map(|(g, d)| world.report(g, d, t));
        let reach = self.reach(t)?;
        // A joint pinned at its range end while the goal moves on leaves it now and then: held
        // within the last HELD_WINDOW counts.
        let held_joint = self.monitor.at_range_now.or(self
            .monitor
            .last_held
            .filter(|h| t - h.1 <= HELD_WINDOW)
            .map(|h| h.0));
        let held_by = match (held_joint, self.monitor.at_force_now) {
            (Some(k), _) => Some(HeldBack::RangeEnd {
                joint: self.plant.drives[k].joint.clone(),
            }),
            (None, Some(k)) => {
                let d = &self.plant.drives[k];
                Some(HeldBack::ForceLimit {
                    actuator: self.model.actuator_name(d.actuator),
                    force_range: d.force_range.unwrap_or((f64::NAN, f64::NAN)),
                    gear: d.gear,
                })
            }
            (None, None) => None,
        };
        Ok(Ending {
            closest: reach.closest,
            task_closest: reach.tasks,
            unreachable_because: reach.because,
            held_by,
            blocked_by,
            closest_pairs,
            pairs,
        })
    }

    /// The pair nearest the arm at the end, when a detour keeps it off the path's final goal
    /// by more than the tolerance: what the plan went around is what keeps it there.
    fn detour_kept(&mut self, t: f64) -> Option<([GeomId; 2], f64)> {
        let d = self.approach.detour.as_ref()?;
        let t_path = self.approach.path_time(t);
        (d.offset(t_path).0.norm() > self.params.tol).then_some(())?;
        (self.monitor.clearance)
            .measure(&self.plant.data, &self.plant.q)
            .first()
            .map(|p| (p.geoms, p.distance))
    }

    /// Whether the final goals are within reach, from where the arm ended: for one task, the
    /// closest static IK gets to it; for several (or a relative one), one static solve of
    /// every task at once, in the loop's own cost, so that tasks that cannot all be met are
    /// out of reach even when each one alone is not.
    fn reach(&self, t: f64) -> Result<Reach, Error> {
        let within = |(e, r): (f64, Option<f64>)| {
            e <= self.params.tol && r.is_none_or(|r| r <= self.params.rot_tol)
        };
        let offset = |(position, angle): (f64, Option<f64>)| Offset { position, angle };
        if let [TaskState { base: None, .. }] = self.tasks.each.as_slice() {
            let closest = self.closest(0, t)?;
            return Ok(Reach {
                closest,
                tasks: Vec::new(),
                because: (!within(closest)).then(|| Unreachable::Closest(offset(closest))),
            });
        }
        let tasks = self.closest_together(t)?;
        let mut closest = (0.0f64, None::<f64>);
        for &(e, r) in &tasks {
            closest.0 = closest.0.max(e);
            if let Some(r) = r {
                closest.1 = Some(closest.1.map_or(r, |c| c.max(r)));
            }
        }
        let missed: Vec<usize> = (0..tasks.len()).filter(|&i| !within(tasks[i])).collect();
        let because = match missed.as_slice() {
            [] => None,
            _ => {
                let mut alone = Vec::new();
                for &i in &missed {
                    let own = self.closest(i, t)?;
                    if !within(own) {
                        alone.push((self.task_name(i), offset(own)));
                    }
                }
                Some(match alone.is_empty() {
                    false => Unreachable::Alone(alone),
                    true => Unreachable::Together(
                        (missed.iter())
                            .map(|&i| (self.task_name(i), offset(tasks[i])))
                            .collect(),
                    ),
                })
            }
        };
        Ok(Reach {
            closest,
            tasks,
            because,
        })
    }

    /// Each task's errors (position m, rotation rad) at the configuration one static solve
    /// of all tasks at their goals at `t` finds, from where the arm is: the loop's stacked
    /// cost, its weights included, with restarts.
    fn closest_together(&self, t: f64) -> Result<Vec<(f64, Option<f64>)>, Error> {
        let t_path = self.approach.path_time(t);
        let goals: Vec<Target> = (self.tasks.each.iter())
            .map(|state| state.task.target(t_path))
            .collect();
        let mut kin = self.control.kin.clone();
        let solver = crate::ik::SolverOptions::for_static_ik(crate::ik::SolverKind::Lm).build();
        let found = crate::ik::solve_tasks(
            &mut kin,
            solver.as_ref(),
            &goals,
            self.control.updater.tasks(),
            &self.plant.q,
            &self.static_options(),
        )?;
        Ok(found.errors)
    }

    /// The static solve's options for judging reach: ten times finer than the run's
    /// tolerances.
    fn static_options(&self) -> crate::ik::SolveOptions {
        let defaults = crate::ik::SolveOptions::default();
        crate::ik::SolveOptions {
            tol: defaults
                .tol
                .min(self.params.tol.min(self.params.rot_tol) * 0.1),
            rotation_weight: self.params.rotation_weight,
            ..defaults
        }
    }

    /// The closest static IK gets task `i`'s end effector to its goal at `t` inside the
    /// joint ranges (LM with restarts, from where the arm ended), on that task's own chain
    /// alone (a relative task's: both frames'): (position error m, rotation error rad).
    fn closest(&self, i: usize, t: f64) -> Result<(f64, Option<f64>), Error> {
        let TaskState { task, ee, base, .. } = self.tasks.each[i];
        let goal = task.target(self.approach.path_time(t));
        let mut kin = ArmKinematics::relative(self.model, &[ee], &[base])?;
        let bodies: Vec<_> = std::iter::once(ee)
            .chain(base)
            .map(|e| e.body(self.model))
            .collect();
        let tree = crate::drive::arm_tree(self.model, &bodies)?;
        let q: Vec<f64> = crate::drive::chain_drives(self.model, &tree)?
            .iter()
            .map(|d| self.plant.qpos[d.qpos_adr])
            .collect();
        let solver = crate::ik::SolverOptions::for_static_ik(crate::ik::SolverKind::Lm).build();
        let opts = self.static_options();
        if base.is_none() {
            let found = crate::ik::solve(&mut kin, solver.as_ref(), &goal, &q, &opts)?;
            return Ok((found.position_error, found.rotation_error));
        }
        let rows = [crate::ik::TaskRows::one(goal.orientation.is_some())];
        let goals = std::slice::from_ref(&goal);
        let found = crate::ik::solve_tasks(&mut kin, solver.as_ref(), goals, &rows, &q, &opts)?;
        Ok(found.errors[0])
    }

    /// Task `i`'s name in reports: the frame it names, else its end effector's.
    fn task_name(&self, i: usize) -> String {
        let state = &self.tasks.each[i];
        match &state.task.frame {
            Some(frame) => frame.name().to_string(),
            None => state.ee.describe(self.model),
        }
    }

    /// Each task's own figures, for a trajectory of several: judged as a run is, at its own
    /// final goal, with what held the arm (`ending`) shared by all.
    pub(super) fn task_metrics(
        &mut self,
        t: f64,
        ending: &Ending,
    ) -> Result<Vec<TaskMetrics>, Error> {
        let summaries: Vec<_> = (self.tasks.each.iter_mut())
            .map(|state| state.summary.take())
            .collect();
        let mut tasks = Vec::with_capacity(summaries.len());
        for (i, summary) in summaries.into_iter().enumerate() {
            let Some(summary) = summary else {
                continue;
            };
            let closest = match (summary.reached(), ending.task_closest.get(i)) {
                (Some(c), _) => c,
                (None, Some(&c)) => c,
                (None, None) => self.closest(i, t)?,
            };
            let own = Ending {
                closest,
                task_closest: Vec::new(),
                unreachable_because: ending.unreachable_because.clone(),
                held_by: ending.held_by.clone(),
                blocked_by: ending.blocked_by.clone(),
                closest_pairs: ending.closest_pairs.clone(),
                pairs: ending.pairs.clone(),
            };
            tasks.push(TaskMetrics {
                name: self.task_name(i),
                end_effector: {
                    let TaskState { ee, base, .. } = self.tasks.each[i];
                    match base {
                        Some(base) => format!(
                            "{} relative to {}",
                            ee.describe(self.model),
                            base.describe(self.model)
                        ),
                        None => ee.describe(self.model),
                    }
                },
                metrics: summary.finish(&self.plant.drives, own),
            });
        }
        Ok(tasks)
    }
}
