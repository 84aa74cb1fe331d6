//! The static solve: iterate a [`Solver`]'s step to convergence, with restarts.

use std::time::{Duration, Instant};

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

use super::{linearize, rotation_error, IkError, Solver, Target};

/// An end-effector pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
}

/// Forward kinematics and Jacobians of an arm, for [`solve`].
pub trait Kinematics {
    /// Joint ranges (rad), one per joint; `(-inf, inf)` for an unlimited joint.
    fn limits(&self) -> &[(f64, f64)];

    /// The end-effector pose at `q`, and its Jacobian into `jacobian`: 3×n (position) or,
    /// with `rotation`, 6×n (position rows, then angular-velocity rows, world frame).
    fn evaluate(&mut self, q: &[f64], rotation: bool, jacobian: &mut DMatrix<f64>) -> Pose;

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

/// Options of [`solve`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SolveOptions {
    /// Iterations per attempt. Default 100.
    pub max_iters: usize,
    /// Converged when the position error (m) and, for a pose target, the orientation error
    /// (rad) are both at most this. Default 1e-5.
    pub tol: f64,
    /// Metres per radian in the 6-D residual. Default 0.3 (about the UR5e's wrist-to-shoulder
    /// lever): much smaller neglects orientation until position is done, much larger the reverse.
    pub rotation_weight: f64,
    /// Attempts from random configurations after the first one stalls. Default 20.
    pub restarts: usize,
    /// Seed of those random configurations: equal seeds give bit-identical results.
    pub seed: u64,
    /// Wall-time budget for the whole solve; `None` for none (results then depend only on the
    /// inputs). The benchmark uses 5 ms.
    #[serde(skip)]
    pub time_budget: Option<Duration>,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            max_iters: 100,
            tol: 1e-5,
            rotation_weight: 0.3,
            restarts: 20,
            seed: 0,
            time_budget: None,
        }
    }
}

/// The result of [`solve`]: the best configuration found, converged or not.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Solution {
    /// Joint angles (rad).
    pub qpos: Vec<f64>,
    /// Iterations over all attempts.
    pub iterations: usize,
    /// Attempts made (1 + restarts used).
    pub attempts: usize,
    /// Position error at `qpos` (m).
    pub position_error: f64,
    /// Orientation error at `qpos` (rad), for pose targets.
    pub rotation_error: Option<f64>,
    /// Whether the errors are within tolerance.
    pub converged: bool,
}

/// The best attempt so far: weighted residual, configuration, (position, rotation) error.
type Best = (f64, Vec<f64>, (f64, Option<f64>));

impl Solution {
    /// The solution if converged, else [`IkError::NotConverged`] with the iterations and the
    /// remaining residual, for callers that treat a miss as an error.
    pub fn into_result(self) -> Result<Solution, IkError> {
        if self.converged {
            Ok(self)
        } else {
            Err(IkError::NotConverged {
                iterations: self.iterations,
                residual: self
                    .position_error
                    .hypot(self.rotation_error.unwrap_or(0.0)),
            })
        }
    }
}

/// Small, fast, seedable generator (SplitMix64) for restart configurations.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A uniformly random configuration inside `limits` (unlimited joints in [−π, π]).
pub(crate) fn random_configuration(
    limits: &[(f64, f64)],
    rng: &mut impl FnMut() -> f64,
) -> Vec<f64> {
    limits
        .iter()
        .map(|&(lo, hi)| {
            let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                (lo, hi)
            } else {
                (-std::f64::consts::PI, std::f64::consts::PI)
            };
            lo + (hi - lo) * rng()
        })
        .collect()
}

/// Solves `target` from `start` with `solver`'s step.
///
/// Each iteration proposes `q + Δq` (clamped to the limits) and keeps it only if the weighted
/// residual drops; a rejected step raises the extra damping passed to the solver tenfold (a
/// trust region), an accepted one lowers it. An attempt ends when converged, after
/// `max_iters`, or when the damping saturates (a stall). Stalled attempts restart from seeded
/// random configurations; the best configuration over all attempts is returned, converged or
/// not. Errors are only for bad input.
pub fn solve<K: Kinematics + ?Sized>(
    kin: &mut K,
    solver: &dyn Solver,
    target: &Target,
    start: &[f64],
    opts: &SolveOptions,
) -> Result<Solution, IkError> {
    let n = kin.limits().len();
    if start.len() != n {
        return Err(IkError::Invalid(format!(
            "start has {} joint values, the arm has {n}",
            start.len()
        )));
    }
    if !start.iter().all(|v| v.is_finite()) {
        return Err(IkError::NonFinite("start configuration"));
    }
    if !target.position.iter().all(|v| v.is_finite()) {
        return Err(IkError::NonFinite("goal position"));
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(opts.tol) || !positive(opts.rotation_weight) {
        return Err(IkError::Invalid(
            "tolerance and rotation weight must be positive".into(),
        ));
    }
    let began = Instant::now();
    let rotation = target.orientation.is_some();
    let rows = if rotation { 6 } else { 3 };
    let limits = kin.limits().to_vec();
    let clamp = |q: &mut [f64]| {
        for (v, &(lo, hi)) in q.iter_mut().zip(&limits) {
            *v = v.clamp(lo, hi);
        }
    };
    let errors = |pose: &Pose| {
        let p = (target.position - pose.position).norm();
        let r = target
            .orientation
            .map(|goal| rotation_error(&goal, &pose.orientation).norm());
        (p, r)
    };
    let converged = |(p, r): (f64, Option<f64>)| p <= opts.tol && r.is_none_or(|r| r <= opts.tol);

    let mut rng = SplitMix(opts.seed);
    let mut next = || rng.next_f64();
    let (mut jac, mut jac_new) = (DMatrix::zeros(rows, n), DMatrix::zeros(rows, n));
    let (mut e, mut e_new) = (DVector::zeros(rows), DVector::zeros(rows));
    // (weighted residual, configuration, (position error, rotation error))
    let mut best: Option<Best> = None;
    let mut iterations = 0;
    let mut attempts = 0;
    // Out of time, or asked to stop (Ctrl-C): the best configuration so far is returned.
    let out_of_time = |began: &Instant| {
        opts.time_budget.is_some_and(|b| began.elapsed() > b) || crate::interrupt::requested()
    };

    while attempts <= opts.restarts {
        let mut q = if attempts == 0 {
            start.to_vec()
        } else {
            random_configuration(&limits, &mut next)
        };
        attempts += 1;
        clamp(&mut q);
        let pose = kin.evaluate(&q, rotation, &mut jac);
        linearize(
            target,
            &pose.position,
            &pose.orientation,
            opts.rotation_weight,
            &mut jac,
            &mut e,
        );
        let mut err = errors(&pose);
        let mut norm = e.norm();
        let mut mu = 0.0;
        for _ in 0..opts.max_iters {
            if converged(err) || out_of_time(&began) {
                break;
            }
            iterations += 1;
            let dq = solver.step(&jac, &e, mu)?;
            let mut q_new: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + b).collect();
            clamp(&mut q_new);
            let pose_new = kin.evaluate(&q_new, rotation, &mut jac_new);
            linearize(
                target,
                &pose_new.position,
                &pose_new.orientation,
                opts.rotation_weight,
                &mut jac_new,
                &mut e_new,
            );
            let norm_new = e_new.norm();
            if norm_new < norm {
                q = q_new;
                std::mem::swap(&mut jac, &mut jac_new);
                std::mem::swap(&mut e, &mut e_new);
                norm = norm_new;
                err = errors(&pose_new);
                mu = if mu < 1e-9 { 0.0 } else { mu * 0.1 };
            } else {
                mu = if mu == 0.0 { 1e-4 } else { mu * 10.0 };
                if mu > 1e4 {
                    break; // no step shortening helps: a local minimum or a limit
                }
            }
        }
        if best.as_ref().is_none_or(|(b, _, _)| norm < *b) {
            best = Some((norm, q, err));
        }
        let done = best.as_ref().is_some_and(|(_, _, err)| converged(*err));
        if done || out_of_time(&began) {
            break;
        }
    }
    let (_, qpos, (position_error, rotation_error)) = best.expect("at least one attempt runs");
    Ok(Solution {
        converged: converged((position_error, rotation_error)),
        qpos,
        iterations,
        attempts,
        position_error,
        rotation_error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::testing::Planar;
    use crate::ik::{Gd, GdOptions, Gn, GnOptions, Lm, LmOptions};

    fn arm() -> Planar {
        Planar {
            limits: vec![(-3.0, 3.0), (-3.0, 3.0)],
        }
    }

    fn solvers() -> Vec<Box<dyn Solver>> {
        vec![
            Box::new(Lm::new(LmOptions {
                damping: 1e-3,
                step_size: 1.0,
            })),
            Box::new(Gn::new(GnOptions {
                step_size: 1.0,
                ..GnOptions::default()
            })),
            Box::new(Gd::new(GdOptions { step_size: 0.5 })),
        ]
    }

    #[test]
    fn every_solver_reaches_a_reachable_point() {
        let target = Target::position(Vector3::new(1.2, 0.7, 0.0));
        for s in solvers() {
            let opts = SolveOptions {
                max_iters: 2000,
                ..SolveOptions::default()
            };
            let sol = solve(&mut arm(), s.as_ref(), &target, &[0.3, 0.3], &opts).unwrap();
            assert!(sol.converged, "{}: {sol:?}", s.name());
            let p = arm()
                .evaluate(&sol.qpos, false, &mut DMatrix::zeros(3, 2))
                .position;
            assert!((p - target.position).norm() <= 1e-5);
        }
    }

    #[test]
    fn unreachable_point_returns_the_closest_pose() {
        let target = Target::position(Vector3::new(3.0, 0.0, 0.0));
        let sol = solve(
            &mut arm(),
            solvers()[0].as_ref(),
            &target,
            &[0.3, 0.3],
            &SolveOptions::default(),
        )
        .unwrap();
        assert!(!sol.converged);
        assert!((sol.position_error - 1.0).abs() < 1e-4, "{sol:?}");
        match sol.clone().into_result() {
            Err(IkError::NotConverged {
                iterations,
                residual,
            }) => {
                assert_eq!(iterations, sol.iterations);
                assert!((residual - 1.0).abs() < 1e-4);
            }
            other => panic!("expected NotConverged, got {other:?}"),
        }
    }

    #[test]
    fn singular_start_makes_progress() {
        // q = 0: arm straight, the Jacobian loses rank along x.
        let target = Target::position(Vector3::new(0.5, 1.0, 0.0));
        for s in solvers() {
            let opts = SolveOptions {
                max_iters: 2000,
                ..SolveOptions::default()
            };
            let sol = solve(&mut arm(), s.as_ref(), &target, &[0.0, 0.0], &opts).unwrap();
            assert!(sol.qpos.iter().all(|v| v.is_finite()));
            assert!(sol.converged, "{}: {sol:?}", s.name());
        }
    }

    #[test]
    fn limits_hold_and_seeds_reproduce() {
        let mut tight = Planar {
            limits: vec![(-0.5, 0.5), (0.0, 0.4)],
        };
        let target = Target::position(Vector3::new(-1.0, 1.0, 0.0));
        let opts = SolveOptions {
            seed: 7,
            ..SolveOptions::default()
        };
        let a = solve(
            &mut tight,
            solvers()[0].as_ref(),
            &target,
            &[0.0, 0.0],
            &opts,
        )
        .unwrap();
        let b = solve(
            &mut tight,
            solvers()[0].as_ref(),
            &target,
            &[0.0, 0.0],
            &opts,
        )
        .unwrap();
        assert_eq!(a, b);
        assert!(a.qpos[0].abs() <= 0.5 && (0.0..=0.4).contains(&a.qpos[1]));
    }

    #[test]
    fn restart_configurations_depend_on_the_seed_only() {
        let limits = [(-1.0, 1.0), (0.0, 2.0), (f64::NEG_INFINITY, f64::INFINITY)];
        let draw = |seed| {
            let mut rng = SplitMix(seed);
            random_configuration(&limits, &mut || rng.next_f64())
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
        let q = draw(5);
        assert!(
            q[0].abs() <= 1.0 && (0.0..=2.0).contains(&q[1]) && q[2].abs() <= std::f64::consts::PI
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let s = solvers();
        let nan = Target {
            position: Vector3::new(f64::NAN, 0.0, 0.0),
            orientation: None,
        };
        assert_eq!(
            solve(
                &mut arm(),
                s[0].as_ref(),
                &nan,
                &[0.0, 0.0],
                &SolveOptions::default()
            ),
            Err(IkError::NonFinite("goal position"))
        );
        let ok = Target::position(Vector3::new(1.0, 0.0, 0.0));
        assert!(matches!(
            solve(
                &mut arm(),
                s[0].as_ref(),
                &ok,
                &[0.0],
                &SolveOptions::default()
            ),
            Err(IkError::Invalid(_))
        ));
    }
}
