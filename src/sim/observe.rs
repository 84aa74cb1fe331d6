//! What the loop hands out as it runs: each tick ([`Tick`]) and each frame's state
//! ([`FrameState`]), to an [`Observer`].

use nalgebra::Vector3;

use super::Metrics;
use crate::Error;

/// One physics tick as the loop sees it, handed to an [`Observer`]. It borrows the loop's
/// buffers, so observing a tick allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick<'a> {
    /// Simulated time (s).
    pub t: f64,
    /// The chain joints' positions (rad or m), root first.
    pub q: &'a [f64],
    /// The whole simulated state's positions (MuJoCo's `qpos`): the chain's joints and
    /// everything else the model moves, such as another arm.
    pub qpos: &'a [f64],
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
    /// The distance of the simulated arm's nearest pair of geoms (m) at this tick's state,
    /// as the collision avoidance measured it: infinite when no pair is within the margin
    /// plus [`crate::world::DETECTION`]; `None` when the run measures none (avoidance off, or
    /// the arm has no collidable pairs).
    pub clearance: Option<f64>,
    /// Each task's end effector and goal, for a trajectory of several tasks (then `ee`,
    /// `goal`, `error` and `rot_error` are the worst task's this tick); empty for one.
    pub tasks: &'a [TaskSample],
}

/// One task's end effector and goal at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSample {
    /// End-effector position (m).
    pub ee: Vector3<f64>,
    /// Goal position (m).
    pub goal: Vector3<f64>,
    /// ‖goal − ee‖ (m).
    pub error: f64,
    /// Angle between goal and end-effector orientation (rad), for pose targets.
    pub rot_error: Option<f64>,
}

/// An owned copy of a [`Tick`], as [`super::simulate`] keeps them.
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// Simulated time (s).
    pub t: f64,
    /// Joint positions (rad).
    pub q: Vec<f64>,
    /// The whole state's positions, as [`Tick::qpos`].
    pub qpos: Vec<f64>,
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
    /// The nearest pair's distance (m), as [`Tick::clearance`].
    pub clearance: Option<f64>,
    /// Each task's end effector and goal, as [`Tick::tasks`].
    pub tasks: Vec<TaskSample>,
}

impl From<&Tick<'_>> for TickRecord {
    fn from(t: &Tick<'_>) -> TickRecord {
        TickRecord {
            t: t.t,
            q: t.q.to_vec(),
            qpos: t.qpos.to_vec(),
            ctrl: t.ctrl.to_vec(),
            target: t.target.to_vec(),
            ee: t.ee,
            goal: t.goal,
            error: t.error,
            rot_error: t.rot_error,
            clearance: t.clearance,
            tasks: t.tasks.to_vec(),
        }
    }
}

/// What a run does with its ticks and frames as they happen: write them, plot them, keep them.
/// The loop itself keeps nothing per tick, so a run's memory does not grow with its length.
/// Every method ignores what they are given unless an observer overrides them.
pub trait Observer {
    /// Once, before the first tick: where the path starts in joint space and how the arm gets
    /// there ([`super::approach`]).
    fn planned(&mut self, _plan: &super::PlanReport) -> Result<(), Error> {
        Ok(())
    }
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

/// Keeps every tick and frame, for [`super::simulate`].
#[derive(Debug, Default)]
pub(super) struct Recorder {
    pub(super) ticks: Vec<TickRecord>,
    pub(super) frames: Vec<FrameState>,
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
    /// Goal at `t` (m): the first task's.
    pub goal: Vector3<f64>,
    /// Every task's goal at `t` (m), in order (empty for a picture of poses, which shows
    /// `goal` alone).
    pub goals: Vec<Vector3<f64>>,
}

impl FrameState {
    /// The goals drawn as markers: every task's, less the first where the model's own `goal`
    /// mocap body shows it (`mocap`).
    pub(crate) fn goal_markers(&self, mocap: bool) -> &[Vector3<f64>] {
        let all = match self.goals.is_empty() {
            true => std::slice::from_ref(&self.goal),
            false => &self.goals,
        };
        match mocap {
            true => &all[1..],
            false => all,
        }
    }
}

/// Result of [`super::simulate`]: everything the run produced, kept in memory.
#[derive(Debug, Clone)]
pub struct SimResult {
    /// One record per tick, plus one for the final state at t = duration.
    pub ticks: Vec<TickRecord>,
    /// Frames to render, at `fps` Hz of simulated time.
    pub frames: Vec<FrameState>,
    /// Summary figures.
    pub metrics: Metrics,
}
