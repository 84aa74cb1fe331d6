//! The local step rehearsed: the loop's own IK update run over the whole path on the
//! kinematics alone, each tick's targets taken as reached. Whether the local step follows the
//! path is what decides if the run needs a move onto another branch first; a static solve
//! from the start pose cannot say it, since it takes long steps and can land on another
//! branch than the loop's short, rate-limited ones (the UR10e stretched out at q = 0 met its
//! circle on a branch whose wrist the limits could not keep up with: 34.9 mm RMS).

use nalgebra::{DMatrix, DVector};

use super::control::{TargetUpdater, TaskGoals, UpdateLaw};
use crate::ik::{rotation_error, Kinematics};
use crate::kin::ArmKinematics;
use crate::traj::Trajectory;

/// Position error (m) within which the rehearsed step counts as on the path.
pub(crate) const ON_PATH: f64 = 1e-3;
/// Rotation error (rad) within which it counts as on the path, for a pose path.
pub(crate) const ON_PATH_ROTATION: f64 = 0.01;
/// Time (s) the step has after a corner of a waypoint path before it must be on the path.
const CORNER_SETTLE: f64 = 0.3;

/// When the rehearsed step gets onto the path.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum OnPath {
    /// First at this time (s).
    At(f64),
    /// Never within the run, with a chain joint held at its range end at the end (the step
    /// is trapped there: its index), or none (a slow step, or a goal out of reach: no
    /// evidence either way).
    Never(Option<usize>),
    /// Not judged: the law holds its targets while within tol (the blog's), so it lags by
    /// design.
    NotJudged,
}

/// What the rehearsal runs: the loop's update law and a fresh updater built as the loop's.
pub(crate) struct Rehearsal<'a> {
    /// The loop's update law, with its posture.
    pub law: UpdateLaw<'a>,
    /// An updater made as the loop's is.
    pub updater: TargetUpdater,
    /// Ticks of the run.
    pub ticks: usize,
}

impl Rehearsal<'_> {
    /// Runs the local step from `start` along `traj`: when it first gets onto the path, or
    /// `Err` saying where it leaves the path after reaching it (the rate limits or a range
    /// end hold it back). Overlaps are not judged: the loop keeps clear of them by its own
    /// rows, which the rehearsal leaves out.
    pub fn run(
        mut self,
        kin: &ArmKinematics,
        traj: &Trajectory,
        start: &[f64],
    ) -> Result<OnPath, String> {
        if self.law.options.hold_below_tol {
            return Ok(OnPath::NotJudged);
        }
        let mut kin = kin.clone();
        let pose_path = traj.first().orientation.is_some();
        let mut jacobian = DMatrix::zeros(if pose_path { 6 } else { 3 }, start.len());
        let mut target = DVector::from_column_slice(start);
        let mut measured = target.clone();
        let (mut on_path, mut settled_at) = (false, 0.0);
        let mut first_on = None;
        let dt = self.law.dt;
        let mut before = traj.motion(0.0);
        for tick in 0..self.ticks {
            let t = tick as f64 * dt;
            let goal = traj.target(t);
            let motion = traj.motion(t);
            // A corner of a waypoint path is a step in the goal's velocity, which the rate
            // limits smooth: the step has CORNER_SETTLE to get back onto the path after it.
            let explained = (motion.acceleration.norm() + before.acceleration.norm()) * dt;
            if (motion.velocity - before.velocity).norm() > 2.0 * explained + 1e-9 {
                on_path = false;
                settled_at = t + CORNER_SETTLE;
            }
            before = motion;
            measured.copy_from(&target);
            self.updater
                .update(
                    &self.law,
                    &mut kin,
                    measured.as_slice(),
                    TaskGoals {
                        targets: std::slice::from_ref(&goal),
                        motions: std::slice::from_ref(&before),
                    },
                    &[],
                    &mut target,
                )
                .map_err(|e| format!("fails at t = {t:.2} s: {e}"))?;
            let pose = kin.evaluate(target.as_slice(), pose_path, &mut jacobian);
            let error = (goal.position - pose.position).norm();
            let turn = goal
                .orientation
                .map_or(0.0, |o| rotation_error(&o, &pose.orientation).norm());
            if error <= ON_PATH && turn <= ON_PATH_ROTATION {
                on_path = t >= settled_at;
                first_on = first_on.or(Some(t));
            } else if on_path {
                return Err(format!(
                    "falls {:.2} mm and {:.1} mrad behind the path at t = {t:.2} s (held back by the rate limits or a range end)",
                    error * 1e3,
                    turn * 1e3
                ));
            }
        }
        Ok(match first_on {
            Some(t) => OnPath::At(t),
            None => OnPath::Never(
                target
                    .iter()
                    .zip(kin.limits())
                    .position(|(q, (lo, hi))| *q <= lo + 1e-6 || *q >= hi - 1e-6),
            ),
        })
    }
}
