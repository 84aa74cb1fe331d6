//! Where the path starts in joint space, and how the arm gets there (`--approach plan`).
//!
//! A local step from the start pose takes whichever solution is downhill, and that one may
//! run into a range end further along the path (the trap of the pose circle on a UR5e, whose
//! wrist 1 heads for +2π). Before the run the planner:
//! 1. follows the branch static IK reaches from the start pose (the local one) along the whole
//!    path (`branch`), and rehearses the loop's own step from the start pose on the
//!    kinematics alone ([`super::rehearsal`]); when the branch is kept and the step keeps to
//!    the path once on it (the rate limits or a range end can hold it back on another branch
//!    than static IK's), the loop tracks directly, as with `--approach direct`, unless the
//!    step would get onto a moving path only after [`SETTLED_AFTER`], or never, held at a
//!    range end, and a move to the branch's start gets there sooner (step 3, to that
//!    start);
//! 2. otherwise follows every branch from the path's start solutions and takes the kept one
//!    nearest in travel time from the start pose, preferring those that stay clear of the
//!    singularities where the loop's step damps (σ ≥ [`SINGULAR_BELOW`]);
//! 3. begins the run with a joint-space move to its start at 90% of the speed and
//!    acceleration limits (an acceleration within what the joint's actuator can give it),
//!    straight when that line keeps the collision margin, else through one sampled via
//!    configuration. The path's clock starts when the move ends.

use super::control::{RateLimits, SINGULAR_BELOW};
use super::metrics::SETTLED_AFTER;
use super::rehearsal::{OnPath, Rehearsal};
use crate::branch::{finite_or, format_q, ChainJoints, Follower};
use crate::kin::ArmKinematics;
use crate::mj::Data;
use crate::traj::Trajectory;
use crate::world::Clearance;

/// How a run gets onto its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ApproachMode {
    /// Choose the branch that stays in range and keeps the collision margin along the whole
    /// path, and move there in joint space first when the local step would not get onto it.
    #[default]
    Plan,
    /// Track from the start pose with the local step alone.
    Direct,
    /// As [`ApproachMode::Plan`], and where no branch keeps clear of the world along the
    /// path, a detour around what is in the way, planned over the whole path.
    Detour,
}

impl ApproachMode {
    /// Both modes, in the order `--help` lists them.
    pub(crate) const ALL: [ApproachMode; 3] = [
        ApproachMode::Plan,
        ApproachMode::Direct,
        ApproachMode::Detour,
    ];

    /// The name users type.
    pub fn name(self) -> &'static str {
        match self {
            ApproachMode::Plan => "plan",
            ApproachMode::Direct => "direct",
            ApproachMode::Detour => "detour",
        }
    }
}

impl std::str::FromStr for ApproachMode {
    type Err = String;
    fn from_str(s: &str) -> Result<ApproachMode, String> {
        ApproachMode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown approach {s:?} (plan, direct, detour)"))
    }
}

/// Most kept branches a move is sought to.
const MOST_FOLLOWED: usize = 48;
/// Fraction of the speed and acceleration limits the approach moves at.
const LIMIT_FRACTION: f64 = 0.9;
/// Via configurations tried when the straight move overlaps.
const VIA_TRIES: usize = 400;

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

    /// Where it ends.
    pub(crate) fn end(&self) -> &[f64] {
        &self.segments.last().expect("a move has a segment").to
    }

    /// Whether the move goes through a via configuration.
    pub(crate) fn has_via(&self) -> bool {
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
}

/// What the planner found, for summary.json and `-v`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlanReport {
    /// `plan` or `direct`.
    pub mode: ApproachMode,
    /// Duration of the joint-space move before the path (s, whole ticks); 0 when the loop
    /// tracks from the start pose.
    pub duration_s: f64,
    /// Whether a branch was found that stays in range and keeps the collision margin along
    /// the path.
    pub branch_found: bool,
    /// Whether that branch is the one the local step reaches from the start pose (then no
    /// move is made, unless the step would get onto a moving path only after the metrics
    /// start counting, or never, held at a range end, and a move to the branch's start is
    /// quicker).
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
    /// The detour planned around what stands on the path, when no branch keeps clear of it
    /// (`--approach detour`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detour: Option<super::DetourReport>,
    /// The plans made during the run where the arm was held at the margin
    /// (`--approach detour`), in order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub replans: Vec<super::Replan>,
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
            detour: None,
            replans: Vec::new(),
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
    /// The path's start solutions the survey followed (none when the local branch did).
    pub starts: Vec<Vec<f64>>,
}

/// The inputs of a plan.
pub(crate) struct Planning<'a, 'w> {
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
    /// The targets' limits, which a branch must keep.
    pub rates: &'a RateLimits,
    /// The limits the move onto a branch keeps: the targets', with each joint's acceleration
    /// within what its actuator can give it.
    pub move_rates: RateLimits,
    /// The chain's start configuration.
    pub start: &'a [f64],
    /// The chain joints' names, for the reports.
    pub joint_names: Vec<String>,
    /// The loop's own step, to rehearse from the start pose.
    pub rehearsal: Rehearsal<'a>,
}

impl Planning<'_, '_> {
    /// Plans the approach.
    pub fn plan(self) -> Plan {
        let mut report = PlanReport {
            mode: ApproachMode::Plan,
            ..PlanReport::direct()
        };
        let joints = ChainJoints {
            speed: self.rates.velocity.clone(),
            accel: self.rates.acceleration.clone(),
            names: self.joint_names,
        };
        let mut follower = Follower::new(
            self.kin,
            self.clearance,
            self.state,
            self.traj,
            self.duration,
            self.rotation_weight,
            joints,
        );
        // The local branch needs nothing else when the local step keeps to it: taking it is
        // what `direct` does. When the step would get onto the path late or never, a move to
        // where the branch starts may get there sooner.
        report.followed = 1;
        let local = follower.local(self.start).and_then(|q| {
            (self.rehearsal)
                .run(self.kin, self.traj, self.start)
                .map(|on_path| (q, on_path))
                .map_err(|why| {
                    format!("where the loop's own step, rehearsed on the kinematics, {why}")
                })
        });
        match local {
            Ok((q, on_path)) => {
                report.branch_found = true;
                let moving = !self.traj.first().stands_still();
                // When the step would get there: late on a moving path, or never, trapped at
                // a range end that static IK's branch keeps clear of.
                let late = match on_path {
                    OnPath::At(t) if moving && t > SETTLED_AFTER => {
                        Some((t, format!("gets onto the path only at t = {t:.2} s")))
                    }
                    OnPath::Never(Some(k)) => Some((
                        f64::INFINITY,
                        format!(
                            "never gets onto the path: joint {} stays at its range end",
                            follower.joint_name(k)
                        ),
                    )),
                    _ => None,
                };
                let approach = late.and_then(|(t, why)| {
                    let route = route(&mut follower, self.start, &q, &self.move_rates)?;
                    let approach = JointMove::through(&route, &self.move_rates);
                    (approach.duration() < t).then(|| {
                        report.breaks.push(format!(
                            "the local step, rehearsed, {why}: the run first moves to where its branch starts ({:.2} s)",
                            approach.duration()
                        ));
                        report.via = approach.has_via();
                        report.duration_s = approach.duration();
                        report.branch_start = Some(q.clone());
                        approach
                    })
                });
                return Plan {
                    approach,
                    report,
                    starts: Vec::new(),
                };
            }
            Err(why) => report.local_break = Some(why),
        }
        branch_of_survey(&mut follower, self.start, &self.move_rates, report)
    }
}

/// The approach to a branch the survey finds, when the local one does not do: the nearest in
/// travel time of those with a move there that keeps the collision margin.
fn branch_of_survey(
    follower: &mut Follower<'_, '_>,
    start: &[f64],
    move_rates: &RateLimits,
    mut report: PlanReport,
) -> Plan {
    let mut survey = follower.survey(false);
    let starts = std::mem::take(&mut survey.starts);
    report.solutions = survey.solutions;
    report.followed += survey.followed;
    report.breaks = std::mem::take(&mut survey.breaks);
    for k in &survey.kept {
        if k.sigma < SINGULAR_BELOW {
            report.breaks.push(format!(
                "branch from ({}) passes {:.1} mm from a singularity (σ < {SINGULAR_BELOW} m), so the loop's step damps there",
                format_q(&k.start),
                k.sigma * 1e3
            ));
        }
    }
    // The nearest in travel time, preferring those that stay clear of the singularities
    // where the loop's step adds damping (and lags).
    let travel =
        |q: &[f64]| JointMove::through(&[start.to_vec(), q.to_vec()], move_rates).duration();
    let mut kept: Vec<(bool, f64, Vec<f64>)> = survey
        .kept
        .into_iter()
        .map(|k| (k.sigma < SINGULAR_BELOW, travel(&k.start), k.start))
        .collect();
    kept.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    for (_, _, branch) in kept.iter().take(MOST_FOLLOWED) {
        let Some(route) = route(follower, start, branch, move_rates) else {
            report.breaks.push(format!(
                "branch from ({}): no move there that keeps the collision margin found",
                format_q(branch)
            ));
            continue;
        };
        let approach = JointMove::through(&route, move_rates);
        report.branch_found = true;
        report.local = false;
        report.via = approach.has_via();
        report.duration_s = approach.duration();
        report.branch_start = Some(branch.clone());
        return Plan {
            approach: Some(approach),
            report,
            starts,
        };
    }
    Plan {
        approach: None,
        report,
        starts,
    }
}

/// The waypoints of a move from `from` to `to` that keeps the collision margin: straight, or through the
/// via configuration (of [`VIA_TRIES`] seeded ones inside the ranges) with the shortest
/// move; `None` when none is free.
fn route(
    follower: &mut Follower<'_, '_>,
    from: &[f64],
    to: &[f64],
    rates: &RateLimits,
) -> Option<Vec<Vec<f64>>> {
    let limits = follower.limits().to_vec();
    if follower.line_is_free(from, to) {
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
        let time = JointMove::through(&[from.to_vec(), via.clone(), to.to_vec()], rates).duration();
        if best.as_ref().is_some_and(|b| b.0 <= time) {
            continue;
        }
        if follower.too_close(&via).is_none()
            && follower.line_is_free(from, &via)
            && follower.line_is_free(&via, to)
        {
            best = Some((time, via));
        }
    }
    best.map(|(_, via)| vec![from.to_vec(), via, to.to_vec()])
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
