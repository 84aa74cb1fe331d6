//! What a solver needs of an arm: its end-effector pose and Jacobian at a configuration.

use nalgebra::{DMatrix, UnitQuaternion, Vector3};

use super::TaskRows;

/// An end-effector pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Position (m).
    pub position: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
}

/// Forward kinematics and Jacobians of an arm, for [`super::solve`].
pub trait Kinematics {
    /// Joint ranges (rad), one per joint; `(-inf, inf)` for an unlimited joint.
    fn limits(&self) -> &[(f64, f64)];

    /// The end-effector pose at `q`, and its Jacobian into `jacobian`: 3×n (position) or,
    /// with `rotation`, 6×n (position rows, then angular-velocity rows, world frame).
    fn evaluate(&mut self, q: &[f64], rotation: bool, jacobian: &mut DMatrix<f64>) -> Pose;

    /// Per joint, whether the pose repeats when the joint turns by 2π (a hinge). The solver
    /// then wraps a value leaving a range of 2π or more back into it, instead of stopping at
    /// the range's end. The default: no joint is periodic.
    fn periodic(&self) -> &[bool] {
        &[]
    }

    /// Several end effectors at once (the tasks of one solve): each one's pose at `q` into
    /// `poses`, and their Jacobians stacked into `jacobian`, task `i`'s rows (3, or 6 with
    /// its rotation: [`TaskRows`]) after those of the tasks before it, unweighted. The
    /// default has one end effector: [`Kinematics::evaluate`].
    fn evaluate_tasks(
        &mut self,
        q: &[f64],
        tasks: &[TaskRows],
        jacobian: &mut DMatrix<f64>,
        poses: &mut [Pose],
    ) {
        debug_assert_eq!(tasks.len(), 1, "one end effector");
        poses[0] = self.evaluate(q, tasks[0].rotation, jacobian);
    }

    /// The end-effector pose at `q` alone. The default evaluates the Jacobian too.
    fn pose(&mut self, q: &[f64]) -> Pose {
        let mut jacobian = DMatrix::zeros(6, self.limits().len());
        self.evaluate(q, true, &mut jacobian)
    }

    /// As [`Kinematics::evaluate`] with the Jacobian's position rows taken at the world point
    /// `point`, moving rigidly with the end effector, instead of at the end effector (the
    /// blog's controller takes it at the goal). `jacobian` has 3 or 6 rows.
    fn evaluate_at(
        &mut self,
        q: &[f64],
        point: &Vector3<f64>,
        jacobian: &mut DMatrix<f64>,
    ) -> Pose {
        let n = jacobian.ncols();
        let mut full = DMatrix::zeros(6, n);
        let pose = self.evaluate(q, true, &mut full);
        let offset = point - pose.position;
        for c in 0..n {
            let omega: Vector3<f64> = full.fixed_view::<3, 1>(3, c).into_owned();
            let linear = full.fixed_view::<3, 1>(0, c) + omega.cross(&offset);
            jacobian.fixed_view_mut::<3, 1>(0, c).copy_from(&linear);
            if jacobian.nrows() == 6 {
                jacobian.fixed_view_mut::<3, 1>(3, c).copy_from(&omega);
            }
        }
        pose
    }
}
