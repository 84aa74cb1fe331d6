//! The static solve: iterate a [`Solver`]'s step to convergence, with restarts.

use std::f64::consts::TAU;
use std::time::{Duration, Instant};

use nalgebra::{DMatrix, DVector};

use super::{rotation_error, IkError, Kinematics, Pose, Solver, Target, TaskRows};
use crate::Stop;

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
    /// Attempts from random configurations after the first one stalls. Default 100 (a failing attempt costs about ten iterations).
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
            restarts: 100,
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

/// Extra damping after an attempt's first rejected step, per unit of |e|².
const MU_FIRST: f64 = 0.1;
/// An attempt whose residual fell by less than this factor over the last `STALL_WINDOW`
/// iterations is creeping toward a local minimum and is given up.
const STALL_RATIO: f64 = 0.8;
const STALL_WINDOW: usize = 3;
/// Random configurations drawn for each restart; it starts from the closest to the target
/// (forward kinematics only, a fraction of an iteration's cost each).
const RESTART_CANDIDATES: usize = 8;

/// The best attempt so far.
struct Best {
    /// Its weighted residual norm.
    norm: f64,
    /// Where it ended.
    qpos: Vec<f64>,
    /// Its position and rotation errors.
    err: (f64, Option<f64>),
    /// Iterations it ran.
    spent: usize,
}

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
#[cfg(test)]
fn random_configuration(limits: &[(f64, f64)], rng: &mut impl FnMut() -> f64) -> Vec<f64> {
    let mut q = vec![0.0; limits.len()];
    fill_random_configuration(limits, rng, &mut q);
    q
}

/// A uniformly random configuration inside `limits` (unlimited joints in [−π, π]), into `q`.
fn fill_random_configuration(limits: &[(f64, f64)], rng: &mut impl FnMut() -> f64, q: &mut [f64]) {
    for (v, &(lo, hi)) in q.iter_mut().zip(limits) {
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            (-std::f64::consts::PI, std::f64::consts::PI)
        };
        *v = lo + (hi - lo) * rng();
    }
}

/// Solves `target` from `start` with `solver`'s step.
///
/// Each iteration proposes `q + Δq` (clamped to the limits) and keeps it only if the weighted
/// residual drops. Extra damping passed to the solver makes a trust region: raised when a step
/// is rejected, lowered by how well the linear model predicted an accepted step's reduction
/// (Nielsen's rule). An attempt ends when converged, after `max_iters`, when the damping
/// saturates, or — for solvers that converge fast near a solution ([`Solver::converges_fast`])
/// — when the residual creeps, a sign of a local minimum ahead. Restarts begin from the closest
/// of a few seeded random configurations. If none converges, the best attempt is continued
/// without the creep test (so a goal out of reach ends at the closest pose). The best
/// configuration over all attempts is returned, converged or not. Errors are only for bad
/// input.
pub fn solve<K: Kinematics + ?Sized>(
    kin: &mut K,
    solver: &dyn Solver,
    target: &Target,
    start: &[f64],
    opts: &SolveOptions,
) -> Result<Solution, IkError> {
    solve_until(kin, solver, target, start, opts, &Stop::never())
}

/// [`solve`], ending early with the best configuration so far when `stop` is requested.
pub fn solve_until<K: Kinematics + ?Sized>(
    kin: &mut K,
    solver: &dyn Solver,
    target: &Target,
    start: &[f64],
    opts: &SolveOptions,
    stop: &Stop,
) -> Result<Solution, IkError> {
    let tasks = [TaskRows::one(target.orientation.is_some())];
    let targets = std::slice::from_ref(target);
    solve_stacked(kin, solver, (targets, &tasks, true), start, opts, stop)
}

/// The static solve of several tasks at once ([`Kinematics::evaluate_tasks`]): `targets[i]`
/// for task `i`, whose rows and weight `tasks[i]` gives, in one cost Σ wᵢ‖eᵢ‖² (the loop's).
/// As [`solve`] otherwise. The solution's errors are the largest of any task's; each task's
/// own are [`TasksSolution::errors`]. Converged means every task is within the tolerance.
pub fn solve_tasks<K: Kinematics + ?Sized>(
    kin: &mut K,
    solver: &dyn Solver,
    targets: &[Target],
    tasks: &[TaskRows],
    start: &[f64],
    opts: &SolveOptions,
) -> Result<TasksSolution, IkError> {
    if targets.len() != tasks.len() || tasks.is_empty() {
        return Err(IkError::Invalid(format!(
            "{} targets for {} tasks",
            targets.len(),
            tasks.len()
        )));
    }
    let problem = (targets, tasks, false);
    let solution = solve_stacked(kin, solver, problem, start, opts, &Stop::never())?;
    let mut jacobian = DMatrix::zeros(TaskRows::total(tasks), start.len());
    let mut poses = vec![Pose::default(); tasks.len()];
    kin.evaluate_tasks(&solution.qpos, tasks, &mut jacobian, &mut poses);
    let errors = targets
        .iter()
        .zip(&poses)
        .map(|(target, pose)| {
            let position = (target.position - pose.position).norm();
            let rotation =
                (target.orientation).map(|goal| rotation_error(&goal, &pose.orientation).norm());
            (position, rotation)
        })
        .collect();
    Ok(TasksSolution { solution, errors })
}

/// The result of [`solve_tasks`]: the best configuration found, and each task's own errors
/// there.
#[derive(Debug, Clone, PartialEq)]
pub struct TasksSolution {
    /// The configuration, with the largest of the tasks' errors.
    pub solution: Solution,
    /// Per task: its position error (m) and, for a pose task, its rotation error (rad).
    pub errors: Vec<(f64, Option<f64>)>,
}

/// The solve of [`solve_until`] and [`solve_tasks`]: `plain` when the one task is the pose
/// [`Kinematics::pose`] gives.
fn solve_stacked<K: Kinematics + ?Sized>(
    kin: &mut K,
    solver: &dyn Solver,
    (targets, tasks, plain): (&[Target], &[TaskRows], bool),
    start: &[f64],
    opts: &SolveOptions,
    stop: &Stop,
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
    if !targets
        .iter()
        .all(|t| t.position.iter().all(|v| v.is_finite()))
    {
        return Err(IkError::NonFinite("goal position"));
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(opts.tol) || !positive(opts.rotation_weight) {
        return Err(IkError::Invalid(
            "tolerance and rotation weight must be positive".into(),
        ));
    }
    let wraps: Vec<bool> = (0..n)
        .map(|j| {
            let (lo, hi) = kin.limits()[j];
            kin.periodic().get(j).copied().unwrap_or(false) && hi - lo >= TAU
        })
        .collect();
    let mut descent = Descent::new(kin.limits().to_vec(), wraps, targets, tasks, opts, stop);
    descent.plain = plain;
    let mut rng = SplitMix(opts.seed);
    let mut q = start.to_vec();
    let mut best: Option<Best> = None;
    let mut attempts = 0;
    let creep_test = solver.converges_fast();
    while attempts <= opts.restarts {
        if attempts > 0 {
            descent.restart_configuration(kin, &mut rng, &mut q);
        }
        attempts += 1;
        let before = descent.iterations;
        let (norm, err) = descent.run(kin, solver, &mut q, creep_test, opts.max_iters)?;
        let spent = descent.iterations - before;
        if best.as_ref().is_none_or(|b| norm < b.norm) {
            best = Some(Best {
                norm,
                qpos: q.clone(),
                err,
                spent,
            });
        }
        if descent.converged(err) || descent.out_of_time() {
            break;
        }
    }
    let Best {
        norm,
        mut qpos,
        mut err,
        spent,
    } = best.expect("at least one attempt runs");
    let left = opts.max_iters - spent;
    if creep_test && !descent.converged(err) && !descent.out_of_time() && left > 0 {
        // No attempt converged: carry the best one on to its end, within what is left of
        // its `max_iters`, so that no attempt runs more than `max_iters` iterations.
        let mut carried = qpos.clone();
        let (polished, polished_err) = descent.run(kin, solver, &mut carried, false, left)?;
        if polished <= norm {
            (qpos, err) = (carried, polished_err);
        }
    }
    let (position_error, rotation_error) = err;
    Ok(Solution {
        converged: descent.converged(err),
        qpos,
        iterations: descent.iterations,
        attempts,
        position_error,
        rotation_error,
    })
}

/// The iteration of [`solve`], with its buffers: the same allocations serve every attempt.
struct Descent<'a> {
    limits: Vec<(f64, f64)>,
    /// Per joint: a hinge whose range spans a full turn, wrapped rather than clamped.
    wraps: Vec<bool>,
    targets: &'a [Target],
    tasks: &'a [TaskRows],
    opts: &'a SolveOptions,
    began: Instant,
    stop: &'a Stop,
    /// Each task's pose at the last evaluation.
    poses: Vec<Pose>,
    /// One task, which [`Kinematics::pose`] gives: restarts are chosen by forward kinematics
    /// alone.
    plain: bool,
    jac: DMatrix<f64>,
    jac_new: DMatrix<f64>,
    e: DVector<f64>,
    e_new: DVector<f64>,
    q_new: Vec<f64>,
    taken: DVector<f64>,
    predicted_change: DVector<f64>,
    candidate: Vec<f64>,
    /// Iterations over all attempts.
    iterations: usize,
}

impl<'a> Descent<'a> {
    fn new(
        limits: Vec<(f64, f64)>,
        wraps: Vec<bool>,
        targets: &'a [Target],
        tasks: &'a [TaskRows],
        opts: &'a SolveOptions,
        stop: &'a Stop,
    ) -> Descent<'a> {
        let n = limits.len();
        let rows = TaskRows::total(tasks);
        Descent {
            limits,
            wraps,
            targets,
            tasks,
            opts,
            began: Instant::now(),
            stop,
            poses: vec![Pose::default(); tasks.len()],
            plain: false,
            jac: DMatrix::zeros(rows, n),
            jac_new: DMatrix::zeros(rows, n),
            e: DVector::zeros(rows),
            e_new: DVector::zeros(rows),
            q_new: vec![0.0; n],
            taken: DVector::zeros(n),
            predicted_change: DVector::zeros(rows),
            candidate: vec![0.0; n],
            iterations: 0,
        }
    }

    /// Out of time, or asked to stop: the best configuration so far is returned.
    fn out_of_time(&self) -> bool {
        self.opts
            .time_budget
            .is_some_and(|b| self.began.elapsed() > b)
            || self.stop.requested()
    }

    fn converged(&self, (p, r): (f64, Option<f64>)) -> bool {
        p <= self.opts.tol && r.is_none_or(|r| r <= self.opts.tol)
    }

    /// Position and rotation error from a residual `linearize_tasks` built (its rotation rows
    /// are weighted, and each task's rows by √weight): the largest of any task's.
    fn errors(&self, e: &DVector<f64>) -> (f64, Option<f64>) {
        let (mut worst, mut row) = ((0.0f64, None::<f64>), 0);
        for task in self.tasks {
            let scale = if task.weight == 1.0 {
                1.0
            } else {
                task.weight.sqrt()
            };
            worst.0 = worst.0.max(e.fixed_rows::<3>(row).norm() / scale);
            if task.rotation {
                let r = e.fixed_rows::<3>(row + 3).norm() / self.opts.rotation_weight / scale;
                worst.1 = Some(worst.1.map_or(r, |w| w.max(r)));
            }
            row += task.rows();
        }
        worst
    }

    /// The weighted residual at `q` into `e` and the weighted Jacobian into `jac`, for every
    /// task ([`Kinematics::evaluate_tasks`], [`super::linearize_tasks`]).
    fn linearize<K: Kinematics + ?Sized>(
        kin: &mut K,
        (targets, tasks, rotation_weight): (&[Target], &[TaskRows], f64),
        q: &[f64],
        poses: &mut [Pose],
        jac: &mut DMatrix<f64>,
        e: &mut DVector<f64>,
    ) {
        kin.evaluate_tasks(q, tasks, jac, poses);
        super::linearize_tasks(targets, poses, tasks, rotation_weight, jac, e);
    }

    /// Brings `q` inside the ranges: wrapping joints by whole turns, the others by clamping.
    fn clamp(limits: &[(f64, f64)], wraps: &[bool], q: &mut [f64]) {
        for ((v, &(lo, hi)), &wraps) in q.iter_mut().zip(limits).zip(wraps) {
            if wraps && !(lo..=hi).contains(v) && v.is_finite() {
                *v = lo + (*v - lo).rem_euclid(TAU);
            }
            *v = v.clamp(lo, hi);
        }
    }

    /// Of a few random configurations, the one whose pose is closest to the target, into `q`.
    fn restart_configuration<K: Kinematics + ?Sized>(
        &mut self,
        kin: &mut K,
        rng: &mut SplitMix,
        q: &mut [f64],
    ) {
        let mut closest = f64::INFINITY;
        for _ in 0..RESTART_CANDIDATES {
            fill_random_configuration(&self.limits, &mut || rng.next_f64(), &mut self.candidate);
            let distance = match (self.targets, self.plain) {
                ([target], true) => {
                    let pose = kin.pose(&self.candidate);
                    (target.position - pose.position).norm_squared()
                        + target.orientation.map_or(0.0, |goal| {
                            (rotation_error(&goal, &pose.orientation) * self.opts.rotation_weight)
                                .norm_squared()
                        })
                }
                _ => {
                    let problem = (self.targets, self.tasks, self.opts.rotation_weight);
                    let (poses, jac, e) = (&mut self.poses, &mut self.jac_new, &mut self.e_new);
                    Self::linearize(kin, problem, &self.candidate, poses, jac, e);
                    e.norm_squared()
                }
            };
            if distance < closest {
                closest = distance;
                q.copy_from_slice(&self.candidate);
            }
        }
    }

    /// One attempt from `q`, which it leaves at the attempt's end: the weighted residual's
    /// norm there and the (position, rotation) errors.
    fn run<K: Kinematics + ?Sized>(
        &mut self,
        kin: &mut K,
        solver: &dyn Solver,
        q: &mut Vec<f64>,
        creep_test: bool,
        max_iters: usize,
    ) -> Result<(f64, (f64, Option<f64>)), IkError> {
        Self::clamp(&self.limits, &self.wraps, q);
        let problem = (self.targets, self.tasks, self.opts.rotation_weight);
        Self::linearize(kin, problem, q, &mut self.poses, &mut self.jac, &mut self.e);
        let mut norm = self.e.norm();
        let mut err = self.errors(&self.e);
        // The trust region: extra damping μ, ν its growth on a rejection.
        let (mut mu, mut nu) = (0.0, 2.0);
        // The residual over the last iterations, to tell an attempt creeping toward a local
        // minimum from one converging.
        let mut recent = [f64::INFINITY; STALL_WINDOW];
        for it in 0..max_iters {
            if self.converged(err) || self.out_of_time() {
                break;
            }
            if creep_test && norm > STALL_RATIO * recent[it % STALL_WINDOW] {
                break;
            }
            recent[it % STALL_WINDOW] = norm;
            self.iterations += 1;
            let dq = solver.step(&self.jac, &self.e, mu)?;
            for ((new, old), d) in self.q_new.iter_mut().zip(q.iter()).zip(dq.iter()) {
                *new = old + d;
            }
            // The reduction of ½|e|² the linear model predicts for the step actually taken:
            // shortened by a range's end, not by a wrap (a whole turn changes nothing).
            let ends = self.limits.iter().zip(&self.wraps);
            for (((t, new), old), (&(lo, hi), &wraps)) in self
                .taken
                .iter_mut()
                .zip(&self.q_new)
                .zip(q.iter())
                .zip(ends)
            {
                *t = if wraps { *new } else { new.clamp(lo, hi) } - old;
            }
            Self::clamp(&self.limits, &self.wraps, &mut self.q_new);
            self.jac.mul_to(&self.taken, &mut self.predicted_change);
            let left: f64 = self
                .e
                .iter()
                .zip(self.predicted_change.iter())
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            let predicted = 0.5 * (norm * norm - left);
            let (poses, jac, e) = (&mut self.poses, &mut self.jac_new, &mut self.e_new);
            Self::linearize(kin, problem, &self.q_new, poses, jac, e);
            let norm_new = self.e_new.norm();
            let actual = 0.5 * (norm * norm - norm_new * norm_new);
            if actual > 0.0 {
                let rho = if predicted > 0.0 {
                    actual / predicted
                } else {
                    1.0
                };
                std::mem::swap(q, &mut self.q_new);
                std::mem::swap(&mut self.jac, &mut self.jac_new);
                std::mem::swap(&mut self.e, &mut self.e_new);
                norm = norm_new;
                err = self.errors(&self.e);
                mu *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                if mu < 1e-12 {
                    mu = 0.0;
                }
                nu = 2.0;
            } else {
                mu = if mu == 0.0 {
                    MU_FIRST * norm * norm
                } else {
                    mu * nu
                };
                nu *= 2.0;
                if mu > 1e4 {
                    break; // no step shortening helps: a local minimum or a limit
                }
            }
        }
        Ok((norm, err))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::testing::Planar;
    use crate::ik::{Gd, GdOptions, Gn, GnOptions, Lm, LmOptions};
    use nalgebra::Vector3;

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
