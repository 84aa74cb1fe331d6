//! Branches of solutions along a path: which configurations follow a path the whole way in
//! joint space, inside the ranges, continuously and clear of the world. The approach before a
//! run ([`crate::sim::approach`]) chooses among them; placing a built-in trajectory on an
//! arm ([`crate::arm`]) asks whether there is one.
//!
//! A branch starts at a solution of the path's first point: the closed form on a UR-type arm
//! with a pose path, else static IK from [`SEEDS`] seeded configurations; a full-turn hinge in
//! every turn its range holds. It is followed by static IK seeded from the previous point,
//! every [`SAMPLE_SPACING`] of path time, and kept when every point converges, no joint steps
//! further between points than its speed limit allows or accelerates harder than its limit,
//! and no pair of the arm comes nearer than the loop lets it ([`Clearance::too_close`]: the
//! collision margin). Full-turn hinges are followed without their ranges, once per solution;
//! which turns stay inside the ranges is read off the followed path.

use std::f64::consts::TAU;

use nalgebra::DMatrix;

use crate::ik::{self, Kinematics, Pose, SolveOptions, Target};
use crate::kin::ArmKinematics;
use crate::linalg::smallest_singular_value;
use crate::mj::{Data, GeomId};
use crate::traj::Trajectory;
use crate::world::Clearance;

mod breaks;
pub use breaks::Break;

/// Path time (s) between the points a branch is followed at.
pub const SAMPLE_SPACING: f64 = 0.01;
/// Seeded static solves for the start solutions of an arm without a closed form.
pub const SEEDS: usize = 48;
/// Two solutions closer than this in every joint (rad or m) are one.
const SAME: f64 = 1e-3;
/// Joint-space spacing (rad or m, largest joint) of the overlap checks along a move.
const MOVE_CHECK: f64 = 0.01;
/// Iterations of the static solve from the start pose (the local solution).
const LOCAL_ITERATIONS: usize = 200;

/// The kinematics without the wrap of full-turn hinges, inside `limits`: a followed branch
/// must move as the arm does, continuously.
struct Unwrapped<'k> {
    kin: &'k mut ArmKinematics,
    limits: &'k [(f64, f64)],
}

impl Kinematics for Unwrapped<'_> {
    fn limits(&self) -> &[(f64, f64)] {
        self.limits
    }
    fn evaluate(&mut self, q: &[f64], rotation: bool, jacobian: &mut DMatrix<f64>) -> Pose {
        self.kin.evaluate(q, rotation, jacobian)
    }
}

/// A branch kept: its start configuration and the smallest singular value of the weighted
/// task Jacobian along it (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Kept {
    /// Where it starts (chain joints).
    pub start: Vec<f64>,
    /// Its smallest singular value (m).
    pub sigma: f64,
}

/// What [`Follower::survey`] found.
#[derive(Debug, Clone, Default)]
pub struct Survey {
    /// Start solutions found (before their turns).
    pub solutions: usize,
    /// The start solutions themselves, as solved (before their turns).
    pub starts: Vec<Vec<f64>>,
    /// Solutions followed along the path.
    pub followed: usize,
    /// The branches kept, each turn of a solution that stays inside the ranges.
    pub kept: Vec<Kept>,
    /// Where each solution broke, one line each.
    pub breaks: Vec<String>,
}

/// The chain joints a branch is followed on, in chain order.
#[derive(Debug, Clone)]
pub struct ChainJoints {
    /// Each one's speed limit (rad/s or m/s).
    pub speed: Vec<f64>,
    /// Each one's acceleration limit (rad/s² or m/s²).
    pub accel: Vec<f64>,
    /// Each one's name.
    pub names: Vec<String>,
}

/// Follows branches of one path on one arm.
pub struct Follower<'f, 'w> {
    kin: ArmKinematics,
    clearance: &'f mut Clearance<'w>,
    state: &'f Data<'f>,
    solver: Box<dyn ik::Solver>,
    opts: SolveOptions,
    traj: &'f Trajectory,
    times: Vec<f64>,
    limits: Vec<(f64, f64)>,
    /// The ranges with full-turn hinges' lifted.
    lifted: Vec<(f64, f64)>,
    hinges: Vec<bool>,
    speed: Vec<f64>,
    accel: Vec<f64>,
    names: Vec<String>,
}

impl<'f, 'w> Follower<'f, 'w> {
    /// A follower of `traj` over `duration` (s) for the arm `kin`, with the world as `state`
    /// has it measured by `clearance`; `joints` are the chain joints' speed and acceleration
    /// limits (a branch must keep them) and names (for the reports), `rotation_weight` the
    /// metres per radian of a pose path.
    pub fn new(
        kin: &ArmKinematics,
        clearance: &'f mut Clearance<'w>,
        state: &'f Data<'f>,
        traj: &'f Trajectory,
        duration: f64,
        rotation_weight: f64,
        joints: ChainJoints,
    ) -> Follower<'f, 'w> {
        let ChainJoints {
            speed,
            accel,
            names,
        } = joints;
        let limits = kin.limits().to_vec();
        let hinges = kin.periodic().to_vec();
        let lifted = limits
            .iter()
            .zip(hinges.iter().chain(std::iter::repeat(&false)))
            .map(|(&(lo, hi), &hinge)| match hinge && hi - lo >= TAU {
                true => (f64::NEG_INFINITY, f64::INFINITY),
                false => (lo, hi),
            })
            .collect();
        Follower {
            kin: kin.clone(),
            clearance,
            state,
            solver: ik::SolverOptions::for_static_ik(ik::SolverKind::Lm).build(),
            opts: SolveOptions {
                restarts: 0,
                rotation_weight,
                ..SolveOptions::default()
            },
            traj,
            times: sample_times(traj, duration),
            limits,
            lifted,
            hinges,
            speed,
            accel,
            names,
        }
    }

    /// The chain's joint ranges.
    pub fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    /// Chain joint `k`'s name.
    pub fn joint_name(&self, k: usize) -> &str {
        &self.names[k]
    }

    /// The branch the local step takes from `start`: where static IK goes from there, inside
    /// the ranges, without wrapping. Where it starts when it is kept; else where it breaks.
    pub fn local(&mut self, start: &[f64]) -> Result<Vec<f64>, String> {
        let first = self.traj.target(0.0);
        let limits = self.limits.clone();
        let Some(q) = self.solve(&first, start, &limits, LOCAL_ITERATIONS) else {
            return Err(
                "at t = 0.00 s: static IK from the start pose does not reach the path inside the ranges"
                    .into(),
            );
        };
        self.follow_path(&q, &limits)
            .map(|_| q)
            .map_err(|b| b.to_string())
    }

    /// Every branch from the path's start solutions; with `first_only`, up to the first kept.
    pub fn survey(&mut self, first_only: bool) -> Survey {
        let first = self.traj.target(0.0);
        let solutions = self.start_solutions(&first);
        let mut survey = Survey {
            solutions: solutions.len(),
            starts: solutions.clone(),
            ..Survey::default()
        };
        let (limits, lifted) = (self.limits.clone(), self.lifted.clone());
        for q0 in &solutions {
            if first_only && !survey.kept.is_empty() {
                break;
            }
            survey.followed += 1;
            let (path, sigma) = match self.follow_path(q0, &lifted) {
                Ok(followed) => followed,
                Err(b) => {
                    survey
                        .breaks
                        .push(format!("branch from ({}) breaks {b}", format_q(q0)));
                    continue;
                }
            };
            let mut outside: Option<(f64, usize)> = None;
            let before = survey.kept.len();
            for offsets in turns(q0, &limits, &self.hinges) {
                match path_outside(&path, &offsets, &limits, &self.times) {
                    None => survey.kept.push(Kept {
                        start: q0.iter().zip(&offsets).map(|(q, o)| q + o).collect(),
                        sigma,
                    }),
                    Some(at) => {
                        outside = Some(outside.map_or(at, |o| if at.0 > o.0 { at } else { o }))
                    }
                }
            }
            if survey.kept.len() == before {
                let why = match outside {
                    Some((t, k)) => format!(
                        "in no turn stays inside the ranges: joint {} leaves its range at t = {t:.2} s",
                        self.names[k]
                    ),
                    None => "in no turn starts inside the ranges".into(),
                };
                survey
                    .breaks
                    .push(format!("branch from ({}) {why}", format_q(q0)));
            }
        }
        survey
    }

    /// Whether the path has a branch: the local one from `start`, else any; `Err` gives where
    /// the local one and the first few others break.
    pub fn has_branch(&mut self, start: &[f64]) -> Result<(), Vec<String>> {
        let local = match self.local(start) {
            Ok(_) => return Ok(()),
            Err(why) => format!("the local step's branch breaks {why}"),
        };
        let survey = self.survey(true);
        if survey.kept.is_empty() {
            Err(std::iter::once(local).chain(survey.breaks).collect())
        } else {
            Ok(())
        }
    }

    /// The closest pair at `q` nearer than the loop lets it come, if any
    /// ([`Clearance::too_close`]): a branch through there would be held back.
    pub fn too_close(&mut self, q: &[f64]) -> Option<([GeomId; 2], f64)> {
        self.clearance.too_close(self.state, q)
    }

    /// The closest pair at `q` too close, as a break at path time `t`.
    fn too_close_at(&mut self, q: &[f64], t: f64) -> Option<Break> {
        let (geoms, distance) = self.too_close(q)?;
        Some(Break::Overlap {
            t,
            pair: self.clearance.world().report(geoms, distance, t),
        })
    }

    /// Static IK for `target` from `seed` inside `limits` without wrapping, at most
    /// `iterations`; the solution when it converges.
    fn solve(
        &mut self,
        target: &Target,
        seed: &[f64],
        limits: &[(f64, f64)],
        iterations: usize,
    ) -> Option<Vec<f64>> {
        let mut kin = Unwrapped {
            kin: &mut self.kin,
            limits,
        };
        let opts = SolveOptions {
            max_iters: iterations,
            ..self.opts.clone()
        };
        ik::solve(&mut kin, self.solver.as_ref(), target, seed, &opts)
            .ok()
            .filter(|s| s.converged)
            .map(|s| s.qpos)
    }

    /// Follows the branch that starts at `q0` along the path inside `limits`: the
    /// configuration at every sample time, and the smallest singular value of the weighted
    /// task Jacobian along it (m).
    fn follow_path(
        &mut self,
        q0: &[f64],
        limits: &[(f64, f64)],
    ) -> Result<(Vec<Vec<f64>>, f64), Break> {
        let mut q = q0.to_vec();
        let mut previous_t = 0.0;
        let rows = if self.traj.first().orientation.is_some() {
            6
        } else {
            3
        };
        let mut jacobian = DMatrix::zeros(rows, q.len());
        let mut sigma = f64::INFINITY;
        let mut path: Vec<Vec<f64>> = Vec::with_capacity(self.times.len());
        // Whether the goal moved smoothly over the interval before this one.
        let mut smooth_before = true;
        for &t in &self.times.clone() {
            let target = self.traj.target(t);
            let mut kin = Unwrapped {
                kin: &mut self.kin,
                limits,
            };
            let s = ik::solve(&mut kin, self.solver.as_ref(), &target, &q, &self.opts).map_err(
                |_| Break::Unsolved {
                    t,
                    error: f64::NAN,
                    joint_at_range: None,
                },
            )?;
            if !s.converged {
                let joint_at_range = s
                    .qpos
                    .iter()
                    .zip(limits)
                    .position(|(v, (lo, hi))| *v <= lo + 1e-6 || *v >= hi - 1e-6)
                    .map(|k| self.names[k].clone());
                return Err(Break::Unsolved {
                    t,
                    error: s.position_error,
                    joint_at_range,
                });
            }
            let dt = (t - previous_t).max(SAMPLE_SPACING);
            // A corner of a linear waypoint path is a velocity step of the goal itself, which
            // the loop's limits smooth: no acceleration is judged over the two intervals
            // around it.
            let (now, then) = (self.traj.motion(t), self.traj.motion(previous_t));
            let explained = (now.acceleration.norm() + then.acceleration.norm()) * dt;
            let smooth_now = (now.velocity - then.velocity).norm() <= 2.0 * explained + 1e-9;
            let smooth = smooth_now && smooth_before;
            smooth_before = smooth_now;
            for (k, (a, b)) in q.iter().zip(&s.qpos).enumerate() {
                let allowed = finite_or(self.speed[k], 1.0) * dt + 1e-4;
                if (b - a).abs() > allowed && t > 0.0 {
                    return Err(Break::Jump {
                        t,
                        joint: self.names[k].clone(),
                        step: (b - a).abs(),
                    });
                }
                // The acceleration from the last three points (equally spaced but at the end).
                if let Some(before) = path
                    .len()
                    .checked_sub(2)
                    .map(|i| &path[i])
                    .filter(|_| smooth)
                {
                    let accel = ((b - a) / dt - (a - before[k]) / SAMPLE_SPACING) / dt;
                    if accel.abs() > finite_or(self.accel[k], 5.0) * 1.01 + 1e-2 {
                        return Err(Break::TooFast {
                            t,
                            joint: self.names[k].clone(),
                            accel: accel.abs(),
                        });
                    }
                }
            }
            q = s.qpos;
            if let Some(close) = self.too_close_at(&q, t) {
                return Err(close);
            }
            self.kin.evaluate(&q, rows == 6, &mut jacobian);
            if rows == 6 {
                jacobian.rows_mut(3, 3).scale_mut(self.opts.rotation_weight);
            }
            sigma = sigma.min(smallest_singular_value(&jacobian));
            path.push(q.clone());
            previous_t = t;
        }
        Ok((path, sigma))
    }

    /// Whether the straight joint-space line from `a` to `b` is free of overlaps.
    pub fn line_is_free(&mut self, a: &[f64], b: &[f64]) -> bool {
        let span = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let n = (span / MOVE_CHECK).ceil().max(1.0) as usize;
        let mut q = a.to_vec();
        (0..=n).all(|i| {
            let s = i as f64 / n as f64;
            for (k, v) in q.iter_mut().enumerate() {
                *v = a[k] + (b[k] - a[k]) * s;
            }
            self.too_close(&q).is_none()
        })
    }

    /// The solutions at `first`: the closed form's on a UR-type arm with a pose goal, else the
    /// converged ends of static IK (inside `limits`) from seeded configurations.
    fn start_solutions(&mut self, first: &Target) -> Vec<Vec<f64>> {
        let limits = self.lifted.clone();
        let limits = &limits[..];
        let kin = &mut self.kin;
        if let Some(orientation) = first.orientation {
            if let Ok(arm) = ik::ur::UrArm::recognise(kin) {
                let pose = Pose {
                    position: first.position,
                    orientation,
                };
                return arm
                    .solve(&pose)
                    .solutions
                    .iter()
                    .map(|q| q.to_vec())
                    .filter(|q| {
                        let p = kin.pose(q);
                        (p.position - pose.position).norm() < 1e-6
                    })
                    .collect();
            }
        }
        let mut found: Vec<Vec<f64>> = Vec::new();
        for seed in 0..SEEDS {
            let q: Vec<f64> = limits
                .iter()
                .enumerate()
                .map(|(j, &(lo, hi))| {
                    let f = (0.5
                        + 0.618_033_988_75 * (seed as f64 + 1.0) * (1.0 + 0.37 * j as f64))
                        .fract();
                    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                        (lo, hi)
                    } else {
                        (-std::f64::consts::PI, std::f64::consts::PI)
                    };
                    lo + (hi - lo) * f
                })
                .collect();
            if let Some(s) = self.solve(first, &q, limits, self.opts.max_iters) {
                if !found.iter().any(|f| same(f, &s)) {
                    found.push(s);
                }
            }
        }
        found
    }
}

/// The first time (s) and joint at which `path` shifted by `offsets` leaves `limits`, if it
/// does.
fn path_outside(
    path: &[Vec<f64>],
    offsets: &[f64],
    limits: &[(f64, f64)],
    times: &[f64],
) -> Option<(f64, usize)> {
    path.iter().zip(times).find_map(|(q, &t)| {
        q.iter()
            .zip(offsets)
            .zip(limits)
            .position(|((v, o), &(lo, hi))| !(lo - 1e-9..=hi + 1e-9).contains(&(v + o)))
            .map(|k| (t, k))
    })
}

/// The path times a branch is checked at: every [`SAMPLE_SPACING`] and the end (the start
/// alone for a fixed goal).
fn sample_times(traj: &Trajectory, duration: f64) -> Vec<f64> {
    if traj.first().stands_still() {
        return vec![0.0];
    }
    let n = (duration / SAMPLE_SPACING).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| (k as f64 * SAMPLE_SPACING).min(duration))
        .collect()
}

fn same(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < SAME)
}

/// `q` as the reports print it: three decimals, comma-separated.
pub fn format_q(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{v:.3}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The whole-turn offsets that put `q` inside `limits`: every turn a full-turn hinge's range
/// holds, 0 for other joints (none when a joint is outside its range).
fn turns(q: &[f64], limits: &[(f64, f64)], hinges: &[bool]) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::with_capacity(q.len())];
    for (k, (&x, &(lo, hi))) in q.iter().zip(limits).enumerate() {
        let inside = |v: f64| (lo - 1e-9..=hi + 1e-9).contains(&v);
        let options: Vec<f64> = match hinges.get(k) {
            Some(true) if hi - lo >= TAU => (-3..=3)
                .map(|i| i as f64 * TAU)
                .filter(|o| inside(x + o))
                .collect(),
            _ if inside(x) => vec![0.0],
            _ => Vec::new(),
        };
        out = out
            .into_iter()
            .flat_map(|prefix| {
                options.iter().map(move |&v| {
                    let mut p = prefix.clone();
                    p.push(v);
                    p
                })
            })
            .collect();
    }
    out
}

/// `v` when it is a positive finite limit, else `fallback`.
pub(crate) fn finite_or(v: f64, fallback: f64) -> f64 {
    if v.is_finite() && v > 0.0 {
        v
    } else {
        fallback
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turns_lists_every_whole_turn_a_range_holds() {
        let limits = [(-TAU, TAU), (-1.0, 1.0)];
        let all = turns(&[0.5, 0.2], &limits, &[true, true]);
        assert_eq!(all.len(), 2);
        assert!(all
            .iter()
            .any(|o| (o[0] + TAU).abs() < 1e-12 && o[1] == 0.0));
        assert!(turns(&[0.5, 2.0], &limits, &[true, false]).is_empty());
    }
}
