//! The closed loop: every tick read the arm's state, update the joint targets by differential
//! IK, compute each actuator's input ([`control`]), check stability, hand the tick and any
//! frames due to an [`Observer`], step the physics. [`metrics`] sums the run up.

mod actuate;
pub mod approach;
pub mod control;
mod detour;
mod ending;
mod error;
mod frames;
pub mod metrics;
mod monitor;
mod observe;
mod params;
mod prepare;
pub mod rehearsal;
mod replan;

use nalgebra::DVector;

pub use approach::{ApproachMode, PlanReport};
pub use control::{
    Bound, LoopOptions, Preset, RateLimits, TargetUpdate, TargetUpdater, TaskGoals, UpdateLaw,
};
pub use detour::DetourReport;
pub use error::LoopError;
pub use metrics::{
    BlockedTime, HeldBack, HeldBy, JointLimitTicks, Metrics, Offset, Status, TaskMetrics,
    Unreachable,
};
pub use observe::{FrameState, Observer, SimResult, TaskSample, Tick, TickRecord};
pub use params::{
    frame_count, rate_limits, simulated_duration, tick_count, LoopParams, PerJoint, Posture,
    DEFAULT_MAX_JOINT_ACC, DEFAULT_MAX_JOINT_VEL, MAX_BANDWIDTH_TIMESTEP,
};
pub use replan::Replan;

use crate::drive::JointDrive;
use crate::ik::{rotation_error, Kinematics, Pose, Target};
use crate::kin::{ArmKinematics, EndEffector};
use crate::mj::{Data, Model};
use crate::traj::{GoalMotion, Task, Trajectory};
use crate::world::{Proximity, Surroundings};
use crate::{Error, Stop};
use control::{clamp_to_ranges, JointLoop};
use frames::FrameSampler;
use metrics::MetricsAccumulator;
use monitor::Monitor;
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
    observer.planned(&run.approach.plan)?;
    let dt = model.timestep();
    // The approach's ticks, then the path's.
    let n_ticks = run.approach.ticks + tick_count(params.duration, dt);
    // Frames of the time actually simulated (a whole number of ticks), so that every count
    // agrees with what is written: --duration 4.0009 simulates 4.000 s, 240 frames.
    let mut frames = FrameSampler {
        count: frame_count(n_ticks as f64 * dt, params.fps),
        done: 0,
        fps: params.fps,
        lead: run.approach.lead,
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
        run.get_free(t);
        run.advance();
        frames.emit(
            (t, dt),
            (&run.plant.qpos, run.plant.data.qpos()),
            &run.tasks,
            observer,
        )?;
    }
    let t_end = n_ticks as f64 * dt;
    let ending = run.ending(t_end)?;
    let mut tasks = run.task_metrics(t_end, &ending)?;
    let (blocked_s, blocked_time) = run.monitor.blocked_time(dt);
    for task in &mut tasks {
        (task.metrics.blocked_s, task.metrics.blocked_time) = (blocked_s, blocked_time.clone());
    }
    let mut metrics = run.monitor.summary.finish(&run.plant.drives, ending);
    metrics.approach = run.approach.plan;
    metrics.tasks = tasks;
    (metrics.blocked_s, metrics.blocked_time) = (blocked_s, blocked_time);
    Ok(metrics)
}

/// The loop's state between ticks, split as a tick uses it: the simulated arm, the tasks,
/// the controller, what the run watches and sums up, and the move before the path. Every
/// buffer is reused, so that a tick allocates nothing.
struct ClosedLoop<'a> {
    model: &'a Model,
    params: &'a LoopParams,
    traj: &'a Trajectory,
    plant: Plant<'a>,
    tasks: Tasks<'a>,
    control: Controller,
    monitor: Monitor<'a>,
    approach: Approach,
}

/// The simulated arm: MuJoCo's state, the chain's joints, and what each tick reads of them.
struct Plant<'a> {
    data: Data<'a>,
    drives: Vec<JointDrive>,
    /// Per chain joint: positions (as sensed, then as read back after control) and
    /// velocities (as sensed).
    q: Vec<f64>,
    qvel: Vec<f64>,
    /// Per chain joint: servo inputs and actuator forces, read back after control.
    ctrl: Vec<f64>,
    force: Vec<f64>,
    /// The whole state, for the frames.
    qpos: Vec<f64>,
    /// The mocap body that shows the first task's goal, when the scene has one (`goal`).
    goal_marker: Option<usize>,
    warnings_at_start: [i32; crate::mj::WARNING_KIND_COUNT],
}

/// The tasks: each one's own state, and this tick's goals as the target update takes them.
struct Tasks<'a> {
    each: Vec<TaskState<'a>>,
    /// Per task, this tick: its goal and the goal's motion.
    targets: Vec<Target>,
    motions: Vec<GoalMotion>,
    /// Per task, this tick: what is logged of it.
    samples: Vec<TaskSample>,
}

/// One task: what it asks, the frame it steers and the one it is held relative to (a relative
/// task's), where they are this tick, and its own figures.
struct TaskState<'a> {
    task: &'a Task,
    ee: EndEffector,
    base: Option<EndEffector>,
    measured: Pose,
    base_measured: Option<Pose>,
    /// Its own summary figures, in a run of several tasks.
    summary: Option<MetricsAccumulator>,
}

/// The controller: the kinematics the update solves on, the target update, the joint loop,
/// and the compensation's buffers.
struct Controller {
    kin: ArmKinematics,
    updater: TargetUpdater,
    actuation: Actuation,
    rates: RateLimits,
    /// The posture pull in the chain's coordinates.
    posture: Option<Posture>,
    /// The pull toward a detour's configuration, moved along it each tick.
    detour_posture: Posture,
    /// The joint targets (chain order).
    target: DVector<f64>,
    /// Per dof: the bias forces.
    bias: Vec<f64>,
    /// Per chain joint: the force its dry friction will take this tick, fed forward.
    friction: Vec<f64>,
    /// Whether any chain joint has dry friction.
    has_friction: bool,
    /// The pairs near the arm as the targets would have them (the update's QP rows).
    near_targets: Vec<Proximity>,
}

/// The joint loop and its buffers: per dof, the acceleration asked for and the torque that
/// gives it.
struct Actuation {
    joint_loop: JointLoop,
    accel: Vec<f64>,
    torque: Vec<f64>,
}

/// The move onto the path's branch before the path: what the planner found, the move (if
/// one is made), its length in ticks and in time (s; the path's clock starts at `lead`).
struct Approach {
    plan: PlanReport,
    motion: Option<approach::JointMove>,
    ticks: usize,
    lead: f64,
    /// The move's velocity and acceleration this tick.
    velocity: DVector<f64>,
    acceleration: DVector<f64>,
    /// The detour around what stands on the path, when one was planned: the loop steers
    /// toward the path's goal plus the plan's offset, its redundancy pulled toward the
    /// plan's configuration ([`Controller::detour_posture`]).
    detour: Option<detour::Detour>,
}

impl Approach {
    /// The path's clock at simulated time `t`: it starts when the approach ends.
    fn path_time(&self, t: f64) -> f64 {
        (t - self.lead).max(0.0)
    }

    /// Whether the move, not the path, drives the targets at `t`.
    fn moving(&self, t: f64) -> bool {
        self.motion.is_some() && t < self.lead
    }
}

impl<'a> ClosedLoop<'a> {
    /// Reads the state: each task's goal, the goal marker moved to the first, positions,
    /// velocities and bias forces (`mj_step1`) and each end effector measured.
    fn sense(&mut self, t: f64) {
        let t_path = self.approach.path_time(t);
        let tasks = &mut self.tasks;
        for (goal, state) in tasks.targets.iter_mut().zip(&tasks.each) {
            *goal = state.task.target(t_path);
        }
        let plant = &mut self.plant;
        if let Some(i) = plant.goal_marker {
            plant.data.set_mocap_pos(i, &tasks.targets[0].position);
        }
        plant.data.step1();
        for state in &mut tasks.each {
            state.measured = state.ee.pose(&plant.data);
            state.base_measured = state.base.map(|b| b.pose(&plant.data));
        }
        for (k, d) in plant.drives.iter().enumerate() {
            plant.q[k] = plant.data.qpos()[d.qpos_adr];
            plant.qvel[k] = plant.data.qvel()[d.dof_adr];
        }
        self.monitor.measure(&self.plant, &self.control.rates, t);
    }

    /// Updates the targets toward the goals, sets every chain actuator's input and cancels
    /// gravity and Coriolis forces where the options ask for it.
    fn control(&mut self, t: f64) -> Result<(), Error> {
        match self.approach.moving(t) {
            true => self.approach_step(t),
            false => self.track(t)?,
        }
        let options = self.params.options;
        if options.gravity_compensation || options.friction_feedforward {
            self.control.apply_forces(options, &mut self.plant);
        }
        Ok(())
    }

    /// One tick of the move onto the path's branch: the targets follow it (clear of overlaps
    /// by the plan) and the actuators follow the targets.
    fn approach_step(&mut self, t: f64) {
        let Some(motion) = &self.approach.motion else {
            return;
        };
        let control = &mut self.control;
        motion.sample(
            t,
            control.target.as_mut_slice(),
            self.approach.velocity.as_mut_slice(),
            self.approach.acceleration.as_mut_slice(),
        );
        clamp_to_ranges(&mut control.target, control.kin.limits());
        let update = TargetUpdate {
            velocity: &self.approach.velocity,
            acceleration: &self.approach.acceleration,
            bound: Bound::default(),
            manipulability: f64::NAN,
            blocked_by: None,
        };
        let guard = self.monitor.guard(self.params.avoidance.as_ref());
        let held =
            (control.actuation).actuate(&mut self.plant, control.target.as_slice(), &update, guard);
        let near = self.monitor.clearance.near();
        self.monitor.blocked_now = held.map(|i| (near[i].geoms, near[i].distance));
    }

    /// One tick of tracking: the IK update moves the targets toward the goals, kept clear of
    /// the pairs near the arm, and the actuators follow the targets.
    fn track(&mut self, t: f64) -> Result<(), Error> {
        let control = &mut self.control;
        let t_path = self.approach.path_time(t);
        let detour = self.approach.detour.as_ref();
        if let Some(d) = detour {
            d.configuration(t_path, &mut control.detour_posture.target);
        }
        let law = UpdateLaw {
            posture: match detour {
                Some(_) => Some(&control.detour_posture),
                None => control.posture.as_ref(),
            },
            ..self.params.law(&control.rates, self.model.timestep())
        };
        let tasks = &mut self.tasks;
        for (motion, state) in tasks.motions.iter_mut().zip(&tasks.each) {
            *motion = state.task.motion(t_path);
        }
        // The pairs as the targets would have them: the simulated arm's, moved on to the
        // targets along each pair's gradient. With avoidance off the loop runs as if alone
        // (no measuring); the end of the run still looks for contacts.
        control.near_targets.clear();
        if law.avoidance.is_some() {
            for p in self.monitor.clearance.near() {
                let mut at_targets = p.clone();
                let ahead: f64 = (p
                    .gradient
                    .iter()
                    .zip(control.target.iter().zip(&self.plant.q)))
                .map(|(g, (t, q))| g * (t - q))
                .sum();
                at_targets.distance += ahead;
                control.near_targets.push(at_targets);
            }
        }
        // A detour steers the one task by the plan's offset from its path there; every
        // figure is still measured against the path's own goal (`tasks.targets`).
        let steered = detour.map(|d| d.steer(t_path, &tasks.targets[0], &tasks.motions[0]));
        let goals = match &steered {
            Some((target, motion)) => TaskGoals {
                targets: target,
                motions: motion,
            },
            None => TaskGoals {
                targets: &tasks.targets,
                motions: &tasks.motions,
            },
        };
        let update = control
            .updater
            .update(
                &law,
                &mut control.kin,
                &self.plant.q,
                goals,
                &control.near_targets,
                &mut control.target,
            )
            .map_err(|source| LoopError::IkStep { t, source })?;
        let monitor = &mut self.monitor;
        monitor.summary.add_update(&update);
        for summary in tasks.each.iter_mut().filter_map(|s| s.summary.as_mut()) {
            summary.add_update(&update);
        }
        let guard = monitor.guard(self.params.avoidance.as_ref());
        let held =
            (control.actuation).actuate(&mut self.plant, control.target.as_slice(), &update, guard);
        // The pair that held the arm back: the one its own braking kept it from, else the
        // one that held the targets; at its distance from the simulated arm.
        let near = monitor.clearance.near();
        monitor.blocked_now = held
            .or(update.blocked_by)
            .map(|i| (near[i].geoms, near[i].distance));
        Ok(())
    }

    /// Reads back what this tick will log, fails if MuJoCo warned or the state is no longer
    /// finite, and notes joints at their ranges.
    fn read_back(&mut self, t: f64) -> Result<(), Error> {
        self.plant.read_back(t)?;
        self.monitor
            .note_ranges(&self.plant, self.control.target.as_slice(), t);
        Ok(())
    }

    /// Adds this tick to the summary and hands it to `observer`. With several tasks the
    /// tick's end effector, goal and errors are the worst task's.
    fn record(&mut self, t: f64, observer: &mut dyn Observer) -> Result<(), Error> {
        let tasks = &mut self.tasks;
        for (i, state) in tasks.each.iter().enumerate() {
            let (goal, measured) = (&tasks.targets[i], &state.measured);
            // A relative task's goal in the world: the offset from where its frame is.
            let base = state.base_measured;
            let at = base.map_or(goal.position, |b| b.position + goal.position);
            // Its orientation in its frame's axes.
            let turned = base.map_or(measured.orientation, |b| {
                b.orientation.inverse() * measured.orientation
            });
            tasks.samples[i] = TaskSample {
                ee: measured.position,
                goal: at,
                rot_error: goal.orientation.map(|g| rotation_error(&g, &turned).norm()),
                error: (at - measured.position).norm(),
            };
        }
        let worst = (tasks.samples.iter())
            .max_by(|a, b| a.error.total_cmp(&b.error))
            .copied()
            .expect("a run has a task");
        let several = tasks.samples.len() > 1;
        let monitor = &mut self.monitor;
        let tick = Tick {
            t,
            q: &self.plant.q,
            qpos: &self.plant.qpos,
            ctrl: &self.plant.ctrl,
            target: self.control.target.as_slice(),
            force: &self.plant.force,
            ee: worst.ee,
            goal: worst.goal,
            rot_error: (tasks.samples.iter())
                .filter_map(|s| s.rot_error)
                .reduce(f64::max),
            error: worst.error,
            clearance: monitor
                .measures
                .then(|| monitor.nearest_now.map_or(f64::INFINITY, |n| n.1)),
            tasks: if several { &tasks.samples } else { &[] },
        };
        // The metrics are the path's: from the end of the approach, on the path's clock.
        if t >= self.approach.lead {
            let path_tick = Tick {
                t: t - self.approach.lead,
                ..tick
            };
            monitor.summary.add(&path_tick);
            let margin = self.params.avoidance.map_or(0.0, |a| a.margin);
            // A tick the plan takes the arm off the path around what is in the way is not
            // one where the path was clear, as one where a pair held it back is not.
            let detoured =
                (self.approach.detour.as_ref()).is_some_and(|d| d.leaves_path(path_tick.t));
            let clear = !monitor.note_held(margin, path_tick.t) && !detoured;
            if clear {
                monitor.summary.add_clear(&path_tick);
            }
            for (state, sample) in tasks.each.iter_mut().zip(&tasks.samples) {
                if let Some(summary) = &mut state.summary {
                    let own = Tick {
                        ee: sample.ee,
                        goal: sample.goal,
                        error: sample.error,
                        rot_error: sample.rot_error,
                        ..path_tick
                    };
                    summary.add(&own);
                    if clear {
                        summary.add_clear(&own);
                    }
                }
            }
        }
        observer.tick(&tick)
    }

    /// Integrates the step (`mj_step2`) and notes actuators at their force limits.
    fn advance(&mut self) {
        let plant = &mut self.plant;
        plant.data.step2();
        let force = plant.data.actuator_force();
        self.monitor.at_force_now = plant.drives.iter().position(|d| {
            d.force_range.is_some_and(|(lo, hi)| {
                let f = force[d.actuator.0];
                f <= lo + 1e-9 || f >= hi - 1e-9
            })
        });
        self.monitor.summary.hit_force_limit |= self.monitor.at_force_now.is_some();
    }
}

impl Plant<'_> {
    /// Reads back what this tick will log; fails if MuJoCo warned or the state is no longer
    /// finite.
    fn read_back(&mut self, t: f64) -> Result<(), Error> {
        self.qpos.copy_from_slice(self.data.qpos());
        for (k, d) in self.drives.iter().enumerate() {
            self.q[k] = self.qpos[d.qpos_adr];
            self.ctrl[k] = self.data.ctrl()[d.actuator.0];
            self.force[k] = self.data.actuator_force()[d.actuator.0];
        }
        let warning = self.data.new_warning(&self.warnings_at_start);
        let finite = (self.qpos.iter())
            .chain(self.data.qvel())
            .all(|v| v.is_finite());
        match (warning, finite) {
            (Some(warning), _) => Err(LoopError::Warning { t, warning }.into()),
            (None, false) => Err(LoopError::NotFinite { t }.into()),
            (None, true) => Ok(()),
        }
    }
}
