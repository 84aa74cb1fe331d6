//! A detour around what stands on the path, planned over the whole path before the run
//! (`--approach detour`).
//!
//! When no branch of solutions follows the path clear of the world (the approach's survey
//! finds none) and the local step along it would come within the margin of something, the
//! goal pulls the arm straight into what is in the way, and the loop can only hold it at the
//! margin until the goal has gone past. The path is known in advance, so the planner finds,
//! over samples of it every [`STEP`], the joint configurations that stay on it where they can
//! and leave it the least where the world forces them to: sequential convex optimisation of
//!
//! `Σₖ |p(qₖ) − gₖ|² + w Σₖ |qₖ₊₁ − 2qₖ + qₖ₋₁|²`
//!
//! (the end effector's distance from the path's goal at each sample, and the joints'
//! second differences, for a smooth detour), with every pair of geoms near the arm at least
//! the margin apart plus [`ROOM`] (each pair's distance linearised along its gradient, as the
//! loop's own collision rows are), the joint ranges, and the joints' speed limits between
//! samples. Each round solves one sparse QP (clarabel) in the steps of all samples at once
//! inside a trust region, and keeps the step when the true cost (a pair's shortfall from the
//! margin counted at [`SHORTFALL_COST`] per metre) goes down. The first guess is the local
//! step along the path, through the obstacle; the shortfall pushes it out, and its neighbours
//! follow through the smoothness term, so the detour starts before the obstacle and ends after
//! it.
//!
//! The loop then steers each tick toward the path's goal plus the plan's offset there from
//! where the plain local step would have the end effector (zero on the way onto the path and
//! wherever the path is clear), with the redundancy pulled toward the plan's configuration;
//! the collision rows still guard every tick, and every figure is still measured against the
//! path's own goal. Where the simulated arm is held at the margin all the same, the rest of
//! the path is planned again from where it is ([`super::replan`]). A path that stands still, holds an orientation or has several tasks gets
//! no detour (the run tracks it as `plan` does).

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::{DMatrix, Vector3};

use super::approach::JointMove;
use super::control::RateLimits;
use crate::ik::{Kinematics, Target};
use crate::kin::ArmKinematics;
use crate::mj::Data;
use crate::traj::{GoalMotion, Trajectory};
use crate::world::Clearance;

mod start;
use start::Branch;

/// Spacing of the plan's samples (s of the path's clock).
pub(crate) const STEP: f64 = 0.04;
/// Room (m) the plan keeps beyond the margin, for the loop's own tracking error around it.
const ROOM: f64 = 0.003;
/// Cost of a pair's shortfall from the margin plus [`ROOM`], per metre, per sample: far above
/// what leaving the path costs, so that a detour is always cheaper than an overlap.
const SHORTFALL_COST: f64 = 10.0;
/// Weight of the joints' second differences (per rad²) against the end effector's distance
/// from the path (per m²).
const SMOOTHNESS: f64 = 0.5;
/// Most rounds of the optimisation: the bar of `tests/models/ur5e_bar.xml`, the slowest of
/// the benchmark's scenes to settle, ends as near the path after 40 as after 60.
const ROUNDS: usize = 40;
/// The trust region's first and smallest half-width (rad per joint and sample).
const TRUST: (f64, f64) = (0.2, 1e-4);
/// Rate (1/s) of the pull toward the plan's configuration in the redundancy the task leaves.
/// At 5/s the arm's redundancy lagged the plan enough to be held at the margin past the bar
/// of `tests/models/ur5e_bar.xml` (0.22 s) and the other arm of `models/two_ur5e.xml`
/// (0.29 s, planning again during the run); at 20/s, 0 s and 0.04 s; at 40/s the two arms'
/// wrists are held 0.09 s.
pub(crate) const PULL: f64 = 20.0;
/// A plan's offset from the path (m) that counts as leaving it.
const OFF_PATH: f64 = 1e-3;

/// The planned detour: per sample, the chain's configuration and the end effector's offset
/// from the path's goal there.
#[derive(Debug, Clone)]
pub(crate) struct Detour {
    /// Path time (s) of the first sample: 0, or where a plan made during the run starts.
    from: f64,
    q: Vec<Vec<f64>>,
    offset: Vec<Vector3<f64>>,
    /// The move from the start pose to the branch the plan starts on, when that is another
    /// one than the start pose's.
    pub(crate) approach: Option<JointMove>,
    /// What the plan found.
    pub(crate) report: DetourReport,
}

/// What the detour's planning found, for summary.json (`metrics.approach.detour`) and the
/// report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DetourReport {
    /// Wall time of the planning (s).
    pub plan_s: f64,
    /// Rounds of the optimisation.
    pub rounds: usize,
    /// Samples of the path (one every 40 ms).
    pub samples: usize,
    /// The most the plan leaves the path (m): its end effector's distance from where the
    /// plain local step would have it.
    pub max_deviation: f64,
    /// Path time (s) in which the plan is more than 1 mm off the path.
    pub off_path_s: f64,
    /// When (s, the path's clock) the plan first leaves the path by more than 1 mm.
    pub off_path_from: Option<f64>,
    /// When it last is more than 1 mm off the path.
    pub off_path_until: Option<f64>,
    /// The least distance (m) of any pair along the plan, on the kinematics.
    pub clearance: f64,
}

impl Detour {
    /// The plan's offset (m) from the path's goal at path time `t`, and its rate (m/s):
    /// linear between samples.
    pub(crate) fn offset(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (k, f) = self.sample(t);
        let (a, b) = (
            self.offset[k],
            self.offset[(k + 1).min(self.offset.len() - 1)],
        );
        (a + (b - a) * f, (b - a) / STEP)
    }

    /// The one task's goal and its motion at path time `t` moved by the plan's offset there:
    /// what the loop steers toward.
    pub(crate) fn steer(
        &self,
        t: f64,
        goal: &Target,
        motion: &GoalMotion,
    ) -> ([Target; 1], [GoalMotion; 1]) {
        let (offset, rate) = self.offset(t);
        let target = Target {
            position: goal.position + offset,
            orientation: goal.orientation,
        };
        let motion = GoalMotion {
            position: motion.position + offset,
            velocity: motion.velocity + rate,
            acceleration: motion.acceleration,
        };
        ([target], [motion])
    }

    /// Whether the plan is off the path at path time `t` (by more than 1 mm).
    pub(crate) fn leaves_path(&self, t: f64) -> bool {
        self.offset(t).0.norm() > OFF_PATH
    }

    /// The plan's configuration at path time `t` into `out`: linear between samples.
    pub(crate) fn configuration(&self, t: f64, out: &mut [f64]) {
        let (k, f) = self.sample(t);
        let (a, b) = (&self.q[k], &self.q[(k + 1).min(self.q.len() - 1)]);
        for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
            *o = a + (b - a) * f;
        }
    }

    /// The sample at or before `t` and the fraction of the way to the next.
    fn sample(&self, t: f64) -> (usize, f64) {
        let x = ((t - self.from) / STEP).max(0.0);
        let k = (x.floor() as usize).min(self.q.len() - 1);
        let f = if k + 1 < self.q.len() {
            x - k as f64
        } else {
            0.0
        };
        (k, f.clamp(0.0, 1.0))
    }
}

/// The inputs of a detour's planning.
pub(crate) struct DetourPlanning<'a, 'w> {
    /// The arm's kinematics (a copy is used).
    pub kin: &'a ArmKinematics,
    /// The loop's clearance (already told the start pose's overlaps).
    pub clearance: &'a mut Clearance<'w>,
    /// The world as the start pose has it.
    pub state: &'a Data<'a>,
    /// The path: one task in the world, position only.
    pub traj: &'a Trajectory,
    /// The path's duration (s).
    pub duration: f64,
    /// Where on the path (its clock, s) the plan starts: `None` before the run, from the
    /// start of the path; `Some(t)` during it, from where the arm is.
    pub from: Option<f64>,
    /// The start configuration (chain joints).
    pub start: &'a [f64],
    /// The path's start solutions (chain joints), other branches the detour may start on.
    pub starts: &'a [Vec<f64>],
    /// The targets' speed limits.
    pub rates: &'a RateLimits,
    /// The limits a move to another branch's start keeps (the approach's).
    pub move_rates: &'a RateLimits,
}

/// One sample as the current guess has it.
struct Sampled {
    /// The goal (m), the end-effector position's error from it (m), and its Jacobian (3 × n).
    goal: Vector3<f64>,
    error: Vector3<f64>,
    jacobian: DMatrix<f64>,
    /// The pairs near the arm: distance (m), the distance kept (m), and the gradient.
    pairs: Vec<(f64, f64, Vec<f64>)>,
}

impl DetourPlanning<'_, '_> {
    /// The detour, when the path is one task in the world without a held orientation and the
    /// optimisation finds a plan that keeps every pair at least the margin apart; `None`
    /// otherwise (the run then tracks the path as it would without a plan).
    pub(crate) fn plan(mut self) -> Option<Detour> {
        let started = Instant::now();
        if !plannable(self.traj) {
            return None;
        }
        let mut kin = self.kin.clone();
        let from = self.from.unwrap_or(0.0);
        let count = ((self.duration - from) / STEP).ceil().max(1.0) as usize;
        let goals: Vec<Vector3<f64>> = (0..=count)
            .map(|k| {
                let t = (from + k as f64 * STEP).min(self.duration);
                self.traj.target(t).position
            })
            .collect();
        let limits: Vec<(f64, f64)> = kin.limits().to_vec();
        let reach: Vec<f64> = self.rates.velocity.iter().map(|v| 0.9 * v * STEP).collect();
        let plain = first_guess(&mut kin, self.start, &goals, &limits, &reach);
        let plain_sampled = self.sample_all(&mut kin, &plain, &goals);
        // Nothing is in the way when the local step keeps the margin (the path may be out of
        // reach or out of range instead, which no detour mends).
        if shortfall(&plain_sampled) == 0.0 {
            return None;
        }
        let other = self.other_branch(
            &mut kin,
            merit(&plain, &plain_sampled),
            &goals,
            &limits,
            &reach,
        );
        // From the other branch when there is one, else (or when that plan cannot keep clear)
        // from the start pose's: the plan, and where the plain local step has the end effector
        // along it, which the offsets are measured from.
        let mut rounds = 0;
        let mut found = None;
        let own = Branch {
            from: self.start.to_vec(),
            guess: plain,
            sampled: plain_sampled,
        };
        for branch in other.into_iter().chain(std::iter::once(own)) {
            let Branch {
                from,
                guess,
                sampled,
            } = branch;
            let plain_at: Vec<Vector3<f64>> = (sampled.iter()).map(|s| s.error + s.goal).collect();
            let (_, q, sampled, used) = self.optimise(&mut kin, guess, sampled, &limits, &reach);
            rounds += used;
            if (sampled.iter()).all(|s| s.pairs.iter().all(|p| p.0 >= p.1 - 1e-4)) {
                found = Some((from, plain_at, q, sampled));
                break;
            }
        }
        let (branch_start, plain_at, q, sampled) = found?;
        let approach = (branch_start != self.start).then(|| {
            JointMove::through(
                &[self.start.to_vec(), branch_start.clone()],
                self.move_rates,
            )
        });
        let clearance = (sampled.iter())
            .flat_map(|s| s.pairs.iter().map(|p| p.0))
            .fold(f64::INFINITY, f64::min);
        let offset = self.offsets(&sampled, &plain_at);
        let off: Vec<usize> = (0..offset.len())
            .filter(|&k| offset[k].norm() > OFF_PATH)
            .collect();
        let report = DetourReport {
            plan_s: started.elapsed().as_secs_f64(),
            rounds,
            samples: goals.len(),
            max_deviation: offset.iter().map(|o| o.norm()).fold(0.0, f64::max),
            off_path_s: off.len() as f64 * STEP,
            off_path_from: off.first().map(|&k| from + k as f64 * STEP),
            off_path_until: off
                .last()
                .map(|&k| (from + k as f64 * STEP).min(self.duration)),
            clearance,
        };
        Some(Detour {
            from,
            q,
            offset,
            approach,
            report,
        })
    }

    /// The plan's offset, per sample, from where the plain local step (at `plain_at`) would
    /// have the end effector, once that step is on the path: none on the way onto it from the
    /// start of the path (the loop's own), nor where the path is clear. A plan made during the
    /// run starts where the arm is, near the path: where the plain step is not on it there
    /// (held behind what is in the way), the offset is the plan's from the path's goal.
    fn offsets(&self, sampled: &[Sampled], plain_at: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let onto = (plain_at.iter().zip(sampled))
            .position(|(p, s)| (p - s.goal).norm() <= OFF_PATH)
            .unwrap_or(0);
        (sampled.iter().zip(plain_at).enumerate())
            .map(|(k, (s, p))| match (k < onto, self.from) {
                (true, None) => Vector3::zeros(),
                (true, Some(_)) => s.error,
                (false, _) => (s.error + s.goal) - p,
            })
            .collect()
    }

    /// Rounds of the optimisation from `q`, sampled as `sampled`: the cost, configurations and samples it ends at,
    /// and how many rounds it took.
    fn optimise(
        &mut self,
        kin: &mut ArmKinematics,
        mut q: Vec<Vec<f64>>,
        mut sampled: Vec<Sampled>,
        limits: &[(f64, f64)],
        reach: &[f64],
    ) -> (f64, Vec<Vec<f64>>, Vec<Sampled>, usize) {
        let n = self.start.len();
        let goals: Vec<Vector3<f64>> = sampled.iter().map(|s| s.goal).collect();
        let mut cost = merit(&q, &sampled);
        let mut trust = TRUST.0;
        let mut rounds = 0;
        while rounds < ROUNDS && trust > TRUST.1 {
            rounds += 1;
            let Some(step) = solve_round(&q, &sampled, limits, reach, trust) else {
                trust *= 0.5;
                continue;
            };
            let candidate: Vec<Vec<f64>> = (q.iter().enumerate())
                .map(|(k, qk)| match k {
                    0 => qk.clone(),
                    _ => (qk.iter().zip(&step[(k - 1) * n..k * n]))
                        .map(|(a, d)| a + d)
                        .collect(),
                })
                .collect();
            let next = self.sample_all(kin, &candidate, &goals);
            let next_cost = merit(&candidate, &next);
            if next_cost < cost - 1e-12 {
                let gain = (cost - next_cost) / cost.max(1e-12);
                (q, sampled, cost) = (candidate, next, next_cost);
                trust = (trust * 1.5).min(TRUST.0);
                if gain < 1e-5 && shortfall(&sampled) == 0.0 {
                    break;
                }
            } else {
                trust *= 0.5;
            }
        }
        (cost, q, sampled, rounds)
    }

    /// Every sample's error, Jacobian and near pairs at the configurations `q`.
    fn sample_all(
        &mut self,
        kin: &mut ArmKinematics,
        q: &[Vec<f64>],
        goals: &[Vector3<f64>],
    ) -> Vec<Sampled> {
        let n = self.start.len();
        (q.iter().zip(goals))
            .map(|(qk, goal)| {
                let mut jacobian = DMatrix::zeros(3, n);
                let pose = kin.evaluate(qk, false, &mut jacobian);
                let pairs = (self.clearance.measure(self.state, qk).iter())
                    .map(|p| (p.distance, p.keep, p.gradient.iter().copied().collect()))
                    .collect();
                Sampled {
                    goal: *goal,
                    error: pose.position - goal,
                    jacobian,
                    pairs,
                }
            })
            .collect()
    }
}

/// Whether a detour can be planned along `traj`: one task in the world, on a path that moves,
/// without a held orientation.
pub(crate) fn plannable(traj: &Trajectory) -> bool {
    let task = traj.first();
    traj.tasks.len() == 1
        && task.path().is_some()
        && !traj.holds_orientation()
        && !task.stands_still()
}

/// The local step along the samples from `start`: a few damped least-squares updates toward
/// each goal, each joint moving at most `reach` from the sample before, inside its range.
fn first_guess(
    kin: &mut ArmKinematics,
    start: &[f64],
    goals: &[Vector3<f64>],
    limits: &[(f64, f64)],
    reach: &[f64],
) -> Vec<Vec<f64>> {
    let n = start.len();
    let mut jacobian = DMatrix::zeros(3, n);
    let mut out = vec![start.to_vec()];
    for goal in &goals[1..] {
        let before = out.last().expect("the start").clone();
        let mut q = before.clone();
        for _ in 0..3 {
            let pose = kin.evaluate(&q, false, &mut jacobian);
            let e = goal - pose.position;
            let jjt = &jacobian * jacobian.transpose() + DMatrix::identity(3, 3) * 0.05f64.powi(2);
            let Some(inverse) = jjt.try_inverse() else {
                break;
            };
            let dq = jacobian.transpose() * (inverse * e);
            for j in 0..n {
                let v = (q[j] + dq[j]).clamp(before[j] - reach[j], before[j] + reach[j]);
                q[j] = v.clamp(limits[j].0, limits[j].1);
            }
        }
        out.push(q);
    }
    out
}

/// The second difference of joint `j` at sample `k` (1 ≤ k < last).
fn second_difference(q: &[Vec<f64>], k: usize, j: usize) -> f64 {
    q[k + 1][j] - 2.0 * q[k][j] + q[k - 1][j]
}

/// Every pair's shortfall from the distance the plan keeps (m), summed over the samples.
fn shortfall(sampled: &[Sampled]) -> f64 {
    (sampled.iter())
        .flat_map(|s| s.pairs.iter().map(|p| (p.1 + ROOM - p.0).max(0.0)))
        .sum()
}

/// The plan's true cost at `q`: distance from the path, roughness, and shortfall.
fn merit(q: &[Vec<f64>], sampled: &[Sampled]) -> f64 {
    let n = q[0].len();
    let off: f64 = sampled.iter().map(|s| s.error.norm_squared()).sum();
    let rough: f64 = (1..q.len() - 1)
        .flat_map(|k| (0..n).map(move |j| (k, j)))
        .map(|(k, j)| second_difference(q, k, j).powi(2))
        .sum();
    off + SMOOTHNESS * rough + SHORTFALL_COST * shortfall(sampled)
}

/// The round's cost in the steps of samples 1… (and the slacks after them, left out here):
/// the end effector's distance from each goal and each joint's second differences, both
/// linearised at `q`, as `½ xᵀPx + cᵀx` with `P`'s upper triangle.
fn cost(q: &[Vec<f64>], sampled: &[Sampled], size: usize) -> (CscMatrix<f64>, Vec<f64>) {
    let n = q[0].len();
    let last = q.len() - 1;
    let var = |k: usize, j: usize| (k - 1) * n + j;
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut c = vec![0.0; size];
    let mut upper = |i: usize, j: usize, v: f64| {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        pi.push(i);
        pj.push(j);
        pv.push(v);
    };
    // The end effector's distance from each goal, linearised.
    for k in 1..=last {
        let (jac, e) = (&sampled[k].jacobian, &sampled[k].error);
        let jtj = jac.transpose() * jac;
        let jte = jac.transpose() * e;
        for a in 0..n {
            c[var(k, a)] += 2.0 * jte[a];
            for b in a..n {
                upper(var(k, a), var(k, b), 2.0 * jtj[(a, b)]);
            }
            upper(var(k, a), var(k, a), 1e-6);
        }
    }
    // Smoothness: each joint's second differences (sample 0 fixed).
    for k in 1..last {
        for j in 0..n {
            let r = second_difference(q, k, j);
            let terms: Vec<(usize, f64)> = [(k - 1, 1.0), (k, -2.0), (k + 1, 1.0)]
                .into_iter()
                .filter(|&(s, _)| s >= 1)
                .map(|(s, w)| (var(s, j), w))
                .collect();
            for &(a, wa) in &terms {
                c[a] += 2.0 * SMOOTHNESS * r * wa;
                for &(b, wb) in &terms {
                    if a <= b {
                        upper(a, b, 2.0 * SMOOTHNESS * wa * wb);
                    }
                }
            }
        }
    }
    (CscMatrix::new_from_triplets(size, size, pi, pj, pv), c)
}

/// One round's QP: the steps of samples 1… (sample 0 is the start) and a slack per pair, the
/// cost linearised at `q` (quadratic in the steps), within `trust` of `q`.
fn solve_round(
    q: &[Vec<f64>],
    sampled: &[Sampled],
    limits: &[(f64, f64)],
    reach: &[f64],
    trust: f64,
) -> Option<Vec<f64>> {
    let n = q[0].len();
    let last = q.len() - 1;
    let var = |k: usize, j: usize| (k - 1) * n + j;
    let steps = last * n;
    let slacks: usize = sampled[1..].iter().map(|s| s.pairs.len()).sum();
    let size = steps + slacks;
    let (p, mut c) = cost(q, sampled, size);
    c[steps..].fill(SHORTFALL_COST);
    // Rows `a·x ≤ b`.
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = |entries: &[(usize, f64)], rhs: f64| {
        let r = b.len();
        for &(col, v) in entries {
            ai.push(r);
            aj.push(col);
            av.push(v);
        }
        b.push(rhs);
    };
    let mut slack = steps;
    for k in 1..=last {
        for (d, keep, gradient) in &sampled[k].pairs {
            // d + g·δ + s ≥ keep + ROOM, s ≥ 0.
            let mut entries: Vec<(usize, f64)> =
                (0..n).map(|j| (var(k, j), -gradient[j])).collect();
            entries.push((slack, -1.0));
            row(&entries, d - keep - ROOM);
            row(&[(slack, -1.0)], 0.0);
            slack += 1;
        }
        for j in 0..n {
            let (lo, hi) = limits[j];
            let x = q[k][j];
            row(&[(var(k, j), 1.0)], trust.min((hi - x).max(0.0)));
            row(&[(var(k, j), -1.0)], trust.min((x - lo).max(0.0)));
            // The speed limit between this sample and the one before.
            let gap = x - q[k - 1][j];
            let mut forward = vec![(var(k, j), 1.0)];
            let mut backward = vec![(var(k, j), -1.0)];
            if k > 1 {
                forward.push((var(k - 1, j), -1.0));
                backward.push((var(k - 1, j), 1.0));
            }
            row(&forward, (reach[j] - gap).max(0.0));
            row(&backward, (reach[j] + gap).max(0.0));
        }
    }
    let a = CscMatrix::new_from_triplets(b.len(), size, ai, aj, av);
    // A round's step needs no more than a few digits: the next round linearises again.
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-6)
        .tol_gap_rel(1e-6)
        .tol_feas(1e-6)
        .max_iter(60)
        .build()
        .ok()?;
    let cones = [NonnegativeConeT(b.len())];
    let mut solver = DefaultSolver::new(&p, &c, &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Some(solver.solution.x[..steps].to_vec())
        }
        _ => None,
    }
}
