//! The closed loop: every tick read the arm's state, update the joint targets by differential
//! IK, compute each actuator's input ([`control`]), check stability, hand the tick and any
//! frames due to an [`Observer`], step the physics. [`metrics`] sums the run up.

pub mod approach;
pub mod control;
pub mod metrics;
mod observe;
mod params;
mod prepare;
pub mod rehearsal;

use nalgebra::DVector;

pub use approach::{ApproachMode, PlanReport};
use control::Avoidance;
pub use control::{Bound, LoopOptions, Preset, RateLimits, TargetUpdate, TargetUpdater, UpdateLaw};
pub use metrics::{JointLimitTicks, Metrics, Status, TaskMetrics};
pub use observe::{FrameState, Observer, SimResult, TaskSample, Tick, TickRecord};
pub use params::{
    frame_count, rate_limits, simulated_duration, tick_count, LoopParams, PerJoint, Posture,
    DEFAULT_MAX_JOINT_ACC, DEFAULT_MAX_JOINT_VEL, MAX_BANDWIDTH_TIMESTEP,
};

use crate::drive::JointDrive;
use crate::ik::{rotation_error, Kinematics, Pose, Target};
use crate::kin::{ArmKinematics, EndEffector};
use crate::mj::GeomId;
use crate::mj::{Data, Model};
use crate::traj::GoalMotion;
use crate::traj::Trajectory;
use crate::world::{Clearance, PairReport, Proximity, Surroundings};
use crate::{Error, Stop};
use control::actuation::add_joint_torque;
use control::{clamp_to_ranges, JointLoop, JointState};
use metrics::{Ending, MetricsAccumulator, WatchedPairs};
use observe::Recorder;

/// Runs the closed loop on `model` from `start` (joint angles, rad) along `traj` and keeps
/// every tick and frame. Long runs should use [`simulate_with`] and stream instead. `ee` is
/// the end effector of a trajectory of one; one of several tasks names each one's frame.
pub fn simulate(
    model: &Model,
    traj: &Trajectory,
    ee: EndEffector,
    start: &[f64],
    params: &LoopParams,
) -> Result<SimResult, Error> {
    let mut recorder = Recorder::default();
    let metrics = simulate_with(
        model,
        traj,
        ee,
        start,
        params,
        &mut recorder,
        &Stop::never(),
    )?;
    Ok(SimResult {
        ticks: recorder.ticks,
        frames: recorder.frames,
        metrics,
    })
}

/// Runs the closed loop, handing each tick and frame to `observer` as it happens; returns the
/// summary figures. Memory use does not depend on the run's length. `stop` ends the run early
/// with [`Error::Interrupted`].
pub fn simulate_with(
    model: &Model,
    traj: &Trajectory,
    ee: EndEffector,
    start: &[f64],
    params: &LoopParams,
    observer: &mut dyn Observer,
    stop: &Stop,
) -> Result<Metrics, Error> {
    let ees = EndEffector::of_tasks(model, traj, Some(ee))?;
    let bases = EndEffector::bases_of_tasks(model, traj, Some(ee))?;
    let bodies: Vec<_> = (ees.iter().chain(bases.iter().flatten()))
        .map(|e| e.body(model))
        .collect();
    let chain = crate::drive::arm_tree(model, &bodies)?;
    let margin = params.avoidance.map_or(0.0, |a| a.margin);
    let world = Surroundings::new(model, &chain, margin);
    let mut run = ClosedLoop::prepare(model, traj, (ees, bases), start, params, &world)?;
    observer.planned(&run.plan)?;
    let dt = model.timestep();
    // The approach's ticks, then the path's.
    let n_ticks = run.approach_ticks + tick_count(params.duration, dt);
    // Frames of the time actually simulated (a whole number of ticks), so that every count
    // agrees with what is written: --duration 4.0009 simulates 4.000 s, 240 frames.
    let mut frames = FrameSampler {
        count: frame_count(n_ticks as f64 * dt, params.fps),
        done: 0,
        fps: params.fps,
        lead: run.lead,
    };
    for tick in 0..=n_ticks {
        let t = tick as f64 * dt;
        if tick % 4096 == 0 && stop.requested() {
            return Err(Error::Interrupted(format!(
                "interrupted at t = {t:.3} s of simulated time"
            )));
        }
        run.sense(t);
        if tick < n_ticks {
            run.control(t)?;
        }
        run.read_back(t)?;
        run.record(t, observer)?;
        if tick == n_ticks {
            break;
        }
        run.advance();
        frames.emit(
            (t, dt),
            (&run.qpos_now, run.data.qpos()),
            traj,
            &run.samples,
            observer,
        )?;
    }
    let t_end = n_ticks as f64 * dt;
    let ending = run.ending(t_end)?;
    let tasks = run.task_metrics(t_end, &ending)?;
    let mut metrics = run.summary.finish(&run.drives, ending);
    metrics.approach = run.plan;
    metrics.tasks = tasks;
    Ok(metrics)
}

/// Whether a run's final goals are within reach ([`ClosedLoop::reach`]).
struct Reach {
    /// The largest of the tasks' closest errors (position m, rotation rad).
    closest: (f64, Option<f64>),
    /// Each task's, for a trajectory of tasks; empty for one end effector.
    tasks: Vec<(f64, Option<f64>)>,
    /// Why the goals are out of reach, in words, when they are.
    because: Option<String>,
}

/// `a`, `a and b`, `a, b and c`.
fn and_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// How close (rad or m) a joint or its target must be to a range end for the run's status to
/// call the arm held there.
const HELD_MARGIN: f64 = 1e-3;

/// How recently (s) a joint must have been held at its range end for the run's status to call
/// the arm held there.
const HELD_WINDOW: f64 = 0.5;

/// How many of the nearest pairs a run's summary names.
const CLOSEST_PAIRS: usize = 5;

/// The distance (m) at or below which the arm's nearest pair counts as in contact.
const TOUCHING: f64 = 1e-4;

/// The loop's state between ticks: the simulation, the controller and the buffers every tick
/// reuses, so that a tick allocates nothing.
struct ClosedLoop<'a> {
    model: &'a Model,
    traj: &'a Trajectory,
    /// The end effectors, one per task.
    ees: Vec<EndEffector>,
    /// Per task, the frame a relative task is held relative to, and where it is this tick.
    bases: Vec<Option<EndEffector>>,
    base_measured: Vec<Option<Pose>>,
    /// Per task, this tick: the goal, its motion, the measured end effector and what is
    /// logged of it.
    goals: Vec<Target>,
    motions: Vec<GoalMotion>,
    measured: Vec<Pose>,
    samples: Vec<TaskSample>,
    /// Per task, with several: its own summary figures.
    task_summaries: Vec<MetricsAccumulator>,
    params: &'a LoopParams,
    data: Data<'a>,
    drives: Vec<JointDrive>,
    kin: ArmKinematics,
    updater: TargetUpdater,
    joint_loop: JointLoop,
    rates: RateLimits,
    /// The posture pull in the chain's coordinates.
    posture: Option<Posture>,
    mocap: Option<usize>,
    /// The joint targets (chain order).
    target: DVector<f64>,
    /// Per dof: the acceleration asked for, the torque that gives it, the bias forces.
    accel: Vec<f64>,
    torque: Vec<f64>,
    bias: Vec<f64>,
    /// Per chain joint: the force its dry friction will take this tick, fed forward.
    friction: Vec<f64>,
    /// Whether any chain joint has dry friction.
    has_friction: bool,
    /// Per chain joint: positions, servo inputs and actuator forces read back after control.
    q_now: Vec<f64>,
    ctrl_now: Vec<f64>,
    force_now: Vec<f64>,
    /// Per chain joint: velocities, as sensed.
    qvel_now: Vec<f64>,
    /// The whole state, for the frames.
    qpos_now: Vec<f64>,
    /// The chain joint at its range end, and the chain actuator at its force limit, in the
    /// latest tick.
    at_range_now: Option<usize>,
    /// The chain joint last held at its range end, and when (s).
    last_held: Option<(usize, f64)>,
    at_force_now: Option<usize>,
    summary: MetricsAccumulator,
    warnings_at_start: [i32; crate::mj::WARNING_KIND_COUNT],
    /// The pairs near the simulated arm, measured on it every tick.
    clearance: Clearance<'a>,
    /// The same pairs as the targets would have them (the update's QP rows).
    near_targets: Vec<Proximity>,
    /// This tick's nearest pair, and the pair that held the step back (geoms, distance).
    nearest_now: Option<([GeomId; 2], f64)>,
    blocked_now: Option<([GeomId; 2], f64)>,
    /// Each pair that came near: the nearest it came over the run, and when.
    closest: Vec<([GeomId; 2], f64, f64)>,
    /// Whether the loop measures its pairs each tick (avoidance on, and the arm has pairs).
    measures: bool,
    /// The pairs that overlap in the start pose, with their distance then.
    start_overlaps: Vec<([GeomId; 2], f64)>,
    /// What the planner found, the move before the path (if one is made), its length in
    /// ticks and in time (s): the path's clock starts at `lead`.
    plan: PlanReport,
    approach: Option<approach::JointMove>,
    approach_ticks: usize,
    lead: f64,
    /// The move's velocity and acceleration this tick.
    approach_motion: (DVector<f64>, DVector<f64>),
}

impl<'a> ClosedLoop<'a> {
    /// Reads the state: each task's goal, the goal marker moved to the first, positions,
    /// velocities and bias forces (`mj_step1`) and each end effector measured.
    fn sense(&mut self, t: f64) {
        let t_path = self.path_time(t);
        for (i, goal) in self.goals.iter_mut().enumerate() {
            *goal = self.traj.tasks[i].target(t_path);
        }
        if let Some(i) = self.mocap {
            self.data.set_mocap_pos(i, &self.goals[0].position);
        }
        self.data.step1();
        for (m, ee) in self.measured.iter_mut().zip(&self.ees) {
            *m = ee.pose(&self.data);
        }
        for (m, base) in self.base_measured.iter_mut().zip(&self.bases) {
            *m = base.map(|b| b.pose(&self.data));
        }
        for (k, d) in self.drives.iter().enumerate() {
            self.q_now[k] = self.data.qpos()[d.qpos_adr];
            self.qvel_now[k] = self.data.qvel()[d.dof_adr];
        }
        self.measure_plant(t);
    }

    /// Measures the pairs near the simulated arm where it is now (every tick, the approach's
    /// and the last included): what the tick reports, and what the controller keeps clear.
    fn measure_plant(&mut self, t: f64) {
        if !self.measures {
            self.nearest_now = None;
            return;
        }
        // What the arm can reach before its joints stop from their speeds: each joint
        // braking at its acceleration limit takes |q̇|/a_max.
        let horizon = (self.qvel_now.iter().zip(&self.rates.acceleration))
            .map(|(v, a)| v.abs() / a)
            .fold(0.0, f64::max);
        let near = self
            .clearance
            .measure_moving(&self.data, &self.q_now, &self.qvel_now, horizon);
        self.nearest_now = near.first().map(|p| (p.geoms, p.distance));
        for p in near {
            match self.closest.iter_mut().find(|c| c.0 == p.geoms) {
                Some(c) if p.distance < c.1 => (c.1, c.2) = (p.distance, t),
                Some(_) => {}
                None => self.closest.push((p.geoms, p.distance, t)),
            }
        }
    }

    /// Updates the targets toward the goals, sets every chain actuator's input and cancels
    /// gravity and Coriolis forces where the options ask for it.
    fn control(&mut self, t: f64) -> Result<(), Error> {
        match self.approach.is_some() && t < self.lead {
            true => self.approach_step(t),
            false => self.track(t)?,
        }
        let options = self.params.options;
        if options.gravity_compensation || options.friction_feedforward {
            self.apply_forces();
        }
        Ok(())
    }

    /// One tick of the move onto the path's branch: the targets follow it (clear of overlaps
    /// by the plan) and the actuators follow the targets.
    fn approach_step(&mut self, t: f64) {
        let Some(approach) = &self.approach else {
            return;
        };
        let (velocity, acceleration) = &mut self.approach_motion;
        approach.sample(
            t,
            self.target.as_mut_slice(),
            velocity.as_mut_slice(),
            acceleration.as_mut_slice(),
        );
        clamp_to_ranges(&mut self.target, self.kin.limits());
        let update = TargetUpdate {
            velocity,
            acceleration,
            bound: Bound::default(),
            manipulability: f64::NAN,
            blocked_by: None,
        };
        let guard = match (self.measures, &self.params.avoidance) {
            (true, Some(a)) => Some((self.clearance.near(), a)),
            _ => None,
        };
        let held = Self::actuate(
            &self.joint_loop,
            &self.drives,
            &mut self.data,
            self.target.as_slice(),
            &update,
            guard,
            (&mut self.accel, &mut self.torque),
        );
        self.blocked_now = held.map(|i| {
            let p = &self.clearance.near()[i];
            (p.geoms, p.distance)
        });
    }

    /// One tick of tracking: the IK update moves the targets toward the goals, kept clear of
    /// the pairs near the arm, and the actuators follow the targets.
    fn track(&mut self, t: f64) -> Result<(), Error> {
        let law = UpdateLaw {
            posture: self.posture.as_ref(),
            ..self.params.law(&self.rates, self.model.timestep())
        };
        let t_path = self.path_time(t);
        for (i, motion) in self.motions.iter_mut().enumerate() {
            *motion = self.traj.tasks[i].motion(t_path);
        }
        // The pairs as the targets would have them: the simulated arm's, moved on to the
        // targets along each pair's gradient. With avoidance off the loop runs as if alone
        // (no measuring); the end of the run still looks for contacts.
        self.near_targets.clear();
        if law.avoidance.is_some() {
            for p in self.clearance.near() {
                let mut at_targets = p.clone();
                let ahead: f64 = (p.gradient.iter().zip(self.target.iter().zip(&self.q_now)))
                    .map(|(g, (t, q))| g * (t - q))
                    .sum();
                at_targets.distance += ahead;
                self.near_targets.push(at_targets);
            }
        }
        let update = self
            .updater
            .update(
                &law,
                &mut self.kin,
                &self.q_now,
                &self.goals,
                &self.motions,
                &self.near_targets,
                &mut self.target,
            )
            .map_err(|e| Error::Unstable(format!("IK step failed at t = {t:.3} s: {e}")))?;
        self.summary.add_update(&update);
        for summary in &mut self.task_summaries {
            summary.add_update(&update);
        }
        let guard = match (self.measures, &self.params.avoidance) {
            (true, Some(a)) => Some((self.clearance.near(), a)),
            _ => None,
        };
        let held = Self::actuate(
            &self.joint_loop,
            &self.drives,
            &mut self.data,
            self.target.as_slice(),
            &update,
            guard,
            (&mut self.accel, &mut self.torque),
        );
        // The pair that held the arm back: the one its own braking kept it from, else the
        // one that held the targets; at its distance from the simulated arm.
        let near = self.clearance.near();
        let by_targets = update.blocked_by;
        self.blocked_now = held
            .or(by_targets)
            .map(|i| (near[i].geoms, near[i].distance));
        Ok(())
    }

    /// Sets every chain actuator's input for the targets `target` moving as `update` says,
    /// the arm kept clear of the pairs `guard` names (measured on it this tick). Returns the
    /// pair that held the arm back.
    fn actuate(
        joint_loop: &JointLoop,
        drives: &[JointDrive],
        data: &mut Data<'_>,
        target: &[f64],
        update: &TargetUpdate<'_>,
        guard: Option<(&[Proximity], &Avoidance)>,
        (accel, torque): (&mut [f64], &mut [f64]),
    ) -> Option<usize> {
        let state = JointState {
            qpos: data.qpos(),
            qvel: data.qvel(),
        };
        joint_loop.acceleration(drives, state, target, update, accel);
        let held = guard.and_then(|(near, avoidance)| {
            joint_loop.keep_clear(drives, state, near, avoidance, accel)
        });
        data.mul_mass(accel, torque);
        let (qpos, qvel, ctrl) = data.state_and_ctrl_mut();
        joint_loop.commands(
            drives,
            JointState { qpos, qvel },
            target,
            update,
            accel,
            torque,
            ctrl,
        );
        held
    }

    /// The path's clock at simulated time `t`: it starts when the approach ends.
    fn path_time(&self, t: f64) -> f64 {
        (t - self.lead).max(0.0)
    }

    /// The compensation, through each chain joint's own actuator (so within its force and
    /// control ranges, where MuJoCo clamps it): gravity, Coriolis and passive forces
    /// cancelled (with gravity compensation), and the force dry friction will take fed
    /// forward (with friction feed-forward). Nothing acts on the arm from outside its
    /// actuators: an actuator that saturates leaves the arm short, and the run says so.
    fn apply_forces(&mut self) {
        let options = self.params.options;
        if options.gravity_compensation {
            self.bias.copy_from_slice(self.data.qfrc_bias());
            for (b, p) in self.bias.iter_mut().zip(self.data.qfrc_passive()) {
                *b -= p;
            }
            for d in &self.drives {
                add_joint_torque(d, self.bias[d.dof_adr], self.data.ctrl_mut());
            }
        }
        if !(options.friction_feedforward && self.has_friction) {
            return;
        }
        // The friction constraint's force depends on the acceleration every other force
        // gives (DryFriction::force): with this tick's inputs set, MuJoCo's own.
        let smooth = self.data.smooth_acceleration();
        for (f, d) in self.friction.iter_mut().zip(&self.drives) {
            *f = smooth[d.dof_adr];
        }
        for (f, d) in self.friction.iter_mut().zip(&self.drives) {
            *f = d.friction.force(self.data.qvel()[d.dof_adr], *f);
        }
        for (f, d) in self.friction.iter().zip(&self.drives) {
            add_joint_torque(d, *f, self.data.ctrl_mut());
        }
    }

    /// Reads back what this tick will log, fails if MuJoCo warned or the state is no longer
    /// finite, and notes joints at their ranges.
    fn read_back(&mut self, t: f64) -> Result<(), Error> {
        self.qpos_now.copy_from_slice(self.data.qpos());
        for (k, d) in self.drives.iter().enumerate() {
            self.q_now[k] = self.qpos_now[d.qpos_adr];
            self.ctrl_now[k] = self.data.ctrl()[d.actuator.0];
            self.force_now[k] = self.data.actuator_force()[d.actuator.0];
        }
        let warning = self.data.new_warning(&self.warnings_at_start);
        let finite = self
            .qpos_now
            .iter()
            .chain(self.data.qvel())
            .all(|v| v.is_finite());
        if warning.is_some() || !finite {
            let why = match warning {
                Some(w) => format!("MuJoCo warning: {w}"),
                None => "joint state is no longer finite".to_string(),
            };
            return Err(Error::Unstable(format!(
                "simulation became unstable at t = {t:.3} s: {why}"
            )));
        }
        // A limit is hit when a joint reaches its range, or when the controller had to hold
        // its target at the range's end (the servo then keeps the joint a hair inside).
        let at_range = |(d, (q, t)): (&JointDrive, (&f64, &f64))| {
            d.range.is_some_and(|(lo, hi)| {
                *q <= lo + 1e-6 || *q >= hi - 1e-6 || *t <= lo + 1e-9 || *t >= hi - 1e-9
            })
        };
        self.summary.hit_joint_limit |= self
            .drives
            .iter()
            .zip(self.q_now.iter().zip(self.target.iter()))
            .any(at_range);
        // Held at a range end: the joint or its target within a milliradian (or a
        // millimetre) of it, where the soft joint limit and the braking before it keep them.
        let held = |(d, (q, t)): (&JointDrive, (&f64, &f64))| {
            d.range.is_some_and(|(lo, hi)| {
                q.min(*t) <= lo + HELD_MARGIN || q.max(*t) >= hi - HELD_MARGIN
            })
        };
        self.at_range_now = self
            .drives
            .iter()
            .zip(self.q_now.iter().zip(self.target.iter()))
            .position(held);
        if let Some(k) = self.at_range_now {
            self.last_held = Some((k, t));
        }
        Ok(())
    }

    /// How the run ended at time `t`: unless it reached the goal, the closest static IK gets
    /// to the final goal inside the joint ranges (LM with restarts, from where the arm ended),
    /// and what held the arm.
    fn ending(&mut self, t: f64) -> Result<Ending, Error> {
        let world = self.clearance.world();
        self.closest.sort_by(|a, b| a.1.total_cmp(&b.1));
        let closest_pairs: Vec<_> = (self.closest.iter().take(CLOSEST_PAIRS))
            .map(|&(g, d, at)| world.report(g, d, at))
            .collect();
        let pairs = match self.measures {
            true => {
                let report = |pairs: &[([GeomId; 2], f64)]| -> Vec<PairReport> {
                    pairs
                        .iter()
                        .map(|(g, d)| world.report(*g, *d, 0.0))
                        .collect()
                };
                WatchedPairs {
                    count: world.pairs().len(),
                    overlapping: report(&self.start_overlaps),
                    inside_margin: report(self.clearance.started_inside()),
                }
            }
            false => WatchedPairs::default(),
        };
        if let Some(closest) = self.summary.reached() {
            return Ok(Ending {
                closest,
                task_closest: Vec::new(),
                unreachable_because: None,
                held_by: None,
                blocked_by: None,
                closest_pairs,
                pairs,
            });
        }
        // Held back by a pair: the step was kept clear of it at the last tick, or the arm's
        // nearest pair is in contact (avoidance off, or a pair it leaves alone).
        let touching = self
            .clearance
            .measure(&self.data, &self.q_now)
            .first()
            .map(|p| (p.geoms, p.distance))
            .filter(|n| n.1 <= TOUCHING);
        // An actuator at its force limit at the end held the arm first: a pair it then came
        // to (the arm sagging onto the floor) is what it met, not what held it.
        let blocked_by = match self.at_force_now {
            Some(_) => None,
            None => self.blocked_now.or(touching),
        }
        .map(|(g, d)| world.report(g, d, t));
        let reach = self.reach(t)?;
        // A joint pinned at its range end while the goal moves on leaves it now and then: held
        // within the last HELD_WINDOW counts.
        let held_joint = self.at_range_now.or(self
            .last_held
            .filter(|h| t - h.1 <= HELD_WINDOW)
            .map(|h| h.0));
        let held_by = match (held_joint, self.at_force_now) {
            (Some(k), _) => Some(format!("joint {} at its range end", self.drives[k].joint)),
            (None, Some(k)) => {
                let d = &self.drives[k];
                let (lo, hi) = d.force_range.unwrap_or((f64::NAN, f64::NAN));
                Some(format!(
                    "actuator {} at its force limit (forcerange {lo} to {hi}, gear {})",
                    self.model.actuator_name(d.actuator),
                    d.gear
                ))
            }
            (None, None) => None,
        };
        Ok(Ending {
            closest: reach.closest,
            task_closest: reach.tasks,
            unreachable_because: reach.because,
            held_by,
            blocked_by,
            closest_pairs,
            pairs,
        })
    }

    /// Whether the final goals are within reach, from where the arm ended: for one task, the
    /// closest static IK gets to it; for several (or a relative one), one static solve of
    /// every task at once, in the loop's own cost, so that tasks that cannot all be met are
    /// out of reach even when each one alone is not.
    fn reach(&self, t: f64) -> Result<Reach, Error> {
        let within = |(e, r): (f64, Option<f64>)| {
            e <= self.params.tol && r.is_none_or(|r| r <= self.params.rot_tol)
        };
        let mm = |e: f64| format!("{:.1} mm", e * 1e3);
        let off = |(e, r): (f64, Option<f64>)| match r {
            Some(r) => format!("{} and {:.1}°", mm(e), r.to_degrees()),
            None => mm(e),
        };
        if let ([_], [None]) = (self.ees.as_slice(), self.bases.as_slice()) {
            let closest = self.closest(0, t)?;
            return Ok(Reach {
                closest,
                tasks: Vec::new(),
                because: (!within(closest)).then(|| {
                    format!(
                        "the closest static IK gets inside the joint ranges is {} off",
                        off(closest)
                    )
                }),
            });
        }
        let tasks = self.closest_together(t)?;
        let mut closest = (0.0f64, None::<f64>);
        for &(e, r) in &tasks {
            closest.0 = closest.0.max(e);
            if let Some(r) = r {
                closest.1 = Some(closest.1.map_or(r, |c| c.max(r)));
            }
        }
        let missed: Vec<usize> = (0..tasks.len()).filter(|&i| !within(tasks[i])).collect();
        let name = |i: usize| self.task_name(i);
        let because = match missed.as_slice() {
            [] => None,
            _ => {
                let mut alone = Vec::new();
                for &i in &missed {
                    let own = self.closest(i, t)?;
                    if !within(own) {
                        alone.push(format!(
                            "{} is out of reach on its own ({} off at best)",
                            name(i),
                            off(own)
                        ));
                    }
                }
                Some(match alone.is_empty() {
                    false => alone.join("; "),
                    true => {
                        let names: Vec<String> = missed.iter().map(|&i| name(i)).collect();
                        let offs: Vec<String> = missed.iter().map(|&i| off(tasks[i])).collect();
                        format!(
                            "{} cannot be met together (each can on its own): one static solve of every task leaves {} off",
                            and_list(&names),
                            and_list(&offs)
                        )
                    }
                })
            }
        };
        Ok(Reach {
            closest,
            tasks,
            because,
        })
    }

    /// Each task's errors (position m, rotation rad) at the configuration one static solve
    /// of all tasks at their goals at `t` finds, from where the arm is: the loop's stacked
    /// cost, its weights included, with restarts.
    fn closest_together(&self, t: f64) -> Result<Vec<(f64, Option<f64>)>, Error> {
        let t_path = self.path_time(t);
        let goals: Vec<Target> = (self.traj.tasks.iter())
            .map(|task| task.target(t_path))
            .collect();
        let mut kin = self.kin.clone();
        let solver = crate::ik::SolverOptions::for_static_ik(crate::ik::SolverKind::Lm).build();
        let found = crate::ik::solve_tasks(
            &mut kin,
            solver.as_ref(),
            &goals,
            self.updater.tasks(),
            &self.q_now,
            &self.static_options(),
        )?;
        Ok(found.errors)
    }

    /// The static solve's options for judging reach: ten times finer than the run's
    /// tolerances.
    fn static_options(&self) -> crate::ik::SolveOptions {
        let defaults = crate::ik::SolveOptions::default();
        crate::ik::SolveOptions {
            tol: defaults
                .tol
                .min(self.params.tol.min(self.params.rot_tol) * 0.1),
            rotation_weight: self.params.rotation_weight,
            ..defaults
        }
    }

    /// The closest static IK gets task `i`'s end effector to its goal at `t` inside the
    /// joint ranges (LM with restarts, from where the arm ended), on that task's own chain
    /// alone (a relative task's: both frames'): (position error m, rotation error rad).
    fn closest(&self, i: usize, t: f64) -> Result<(f64, Option<f64>), Error> {
        let (ee, base) = (self.ees[i], self.bases[i]);
        let goal = self.traj.tasks[i].target(self.path_time(t));
        let mut kin = ArmKinematics::relative(self.model, &[ee], &[base])?;
        let bodies: Vec<_> = std::iter::once(ee)
            .chain(base)
            .map(|e| e.body(self.model))
            .collect();
        let tree = crate::drive::arm_tree(self.model, &bodies)?;
        let q: Vec<f64> = crate::drive::chain_drives(self.model, &tree)?
            .iter()
            .map(|d| self.qpos_now[d.qpos_adr])
            .collect();
        let solver = crate::ik::SolverOptions::for_static_ik(crate::ik::SolverKind::Lm).build();
        let opts = self.static_options();
        if base.is_none() {
            let found = crate::ik::solve(&mut kin, solver.as_ref(), &goal, &q, &opts)?;
            return Ok((found.position_error, found.rotation_error));
        }
        let rows = [crate::ik::TaskRows::one(goal.orientation.is_some())];
        let goals = std::slice::from_ref(&goal);
        let found = crate::ik::solve_tasks(&mut kin, solver.as_ref(), goals, &rows, &q, &opts)?;
        Ok(found.errors[0])
    }

    /// Task `i`'s name in reports: the frame it names, else its end effector's.
    fn task_name(&self, i: usize) -> String {
        match &self.traj.tasks[i].frame {
            Some(frame) => frame.name().to_string(),
            None => self.ees[i].describe(self.model),
        }
    }

    /// Each task's own figures, for a trajectory of several: judged as a run is, at its own
    /// final goal, with what held the arm (`ending`) shared by all.
    fn task_metrics(&mut self, t: f64, ending: &Ending) -> Result<Vec<TaskMetrics>, Error> {
        let summaries = std::mem::take(&mut self.task_summaries);
        let mut tasks = Vec::with_capacity(summaries.len());
        for (i, summary) in summaries.into_iter().enumerate() {
            let closest = match (summary.reached(), ending.task_closest.get(i)) {
                (Some(c), _) => c,
                (None, Some(&c)) => c,
                (None, None) => self.closest(i, t)?,
            };
            let own = Ending {
                closest,
                task_closest: Vec::new(),
                unreachable_because: ending.unreachable_because.clone(),
                held_by: ending.held_by.clone(),
                blocked_by: ending.blocked_by.clone(),
                closest_pairs: ending.closest_pairs.clone(),
                pairs: ending.pairs.clone(),
            };
            tasks.push(TaskMetrics {
                name: self.task_name(i),
                end_effector: match self.bases[i] {
                    Some(base) => format!(
                        "{} relative to {}",
                        self.ees[i].describe(self.model),
                        base.describe(self.model)
                    ),
                    None => self.ees[i].describe(self.model),
                },
                metrics: summary.finish(&self.drives, own),
            });
        }
        Ok(tasks)
    }

    /// Adds this tick to the summary and hands it to `observer`. With several tasks the
    /// tick's end effector, goal and errors are the worst task's.
    fn record(&mut self, t: f64, observer: &mut dyn Observer) -> Result<(), Error> {
        for (i, sample) in self.samples.iter_mut().enumerate() {
            let (goal, measured) = (&self.goals[i], &self.measured[i]);
            // A relative task's goal in the world: the offset from where its frame is.
            let base = self.base_measured[i];
            let at = base.map_or(goal.position, |b| b.position + goal.position);
            // Its orientation in its frame's axes.
            let turned = base.map_or(measured.orientation, |b| {
                b.orientation.inverse() * measured.orientation
            });
            *sample = TaskSample {
                ee: measured.position,
                goal: at,
                rot_error: goal.orientation.map(|g| rotation_error(&g, &turned).norm()),
                error: (at - measured.position).norm(),
            };
        }
        let worst = (self.samples.iter())
            .max_by(|a, b| a.error.total_cmp(&b.error))
            .copied()
            .expect("a run has a task");
        let several = self.samples.len() > 1;
        let tick = Tick {
            t,
            q: &self.q_now,
            ctrl: &self.ctrl_now,
            target: self.target.as_slice(),
            force: &self.force_now,
            ee: worst.ee,
            goal: worst.goal,
            rot_error: (self.samples.iter())
                .filter_map(|s| s.rot_error)
                .reduce(f64::max),
            error: worst.error,
            clearance: self
                .measures
                .then(|| self.nearest_now.map_or(f64::INFINITY, |n| n.1)),
            tasks: if several { &self.samples } else { &[] },
        };
        // The metrics are the path's: from the end of the approach, on the path's clock.
        if t >= self.lead {
            let path_tick = Tick {
                t: t - self.lead,
                ..tick
            };
            self.summary.add(&path_tick);
            for (summary, sample) in self.task_summaries.iter_mut().zip(&self.samples) {
                summary.add(&Tick {
                    ee: sample.ee,
                    goal: sample.goal,
                    error: sample.error,
                    rot_error: sample.rot_error,
                    ..path_tick
                });
            }
        }
        observer.tick(&tick)
    }

    /// Integrates the step (`mj_step2`) and notes actuators at their force limits.
    fn advance(&mut self) {
        self.data.step2();
        let force = self.data.actuator_force();
        self.at_force_now = self.drives.iter().position(|d| {
            d.force_range.is_some_and(|(lo, hi)| {
                let f = force[d.actuator.0];
                f <= lo + 1e-9 || f >= hi - 1e-9
            })
        });
        self.summary.hit_force_limit |= self.at_force_now.is_some();
    }
}

/// The frames due at a fixed rate of simulated time.
struct FrameSampler {
    count: usize,
    done: usize,
    fps: f64,
    /// When the path's clock starts (s).
    lead: f64,
}

impl FrameSampler {
    /// Hands `observer` the frames whose time falls in `[t, t + dt)`, each interpolated
    /// between this tick's state `now` and the next one's, `next`; a relative task's goal is
    /// this tick's (`samples`).
    fn emit(
        &mut self,
        (t, dt): (f64, f64),
        (now, next): (&[f64], &[f64]),
        traj: &Trajectory,
        samples: &[TaskSample],
        observer: &mut dyn Observer,
    ) -> Result<(), Error> {
        while self.done < self.count {
            let t_frame = self.done as f64 / self.fps;
            if t_frame >= t + dt - 1e-12 {
                break;
            }
            let w = ((t_frame - t) / dt).clamp(0.0, 1.0);
            let qpos = now.iter().zip(next).map(|(a, b)| a + (b - a) * w).collect();
            // A relative task's goal moves with its other frame: this tick's.
            let goals: Vec<_> = (traj.tasks.iter().enumerate())
                .map(|(i, task)| match task.relative_to() {
                    Some(_) => samples[i].goal,
                    None => task.motion((t_frame - self.lead).max(0.0)).position,
                })
                .collect();
            observer.frame(FrameState {
                index: self.done,
                t: t_frame,
                qpos,
                goal: goals[0],
                goals,
            })?;
            self.done += 1;
        }
        Ok(())
    }
}
