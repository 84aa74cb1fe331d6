//! A run's summary figures, accumulated tick by tick.

use super::control::TargetUpdate;
use super::Tick;
use crate::drive::JointDrive;
use crate::world::PairReport;

/// Path time (s) after which the tracking metrics (`*_after_1s`) count: the loop has had
/// time to get onto the path.
pub const SETTLED_AFTER: f64 = 1.0;

/// How many pairs the avoidance watched, and those the start pose set apart.
#[derive(Debug, Clone, Default)]
pub(crate) struct WatchedPairs {
    /// Pairs watched (0 with avoidance off).
    pub count: usize,
    /// Left alone for overlapping in the start pose.
    pub overlapping: Vec<PairReport>,
    /// Apart but inside the margin in the start pose: kept a little less than their start
    /// distance apart ([`crate::world::kept_apart`]).
    pub inside_margin: Vec<PairReport>,
}

/// How long one pair held the simulated arm back over a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BlockedTime {
    /// The arm's geom, then the other.
    pub geoms: [String; 2],
    /// Their bodies.
    pub bodies: [String; 2],
    /// Simulated time it held the arm back (s).
    pub seconds: f64,
    /// When it first did (s, on the path's clock).
    pub from_t: f64,
}

/// Summary figures of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// Error at the end of the run (m).
    pub final_error: f64,
    /// RMS of the error over ticks with t ≥ 1 s (m); `None` for a run shorter than 1 s (then
    /// [`Metrics::notes`] says so).
    pub rms_error_after_1s: Option<f64>,
    /// Largest error over ticks with t ≥ 1 s (m); `None` for a run shorter than 1 s.
    pub max_error_after_1s: Option<f64>,
    /// First time the error fell below tol (s); `None` when it never did.
    pub time_to_tol: Option<f64>,
    /// Fraction of ticks with error < tol.
    pub fraction_within_tol: f64,
    /// Whether any joint reached the end of its range.
    pub hit_joint_limit: bool,
    /// Whether any actuator reached its force limit.
    pub hit_force_limit: bool,
    /// RMS of the orientation error over ticks with t ≥ 1 s (rad), for pose targets; `None`
    /// for position goals and for runs shorter than 1 s.
    pub rms_rot_error_after_1s: Option<f64>,
    /// Ticks in which a joint's target speed or acceleration limit bound, per chain joint.
    pub limit_ticks: Vec<JointLimitTicks>,
    /// The measured joints' largest speed over the run, per chain joint (rad/s or m/s): finite
    /// differences of q between ticks, beside the limits (`parameters.max_joint_vel`), which
    /// the joints keep where simrun closes their loop, and their targets everywhere.
    pub measured_max_joint_vel: Vec<f64>,
    /// The same for acceleration (rad/s² or m/s²), second differences of q from the third
    /// tick on.
    pub measured_max_joint_acc: Vec<f64>,
    /// The smallest manipulability `√det(J Jᵀ)` of the targets' task Jacobian along the run
    /// (position rows, m³; for pose goals with the rotation rows weighted as the IK weighs
    /// them): near 0 means near a singularity.
    pub min_manipulability: f64,
    /// How the run ended ([`Status`]).
    pub status: Status,
    /// What held the arm back, for `held_back`: a joint at its range end or an actuator at
    /// its force limit. summary.json writes it in words.
    pub held_back_by: Option<HeldBack>,
    /// Why the final goal is out of reach, for `unreachable`: how close static IK gets; for
    /// several tasks, which cannot be met, and whether each can on its own. summary.json
    /// writes it in words.
    pub unreachable_because: Option<Unreachable>,
    /// What held the arm back, for `blocked`: the pair kept at the collision margin (or, with
    /// avoidance off, in contact) at the end, with their distance then.
    pub blocked_by: Option<PairReport>,
    /// The nearest any of the arm's pairs came over the run, and when (measured on the
    /// simulated arm at every tick, the approach's included, pairs within the margin plus
    /// [`crate::world::DETECTION`]); `None`
    /// when none came that near.
    pub closest_pair: Option<PairReport>,
    /// The pairs that came nearest, up to five, nearest first: each with the nearest it came
    /// and when.
    pub closest_pairs: Vec<PairReport>,
    /// Ticks in which a pair held the step back (the constrained step was solved).
    pub blocked_ticks: usize,
    /// Simulated time (s, on the path's clock) in which a pair held the simulated arm back at
    /// the collision margin (within 1 mm of it, measured on the arm): its own braking kept
    /// it from the pair, or the pair held its targets.
    pub blocked_s: f64,
    /// The pairs that held the arm back, longest first (up to five): how long each did, and
    /// from when.
    pub blocked_time: Vec<BlockedTime>,
    /// RMS of the error over ticks with t ≥ 1 s in which no pair held the arm back (m): how
    /// the arm tracks where its way is clear. `None` without such ticks.
    pub rms_error_clear_after_1s: Option<f64>,
    /// How many pairs of geoms the collision avoidance watched (0 with it off).
    pub collision_pairs: usize,
    /// The pairs that overlapped in the start pose, which the avoidance leaves alone (no
    /// motion of the arm may be able to part them: the model's own overlaps).
    pub start_overlaps: Vec<PairReport>,
    /// The pairs apart but inside the margin in the start pose, with their distance then:
    /// each is kept somewhat less than that apart, not the margin
    /// ([`crate::world::kept_apart`]).
    pub start_inside_margin: Vec<PairReport>,
    /// The closest the arm can get to the final goal inside its joint ranges, as static IK
    /// (with restarts) finds it (m): about 0 for a goal within reach. For a run that reached
    /// its goal, the run's own final error (static IK is not needed to judge it).
    pub closest_distance: f64,
    /// The same for a held orientation (rad).
    pub closest_angle: Option<f64>,
    /// Physics ticks of the path (after the approach, if one was made).
    pub ticks: usize,
    /// Where the path starts in joint space and how the arm got there (`--approach`); every
    /// other figure counts from the end of that move, on the path's clock.
    pub approach: super::PlanReport,
    /// Why a figure is missing, one sentence each: `the run is shorter than 1 s, so it has no
    /// figures after 1 s`.
    pub notes: Vec<String>,
    /// Each task's own figures, for a trajectory of several tasks (then the figures above are
    /// those of the worst task at each tick); empty for one. summary.json gives them beside
    /// `metrics`, as `tasks`.
    #[serde(skip)]
    pub tasks: Vec<TaskMetrics>,
}

/// What held the arm back at the end of a run whose status is `held_back`.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum HeldBack {
    /// A chain joint sat at the end of its range (or left it only briefly).
    RangeEnd {
        /// The joint's name.
        joint: String,
    },
    /// A chain actuator was at its force limit.
    ForceLimit {
        /// The actuator's name.
        actuator: String,
        /// Its `forcerange` (N or N·m at the actuator).
        force_range: (f64, f64),
        /// Its gear.
        gear: f64,
    },
}

/// How far from its goal a task can get at best: position (m) and, for a held orientation,
/// rotation (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offset {
    /// Position error (m).
    pub position: f64,
    /// Orientation error (rad), for a held orientation.
    pub angle: Option<f64>,
}

/// Why the final goals are out of reach, for a run whose status is `unreachable`.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Unreachable {
    /// One task: the closest static IK gets to it inside the joint ranges.
    Closest(Offset),
    /// Several tasks, some out of reach on their own: each such task by name, with the
    /// closest it gets alone.
    Alone(Vec<(String, Offset)>),
    /// Several tasks, each within reach on its own but not together: the ones missed by name,
    /// with what one static solve of every task leaves each.
    Together(Vec<(String, Offset)>),
}

/// What held the arm at the end of a run: a joint or actuator ([`HeldBack`], for
/// `held_back`) or a pair of geoms ([`PairReport`], for `blocked`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeldBy<'a> {
    /// A joint or actuator.
    Drive(&'a HeldBack),
    /// A pair of geoms.
    Pair(&'a PairReport),
}

impl Metrics {
    /// What held the arm back or blocked it, for `held_back` and `blocked`.
    pub fn held_by(&self) -> Option<HeldBy<'_>> {
        (self.held_back_by.as_ref().map(HeldBy::Drive))
            .or(self.blocked_by.as_ref().map(HeldBy::Pair))
    }
}

/// One task's figures in a run of several.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TaskMetrics {
    /// The task's name: the frame it steers, as the trajectory names it.
    pub name: String,
    /// Its end effector as reports name it: `site S on body B` or `body B`.
    pub end_effector: String,
    /// Its figures, judged as a run's are, at its own goal.
    pub metrics: Metrics,
}

/// How a run ended, judged at its final goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The end effector ended within `tol` of the goal (and within `rot_tol` of a held
    /// orientation).
    Reached,
    /// Not there yet, but a solution inside the joint ranges exists and nothing held the arm
    /// back: it was still on its way (slowed by its speed or acceleration limits) when the
    /// run ended; a longer run gets there.
    OnTheWay,
    /// Static IK at the final goal finds no configuration inside the joint ranges within
    /// `tol` (and `rot_tol`): no run gets there.
    Unreachable,
    /// A solution exists, but at the end a joint sat at its range end or an actuator at its
    /// force limit ([`Metrics::held_back_by`] names it).
    HeldBack,
    /// A solution exists, but at the end a pair of geoms held the arm back: kept at the
    /// collision margin, or in contact with avoidance off ([`Metrics::blocked_by`] names it).
    Blocked,
}

impl Status {
    /// The name summary.json and the reports use.
    pub fn name(self) -> &'static str {
        match self {
            Status::Reached => "reached",
            Status::OnTheWay => "on_the_way",
            Status::Unreachable => "unreachable",
            Status::HeldBack => "held_back",
            Status::Blocked => "blocked",
        }
    }
}

/// What the end of a run needs to be judged: the final goal's static solution and what held
/// the arm at the last tick.
#[derive(Clone)]
pub(crate) struct Ending {
    /// Static IK's closest position error (m) and rotation error (rad) at the final goal.
    pub closest: (f64, Option<f64>),
    /// Per task, with several: its own, from the one static solve of them all.
    pub task_closest: Vec<(f64, Option<f64>)>,
    /// Why the final goals are out of reach, when static IK finds them so.
    pub unreachable_because: Option<Unreachable>,
    /// A joint at its range end or an actuator at its force limit, at the last tick.
    pub held_by: Option<HeldBack>,
    /// The pair that held the step back at the last tick, or the arm's pair in contact then.
    pub blocked_by: Option<PairReport>,
    /// The pairs that came nearest over the run, nearest first.
    pub closest_pairs: Vec<PairReport>,
    /// The pairs watched.
    pub pairs: WatchedPairs,
}

/// How often one joint's rate limits bound.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointLimitTicks {
    /// The joint's name.
    pub joint: String,
    /// Ticks in which its speed limit (or braking before its range) set the step.
    pub velocity: usize,
    /// Ticks in which its acceleration limit set the step.
    pub acceleration: usize,
}

/// The summary figures, accumulated tick by tick.
pub(crate) struct MetricsAccumulator {
    tol: f64,
    rot_tol: f64,
    within: usize,
    time_to_tol: Option<f64>,
    final_error: f64,
    /// (sum of squared errors, largest error, ticks) over ticks with t ≥ 1 s, and over all
    /// ticks (for runs shorter than that, and the tick count).
    late: (f64, f64, usize),
    all: (f64, f64, usize),
    pub(crate) hit_joint_limit: bool,
    pub(crate) hit_force_limit: bool,
    /// (sum of squared orientation errors, ticks) over ticks with t ≥ 1 s.
    rot_late: (f64, usize),
    velocity_bound: Vec<usize>,
    acceleration_bound: Vec<usize>,
    min_manipulability: f64,
    blocked_ticks: usize,
    /// Over the ticks with t ≥ 1 s in which no pair held the arm back: Σe² and their count.
    clear_late: (f64, usize),
    final_rot_error: Option<f64>,
    /// Last tick's time, positions and velocities (finite differences), and the largest
    /// |velocity| and |acceleration| so far, per chain joint.
    last: Option<(f64, Vec<f64>, Option<Vec<f64>>)>,
    max_vel: Vec<f64>,
    max_acc: Vec<f64>,
}

impl MetricsAccumulator {
    pub(crate) fn new(tol: f64, rot_tol: f64) -> MetricsAccumulator {
        MetricsAccumulator {
            tol,
            rot_tol,
            within: 0,
            time_to_tol: None,
            final_error: f64::NAN,
            late: (0.0, 0.0, 0),
            all: (0.0, 0.0, 0),
            hit_joint_limit: false,
            hit_force_limit: false,
            rot_late: (0.0, 0),
            velocity_bound: Vec::new(),
            acceleration_bound: Vec::new(),
            min_manipulability: f64::INFINITY,
            blocked_ticks: 0,
            clear_late: (0.0, 0),
            final_rot_error: None,
            last: None,
            max_vel: Vec::new(),
            max_acc: Vec::new(),
        }
    }

    /// What the controller did this tick: which limits bound and how close to a
    /// singularity its targets are.
    pub(crate) fn add_update(&mut self, update: &TargetUpdate<'_>) {
        let bound = update.bound;
        let n = update.velocity.len();
        self.velocity_bound.resize(n, 0);
        self.acceleration_bound.resize(n, 0);
        if let Some(k) = bound.velocity {
            self.velocity_bound[k] += 1;
        }
        if let Some(k) = bound.acceleration {
            self.acceleration_bound[k] += 1;
        }
        self.min_manipulability = self.min_manipulability.min(update.manipulability);
        self.blocked_ticks += usize::from(update.blocked_by.is_some());
    }

    /// Whether the error of `tick` is within the tolerances: position, and orientation for a
    /// pose goal.
    fn within(&self, tick: &Tick<'_>) -> bool {
        tick.error < self.tol && tick.rot_error.is_none_or(|r| r < self.rot_tol)
    }

    pub(crate) fn add(&mut self, tick: &Tick<'_>) {
        let e = tick.error;
        if self.within(tick) {
            self.within += 1;
            self.time_to_tol.get_or_insert(tick.t);
        }
        self.final_error = e;
        self.final_rot_error = tick.rot_error;
        self.add_motion(tick);
        let add_to = |(sum, max, n): &mut (f64, f64, usize)| {
            *sum += e * e;
            *max = f64::max(*max, e);
            *n += 1;
        };
        add_to(&mut self.all);
        let late = tick.t >= SETTLED_AFTER - 1e-9;
        if late {
            add_to(&mut self.late);
        }
        if let (Some(r), true) = (tick.rot_error, late) {
            self.rot_late.0 += r * r;
            self.rot_late.1 += 1;
        }
    }

    /// Adds `tick`, in which no pair held the arm back, to the figures of the clear ticks.
    pub(crate) fn add_clear(&mut self, tick: &Tick<'_>) {
        if tick.t >= SETTLED_AFTER - 1e-9 {
            self.clear_late.0 += tick.error * tick.error;
            self.clear_late.1 += 1;
        }
    }

    /// The measured joints' speed and acceleration by finite differences, without allocating
    /// after the first two ticks.
    fn add_motion(&mut self, tick: &Tick<'_>) {
        let n = tick.q.len();
        let Some((t0, q0, v0)) = &mut self.last else {
            self.max_vel = vec![0.0; n];
            self.max_acc = vec![0.0; n];
            self.last = Some((tick.t, tick.q.to_vec(), None));
            return;
        };
        let h = tick.t - *t0;
        if h <= 0.0 {
            return;
        }
        let v = v0.get_or_insert_with(|| vec![f64::NAN; n]);
        for k in 0..n {
            let vk = (tick.q[k] - q0[k]) / h;
            if v[k].is_finite() {
                self.max_acc[k] = self.max_acc[k].max(((vk - v[k]) / h).abs());
            }
            self.max_vel[k] = self.max_vel[k].max(vk.abs());
            v[k] = vk;
            q0[k] = tick.q[k];
        }
        *t0 = tick.t;
    }

    /// The final errors when the arm ended within the tolerances: then no static solve is
    /// needed to judge the run.
    pub(crate) fn reached(&self) -> Option<(f64, Option<f64>)> {
        let within =
            self.final_error <= self.tol && self.final_rot_error.is_none_or(|r| r <= self.rot_tol);
        within.then_some((self.final_error, self.final_rot_error))
    }

    /// Reached if the arm ended within the tolerances; else unreachable when static IK finds
    /// no solution, blocked when a pair of geoms held the arm, held back when a range end or a
    /// force limit did, and on the way otherwise.
    fn status(&self, ending: &Ending) -> Status {
        let within = |e: f64, r: Option<f64>| e <= self.tol && r.is_none_or(|r| r <= self.rot_tol);
        if within(self.final_error, self.final_rot_error) {
            Status::Reached
        } else if !within(ending.closest.0, ending.closest.1) {
            Status::Unreachable
        } else if ending.blocked_by.is_some() {
            Status::Blocked
        } else if ending.held_by.is_some() {
            Status::HeldBack
        } else {
            Status::OnTheWay
        }
    }

    pub(crate) fn finish(self, servos: &[JointDrive], ending: Ending) -> Metrics {
        let status = self.status(&ending);
        let (sum, max, n) = self.late;
        let (rot_sum, rot_n) = self.rot_late;
        let mut notes = Vec::new();
        if n == 0 {
            notes.push("the run is shorter than 1 s, so it has no figures after 1 s".to_string());
        }
        let limit_ticks = servos
            .iter()
            .enumerate()
            .map(|(k, s)| JointLimitTicks {
                joint: s.joint.clone(),
                velocity: self.velocity_bound.get(k).copied().unwrap_or(0),
                acceleration: self.acceleration_bound.get(k).copied().unwrap_or(0),
            })
            .collect();
        Metrics {
            final_error: self.final_error,
            rms_error_after_1s: (n > 0).then(|| (sum / n as f64).sqrt()),
            max_error_after_1s: (n > 0).then_some(max),
            time_to_tol: self.time_to_tol,
            fraction_within_tol: self.within as f64 / self.all.2 as f64,
            hit_joint_limit: self.hit_joint_limit,
            hit_force_limit: self.hit_force_limit,
            rms_rot_error_after_1s: (rot_n > 0).then(|| (rot_sum / rot_n as f64).sqrt()),
            limit_ticks,
            measured_max_joint_vel: self.max_vel,
            measured_max_joint_acc: self.max_acc,
            min_manipulability: self.min_manipulability,
            status,
            unreachable_because: ending
                .unreachable_because
                .filter(|_| status == Status::Unreachable),
            held_back_by: ending.held_by.filter(|_| status == Status::HeldBack),
            blocked_by: ending.blocked_by.filter(|_| status == Status::Blocked),
            closest_pair: ending.closest_pairs.first().cloned(),
            closest_pairs: ending.closest_pairs,
            blocked_ticks: self.blocked_ticks,
            blocked_s: 0.0,
            blocked_time: Vec::new(),
            rms_error_clear_after_1s: (self.clear_late.1 > 0)
                .then(|| (self.clear_late.0 / self.clear_late.1 as f64).sqrt()),
            collision_pairs: ending.pairs.count,
            start_overlaps: ending.pairs.overlapping,
            start_inside_margin: ending.pairs.inside_margin,
            closest_distance: ending.closest.0,
            closest_angle: ending.closest.1,
            ticks: self.all.2.saturating_sub(1),
            approach: super::PlanReport::direct(),
            notes,
            tasks: Vec::new(),
        }
    }
}
