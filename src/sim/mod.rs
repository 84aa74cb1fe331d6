//! The closed loop: every tick read the arm's state, update the joint targets by differential
//! IK ([`controller`]), send them to the position servos, step the physics. Frames are
//! sampled at a fixed rate of simulated time for the renderer; [`metrics`] sums the run up.

pub mod controller;
pub mod metrics;

use nalgebra::{DVector, Vector3};

pub use controller::{Bound, Controller, LoopOptions, RateLimits, TargetUpdater, UpdateLaw};
pub use metrics::{JointLimitTicks, Metrics, Reach};

use crate::ik::{rotation_error, SolverOptions};
use crate::kin::{ArmKinematics, EndEffector};
use crate::mj::{Data, JointDrive, Model};
use crate::traj::Trajectory;
use crate::Error;
use metrics::MetricsAccumulator;

/// Parameters of the closed loop. Defaults are the blog's.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopParams {
    /// What the update does; [`Controller`] names the presets. Default: `Controller::Default`.
    pub options: LoopOptions,
    /// The IK step and its options (step size α: too small lags, too large overshoots near
    /// singularities; LM's damping λ in m²: too little gives huge steps near singular poses,
    /// too much slow convergence). Default LM, α 0.5, λ 0.15.
    pub solver: SolverOptions,
    /// Error (m) counted as reached; the blog controller stops updating below it. Default 0.01.
    pub tol: f64,
    /// Metres per radian when a trajectory has an orientation. Default 0.3.
    pub rotation_weight: f64,
    /// Largest speed of each joint target (rad/s, m/s for a slide); `None` for
    /// [`DEFAULT_MAX_JOINT_VEL`].
    pub max_joint_vel: Option<PerJoint>,
    /// Largest acceleration of each joint target (rad/s², m/s²); `None` for
    /// [`DEFAULT_MAX_JOINT_ACC`].
    pub max_joint_acc: Option<PerJoint>,
    /// Posture (rad) the arm is drawn toward in the directions the target leaves free
    /// (the nullspace of J); `None` for none.
    pub posture: Option<Vec<f64>>,
    /// Gain of that pull per update (0 to 1). Default 0.05.
    pub posture_gain: f64,
    /// IK updates per physics tick, with kinematic targets (one otherwise). Default 2: with the
    /// targets warm-started where they are heading, one update leaves 0.015 mm RMS on the
    /// circle, two 0.007 mm, four 0.003 mm, at 0.6 µs an update.
    pub updates_per_tick: u32,
    /// Run length (s).
    pub duration: f64,
    /// Frame rate for rendering (Hz of simulated time). Default 60.
    pub fps: f64,
    /// Natural frequency ω (rad/s) of the joint loop simrun closes (through a servo with
    /// [`LoopOptions::computed_torque`], and always around a torque motor): the joint error
    /// obeys ë + 2ωė + ω²e = 0, critically damped. Default 40: higher tracks closer (the
    /// error on the circle halves as ω doubles) but the loop is explicit, so ω·timestep must
    /// stay well below 1.
    pub bandwidth: f64,
}

/// One value for every joint, or one per joint (chain order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same for every joint.
    All(f64),
    /// One per chain joint.
    Each(Vec<f64>),
}

impl PerJoint {
    /// The values for `n` joints; `what` names the option in the error.
    pub fn resolve(&self, n: usize, what: &str) -> Result<Vec<f64>, Error> {
        match self {
            PerJoint::All(v) => Ok(vec![*v; n]),
            PerJoint::Each(v) if v.len() == n => Ok(v.clone()),
            PerJoint::Each(v) => Err(Error::Config(format!(
                "{what} gives {} values; the arm has {n} joints (give one value for all, or one per joint)",
                v.len()
            ))),
        }
    }
}

/// Largest ω·timestep of the joint loop (see [`LoopParams::effective_bandwidth`]).
pub const MAX_BANDWIDTH_TIMESTEP: f64 = 0.25;

/// Joint target speed limit when neither a flag nor the model gives one: π rad/s for a hinge
/// (the UR5e's datasheet figure for every joint), 1 m/s for a slide.
pub const DEFAULT_MAX_JOINT_VEL: (f64, f64) = (std::f64::consts::PI, 1.0);
/// Joint target acceleration limit by default: 20 rad/s² for a hinge, 5 m/s² for a slide
/// (at 10 the 7-DoF test arm still closes in on the circle after 1 s: 3.7 mm RMS, 0.015 mm at
/// 20).
pub const DEFAULT_MAX_JOINT_ACC: (f64, f64) = (20.0, 5.0);

impl LoopParams {
    /// The controller preset's name, or `custom` for options that match none.
    pub fn controller_name(&self) -> &'static str {
        self.options.preset().map_or("custom", Controller::name)
    }

    /// The joint loop's natural frequency on a model stepping at `dt`: `bandwidth`, at most
    /// `MAX_BANDWIDTH_TIMESTEP / dt`. The loop is explicit (its torque is computed from the
    /// state at the start of the tick), so a coarse timestep needs a slower loop to stay
    /// stable; 40 rad/s needs dt ≤ 6 ms.
    pub fn effective_bandwidth(&self, dt: f64) -> f64 {
        self.bandwidth.min(MAX_BANDWIDTH_TIMESTEP / dt)
    }

    /// The part of the parameters the update law reads.
    pub fn law<'a>(&'a self, rates: &'a RateLimits, dt: f64) -> UpdateLaw<'a> {
        UpdateLaw {
            options: self.options,
            rotation_weight: self.rotation_weight,
            tol: self.tol,
            updates_per_tick: self.updates_per_tick,
            dt,
            rates,
            posture: self.posture.as_deref().map(|p| (p, self.posture_gain)),
        }
    }
}

impl Default for LoopParams {
    fn default() -> Self {
        LoopParams {
            options: LoopOptions::default(),
            solver: SolverOptions::default(),
            rotation_weight: 0.3,
            max_joint_vel: None,
            max_joint_acc: None,
            posture: None,
            posture_gain: 0.05,
            tol: 0.01,
            updates_per_tick: 2,
            duration: 4.0,
            fps: 60.0,
            bandwidth: 40.0,
        }
    }
}

/// One physics tick as the loop sees it, handed to an [`Observer`]. It borrows the loop's
/// buffers, so observing a tick allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick<'a> {
    /// Simulated time (s).
    pub t: f64,
    /// The chain joints' positions (rad or m), root first.
    pub q: &'a [f64],
    /// The chain servos' inputs sent this tick: gear × (joint target + velocity feed-forward).
    pub ctrl: &'a [f64],
    /// Joint targets of this tick (rad), before feed-forward.
    pub target: &'a [f64],
    /// The chain actuators' force (N·m or N, in the actuator's own units, as its force range
    /// is given) over the step that led to this tick.
    pub force: &'a [f64],
    /// End-effector position (m).
    pub ee: Vector3<f64>,
    /// Goal position (m).
    pub goal: Vector3<f64>,
    /// ‖goal − ee‖ (m).
    pub error: f64,
    /// Angle between goal and end-effector orientation (rad), for pose targets.
    pub rot_error: Option<f64>,
}

/// An owned copy of a [`Tick`], as [`simulate`] keeps them.
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// Simulated time (s).
    pub t: f64,
    /// Joint positions (rad).
    pub q: Vec<f64>,
    /// Servo inputs sent this tick (rad).
    pub ctrl: Vec<f64>,
    /// Joint targets of this tick (rad).
    pub target: Vec<f64>,
    /// End-effector position (m).
    pub ee: Vector3<f64>,
    /// Goal position (m).
    pub goal: Vector3<f64>,
    /// ‖goal − ee‖ (m).
    pub error: f64,
    /// Orientation error (rad), for pose targets.
    pub rot_error: Option<f64>,
}

impl From<&Tick<'_>> for TickRecord {
    fn from(t: &Tick<'_>) -> TickRecord {
        TickRecord {
            t: t.t,
            q: t.q.to_vec(),
            ctrl: t.ctrl.to_vec(),
            target: t.target.to_vec(),
            ee: t.ee,
            goal: t.goal,
            error: t.error,
            rot_error: t.rot_error,
        }
    }
}

/// What a run does with its ticks and frames as they happen: write them, plot them, keep them.
/// The loop itself keeps nothing per tick, so a run's memory does not grow with its length.
/// Both methods ignore what they are given unless an observer overrides them.
pub trait Observer {
    /// Every tick, in order, and once more for the final state at t = duration. An error stops
    /// the run.
    fn tick(&mut self, _tick: &Tick<'_>) -> Result<(), Error> {
        Ok(())
    }
    /// Every frame time, in order.
    fn frame(&mut self, _frame: FrameState) -> Result<(), Error> {
        Ok(())
    }
}

/// Keeps nothing: a sweep cell needs only the [`Metrics`].
impl Observer for () {}

/// Keeps the frames only: what rendering needs.
impl Observer for Vec<FrameState> {
    fn frame(&mut self, frame: FrameState) -> Result<(), Error> {
        self.push(frame);
        Ok(())
    }
}

/// Keeps every tick and frame, for [`simulate`].
#[derive(Debug, Default)]
struct Recorder {
    ticks: Vec<TickRecord>,
    frames: Vec<FrameState>,
}

impl Observer for Recorder {
    fn tick(&mut self, tick: &Tick<'_>) -> Result<(), Error> {
        self.ticks.push(tick.into());
        Ok(())
    }
    fn frame(&mut self, frame: FrameState) -> Result<(), Error> {
        self.frames.push(frame);
        Ok(())
    }
}

/// What the renderer needs to draw frame `index` at `t = index / fps`.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameState {
    /// Frame number.
    pub index: usize,
    /// Simulated time (s).
    pub t: f64,
    /// Joint positions at `t`, interpolated between the two ticks around it (rad).
    pub qpos: Vec<f64>,
    /// Goal at `t` (m).
    pub goal: Vector3<f64>,
}

/// Result of [`simulate`]: everything the run produced, kept in memory.
#[derive(Debug, Clone)]
pub struct SimResult {
    /// One record per tick, plus one for the final state at t = duration.
    pub ticks: Vec<TickRecord>,
    /// Frames to render, at `fps` Hz of simulated time.
    pub frames: Vec<FrameState>,
    /// Summary figures.
    pub metrics: Metrics,
}

/// Runs the closed loop on `model` from `start` (joint angles, rad) along `traj` and keeps
/// every tick and frame. Long runs should use [`simulate_with`] and stream instead.
pub fn simulate(
    model: &Model,
    traj: &Trajectory,
    ee: EndEffector,
    start: &[f64],
    params: &LoopParams,
) -> Result<SimResult, Error> {
    let mut recorder = Recorder::default();
    let metrics = simulate_with(model, traj, ee, start, params, &mut recorder)?;
    Ok(SimResult {
        ticks: recorder.ticks,
        frames: recorder.frames,
        metrics,
    })
}

/// Runs the closed loop, handing each tick and frame to `observer` as it happens; returns the
/// summary figures. Memory use does not depend on the run's length.
pub fn simulate_with(
    model: &Model,
    traj: &Trajectory,
    ee: EndEffector,
    start: &[f64],
    params: &LoopParams,
    observer: &mut dyn Observer,
) -> Result<Metrics, Error> {
    let servos = model.arm_servos(ee.body(model))?;
    let n = servos.len();
    if start.len() != model.nq() {
        return Err(Error::Config(format!(
            "start pose has {} values, the model has {} joint positions",
            start.len(),
            model.nq()
        )));
    }
    // The posture pull, in the chain's coordinates.
    let posture: Option<Vec<f64>> = match &params.posture {
        Some(p) if p.len() != model.nq() => {
            return Err(Error::Config(format!(
                "posture has {} values, the model has {} joint positions",
                p.len(),
                model.nq()
            )))
        }
        Some(p) => Some(servos.iter().map(|s| p[s.qpos_adr]).collect()),
        None => None,
    };
    let dt = model.timestep();
    let n_ticks = tick_count(params.duration, dt);
    if n_ticks == 0 {
        return Err(Error::Config(format!(
            "duration {} s is shorter than one timestep ({dt} s)",
            params.duration
        )));
    }
    // Frames of the time actually simulated (a whole number of ticks), so that every count
    // agrees with what is written: --duration 4.0009 simulates 4.000 s, 240 frames.
    let frame_count = frame_count(simulated_duration(params.duration, dt), params.fps);
    let rows = if traj.orientation.is_some() { 6 } else { 3 };

    let mut data = Data::new(model);
    data.qpos_mut().copy_from_slice(start);
    let mut kin = ArmKinematics::new(model, ee)?;
    let mocap = model.body("goal").and_then(|b| model.mocap_index(b));

    // Actuators off the chain (a gripper) hold the home keyframe's controls.
    if let Some(home) = model.key("home") {
        data.ctrl_mut().copy_from_slice(&model.key_ctrl(home));
    }
    let mut target = DVector::from_iterator(n, servos.iter().map(|s| start[s.qpos_adr]));
    controller::clamp_to_ranges(&mut target, crate::ik::Kinematics::limits(&kin));
    for (k, s) in servos.iter().enumerate() {
        if s.motor_gain.is_none() {
            data.ctrl_mut()[s.actuator.0] = s.command(target[k], 0.0);
        }
    }
    let rates = rate_limits(&servos, params)?;
    let mut updater = TargetUpdater::new(&params.solver, rows, n);
    let law = UpdateLaw {
        posture: posture.as_deref().map(|p| (p, params.posture_gain)),
        ..params.law(&rates, dt)
    };
    let opts = law.options;
    // The joint loop's gains (ë + 2ωė + ω²e = 0) and the damping the integrator treats
    // implicitly, which the arm's effective inertia includes.
    let omega = params.effective_bandwidth(dt);
    let (kp, kd) = (omega * omega, 2.0 * omega);
    let integrator = model.integrator();
    let implicit: Vec<f64> = servos
        .iter()
        .map(|s| {
            if opts.implicit_inertia {
                s.implicit_damping(integrator)
            } else {
                0.0
            }
        })
        .collect();
    let mut accel = vec![0.0; model.nv()];
    let mut torque = vec![0.0; model.nv()];
    // Buffers reused every tick: the loop allocates nothing per tick. `q_now` and `ctrl_now`
    // are the chain's joints and servo inputs; `qpos_now` the whole state, for the frames.
    let mut q_now = vec![0.0; n];
    let mut ctrl_now = vec![0.0; n];
    let mut force_now = vec![0.0; n];
    let mut qpos_now = vec![0.0; model.nq()];
    let mut bias = vec![0.0; model.nv()];
    let mut summary = MetricsAccumulator::new(params.tol);
    let mut frames_done = 0;
    let warnings_at_start = data.warning_counts();

    for tick in 0..=n_ticks {
        let t = tick as f64 * dt;
        if tick % 4096 == 0 && crate::interrupt::requested() {
            return Err(Error::Interrupted(format!(
                "interrupted at t = {t:.3} s of simulated time"
            )));
        }
        let goal = traj.target(t);
        let motion = traj.motion(t);
        if let Some(i) = mocap {
            data.set_mocap_pos(i, &goal.position);
        }
        // Positions, velocities and bias forces of the current state.
        data.step1();
        let measured = ee.pose(&data);
        let error = goal.position - measured.position;
        let rot_error = goal
            .orientation
            .map(|g| rotation_error(&g, &measured.orientation).norm());
        if tick < n_ticks {
            for (q, s) in q_now.iter_mut().zip(&servos) {
                *q = data.qpos()[s.qpos_adr];
            }
            updater
                .update(&law, &mut kin, &q_now, &goal, &motion, &mut target)
                .map_err(|e| Error::Unstable(format!("IK step failed at t = {t:.3} s: {e}")))?;
            summary.add_update(&updater);
            let (v_ref, a_ref) = (updater.velocity(), updater.acceleration());
            // The joint acceleration asked for: the targets' own, plus (where simrun closes
            // the loop) the PD toward them. M_eff times it is the torque to apply.
            accel.fill(0.0);
            for (k, s) in servos.iter().enumerate() {
                let (q, qd) = (data.qpos()[s.qpos_adr], data.qvel()[s.dof_adr]);
                let velocity = if opts.velocity_feedforward {
                    v_ref[k]
                } else {
                    0.0
                };
                let mut a = if opts.acceleration_feedforward {
                    a_ref[k]
                } else {
                    0.0
                };
                if opts.computed_torque || s.motor_gain.is_some() {
                    a += kd * (velocity - qd) + kp * (target[k] - q);
                }
                accel[s.dof_adr] = a;
            }
            data.mul_mass(&accel, &mut torque);
            for (k, s) in servos.iter().enumerate() {
                let (q, qd) = (data.qpos()[s.qpos_adr], data.qvel()[s.dof_adr]);
                let tau = torque[s.dof_adr] + model.timestep() * implicit[k] * accel[s.dof_adr];
                let ctrl = if opts.computed_torque || s.motor_gain.is_some() {
                    s.torque_command(tau, q, qd)
                } else {
                    // The servo's own loop toward the target, with the targets' velocity and
                    // the feed-forward torque added to its input.
                    let velocity = if opts.velocity_feedforward {
                        v_ref[k]
                    } else {
                        0.0
                    };
                    s.command(target[k], velocity) + tau / (s.gear * s.kp)
                };
                data.ctrl_mut()[s.actuator.0] = ctrl;
            }
            // Gravity, Coriolis and passive forces cancelled on the chain's degrees of freedom
            // only: what is left is the actuators' torque.
            if opts.gravity_compensation {
                bias.copy_from_slice(data.qfrc_bias());
                let passive = data.qfrc_passive();
                for (b, p) in bias.iter_mut().zip(passive) {
                    *b -= p;
                }
                for s in &servos {
                    data.qfrc_applied_mut()[s.dof_adr] = bias[s.dof_adr];
                }
            }
        }
        qpos_now.copy_from_slice(data.qpos());
        for (k, s) in servos.iter().enumerate() {
            q_now[k] = qpos_now[s.qpos_adr];
            ctrl_now[k] = data.ctrl()[s.actuator.0];
            force_now[k] = data.actuator_force()[s.actuator.0];
        }
        let warning = data.new_warning(&warnings_at_start);
        let warned = warning.is_some();
        if warned || !qpos_now.iter().chain(data.qvel()).all(|v| v.is_finite()) {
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
        summary.hit_joint_limit |=
            servos
                .iter()
                .zip(&q_now)
                .zip(target.iter())
                .any(|((s, q), t)| {
                    s.range.is_some_and(|(lo, hi)| {
                        *q <= lo + 1e-6 || *q >= hi - 1e-6 || *t <= lo + 1e-9 || *t >= hi - 1e-9
                    })
                });
        let record = Tick {
            t,
            q: &q_now,
            ctrl: &ctrl_now,
            target: target.as_slice(),
            force: &force_now,
            ee: measured.position,
            goal: goal.position,
            rot_error,
            error: error.norm(),
        };
        summary.add(&record);
        observer.tick(&record)?;
        if tick == n_ticks {
            break;
        }
        data.step2();
        summary.hit_force_limit |= servos.iter().any(|s| {
            s.force_range.is_some_and(|(lo, hi)| {
                let f = data.actuator_force()[s.actuator.0];
                f <= lo + 1e-9 || f >= hi - 1e-9
            })
        });
        // Frames whose time falls in [t, t + dt): interpolate between this tick and the next.
        let next_q = data.qpos();
        while frames_done < frame_count {
            let t_frame = frames_done as f64 / params.fps;
            if t_frame >= t + dt - 1e-12 {
                break;
            }
            let w = ((t_frame - t) / dt).clamp(0.0, 1.0);
            let qpos = qpos_now
                .iter()
                .zip(next_q)
                .map(|(a, b)| a + (b - a) * w)
                .collect();
            observer.frame(FrameState {
                index: frames_done,
                t: t_frame,
                qpos,
                goal: traj.goal(t_frame),
            })?;
            frames_done += 1;
        }
    }
    Ok(summary.finish(&servos))
}

/// The chain joints' target speed and acceleration limits: from the flags, else the defaults
/// for hinges and slides.
pub fn rate_limits(servos: &[JointDrive], params: &LoopParams) -> Result<RateLimits, Error> {
    let n = servos.len();
    let default = |(hinge, slide): (f64, f64)| -> Vec<f64> {
        servos
            .iter()
            .map(|s| if s.hinge { hinge } else { slide })
            .collect()
    };
    let velocity = match &params.max_joint_vel {
        Some(v) => v.resolve(n, "--max-joint-vel")?,
        None => default(DEFAULT_MAX_JOINT_VEL),
    };
    let acceleration = match &params.max_joint_acc {
        Some(v) => v.resolve(n, "--max-joint-acc")?,
        None => default(DEFAULT_MAX_JOINT_ACC),
    };
    for (what, values) in [
        ("--max-joint-vel", &velocity),
        ("--max-joint-acc", &acceleration),
    ] {
        if let Some(v) = values.iter().find(|v| v.is_nan() || **v <= 0.0) {
            return Err(Error::Config(format!("{what} {v} must be above 0")));
        }
    }
    Ok(RateLimits {
        velocity,
        acceleration,
    })
}

/// Physics ticks of a run of `duration` at timestep `dt` (the loop records one more, the
/// final state).
pub fn tick_count(duration: f64, dt: f64) -> usize {
    (duration / dt).round() as usize
}

/// The time a run of `duration` actually simulates at timestep `dt`: a whole number of ticks.
pub fn simulated_duration(duration: f64, dt: f64) -> f64 {
    tick_count(duration, dt) as f64 * dt
}

/// Frames of a run: frame k at t = k/fps for every t < duration (240 for 4 s at 60 Hz).
pub fn frame_count(duration: f64, fps: f64) -> usize {
    ((duration * fps - 1e-9).floor() as usize) + 1
}
