//! Where the path starts in joint space, and how the arm gets there (`--approach plan`).
//!
//! A local step from the start pose takes whichever solution is downhill, and that one may
//! run into a range end further along the path (the trap of the pose circle on a UR5e, whose
//! wrist 1 heads for +2π). Before the run the planner:
//! 1. lists the solutions at the path's start: the closed form on a UR-type arm with a pose
//!    path, else static IK from seeded configurations, each full-turn hinge in every turn
//!    its range holds; and the solution static IK reaches from the start pose (the local one);
//! 2. follows them along the whole path, nearest first in travel time from the start pose, by
//!    static IK seeded from the previous point ([`SAMPLE_SPACING`] apart): a branch is kept
//!    when every point converges, no joint steps further than twice its speed limit allows
//!    between points, and no pair of the arm overlaps ([`Clearance`], the same pairs the loop
//!    keeps clear);
//! 3. takes the first branch kept. When it is the local one the loop tracks directly, as with
//!    `--approach direct`; otherwise the run begins with a joint-space move to the branch's
//!    start at 90% of the speed and acceleration limits, straight when that line is free of
//!    overlaps, else through one sampled via configuration. The path's clock starts when
//!    the move ends.

use std::f64::consts::TAU;

use nalgebra::DMatrix;

use super::control::{RateLimits, SINGULAR_BELOW};
use crate::ik::{self, Kinematics, Pose, SolveOptions, Target};
use crate::kin::ArmKinematics;
use crate::linalg::smallest_singular_value;
use crate::mj::{Data, GeomId};
use crate::traj::Trajectory;
use crate::world::{Clearance, PairReport};

/// How a run gets onto its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ApproachMode {
    /// Choose the branch that stays in range and free of overlaps along the whole path, and
    /// move there in joint space first when the local step would not get onto it.
    #[default]
    Plan,
    /// Track from the start pose with the local step alone.
    Direct,
}

impl ApproachMode {
    /// Both modes, in the order `--help` lists them.
    pub const ALL: [ApproachMode; 2] = [ApproachMode::Plan, ApproachMode::Direct];

    /// The name users type.
    pub fn name(self) -> &'static str {
        match self {
            ApproachMode::Plan => "plan",
            ApproachMode::Direct => "direct",
        }
    }
}

impl std::str::FromStr for ApproachMode {
    type Err = String;
    fn from_str(s: &str) -> Result<ApproachMode, String> {
        ApproachMode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown approach {s:?} (plan, direct)"))
    }
}

/// Path time (s) between the points a branch is followed at.
pub const SAMPLE_SPACING: f64 = 0.01;
/// Most branches followed before the planner gives up.
const MOST_FOLLOWED: usize = 48;
/// Seeded static solves for the start solutions of an arm without a closed form.
const SEEDS: usize = 48;
/// Two solutions closer than this in every joint (rad or m) are one.
const SAME: f64 = 1e-3;
/// Fraction of the speed and acceleration limits the approach moves at.
const LIMIT_FRACTION: f64 = 0.9;
/// Joint-space spacing (rad or m, largest joint) of the overlap checks along a move.
const MOVE_CHECK: f64 = 0.01;
/// Via configurations tried when the straight move overlaps.
const VIA_TRIES: usize = 400;

/// Where a followed branch leaves the conditions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Break {
    /// Static IK did not converge at path time `t`: the branch ran into a range end (or out
    /// of reach) there.
    Unsolved {
        /// Path time (s).
        t: f64,
        /// Position error left (m).
        error: f64,
        /// The chain joint at its range end then, if one was.
        joint_at_range: Option<String>,
    },
    /// A joint moved further than its speed allows between two points: the branch flips.
    Jump {
        /// Path time (s).
        t: f64,
        /// The chain joint.
        joint: String,
        /// Its step (rad or m).
        step: f64,
    },
    /// A pair of the arm overlaps.
    Overlap {
        /// Path time (s).
        t: f64,
        /// The pair.
        pair: PairReport,
    },
}

impl std::fmt::Display for Break {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Break::Unsolved {
                t,
                error,
                joint_at_range: Some(j),
            } => write!(
                f,
                "at t = {t:.2} s joint {j} is at its range end, {:.2} mm from the path",
                error * 1e3
            ),
            Break::Unsolved { t, error, .. } => write!(
                f,
                "at t = {t:.2} s static IK stays {:.2} mm from the path",
                error * 1e3
            ),
            Break::Jump { t, joint, step } => {
                write!(
                    f,
                    "at t = {t:.2} s joint {joint} jumps {step:.3} between points"
                )
            }
            Break::Overlap { t, pair } => write!(
                f,
                "at t = {t:.2} s {} ({}) and {} ({}) overlap by {:.2} mm",
                pair.geoms[0],
                pair.bodies[0],
                pair.geoms[1],
                pair.bodies[1],
                -pair.distance * 1e3
            ),
        }
    }
}

/// A joint-space move through waypoints, each segment a straight line timed by one
/// trapezoidal profile that keeps every joint within its speed and acceleration limit.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMove {
    segments: Vec<Segment>,
}

#[derive(Debug, Clone, PartialEq)]
struct Segment {
    from: Vec<f64>,
    to: Vec<f64>,
    profile: Trapezoid,
}

/// A trapezoidal profile of a unit distance: `speed` and `accel` are the path parameter's.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Trapezoid {
    speed: f64,
    accel: f64,
    /// Time at full speed reached (s), and the whole duration (s).
    ramp: f64,
    duration: f64,
}

impl Trapezoid {
    /// The fastest unit move with parameter speed ≤ `speed` and acceleration ≤ `accel`.
    fn new(speed: f64, accel: f64) -> Trapezoid {
        if speed * speed >= accel {
            // The speed limit is never reached: accelerate half way, brake the other half.
            let ramp = (1.0 / accel).sqrt();
            Trapezoid {
                speed: accel * ramp,
                accel,
                ramp,
                duration: 2.0 * ramp,
            }
        } else {
            let ramp = speed / accel;
            Trapezoid {
                speed,
                accel,
                ramp,
                duration: 1.0 / speed + ramp,
            }
        }
    }

    /// The parameter, its speed and its acceleration at time `t`.
    fn at(&self, t: f64) -> (f64, f64, f64) {
        let t = t.clamp(0.0, self.duration);
        let (a, v, r) = (self.accel, self.speed, self.ramp);
        if t < r {
            (0.5 * a * t * t, a * t, a)
        } else if t <= self.duration - r {
            (0.5 * a * r * r + v * (t - r), v, 0.0)
        } else {
            let left = self.duration - t;
            (1.0 - 0.5 * a * left * left, a * left, -a)
        }
    }
}

impl Segment {
    fn new(from: &[f64], to: &[f64], rates: &RateLimits) -> Segment {
        let mut speed = f64::INFINITY;
        let mut accel = f64::INFINITY;
        for (k, (a, b)) in from.iter().zip(to).enumerate() {
            let d = (b - a).abs();
            if d > 0.0 {
                speed = speed.min(LIMIT_FRACTION * finite_or(rates.velocity[k], 1.0) / d);
                accel = accel.min(LIMIT_FRACTION * finite_or(rates.acceleration[k], 5.0) / d);
            }
        }
        let profile = if speed.is_finite() {
            Trapezoid::new(speed, accel)
        } else {
            Trapezoid::new(1.0, 1.0).scaled_to_zero()
        };
        Segment {
            from: from.to_vec(),
            to: to.to_vec(),
            profile,
        }
    }
}

impl Trapezoid {
    /// A move of no distance: no time.
    fn scaled_to_zero(self) -> Trapezoid {
        Trapezoid {
            ramp: 0.0,
            duration: 0.0,
            ..self
        }
    }
}

fn finite_or(v: f64, fallback: f64) -> f64 {
    if v.is_finite() && v > 0.0 {
        v
    } else {
        fallback
    }
}

impl JointMove {
    /// The move through `points` (the first is where it starts).
    pub fn through(points: &[Vec<f64>], rates: &RateLimits) -> JointMove {
        JointMove {
            segments: points
                .windows(2)
                .map(|w| Segment::new(&w[0], &w[1], rates))
                .collect(),
        }
    }

    /// How long the move takes (s).
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s.profile.duration).sum()
    }

    /// Whether the move goes through a via configuration.
    pub fn has_via(&self) -> bool {
        self.segments.len() > 1
    }

    /// The configuration, velocity and acceleration at time `t` (from the move's start) into
    /// the three buffers; the end configuration at rest after the move.
    pub fn sample(&self, mut t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let last = self.segments.len() - 1;
        for (i, seg) in self.segments.iter().enumerate() {
            if t <= seg.profile.duration || i == last {
                let (s, sd, sdd) = seg.profile.at(t);
                let at_rest = t >= seg.profile.duration;
                for k in 0..q.len() {
                    let d = seg.to[k] - seg.from[k];
                    q[k] = if at_rest {
                        seg.to[k]
                    } else {
                        seg.from[k] + d * s
                    };
                    qd[k] = if at_rest { 0.0 } else { d * sd };
                    qdd[k] = if at_rest { 0.0 } else { d * sdd };
                }
                return;
            }
            t -= seg.profile.duration;
        }
    }

    /// The end configuration.
    pub fn end(&self) -> &[f64] {
        &self.segments.last().expect("a move has a segment").to
    }
}

/// What the planner found, for summary.json and `-v`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlanReport {
    /// `plan` or `direct`.
    pub mode: ApproachMode,
    /// Duration of the joint-space move before the path (s, whole ticks); 0 when the loop
    /// tracks from the start pose.
    pub duration_s: f64,
    /// Whether a branch was found that stays in range and free of overlaps along the path.
    pub branch_found: bool,
    /// Whether that branch is the one the local step reaches from the start pose (then no
    /// move is made).
    pub local: bool,
    /// Whether the move goes through a via configuration (the straight move overlaps).
    pub via: bool,
    /// The branch's start configuration (chain joints), when a move is made.
    pub branch_start: Option<Vec<f64>>,
    /// Start solutions found, and branches followed.
    pub solutions: usize,
    /// Branches followed along the path.
    pub followed: usize,
    /// Where the local branch breaks, when it does.
    pub local_break: Option<String>,
    /// Where each followed branch broke, nearest first (for `-v`).
    #[serde(skip)]
    pub breaks: Vec<String>,
}

impl PlanReport {
    /// The report of `--approach direct`: nothing planned.
    pub fn direct() -> PlanReport {
        PlanReport {
            mode: ApproachMode::Direct,
            duration_s: 0.0,
            branch_found: false,
            local: true,
            via: false,
            branch_start: None,
            solutions: 0,
            followed: 0,
            local_break: None,
            breaks: Vec::new(),
        }
    }
}

/// What the loop needs from the planner: the move (none to track directly) and the report.
pub struct Plan {
    /// The joint-space move before the path, when one is made.
    pub approach: Option<JointMove>,
    /// What was found.
    pub report: PlanReport,
}

/// The inputs of a plan.
pub struct Planning<'a, 'w> {
    /// The arm's kinematics (a copy is used).
    pub kin: &'a ArmKinematics,
    /// The loop's own clearance (already told the start pose's overlaps).
    pub clearance: &'a mut Clearance<'w>,
    /// The world as the start pose has it (the geoms off the chain).
    pub state: &'a Data<'a>,
    /// The path.
    pub traj: &'a Trajectory,
    /// The path's duration (s).
    pub duration: f64,
    /// Metres per radian of a pose path's rotation rows.
    pub rotation_weight: f64,
    /// The targets' limits.
    pub rates: &'a RateLimits,
    /// The chain's start configuration.
    pub start: &'a [f64],
    /// The chain joints' names, for the reports.
    pub joint_names: Vec<String>,
}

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

/// A start configuration of a branch kept, with the move's time to it and the branch's
/// smallest singular value (m).
struct Kept {
    start: Vec<f64>,
    travel: f64,
    sigma: f64,
}

impl Planning<'_, '_> {
    /// Plans the approach.
    pub fn plan(self) -> Plan {
        let mut kin = self.kin.clone();
        let limits = kin.limits().to_vec();
        let hinges = kin.periodic().to_vec();
        // Full-turn hinges are followed without their ranges: every turn of a branch moves
        // alike, and which turns stay inside the ranges is read off the followed path.
        let lifted: Vec<(f64, f64)> = limits
            .iter()
            .zip(hinges.iter().chain(std::iter::repeat(&false)))
            .map(|(&(lo, hi), &hinge)| match hinge && hi - lo >= TAU {
                true => (f64::NEG_INFINITY, f64::INFINITY),
                false => (lo, hi),
            })
            .collect();
        let opts = SolveOptions {
            restarts: 0,
            rotation_weight: self.rotation_weight,
            ..SolveOptions::default()
        };
        let solver = ik::SolverOptions::for_static_ik(ik::SolverKind::Lm).build();
        let first = self.traj.target(0.0);
        let mut report = PlanReport {
            mode: ApproachMode::Plan,
            ..PlanReport::direct()
        };
        let travel = |q: &[f64]| {
            JointMove::through(&[self.start.to_vec(), q.to_vec()], self.rates).duration()
        };
        let mut follower = Follower {
            kin: &mut kin,
            clearance: self.clearance,
            state: self.state,
            solver: solver.as_ref(),
            opts: &opts,
            traj: self.traj,
            times: sample_times(self.duration),
            rates: self.rates,
            names: &self.joint_names,
        };
        // The local branch needs nothing else: taking it is what `direct` does.
        let local = follower.solve(&first, self.start, &limits, 200);
        if local.is_none() {
            report.local_break = Some(
                "at t = 0.00 s: static IK from the start pose does not reach the path inside the ranges"
                    .into(),
            );
        }
        if let Some(q) = &local {
            report.followed += 1;
            match follower.follow(q, &limits) {
                Ok(_) => {
                    report.branch_found = true;
                    return Plan {
                        approach: None,
                        report,
                    };
                }
                Err(b) => report.local_break = Some(b.to_string()),
            }
        }
        let solutions = start_solutions(&mut follower, &first, &lifted);
        report.solutions = solutions.len();
        let mut kept: Vec<Kept> = Vec::new();
        for q0 in &solutions {
            report.followed += 1;
            let (path, sigma) = match follower.follow_path(q0, &lifted) {
                Ok(followed) => followed,
                Err(b) => {
                    report
                        .breaks
                        .push(format!("branch from ({}) breaks {b}", format_q(q0)));
                    continue;
                }
            };
            let mut outside: Option<(f64, usize)> = None;
            let before = kept.len();
            for offsets in turns(q0, &limits, &hinges) {
                match path_outside(&path, &offsets, &limits, &follower.times) {
                    None => {
                        let start: Vec<f64> = q0.iter().zip(&offsets).map(|(q, o)| q + o).collect();
                        kept.push(Kept {
                            travel: travel(&start),
                            start,
                            sigma,
                        });
                    }
                    Some(at) => {
                        outside = Some(outside.map_or(at, |o| if at.0 > o.0 { at } else { o }))
                    }
                }
            }
            if kept.len() == before {
                let why = match outside {
                    Some((t, k)) => format!(
                        "in no turn stays inside the ranges: joint {} leaves its range at t = {t:.2} s",
                        self.joint_names[k]
                    ),
                    None => "in no turn starts inside the ranges".into(),
                };
                report
                    .breaks
                    .push(format!("branch from ({}) {why}", format_q(q0)));
            } else if sigma < SINGULAR_BELOW {
                report.breaks.push(format!(
                    "branch from ({}) passes {:.1} mm from a singularity (σ < {SINGULAR_BELOW} m), so the loop's step damps there",
                    format_q(q0),
                    sigma * 1e3
                ));
            }
        }
        // The nearest in travel time, preferring those that stay clear of the singularities
        // where the loop's step adds damping (and lags).
        kept.sort_by(|a, b| {
            (a.sigma < SINGULAR_BELOW)
                .cmp(&(b.sigma < SINGULAR_BELOW))
                .then(a.travel.total_cmp(&b.travel))
        });
        for k in kept.iter().take(MOST_FOLLOWED) {
            let Some(route) = follower.route(self.start, &k.start, &limits) else {
                report.breaks.push(format!(
                    "branch from ({}): no move there free of overlaps found",
                    format_q(&k.start)
                ));
                continue;
            };
            let approach = JointMove::through(&route, self.rates);
            report.branch_found = true;
            report.local = false;
            report.via = approach.has_via();
            report.duration_s = approach.duration();
            report.branch_start = Some(k.start.clone());
            return Plan {
                approach: Some(approach),
                report,
            };
        }
        Plan {
            approach: None,
            report,
        }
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

/// The path times a branch is checked at: every [`SAMPLE_SPACING`] and the end.
fn sample_times(duration: f64) -> Vec<f64> {
    let n = (duration / SAMPLE_SPACING).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| (k as f64 * SAMPLE_SPACING).min(duration))
        .collect()
}

fn same(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < SAME)
}

fn format_q(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{v:.3}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The solutions at `first`: the closed form's on a UR-type arm with a pose goal, else the
/// converged ends of static IK (inside `limits`) from seeded configurations.
fn start_solutions(
    follower: &mut Follower<'_, '_>,
    first: &Target,
    limits: &[(f64, f64)],
) -> Vec<Vec<f64>> {
    let kin = &mut *follower.kin;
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
                let f = (0.5 + 0.618_033_988_75 * (seed as f64 + 1.0) * (1.0 + 0.37 * j as f64))
                    .fract();
                let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                    (lo, hi)
                } else {
                    (-std::f64::consts::PI, std::f64::consts::PI)
                };
                lo + (hi - lo) * f
            })
            .collect();
        if let Some(s) = follower.solve(first, &q, limits, follower.opts.max_iters) {
            if !found.iter().any(|f| same(f, &s)) {
                found.push(s);
            }
        }
    }
    found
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

/// Follows branches along the path and checks moves between configurations.
struct Follower<'f, 'w> {
    kin: &'f mut ArmKinematics,
    clearance: &'f mut Clearance<'w>,
    state: &'f Data<'f>,
    solver: &'f dyn ik::Solver,
    opts: &'f SolveOptions,
    traj: &'f Trajectory,
    times: Vec<f64>,
    rates: &'f RateLimits,
    names: &'f [String],
}

impl Follower<'_, '_> {
    /// The first overlap at `q`, if any.
    fn overlap(&mut self, q: &[f64]) -> Option<([GeomId; 2], f64)> {
        self.clearance
            .measure(self.state, q)
            .first()
            .filter(|p| p.distance < 0.0)
            .map(|p| (p.geoms, p.distance))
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
            kin: self.kin,
            limits,
        };
        let opts = SolveOptions {
            max_iters: iterations,
            ..self.opts.clone()
        };
        ik::solve(&mut kin, self.solver, target, seed, &opts)
            .ok()
            .filter(|s| s.converged)
            .map(|s| s.qpos)
    }

    /// Follows the branch that starts at `q0` along the path inside `limits`; returns its
    /// smallest singular value (m).
    fn follow(&mut self, q0: &[f64], limits: &[(f64, f64)]) -> Result<f64, Break> {
        self.follow_path(q0, limits).map(|(_, sigma)| sigma)
    }

    /// As [`Follower::follow`], with the configuration at every sample time.
    fn follow_path(
        &mut self,
        q0: &[f64],
        limits: &[(f64, f64)],
    ) -> Result<(Vec<Vec<f64>>, f64), Break> {
        let mut q = q0.to_vec();
        let mut previous_t = 0.0;
        let rows = if self.traj.orientation.is_some() {
            6
        } else {
            3
        };
        let mut jacobian = DMatrix::zeros(rows, q.len());
        let mut sigma = f64::INFINITY;
        let mut path = Vec::with_capacity(self.times.len());
        for &t in &self.times.clone() {
            let target = self.traj.target(t);
            let mut kin = Unwrapped {
                kin: self.kin,
                limits,
            };
            let s = ik::solve(&mut kin, self.solver, &target, &q, self.opts).map_err(|_| {
                Break::Unsolved {
                    t,
                    error: f64::NAN,
                    joint_at_range: None,
                }
            })?;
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
            for (k, (a, b)) in q.iter().zip(&s.qpos).enumerate() {
                let allowed = 2.0 * finite_or(self.rates.velocity[k], 1.0) * dt + 1e-3;
                if (b - a).abs() > allowed && t > 0.0 {
                    return Err(Break::Jump {
                        t,
                        joint: self.names[k].clone(),
                        step: (b - a).abs(),
                    });
                }
            }
            q = s.qpos;
            if let Some((geoms, distance)) = self.overlap(&q) {
                return Err(Break::Overlap {
                    t,
                    pair: self.clearance.world().report(geoms, distance, t),
                });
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
    fn line_is_free(&mut self, a: &[f64], b: &[f64]) -> bool {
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
            self.overlap(&q).is_none()
        })
    }

    /// The waypoints of a move from `from` to `to` free of overlaps: straight, or through the
    /// via configuration (of [`VIA_TRIES`] seeded ones inside the ranges) with the shortest
    /// move; `None` when none is free.
    fn route(&mut self, from: &[f64], to: &[f64], limits: &[(f64, f64)]) -> Option<Vec<Vec<f64>>> {
        if self.line_is_free(from, to) {
            return Some(vec![from.to_vec(), to.to_vec()]);
        }
        let mut best: Option<(f64, Vec<f64>)> = None;
        let mut rng = 0x5EED_u64;
        for _ in 0..VIA_TRIES {
            let via: Vec<f64> = limits
                .iter()
                .zip(from.iter().zip(to))
                .map(|(&(lo, hi), (a, b))| {
                    // Around the straight move's middle, up to a radian (or half the range) off.
                    rng = rng
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let u = (rng >> 11) as f64 / (1u64 << 53) as f64;
                    let reach = if lo.is_finite() && hi.is_finite() {
                        (0.5 * (hi - lo)).min(1.5)
                    } else {
                        1.5
                    };
                    (0.5 * (a + b) + (2.0 * u - 1.0) * reach).clamp(lo, hi)
                })
                .collect();
            let time = JointMove::through(&[from.to_vec(), via.clone(), to.to_vec()], self.rates)
                .duration();
            if best.as_ref().is_some_and(|b| b.0 <= time) {
                continue;
            }
            if self.overlap(&via).is_none()
                && self.line_is_free(from, &via)
                && self.line_is_free(&via, to)
            {
                best = Some((time, via));
            }
        }
        best.map(|(_, via)| vec![from.to_vec(), via, to.to_vec()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trapezoid_covers_its_unit_distance_within_its_limits() {
        for (v, a) in [(1.0, 1.0), (0.2, 5.0), (10.0, 0.5)] {
            let p = Trapezoid::new(v, a);
            let (s, sd, _) = p.at(p.duration);
            assert!(
                (s - 1.0).abs() < 1e-12 && sd.abs() < 1e-12,
                "{v} {a}: {s} {sd}"
            );
            let mut previous = 0.0;
            for i in 0..=1000 {
                let (s, sd, sdd) = p.at(p.duration * i as f64 / 1000.0);
                assert!(sd <= v + 1e-12 && sdd.abs() <= a + 1e-12);
                assert!(s >= previous - 1e-15);
                previous = s;
            }
        }
    }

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

    #[test]
    fn a_move_ends_at_rest_where_it_was_sent() {
        let rates = RateLimits {
            velocity: vec![1.0, 2.0],
            acceleration: vec![4.0, 4.0],
        };
        let m = JointMove::through(&[vec![0.0, 0.0], vec![0.5, 0.5], vec![1.0, -1.0]], &rates);
        let (mut q, mut qd, mut qdd) = (vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]);
        let steps = 2000;
        let mut last = vec![0.0, 0.0];
        for i in 0..=steps {
            let t = m.duration() * i as f64 / steps as f64;
            m.sample(t, &mut q, &mut qd, &mut qdd);
            for k in 0..2 {
                assert!(qd[k].abs() <= rates.velocity[k] * LIMIT_FRACTION + 1e-9);
                assert!((q[k] - last[k]).abs() < 0.01, "continuous");
            }
            last.clone_from(&q);
        }
        m.sample(m.duration() + 1.0, &mut q, &mut qd, &mut qdd);
        assert_eq!(q, vec![1.0, -1.0]);
        assert_eq!(qd, vec![0.0, 0.0]);
    }
}
