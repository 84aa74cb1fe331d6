//! Differential inverse kinematics: pure math on nalgebra types, no MuJoCo inside.
//!
//! Three update rules share one trait, [`Solver`]: Levenberg-Marquardt ([`Lm`], damped least
//! squares), Gauss-Newton ([`Gn`], pseudo-inverse) and gradient descent ([`Gd`], Jacobian
//! transpose). Each turns a Jacobian `J` (m×n) and a residual `e` (m) into a joint step `Δq`
//! (n); `m` is 3 for position targets and 6 for full poses (position rows, then rotation rows
//! scaled by a weight in metres per radian). [`solve`] iterates a step to convergence on any
//! [`Kinematics`], with restarts from seeded random configurations.

mod gd;
mod gn;
mod kinematics;
mod lm;
mod solve;
pub mod ur;

use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion, Vector3};

pub use gd::{Gd, GdOptions};
pub use gn::{Gn, GnOptions};
pub use kinematics::{Kinematics, Pose};
pub use lm::{Lm, LmOptions};
pub use solve::{solve, solve_tasks, solve_until, Solution, SolveOptions, TasksSolution};

/// What went wrong in a solve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The iteration budget ran out above tolerance.
    #[error("not converged after {iterations} iterations (residual {residual:.3e})")]
    NotConverged {
        /// Iterations used.
        iterations: usize,
        /// Weighted residual norm at the end.
        residual: f64,
    },
    /// An input (goal, Jacobian, residual, start) holds NaN or infinity.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// An input has the wrong shape or value.
    #[error("{0}")]
    Invalid(String),
}

/// One update rule: `Δq` from `J` and `e`.
pub trait Solver: Send + Sync {
    /// Which solver it is.
    fn kind(&self) -> SolverKind;

    /// Short name: `lm`, `gn` or `gd`.
    fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// Whether the steps converge fast (superlinearly) near a solution, so that an attempt
    /// whose residual creeps is heading for a local minimum and is better restarted.
    /// Gradient descent converges linearly: it creeps on its way to every solution.
    fn converges_fast(&self) -> bool {
        true
    }

    /// The joint step for Jacobian `jacobian` (m×n) and residual `error` (m).
    ///
    /// `extra_damping` ≥ 0 is added by an iterating driver after a rejected step (a trust
    /// region: larger means shorter, safer steps); the closed loop passes 0.
    fn step(
        &self,
        jacobian: &DMatrix<f64>,
        error: &DVector<f64>,
        extra_damping: f64,
    ) -> Result<DVector<f64>, IkError>;
}

/// Which solver, by name: `lm`, `gn` or `gd` on the command line, in sweeps and in files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// Levenberg-Marquardt (damped least squares).
    Lm,
    /// Gauss-Newton (pseudo-inverse).
    Gn,
    /// Gradient descent (Jacobian transpose).
    Gd,
}

/// Every solver's name (what users type) and what `--help` says of it, in the order `--help`
/// lists them: the one table of them.
const SOLVER_TABLE: [(SolverKind, &str, &str); 3] = [
    (
        SolverKind::Lm,
        "lm",
        "Levenberg-Marquardt (damped least squares)",
    ),
    (SolverKind::Gn, "gn", "Gauss-Newton (pseudo-inverse)"),
    (
        SolverKind::Gd,
        "gd",
        "gradient descent (Jacobian transpose)",
    ),
];

impl SolverKind {
    /// Every solver, in the order `--help` lists them.
    pub(crate) const ALL: [SolverKind; 3] =
        [SOLVER_TABLE[0].0, SOLVER_TABLE[1].0, SOLVER_TABLE[2].0];

    /// Its row of the table.
    fn row(self) -> &'static (SolverKind, &'static str, &'static str) {
        (SOLVER_TABLE.iter())
            .find(|row| row.0 == self)
            .expect("every solver has a row")
    }

    /// What `--help` says of the solver.
    pub fn help(self) -> &'static str {
        self.row().2
    }

    /// The name users type: `lm`, `gn` or `gd`.
    pub fn name(self) -> &'static str {
        self.row().1
    }
}

impl std::fmt::Display for SolverKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for SolverKind {
    type Err = IkError;
    fn from_str(s: &str) -> Result<SolverKind, IkError> {
        SolverKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = SolverKind::ALL.iter().map(|k| k.name()).collect();
                IkError::Invalid(format!("unknown solver {s:?} ({})", names.join(", ")))
            })
    }
}

/// A solver and its options: what a closed loop or a static solve runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum SolverOptions {
    /// Levenberg-Marquardt.
    Lm(LmOptions),
    /// Gauss-Newton.
    Gn(GnOptions),
    /// Gradient descent.
    Gd(GdOptions),
}

impl Default for SolverOptions {
    /// Levenberg-Marquardt with its defaults: the closed loop's solver.
    fn default() -> SolverOptions {
        SolverOptions::Lm(LmOptions::default())
    }
}

impl SolverOptions {
    /// `kind` with `step_size` and, for LM, `damping` (its default when `None`). Damping is
    /// refused for Gauss-Newton and gradient descent rather than ignored: Gauss-Newton with
    /// damping is Levenberg-Marquardt, and gradient descent has none.
    pub fn new(
        kind: SolverKind,
        step_size: f64,
        damping: Option<f64>,
    ) -> Result<SolverOptions, IkError> {
        match (kind, damping) {
            (SolverKind::Lm, damping) => Ok(SolverOptions::Lm(LmOptions {
                damping: damping.unwrap_or(LmOptions::default().damping),
                step_size,
            })),
            (SolverKind::Gn, None) => Ok(SolverOptions::Gn(GnOptions {
                step_size,
                ..GnOptions::default()
            })),
            (SolverKind::Gd, None) => Ok(SolverOptions::Gd(GdOptions { step_size })),
            (kind, Some(_)) => Err(IkError::Invalid(format!(
                "--damping applies to the lm solver only, not {kind} ({}: use --solver lm)",
                match kind {
                    SolverKind::Gd => "gradient descent takes a step size, no damping",
                    _ => "Gauss-Newton with damping is Levenberg-Marquardt",
                }
            ))),
        }
    }

    /// The options of a static solve (`simrun solve`): full steps, and for LM a damping of
    /// 1e-6 that the solve raises after a rejected step.
    pub fn for_static_ik(kind: SolverKind) -> SolverOptions {
        let options = SolverOptions::new(kind, 1.0, None).expect("no damping given");
        match options {
            SolverOptions::Lm(lm) => SolverOptions::Lm(LmOptions {
                damping: 1e-6,
                ..lm
            }),
            other => other,
        }
    }

    /// Which solver.
    pub fn kind(&self) -> SolverKind {
        match self {
            SolverOptions::Lm(_) => SolverKind::Lm,
            SolverOptions::Gn(_) => SolverKind::Gn,
            SolverOptions::Gd(_) => SolverKind::Gd,
        }
    }

    /// Fraction of each step applied.
    pub fn step_size(&self) -> f64 {
        match self {
            SolverOptions::Lm(o) => o.step_size,
            SolverOptions::Gn(o) => o.step_size,
            SolverOptions::Gd(o) => o.step_size,
        }
    }

    /// LM's damping; `None` for the solvers without one.
    pub fn damping(&self) -> Option<f64> {
        match self {
            SolverOptions::Lm(o) => Some(o.damping),
            _ => None,
        }
    }

    /// The same solver with another kind, keeping the step size (and LM's default damping).
    pub(crate) fn with_kind(&self, kind: SolverKind) -> SolverOptions {
        SolverOptions::new(kind, self.step_size(), None).expect("no damping given")
    }

    /// The same solver with another step size.
    pub(crate) fn with_step_size(&self, step_size: f64) -> SolverOptions {
        let mut o = *self;
        match &mut o {
            SolverOptions::Lm(o) => o.step_size = step_size,
            SolverOptions::Gn(o) => o.step_size = step_size,
            SolverOptions::Gd(o) => o.step_size = step_size,
        }
        o
    }

    /// The same solver with LM damping `damping`; an error for the others.
    pub(crate) fn with_damping(&self, damping: f64) -> Result<SolverOptions, IkError> {
        SolverOptions::new(self.kind(), self.step_size(), Some(damping))
    }

    /// The solver.
    pub fn build(&self) -> Box<dyn Solver> {
        match *self {
            SolverOptions::Lm(o) => Box::new(Lm::new(o)),
            SolverOptions::Gn(o) => Box::new(Gn::new(o)),
            SolverOptions::Gd(o) => Box::new(Gd::new(o)),
        }
    }
}

/// Where the end effector should be: a position and optionally an orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Position (m, world frame).
    pub position: Vector3<f64>,
    /// Orientation (world frame); `None` for a position-only target.
    pub orientation: Option<UnitQuaternion<f64>>,
}

impl Target {
    /// A position-only target.
    pub fn position(position: Vector3<f64>) -> Target {
        Target {
            position,
            orientation: None,
        }
    }

    /// Checks the numbers and normalises the quaternion, given as **w, x, y, z**.
    pub fn new(position: [f64; 3], quat_wxyz: Option<[f64; 4]>) -> Result<Target, IkError> {
        if !position.iter().all(|v| v.is_finite()) {
            return Err(IkError::NonFinite("goal position"));
        }
        let orientation = quat_wxyz.map(quaternion_wxyz).transpose()?;
        Ok(Target {
            position: Vector3::from(position),
            orientation,
        })
    }
}

/// A unit quaternion from `w, x, y, z`; fails on non-finite values or (near) zero length.
pub fn quaternion_wxyz(q: [f64; 4]) -> Result<UnitQuaternion<f64>, IkError> {
    if !q.iter().all(|v| v.is_finite()) {
        return Err(IkError::NonFinite("quaternion"));
    }
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    if raw.norm() < 1e-9 {
        return Err(IkError::Invalid(
            "quaternion has zero length; give w,x,y,z with w² + x² + y² + z² > 0".into(),
        ));
    }
    Ok(UnitQuaternion::from_quaternion(raw))
}

/// Rotation (as a rotation vector, rad, world frame) that takes `current` to `target`.
pub fn rotation_error(target: &UnitQuaternion<f64>, current: &UnitQuaternion<f64>) -> Vector3<f64> {
    // The rotation vector of the quaternion difference, with one atan2 (nalgebra's
    // `scaled_axis` takes an acos and normalises): the IK solves compute it every iteration.
    let q = (target * current.inverse()).into_inner();
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    if s < 1e-12 {
        return v * 2.0;
    }
    v * (2.0 * s.atan2(w) / s)
}

/// Builds the weighted linear system for `target` at the pose (`position`, `orientation`):
/// the residual into `out` — 3-D for a position target, 6-D (position, then `rotation_weight`
/// × rotation vector) for a pose target — and, for a pose target, scales the rotation rows of
/// the 6×n `jacobian` by the same weight, so that `J Δq = e` stays consistent.
pub fn linearize(
    target: &Target,
    position: &Vector3<f64>,
    orientation: &UnitQuaternion<f64>,
    rotation_weight: f64,
    jacobian: &mut DMatrix<f64>,
    out: &mut DVector<f64>,
) {
    let dp = target.position - position;
    match &target.orientation {
        None => {
            out.resize_vertically_mut(3, 0.0);
            out.fixed_rows_mut::<3>(0).copy_from(&dp);
        }
        Some(goal) => {
            out.resize_vertically_mut(6, 0.0);
            out.fixed_rows_mut::<3>(0).copy_from(&dp);
            out.fixed_rows_mut::<3>(3)
                .copy_from(&(rotation_error(goal, orientation) * rotation_weight));
            jacobian.rows_mut(3, 3).scale_mut(rotation_weight);
        }
    }
}

/// One task's rows in a stacked solve of several end effectors: 3 position rows, then 3
/// rotation rows for a pose goal; weighted by `weight` in the cost (its rows by √weight).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskRows {
    /// Whether the task holds an orientation (6 rows) or a position only (3).
    pub rotation: bool,
    /// The task's weight in the cost Σ wᵢ‖eᵢ‖²: 1 unless the trajectory gives one.
    pub weight: f64,
}

impl TaskRows {
    /// One task of weight 1.
    pub fn one(rotation: bool) -> TaskRows {
        TaskRows {
            rotation,
            weight: 1.0,
        }
    }

    /// Its rows: 3 or 6.
    pub fn rows(&self) -> usize {
        if self.rotation {
            6
        } else {
            3
        }
    }

    /// The rows of all `tasks`.
    pub fn total(tasks: &[TaskRows]) -> usize {
        tasks.iter().map(TaskRows::rows).sum()
    }
}

/// [`linearize`] for several tasks stacked: each task's residual (its goal `targets[i]` less
/// its end effector's `poses[i]`) into its own rows of `out`, its rotation rows of `jacobian`
/// and `out` weighted by `rotation_weight`, and all its rows by `√weight`. One task of weight
/// 1 is exactly [`linearize`].
pub fn linearize_tasks(
    targets: &[Target],
    poses: &[Pose],
    tasks: &[TaskRows],
    rotation_weight: f64,
    jacobian: &mut DMatrix<f64>,
    out: &mut DVector<f64>,
) {
    if let ([target], [pose], [task]) = (targets, poses, tasks) {
        if task.weight == 1.0 {
            return linearize(
                target,
                &pose.position,
                &pose.orientation,
                rotation_weight,
                jacobian,
                out,
            );
        }
    }
    out.resize_vertically_mut(TaskRows::total(tasks), 0.0);
    let mut row = 0;
    for ((target, pose), task) in targets.iter().zip(poses).zip(tasks) {
        out.fixed_rows_mut::<3>(row)
            .copy_from(&(target.position - pose.position));
        if let (true, Some(goal)) = (task.rotation, &target.orientation) {
            out.fixed_rows_mut::<3>(row + 3)
                .copy_from(&(rotation_error(goal, &pose.orientation) * rotation_weight));
        }
        row += task.rows();
    }
    weight_task_rows(jacobian, tasks, rotation_weight);
    row = 0;
    for task in tasks {
        if task.weight != 1.0 {
            out.rows_mut(row, task.rows()).scale_mut(task.weight.sqrt());
        }
        row += task.rows();
    }
}

/// Weights the stacked Jacobian's rows as [`linearize_tasks`] does: rotation rows by
/// `rotation_weight`, each task's rows by √weight.
pub(crate) fn weight_task_rows(
    jacobian: &mut DMatrix<f64>,
    tasks: &[TaskRows],
    rotation_weight: f64,
) {
    let mut row = 0;
    for task in tasks {
        if task.rotation {
            jacobian.rows_mut(row + 3, 3).scale_mut(rotation_weight);
        }
        if task.weight != 1.0 {
            jacobian
                .rows_mut(row, task.rows())
                .scale_mut(task.weight.sqrt());
        }
        row += task.rows();
    }
}

fn check_finite(jacobian: &DMatrix<f64>, error: &DVector<f64>) -> Result<(), IkError> {
    if !jacobian.iter().all(|v| v.is_finite()) {
        return Err(IkError::NonFinite("Jacobian"));
    }
    if !error.iter().all(|v| v.is_finite()) {
        return Err(IkError::NonFinite("residual"));
    }
    if jacobian.nrows() != error.len() {
        return Err(IkError::Invalid(format!(
            "Jacobian has {} rows, residual {}",
            jacobian.nrows(),
            error.len()
        )));
    }
    Ok(())
}

/// Minimum-norm least-squares `Δq = J⁺ e` by SVD, singular values below `threshold` × the
/// largest cut. Always finite.
pub(crate) fn pseudo_inverse_step(
    jacobian: &DMatrix<f64>,
    error: &DVector<f64>,
    threshold: f64,
) -> DVector<f64> {
    let svd = jacobian.clone().svd(true, true);
    let cut = svd.singular_values.max() * threshold;
    svd.solve(error, cut.max(f64::MIN_POSITIVE))
        .unwrap_or_else(|_| DVector::zeros(jacobian.ncols()))
}

/// A toy arm for unit tests of the solvers and the controller.
#[cfg(test)]
pub(crate) mod testing {
    use super::Kinematics;
    use super::Pose;
    use nalgebra::{DMatrix, UnitQuaternion, Vector3};

    /// A planar two-link arm (unit links) in the xy-plane; orientation is the z rotation.
    pub(crate) struct Planar {
        /// Joint ranges (rad).
        pub limits: Vec<(f64, f64)>,
    }

    impl Kinematics for Planar {
        fn limits(&self) -> &[(f64, f64)] {
            &self.limits
        }
        fn evaluate(&mut self, q: &[f64], rotation: bool, jac: &mut DMatrix<f64>) -> Pose {
            let (a, b) = (q[0], q[0] + q[1]);
            let position = Vector3::new(a.cos() + b.cos(), a.sin() + b.sin(), 0.0);
            jac.fill(0.0);
            jac[(0, 0)] = -a.sin() - b.sin();
            jac[(0, 1)] = -b.sin();
            jac[(1, 0)] = a.cos() + b.cos();
            jac[(1, 1)] = b.cos();
            if rotation {
                jac[(5, 0)] = 1.0;
                jac[(5, 1)] = 1.0;
            }
            Pose {
                position,
                orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, b),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_solver_has_one_name_in_files_in_messages_and_when_parsed() {
        for kind in SolverKind::ALL {
            assert_eq!(serde_json::to_value(kind).unwrap(), kind.name());
            assert_eq!(kind.to_string(), kind.name());
            assert_eq!(kind.name().parse::<SolverKind>().unwrap(), kind);
        }
    }

    #[test]
    fn damping_is_for_levenberg_marquardt_only() {
        assert_eq!(
            SolverOptions::new(SolverKind::Lm, 0.5, None)
                .unwrap()
                .damping(),
            Some(LmOptions::default().damping)
        );
        for kind in [SolverKind::Gn, SolverKind::Gd] {
            let lm_only = format!("--damping applies to the lm solver only, not {kind}");
            let e = SolverOptions::new(kind, 0.5, Some(0.1))
                .unwrap_err()
                .to_string();
            assert!(e.contains(&lm_only), "{e}");
            let o = SolverOptions::new(kind, 0.25, None).unwrap();
            assert_eq!((o.kind(), o.step_size(), o.damping()), (kind, 0.25, None));
            let e = o.with_damping(0.1).unwrap_err().to_string();
            assert!(e.contains(&lm_only), "{e}");
        }
        let lm = SolverOptions::default()
            .with_step_size(0.1)
            .with_damping(2.0)
            .unwrap();
        assert_eq!((lm.step_size(), lm.damping()), (0.1, Some(2.0)));
    }

    #[test]
    fn quaternions_are_w_first_and_normalised() {
        let q = quaternion_wxyz([2.0, 0.0, 0.0, 0.0]).unwrap();
        assert!((q.angle()).abs() < 1e-12);
        let q = quaternion_wxyz([0.0, 0.0, 0.0, 1.0]).unwrap(); // 180° about z
        assert!((q.angle() - std::f64::consts::PI).abs() < 1e-12);
        let e = quaternion_wxyz([0.0; 4]).unwrap_err().to_string();
        assert!(e.contains("zero length"), "{e}");
        let e = quaternion_wxyz([f64::NAN, 0.0, 0.0, 1.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("non-finite"), "{e}");
    }

    #[test]
    fn rotation_error_is_the_rotation_vector_between_orientations() {
        let a = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        let d = Vector3::new(0.05, -0.02, 0.04);
        let b = UnitQuaternion::from_scaled_axis(d) * a;
        assert!((rotation_error(&b, &a) - d).norm() < 1e-12);
        // From tiny turns to nearly half a turn, about every axis, it is the rotation vector.
        for k in 0..200 {
            let angle = 3.1 * (k as f64 / 199.0).powi(3) + 1e-9;
            let axis = Vector3::new((k as f64).sin(), (2.0 * k as f64).cos(), 0.3).normalize();
            let b = UnitQuaternion::from_scaled_axis(axis * angle) * a;
            let got = rotation_error(&b, &a);
            assert!(
                (got - axis * angle).norm() < 1e-12 * angle.max(1.0),
                "{angle}: {got}"
            );
        }
    }

    #[test]
    fn linear_system_has_three_or_six_rows_weighted_alike() {
        let mut e = DVector::zeros(0);
        let t = Target::new([1.0, 2.0, 3.0], None).unwrap();
        let mut j3 = DMatrix::from_element(3, 2, 1.0);
        linearize(
            &t,
            &Vector3::new(1.0, 2.0, 2.5),
            &UnitQuaternion::identity(),
            0.3,
            &mut j3,
            &mut e,
        );
        assert_eq!(e.as_slice(), &[0.0, 0.0, 0.5]);
        assert!(j3.iter().all(|v| *v == 1.0));
        let t = Target::new([1.0, 2.0, 3.0], Some([0.0, 0.0, 0.0, 1.0])).unwrap();
        let mut j6 = DMatrix::from_element(6, 2, 1.0);
        linearize(
            &t,
            &Vector3::new(1.0, 2.0, 3.0),
            &UnitQuaternion::identity(),
            0.5,
            &mut j6,
            &mut e,
        );
        assert_eq!(e.len(), 6);
        assert!((e[5].abs() - 0.5 * std::f64::consts::PI).abs() < 1e-12);
        assert!(j6.rows(0, 3).iter().all(|v| *v == 1.0) && j6.rows(3, 3).iter().all(|v| *v == 0.5));
    }
}
