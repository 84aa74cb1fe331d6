//! The closed loop: every tick read the arm's state, update the joint targets by differential
//! IK ([`controller`]), send them to the position servos, step the physics. Frames are
//! sampled at a fixed rate of simulated time for the renderer; [`metrics`] sums the run up.

pub mod controller;
pub mod metrics;

use nalgebra::{DVector, Vector3};

pub use controller::{Controller, LoopOptions, TargetUpdater, UpdateLaw};
pub use metrics::Metrics;

use crate::ik::{rotation_error, SolverOptions};
use crate::kin::{ArmKinematics, EndEffector};
use crate::mj::{Data, Model};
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
    /// Largest change of a joint target per tick (rad); `None` for no cap.
    pub max_joint_step: Option<f64>,
    /// Posture (rad) the arm is drawn toward in the directions the target leaves free
    /// (the nullspace of J); `None` for none.
    pub posture: Option<Vec<f64>>,
    /// Gain of that pull per update (0 to 1). Default 0.05.
    pub posture_gain: f64,
    /// IK updates per physics tick, with kinematic targets (one otherwise). Default 4: one
    /// update leaves 2.9 mm RMS on the circle, four 1.2 mm, eight 1.0 mm.
    pub updates_per_tick: u32,
    /// Run length (s).
    pub duration: f64,
    /// Frame rate for rendering (Hz of simulated time). Default 60.
    pub fps: f64,
    /// Bandwidth ω (rad/s) of the joint loop simrun closes around a torque motor: gains
    /// `kp = M·ω²`, `kv = 2·M·ω` (critically damped) from the mass matrix's diagonal M
    /// (armature included) at the start pose. Default 60: too low lags (30 leaves 4.9 mm RMS on
    /// the 7-DoF test arm's circle, 60 1.9 mm, as its servos do); too high rings, and
    /// the loop is explicit, so ω·timestep must stay well below 1. Servos ignore it.
    pub motor_bandwidth: f64,
}

impl LoopParams {
    /// The controller preset's name, or `custom` for options that match none.
    pub fn controller_name(&self) -> &'static str {
        self.options.preset().map_or("custom", Controller::name)
    }

    /// The part of the parameters the update law reads.
    pub fn law(&self) -> UpdateLaw<'_> {
        UpdateLaw {
            options: self.options,
            rotation_weight: self.rotation_weight,
            tol: self.tol,
            updates_per_tick: self.updates_per_tick,
            max_joint_step: self.max_joint_step,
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
            max_joint_step: None,
            posture: None,
            posture_gain: 0.05,
            tol: 0.01,
            updates_per_tick: 4,
            duration: 4.0,
            fps: 60.0,
            motor_bandwidth: 60.0,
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
    let frame_count = frame_count(params.duration, params.fps);
    let rows = if traj.orientation.is_some() { 6 } else { 3 };

    let mut data = Data::new(model);
    data.qpos_mut().copy_from_slice(start);
    let mut kin = ArmKinematics::new(model, ee)?;
    let mocap = model.body("goal").and_then(|b| model.mocap_index(b));

    // Actuators off the chain (a gripper) hold the home keyframe's controls.
    if let Some(home) = model.key("home") {
        data.ctrl_mut().copy_from_slice(&model.key_ctrl(home));
    }
    // Gains of the loops simrun closes around torque motors, from the start pose's inertia.
    let motor_gains: Vec<(f64, f64)> = if servos.iter().any(|s| s.motor_gain.is_some()) {
        let mut scratch = Data::new(model);
        scratch.qpos_mut().copy_from_slice(start);
        let mass = scratch.mass_diagonal();
        let w = params.motor_bandwidth;
        servos
            .iter()
            .map(|s| (mass[s.dof_adr] * w * w, 2.0 * mass[s.dof_adr] * w))
            .collect()
    } else {
        vec![(0.0, 0.0); n]
    };
    let mut target = DVector::from_iterator(n, servos.iter().map(|s| start[s.qpos_adr]));
    controller::clamp_to_ranges(&mut target, crate::ik::Kinematics::limits(&kin));
    for (k, s) in servos.iter().enumerate() {
        if s.motor_gain.is_none() {
            data.ctrl_mut()[s.actuator.0] = s.command(target[k], 0.0);
        }
    }
    let mut updater = TargetUpdater::new(&params.solver, rows, n);
    let law = UpdateLaw {
        posture: posture.as_deref().map(|p| (p, params.posture_gain)),
        ..params.law()
    };
    // Buffers reused every tick: the loop allocates nothing per tick. `q_now` and `ctrl_now`
    // are the chain's joints and servo inputs; `qpos_now` the whole state, for the frames.
    let mut q_now = vec![0.0; n];
    let mut ctrl_now = vec![0.0; n];
    let mut qpos_now = vec![0.0; model.nq()];
    let mut bias = vec![0.0; model.nv()];
    let mut summary = MetricsAccumulator::new(params.tol);
    let mut frames_done = 0;
    let warnings_at_start = data.warning_count();

    for tick in 0..=n_ticks {
        let t = tick as f64 * dt;
        if tick % 4096 == 0 && crate::interrupt::requested() {
            return Err(Error::Interrupted(format!(
                "interrupted at t = {t:.3} s of simulated time"
            )));
        }
        let goal = traj.target(t);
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
            let previous = updater
                .update(&law, &mut kin, &q_now, &goal, &mut target)
                .map_err(|e| Error::Unstable(format!("IK step failed at t = {t:.3} s: {e}")))?;
            for (k, s) in servos.iter().enumerate() {
                let velocity = if law.options.velocity_feedforward {
                    (target[k] - previous[k]) / dt
                } else {
                    0.0
                };
                let ctrl = match s.motor_gain {
                    None => s.command(target[k], velocity),
                    // PD toward the target; gravity and Coriolis are compensated below.
                    Some(_) => {
                        let (kp, kv) = motor_gains[k];
                        let (q, qd) = (data.qpos()[s.qpos_adr], data.qvel()[s.dof_adr]);
                        s.motor_command(kp * (target[k] - q) + kv * (velocity - qd))
                    }
                };
                data.ctrl_mut()[s.actuator.0] = ctrl;
            }
            // Gravity and Coriolis compensation on the chain's degrees of freedom only.
            if law.options.gravity_compensation {
                bias.copy_from_slice(data.qfrc_bias());
                for s in &servos {
                    data.qfrc_applied_mut()[s.dof_adr] = bias[s.dof_adr];
                }
            }
        }
        qpos_now.copy_from_slice(data.qpos());
        for (k, s) in servos.iter().enumerate() {
            q_now[k] = qpos_now[s.qpos_adr];
            ctrl_now[k] = data.ctrl()[s.actuator.0];
        }
        let warned = data.warning_count() > warnings_at_start;
        if warned || !qpos_now.iter().chain(data.qvel()).all(|v| v.is_finite()) {
            let why = match crate::mj::last_warning().filter(|_| warned) {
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
    Ok(summary.finish())
}

/// Physics ticks of a run of `duration` at timestep `dt` (the loop records one more, the
/// final state).
pub fn tick_count(duration: f64, dt: f64) -> usize {
    (duration / dt).round() as usize
}

/// Frames of a run: frame k at t = k/fps for every t < duration (240 for 4 s at 60 Hz).
pub fn frame_count(duration: f64, fps: f64) -> usize {
    ((duration * fps - 1e-9).floor() as usize) + 1
}
