//! A run's summary figures, accumulated tick by tick.

use super::control::TargetUpdate;
use super::Tick;
use crate::drive::JointDrive;

/// Summary figures of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// Error at the end of the run (m).
    pub final_error: f64,
    /// RMS of the error over ticks with t ≥ 1 s (m); over the whole run if shorter.
    pub rms_error_after_1s: f64,
    /// Largest error over ticks with t ≥ 1 s (m).
    pub max_error_after_1s: f64,
    /// First time the error fell below tol (s); `None` when it never did.
    pub time_to_tol: Option<f64>,
    /// Fraction of ticks with error < tol.
    pub fraction_within_tol: f64,
    /// Whether any joint reached the end of its range.
    pub hit_joint_limit: bool,
    /// Whether any actuator reached its force limit.
    pub hit_force_limit: bool,
    /// RMS of the orientation error over ticks with t ≥ 1 s (rad), for pose targets.
    pub rms_rot_error_after_1s: Option<f64>,
    /// Ticks in which a joint's target speed or acceleration limit bound, per chain joint.
    pub limit_ticks: Vec<JointLimitTicks>,
    /// The smallest manipulability `√det(J Jᵀ)` of the targets' task Jacobian along the run
    /// (position rows, m³; for pose goals with the rotation rows weighted as the IK weighs
    /// them): near 0 means near a singularity.
    pub min_manipulability: f64,
    /// `reached` when the targets' own end effector ended within tol of the goal (tol in
    /// metres, and in radians for a held orientation);
    /// `unreachable` when even the targets could not get there (the goal is out of reach or
    /// out of the joint ranges): the arm then settles at the closest point it finds.
    pub reach: Reach,
    /// How far (m) the targets' end effector ended from the goal: what no tracking can close.
    pub unreachable_distance: f64,
    /// How far (rad) the targets' end effector ended turned from a held orientation.
    pub unreachable_angle: Option<f64>,
    /// Physics ticks simulated.
    pub ticks: usize,
}

/// Whether the goal at the end of the run was within the arm's reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Reach {
    /// The targets reached the goal within tol.
    Reached,
    /// They ended further than tol from it.
    Unreachable,
}

/// How often one joint's rate limits bound.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointLimitTicks {
    /// The joint's name.
    pub joint: String,
    /// Ticks in which its speed limit (or braking before its range) set the step.
    pub velocity: usize,
    /// Ticks in which its acceleration limit set the step.
    pub acceleration: usize,
}

/// The summary figures, accumulated tick by tick.
pub(crate) struct MetricsAccumulator {
    tol: f64,
    within: usize,
    time_to_tol: Option<f64>,
    final_error: f64,
    /// (sum of squared errors, largest error, ticks) over ticks with t ≥ 1 s, and over all
    /// ticks (for runs shorter than that, and the tick count).
    late: (f64, f64, usize),
    all: (f64, f64, usize),
    pub(crate) hit_joint_limit: bool,
    pub(crate) hit_force_limit: bool,
    /// (sum of squared orientation errors, ticks) over ticks with t ≥ 1 s, and over all.
    rot_late: (f64, usize),
    rot_all: (f64, usize),
    velocity_bound: Vec<usize>,
    acceleration_bound: Vec<usize>,
    min_manipulability: f64,
    target_error: f64,
    target_rot_error: f64,
}

impl MetricsAccumulator {
    pub(crate) fn new(tol: f64) -> MetricsAccumulator {
        MetricsAccumulator {
            tol,
            within: 0,
            time_to_tol: None,
            final_error: f64::NAN,
            late: (0.0, 0.0, 0),
            all: (0.0, 0.0, 0),
            hit_joint_limit: false,
            hit_force_limit: false,
            rot_late: (0.0, 0),
            rot_all: (0.0, 0),
            velocity_bound: Vec::new(),
            acceleration_bound: Vec::new(),
            min_manipulability: f64::INFINITY,
            target_error: 0.0,
            target_rot_error: 0.0,
        }
    }

    /// What the controller did this tick: which limits bound, how close to a singularity
    /// and how far from the goal its targets are.
    pub(crate) fn add_update(&mut self, update: &TargetUpdate<'_>) {
        let bound = update.bound;
        let n = update.velocity.len();
        self.velocity_bound.resize(n, 0);
        self.acceleration_bound.resize(n, 0);
        if let Some(k) = bound.velocity {
            self.velocity_bound[k] += 1;
        }
        if let Some(k) = bound.acceleration {
            self.acceleration_bound[k] += 1;
        }
        self.min_manipulability = self.min_manipulability.min(update.manipulability);
        self.target_error = update.target_error;
        self.target_rot_error = update.target_rot_error;
    }

    pub(crate) fn add(&mut self, tick: &Tick<'_>) {
        let e = tick.error;
        if e < self.tol {
            self.within += 1;
            self.time_to_tol.get_or_insert(tick.t);
        }
        self.final_error = e;
        let add_to = |(sum, max, n): &mut (f64, f64, usize)| {
            *sum += e * e;
            *max = f64::max(*max, e);
            *n += 1;
        };
        add_to(&mut self.all);
        let late = tick.t >= 1.0 - 1e-9;
        if late {
            add_to(&mut self.late);
        }
        if let Some(r) = tick.rot_error {
            let add_rot = |(sum, n): &mut (f64, usize)| {
                *sum += r * r;
                *n += 1;
            };
            add_rot(&mut self.rot_all);
            if late {
                add_rot(&mut self.rot_late);
            }
        }
    }

    pub(crate) fn finish(self, servos: &[JointDrive]) -> Metrics {
        let (sum, max, n) = if self.late.2 > 0 { self.late } else { self.all };
        let (rot_sum, rot_n) = if self.rot_late.1 > 0 {
            self.rot_late
        } else {
            self.rot_all
        };
        let limit_ticks = servos
            .iter()
            .enumerate()
            .map(|(k, s)| JointLimitTicks {
                joint: s.joint.clone(),
                velocity: self.velocity_bound.get(k).copied().unwrap_or(0),
                acceleration: self.acceleration_bound.get(k).copied().unwrap_or(0),
            })
            .collect();
        Metrics {
            final_error: self.final_error,
            rms_error_after_1s: (sum / n as f64).sqrt(),
            max_error_after_1s: max,
            time_to_tol: self.time_to_tol,
            fraction_within_tol: self.within as f64 / self.all.2 as f64,
            hit_joint_limit: self.hit_joint_limit,
            hit_force_limit: self.hit_force_limit,
            rms_rot_error_after_1s: (rot_n > 0).then(|| (rot_sum / rot_n as f64).sqrt()),
            limit_ticks,
            min_manipulability: self.min_manipulability,
            reach: if self.target_error <= self.tol && self.target_rot_error <= self.tol {
                Reach::Reached
            } else {
                Reach::Unreachable
            },
            unreachable_distance: self.target_error,
            unreachable_angle: (self.rot_all.1 > 0).then_some(self.target_rot_error),
            ticks: self.all.2.saturating_sub(1),
        }
    }
}
