//! The joint targets' velocity and acceleration from the goal's own motion, for feed-forward:
//! `q̇ = J⁺ẋ` and `q̈ = J⁺(ẍ − J̇q̇)`, with `J̇q̇` from a difference of J along q̇.

use nalgebra::{DMatrix, DVector};

use super::rates::scale_into;
use super::UpdateLaw;
use crate::ik::{Kinematics, Pose, TaskRows};
use crate::traj::GoalMotion;

/// The buffers of [`FeedForward::goal_motion`], reused every tick.
pub struct FeedForward {
    task: DVector<f64>,
    ahead: DVector<f64>,
    jac_ahead: DMatrix<f64>,
    poses: Vec<Pose>,
}

/// The targets' motion: velocity (rad/s) and acceleration (rad/s²), one per chain joint.
pub struct JointMotion<'a> {
    /// Out: q̇.
    pub velocity: &'a mut DVector<f64>,
    /// Out: q̈.
    pub acceleration: &'a mut DVector<f64>,
}

/// The tasks linearised at the targets: what the goals' motion is mapped through.
pub struct Linearised<'a> {
    /// The tasks' rows, in the order they are stacked.
    pub tasks: &'a [TaskRows],
    /// The targets (rad).
    pub target: &'a DVector<f64>,
    /// This tick's reachable ranges, per joint.
    pub ranges: &'a [(f64, f64)],
    /// The stacked Jacobian at `target`.
    pub jacobian: &'a mut DMatrix<f64>,
}

impl FeedForward {
    /// Buffers for `rows` task rows and `nv` joints.
    pub fn new(rows: usize, nv: usize) -> FeedForward {
        FeedForward {
            task: DVector::zeros(rows),
            ahead: DVector::zeros(nv),
            jac_ahead: DMatrix::zeros(rows, nv),
            poses: Vec::new(),
        }
    }

    /// Sets `out` from the goals' `motions` (one per task), through the stacked Jacobian at
    /// the targets (`at`: unscaled in, rotation rows weighted out), each scaled into the rate
    /// limits as a whole. A joint at an end of this tick's ranges that its velocity would take
    /// it past is held, and the others take over. The velocity is taken half a tick back, as
    /// the integrator steps. `extra_damping` is the singularity rule's.
    pub fn goal_motion(
        &mut self,
        law: &UpdateLaw<'_>,
        kin: &mut dyn Kinematics,
        at: Linearised<'_>,
        motions: &[GoalMotion],
        extra_damping: f64,
        out: JointMotion<'_>,
    ) {
        let Linearised {
            tasks,
            target,
            ranges,
            jacobian,
        } = at;
        let JointMotion {
            velocity,
            acceleration,
        } = out;
        crate::ik::weight_task_rows(jacobian, tasks, law.rotation_weight);
        let floor = 1e-6 + extra_damping;
        self.fill_task(tasks, motions, |m| &m.velocity);
        dls_or_zero(jacobian, &self.task, floor, velocity);
        // A joint held at the end of this tick's range cannot follow: the others take over.
        for _ in 0..target.len() {
            let mut held = false;
            for (k, &(lo, hi)) in ranges.iter().enumerate() {
                let v = velocity[k];
                if (v > 0.0 && target[k] >= hi) || (v < 0.0 && target[k] <= lo) {
                    jacobian.column_mut(k).fill(0.0);
                    held = true;
                }
            }
            if !held {
                break;
            }
            dls_or_zero(jacobian, &self.task, floor, velocity);
        }
        self.fill_task(tasks, motions, |m| &m.acceleration);
        let speed = velocity.amax();
        if speed > 0.0 {
            // A step of 10⁻⁶ rad along q̇: the difference's own error (h·J̈q̇²) is far below
            // what it measures, and rounding (10⁻¹⁶/h) too.
            let h = 1e-6 / speed;
            self.ahead.copy_from(target);
            self.ahead.axpy(h, velocity, 1.0);
            self.poses.resize(tasks.len(), Pose::default());
            kin.evaluate_tasks(
                self.ahead.as_slice(),
                tasks,
                &mut self.jac_ahead,
                &mut self.poses,
            );
            crate::ik::weight_task_rows(&mut self.jac_ahead, tasks, law.rotation_weight);
            self.jac_ahead -= &*jacobian;
            self.task.gemv(-1.0 / h, &self.jac_ahead, velocity, 1.0);
        }
        dls_or_zero(jacobian, &self.task, floor, acceleration);
        // The velocity the integrator's step carries is the one half a tick back (semi-implicit
        // Euler moves q by dt·v_next): feeding q̇ − dt/2·q̈ makes the tick grid's targets exact.
        velocity.axpy(-0.5 * law.dt, acceleration, 1.0);
        scale_into(velocity, &law.rates.velocity);
        scale_into(acceleration, &law.rates.acceleration);
    }
}

impl FeedForward {
    /// The task vector: each task's goal velocity (or acceleration, as `of` picks) in its
    /// position rows, weighted as its rows are; nothing asked of its rotation rows.
    fn fill_task(
        &mut self,
        tasks: &[TaskRows],
        motions: &[GoalMotion],
        of: impl Fn(&GoalMotion) -> &nalgebra::Vector3<f64>,
    ) {
        self.task.fill(0.0);
        let mut row = 0;
        for (task, motion) in tasks.iter().zip(motions) {
            let mut rows = self.task.fixed_rows_mut::<3>(row);
            rows.copy_from(of(motion));
            if task.weight != 1.0 {
                rows.scale_mut(task.weight.sqrt());
            }
            row += task.rows();
        }
    }
}

/// [`crate::linalg::dls_solve`], with no motion where `JJᵀ + μI` cannot be factored.
fn dls_or_zero(jac: &DMatrix<f64>, x: &DVector<f64>, mu: f64, out: &mut DVector<f64>) {
    if !crate::linalg::dls_solve(jac, x, mu, out) {
        out.fill(0.0);
    }
}
