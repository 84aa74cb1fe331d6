//! The target update: the joint targets of the next tick from the state, the goal and the
//! arm's kinematics. Pure: no MuJoCo inside, so it can be tested on a toy arm.

use nalgebra::{DMatrix, DVector};

use super::avoid::{keep_clear, most_violated, StepBox};
use super::feedforward::{FeedForward, JointMotion, Linearised};
use super::rates::{clamp_to_ranges, limit_step, reachable_ranges, Bound};
use super::redundancy::{add_nullspace_motion, hold_at_limits, StepSystem};
use super::UpdateLaw;
use crate::ik::{self, IkError, Kinematics, Pose, Solver, SolverOptions, Target, TaskRows};
use crate::linalg::{manipulability_in, singular_value_at, smallest_singular_value};
use crate::traj::GoalMotion;
use crate::world::Proximity;

/// The smallest singular value (m/rad) below which [`singularity_damping`] grows.
pub const SINGULAR_BELOW: f64 = 0.01;
/// The damping [`singularity_damping`] reaches at a singularity (m²).
pub const SINGULAR_DAMPING: f64 = 0.05;

/// The singularity rule: extra damping (added to `JJᵀ`, in m²) that grows from 0 as the
/// Jacobian's smallest singular value `sigma` falls below [`SINGULAR_BELOW`], to
/// [`SINGULAR_DAMPING`] at a singularity: `SINGULAR_DAMPING · (1 − (σ/ε)²)` for σ < ε
/// (Maciejewski and Klein's rule; ε and the ceiling measured on the UR5e, see docs/controllers.md).
pub fn singularity_damping(sigma: f64) -> f64 {
    if sigma >= SINGULAR_BELOW {
        0.0
    } else {
        SINGULAR_DAMPING * (1.0 - (sigma / SINGULAR_BELOW).powi(2))
    }
}

/// What one tick's target update decided, beside the targets themselves.
#[derive(Debug, Clone, Copy)]
pub struct TargetUpdate<'a> {
    /// The targets' velocity (rad/s): the goal's velocity mapped through the Jacobian while
    /// the targets follow the goal, else their own step per tick.
    pub velocity: &'a DVector<f64>,
    /// The targets' acceleration (rad/s²), as the velocity.
    pub acceleration: &'a DVector<f64>,
    /// Which rate limit bound the step, if any.
    pub bound: Bound,
    /// The manipulability of the task Jacobian at the targets, over the task's own dimension
    /// (`manipulability_in`).
    pub manipulability: f64,
    /// The near pair (its index in the pairs the update was given) that held the step back,
    /// if one did.
    pub blocked_by: Option<usize>,
}

/// Moves the joint targets toward the goal each tick: one solver and the buffers it reuses,
/// so an update allocates nothing unless a joint is held at its range.
pub struct TargetUpdater {
    solver: Box<dyn Solver>,
    jacobian: DMatrix<f64>,
    residual: DVector<f64>,
    previous: DVector<f64>,
    step: DVector<f64>,
    velocity: DVector<f64>,
    /// The part of `velocity` the next tick's targets start from: the goal's own motion
    /// through the Jacobian, without this tick's pull in the nullspace (which each tick asks
    /// for afresh), or the step taken where a limit or a pair bound it.
    carried: DVector<f64>,
    /// The posture pull in the nullspace this tick's updates added (rad or m).
    pulled: DVector<f64>,
    /// The targets' own motion last tick (their step / dt): what the limits compare with.
    last_velocity: DVector<f64>,
    acceleration: DVector<f64>,
    feedforward: FeedForward,
    /// This tick's reachable ranges: the joint ranges, narrowed to where each joint can still
    /// brake before their ends.
    ranges: Vec<(f64, f64)>,
    /// The task's own dimension (see [`crate::linalg::task_dimension`]), for the
    /// manipulability: the rows, unless the arm cannot span them.
    task_dim: usize,
    /// The damping of the metric the step is kept clear in (LM's own λ).
    metric_damping: f64,
    /// The tasks' rows, stacked in the Jacobian and the residual: one task (3 or 6 rows), or
    /// one per end effector.
    tasks: Vec<TaskRows>,
    /// Each task's end-effector pose at the last evaluation.
    poses: Vec<Pose>,
}

/// What the tasks ask of one update: each task's goal and the goal's motion, in the order the
/// tasks are stacked.
#[derive(Debug, Clone, Copy)]
pub struct TaskGoals<'a> {
    /// Each task's goal.
    pub targets: &'a [Target],
    /// Each goal's position, velocity and acceleration.
    pub motions: &'a [GoalMotion],
}

impl TargetUpdater {
    /// An updater for `nv` joints and `rows` task rows (3 for position goals, 6 for poses).
    pub fn new(solver: &SolverOptions, rows: usize, nv: usize) -> TargetUpdater {
        Self::for_tasks(solver, vec![TaskRows::one(rows == 6)], nv)
    }

    /// An updater for `nv` joints and several end effectors' tasks, their rows stacked in one
    /// cost ([`ik::linearize_tasks`]).
    pub(crate) fn for_tasks(
        solver: &SolverOptions,
        tasks: Vec<TaskRows>,
        nv: usize,
    ) -> TargetUpdater {
        let rows = TaskRows::total(&tasks);
        TargetUpdater {
            poses: vec![Pose::default(); tasks.len()],
            tasks,
            solver: solver.build(),
            jacobian: DMatrix::zeros(rows, nv),
            residual: DVector::zeros(rows),
            previous: DVector::zeros(nv),
            step: DVector::zeros(nv),
            velocity: DVector::zeros(nv),
            carried: DVector::zeros(nv),
            pulled: DVector::zeros(nv),
            last_velocity: DVector::zeros(nv),
            acceleration: DVector::zeros(nv),
            feedforward: FeedForward::new(rows, nv),
            ranges: vec![(f64::NEG_INFINITY, f64::INFINITY); nv],
            task_dim: rows,
            metric_damping: solver.damping().unwrap_or(super::avoid::METRIC_DAMPING),
        }
    }

    /// The tasks' rows and weights, in the order they are stacked.
    pub fn tasks(&self) -> &[TaskRows] {
        &self.tasks
    }

    /// The task's own dimension.
    pub fn task_dimension(&self) -> usize {
        self.task_dim
    }

    /// Sets the task's own dimension, when the arm spans fewer directions than the rows.
    pub(crate) fn set_task_dimension(&mut self, dim: usize) {
        self.task_dim = dim;
    }

    /// Moves `target` (joint targets, rad; in: last tick's, out: this tick's) toward the
    /// `goals` of the tasks, with the arm measured at `measured` (rad). Targets stay within
    /// `kin`'s joint ranges and `law.rates`, and with `law.avoidance` clear of the pairs
    /// `near` (measured at the targets `target` holds on entry); the returned
    /// [`TargetUpdate`] gives their motion, for feed-forward.
    pub fn update(
        &mut self,
        law: &UpdateLaw<'_>,
        kin: &mut dyn Kinematics,
        measured: &[f64],
        goals: TaskGoals<'_>,
        near: &[Proximity],
        target: &mut DVector<f64>,
    ) -> Result<TargetUpdate<'_>, IkError> {
        debug_assert_eq!(goals.targets.len(), self.tasks.len());
        self.previous.copy_from(target);
        reachable_ranges(kin.limits(), target, law.rates, law.dt, &mut self.ranges);
        let extra_damping = self.solve(law, kin, measured, goals.targets, target)?;
        // Where the targets would go, and how they would move there: the goal's own velocity
        // and acceleration mapped through the Jacobian at the new targets when they follow the
        // goal (kinematic targets).
        kin.evaluate_tasks(
            target.as_slice(),
            &self.tasks,
            &mut self.jacobian,
            &mut self.poses,
        );
        let mut manipulability = self.manipulability(law);
        if law.options.kinematic_targets {
            self.feedforward.goal_motion(
                law,
                kin,
                Linearised {
                    tasks: &self.tasks,
                    target,
                    ranges: &self.ranges,
                    jacobian: &mut self.jacobian,
                },
                goals.motions,
                extra_damping,
                JointMotion {
                    velocity: &mut self.velocity,
                    acceleration: &mut self.acceleration,
                },
            );
            // The pull in the nullspace is motion the targets are asked to make this tick, at
            // its own rate, not a lag to catch up on (which the limits would let close only as
            // fast as a joint could brake over it).
            self.carried.copy_from(&self.velocity);
            self.velocity.axpy(1.0 / law.dt, &self.pulled, 1.0);
        } else {
            self.velocity.fill(0.0);
            self.acceleration.fill(0.0);
        }
        let mut bound = self.limit(law, kin.limits(), target);
        let blocked_by = match &law.avoidance {
            Some(_) if !near.is_empty() => self.avoid(law, kin, near, target),
            _ => None,
        };
        if blocked_by.is_some() {
            // The QP's step replaced the limited one: a limit bound only if the step taken
            // is at it (a step held still behind a pair is at none).
            bound = self.bound_of_taken(law, target);
        }
        if bound != Bound::default() || blocked_by.is_some() {
            kin.evaluate_tasks(
                target.as_slice(),
                &self.tasks,
                &mut self.jacobian,
                &mut self.poses,
            );
            manipulability = self.manipulability(law);
            // The step taken carries on into the next tick without its motion in the
            // nullspace: the pull asks for that afresh each tick.
            if law.posture.is_some() {
                let n = self.carried.len();
                let pinv = (self.jacobian.clone().pseudo_inverse(1e-9))
                    .unwrap_or_else(|_| DMatrix::zeros(n, self.jacobian.nrows()));
                self.carried = pinv * (&self.jacobian * &self.carried);
            }
        }
        // Kept for the next tick: the limits compare with what the targets did.
        self.last_velocity.copy_from(target);
        self.last_velocity -= &self.previous;
        self.last_velocity /= law.dt;
        Ok(TargetUpdate {
            velocity: &self.velocity,
            acceleration: &self.acceleration,
            bound,
            manipulability,
            blocked_by,
        })
    }

    /// The manipulability of the Jacobian this updater holds (unweighted), in the task's own
    /// dimension: the rotation rows weighted as the IK weighs them, and with several tasks
    /// each task's rows by √weight.
    fn manipulability(&self, law: &UpdateLaw<'_>) -> f64 {
        if let [_] = self.tasks.as_slice() {
            return manipulability_in(&self.jacobian, law.rotation_weight, self.task_dim);
        }
        let mut weighted = self.jacobian.clone();
        ik::weight_task_rows(&mut weighted, &self.tasks, law.rotation_weight);
        manipulability_in(&weighted, 1.0, self.task_dim)
    }

    /// Keeps this tick's step clear of the pairs `near` ([`keep_clear`]); where a pair held it
    /// back, the targets move by the constrained step and their velocity and acceleration
    /// become its own. Returns the pair that held it.
    fn avoid(
        &mut self,
        law: &UpdateLaw<'_>,
        kin: &mut dyn Kinematics,
        near: &[Proximity],
        target: &mut DVector<f64>,
    ) -> Option<usize> {
        let avoidance = law.avoidance.as_ref()?;
        let dt = law.dt;
        self.step.copy_from(target);
        self.step -= &self.previous;
        // Most ticks keep every pair clear: nothing to build then.
        most_violated(&self.step, near, avoidance, dt)?;
        let n = self.step.len();
        let mut ranges = StepBox {
            lower: vec![0.0; n],
            upper: vec![0.0; n],
        };
        let mut rates = ranges.clone();
        for k in 0..n {
            let (lo, hi) = self.ranges[k];
            ranges.lower[k] = lo - self.previous[k];
            ranges.upper[k] = hi - self.previous[k];
            let (v, a, last) = (
                law.rates.velocity[k],
                law.rates.acceleration[k],
                self.last_velocity[k],
            );
            let lower = ranges.lower[k].max(dt * (-v).max(last - a * dt));
            let upper = ranges.upper[k].min(dt * v.min(last + a * dt));
            (rates.lower[k], rates.upper[k]) = if lower <= upper {
                (lower, upper)
            } else {
                (ranges.lower[k], ranges.upper[k])
            };
        }
        let (jacobian, damping) = (&mut self.jacobian, self.metric_damping);
        let (tasks, poses) = (&self.tasks, &mut self.poses);
        let metric = || {
            kin.evaluate_tasks(target.as_slice(), tasks, jacobian, poses);
            ik::weight_task_rows(jacobian, tasks, law.rotation_weight);
            jacobian.tr_mul(jacobian) + DMatrix::identity(n, n) * damping
        };
        let blocked = keep_clear(&mut self.step, metric, near, avoidance, dt, &rates, &ranges);
        if blocked.is_some() {
            target.copy_from(&self.previous);
            *target += &self.step;
            clamp_to_ranges(target, &self.ranges);
            self.velocity.copy_from(&self.step);
            self.velocity /= dt;
            self.carried.copy_from(&self.velocity);
            self.own_acceleration(dt);
        }
        blocked
    }

    /// The IK updates of one tick, from the targets warm-started where they are heading
    /// (kinematic targets) or from the measured arm (the blog). Returns the singularity
    /// rule's extra damping, taken at the first update.
    fn solve(
        &mut self,
        law: &UpdateLaw<'_>,
        kin: &mut dyn Kinematics,
        measured: &[f64],
        goals: &[Target],
        target: &mut DVector<f64>,
    ) -> Result<f64, IkError> {
        let opts = &law.options;
        if opts.kinematic_targets {
            // Warm start where the targets are heading: last tick's velocity carried on (the
            // goal's own motion mapped through J while the targets follow it, so that no
            // motion in the nullspace carries on by itself).
            target.axpy(law.dt, &self.carried, 1.0);
            clamp_to_ranges(target, &self.ranges);
        } else {
            target.copy_from_slice(measured);
        }
        let mut moved = false;
        self.pulled.fill(0.0);
        let mut extra_damping = 0.0;
        for update in 0..law.updates() {
            match (opts.jacobian_at_goal, goals) {
                // The blog's Jacobian at the goal (one task).
                (true, [goal]) => {
                    self.poses[0] =
                        kin.evaluate_at(target.as_slice(), &goal.position, &mut self.jacobian)
                }
                _ => kin.evaluate_tasks(
                    target.as_slice(),
                    &self.tasks,
                    &mut self.jacobian,
                    &mut self.poses,
                ),
            }
            ik::linearize_tasks(
                goals,
                &self.poses,
                &self.tasks,
                law.rotation_weight,
                &mut self.jacobian,
                &mut self.residual,
            );
            if update == 0 && opts.singularity_damping {
                // Several tasks: a row no joint moves (a task on fewer joints than its rows)
                // is no singularity; the rule looks at the stack's own dimension.
                let sigma = match self.tasks.len() {
                    1 => smallest_singular_value(&self.jacobian),
                    _ => {
                        singular_value_at(&self.jacobian, self.task_dim.min(self.jacobian.ncols()))
                    }
                };
                extra_damping = singularity_damping(sigma);
            }
            let within = |(g, p): (&Target, &Pose)| (g.position - p.position).norm() < law.tol;
            if opts.hold_below_tol && goals.iter().zip(&self.poses).all(within) {
                break;
            }
            let mut dq = self
                .solver
                .step(&self.jacobian, &self.residual, extra_damping)?;
            let pull = add_nullspace_motion(
                &mut dq,
                &self.jacobian,
                target,
                law,
                kin.limits(),
                kin.periodic(),
            );
            let asked = pull.as_ref().map(|_| dq.clone());
            let system = StepSystem {
                solver: &*self.solver,
                jacobian: &self.jacobian,
                residual: &self.residual,
                extra_damping,
            };
            hold_at_limits(
                &system,
                law,
                kin.limits(),
                kin.periodic(),
                &self.ranges,
                target,
                &mut dq,
            )?;
            // The pull is this tick's motion only as asked: where a joint was held at its
            // range instead, the step is another one, and the limits take it as it comes.
            if let (Some(pull), Some(asked)) = (pull, asked) {
                if asked == dq {
                    self.pulled += pull;
                }
            }
            *target += dq;
            clamp_to_ranges(target, &self.ranges);
            moved = true;
        }
        if !opts.kinematic_targets && !moved {
            target.copy_from(&self.previous); // the blog holds its last targets below tol
        }
        Ok(extra_damping)
    }

    /// This tick's step within the rate limits. Where a limit bound, the targets are moved
    /// back onto the limited step and their velocity and acceleration become its own; returns
    /// which limit bound.
    fn limit(
        &mut self,
        law: &UpdateLaw<'_>,
        joint_ranges: &[(f64, f64)],
        target: &mut DVector<f64>,
    ) -> Bound {
        self.step.copy_from(target);
        self.step -= &self.previous;
        let bound = limit_step(
            &mut self.step,
            &self.velocity,
            &self.last_velocity,
            &self.previous,
            joint_ranges,
            law.rates,
            law.dt,
        );
        if bound != Bound::default() {
            target.copy_from(&self.previous);
            *target += &self.step;
            clamp_to_ranges(target, joint_ranges);
            self.velocity.copy_from(target);
            self.velocity -= &self.previous;
            self.velocity /= law.dt;
            self.carried.copy_from(&self.velocity);
            self.own_acceleration(law.dt);
        } else if !law.options.kinematic_targets {
            self.velocity.copy_from(&self.step);
            self.velocity /= law.dt;
            self.own_acceleration(law.dt);
        }
        bound
    }

    /// Which rate limits the step from `self.previous` to `target` is at (within a part in
    /// 10⁶): its speed, and its change of speed from last tick's.
    fn bound_of_taken(&self, law: &UpdateLaw<'_>, target: &DVector<f64>) -> Bound {
        let at = |value: f64, limit: f64| limit.is_finite() && value >= limit * (1.0 - 1e-6);
        let mut bound = Bound::default();
        for k in 0..target.len() {
            let v = (target[k] - self.previous[k]) / law.dt;
            if bound.velocity.is_none() && at(v.abs(), law.rates.velocity[k]) {
                bound.velocity = Some(k);
            }
            let dv = (v - self.last_velocity[k]).abs();
            if bound.acceleration.is_none() && at(dv, law.rates.acceleration[k] * law.dt) {
                bound.acceleration = Some(k);
            }
        }
        bound
    }

    /// The targets' acceleration from their own velocity and last tick's.
    fn own_acceleration(&mut self, dt: f64) {
        self.acceleration.copy_from(&self.velocity);
        self.acceleration -= &self.last_velocity;
        self.acceleration /= dt;
    }
}
