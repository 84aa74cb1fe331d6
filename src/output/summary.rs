//! `summary.json`: what a run was asked to do, what it measured and how long each stage took.

use std::path::PathBuf;

use serde::Serialize;

use crate::ik::SolverKind;
use crate::sim::Metrics;
use crate::traj::GoalPath;
use crate::Error;

/// Wall time per stage of a run (s).
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimes {
    /// Model loading and validation.
    pub load_s: f64,
    /// The closed loop.
    pub simulate_s: f64,
    /// Rendering and read-back: the busiest GL context's time drawing.
    pub render_s: f64,
    /// Each output format that took the frames, on its own thread, by its sink's name:
    /// `png_s`, `gif_s` and, with `--mp4`, `mp4_s` (preparing, taking the frames and
    /// finishing).
    #[serde(flatten)]
    pub outputs: std::collections::BTreeMap<String, f64>,
    /// `report.html`: its charts and the page; 0 with `--no-report`.
    pub report_s: f64,
    /// The whole run.
    pub total_s: f64,
}

/// How a run kept clear of the world, as `summary.json` records it.
#[derive(Debug, Clone, Serialize)]
pub struct CollisionParameters {
    /// d_min (m).
    pub margin: f64,
    /// The rate at which the room above the margin may close (1/s).
    pub gain: f64,
}

/// Every parameter of a run, as `summary.json` records it.
#[derive(Debug, Clone, Serialize)]
pub struct Parameters {
    /// Trajectory name.
    pub trajectory: String,
    /// The trajectory's goal path, in world coordinates, as the run followed it; `null` for
    /// a trajectory of tasks (`tasks` gives each one's).
    pub path: Option<GoalPath>,
    /// Each task of a trajectory of `[[task]]`s, in order: its frame, path, orientation and
    /// weight as the file gives them (absent for one `[path]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tasks: Vec<TaskParameters>,
    /// How a built-in trajectory was carried over from the built-in UR5e to this arm;
    /// `null` when the path was used as written.
    pub placement: Option<Placed>,
    /// `builtin:models/ur5e.xml` or the model file.
    pub model: String,
    /// End-effector body; `null` when a site was steered instead, and for a trajectory of
    /// tasks (each names its own).
    pub body: Option<String>,
    /// End-effector site, when one was steered instead of the body.
    pub site: Option<String>,
    /// IK step.
    pub solver: SolverKind,
    /// Goal orientation held along the trajectory, `w, x, y, z`.
    pub orientation: Option<[f64; 4]>,
    /// Metres per radian in the pose residual.
    pub rotation_weight: f64,
    /// Joint target speed limits (rad/s or m/s), one per chain joint.
    pub max_joint_vel: Vec<f64>,
    /// Joint target acceleration limits (rad/s² or m/s²), one per chain joint.
    pub max_joint_acc: Vec<f64>,
    /// The collision margin kept (m) and the gain (1/s) at which the room above it may close;
    /// `null` with `--no-collision`.
    pub collision: Option<CollisionParameters>,
    /// Posture gain, when `--posture` was on.
    pub posture_gain: Option<f64>,
    /// Controller preset, or `custom`.
    pub controller: &'static str,
    /// Fraction of each IK step applied.
    pub step_size: f64,
    /// LM damping; `null` for solvers without one.
    pub damping: Option<f64>,
    /// Error counted as reached (m).
    pub tol: f64,
    /// Orientation error counted as reached (rad), for a held orientation; `null` for a
    /// position goal.
    pub rot_tol: Option<f64>,
    /// IK updates per tick.
    pub updates_per_tick: u32,
    /// Natural frequency of the joint loop simrun closes (rad/s); `null` when it closes none
    /// (servos with a controller that leaves them their own loop).
    pub bandwidth: Option<f64>,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Physics timestep (s).
    pub timestep_s: f64,
    /// Frame rate (Hz of simulated time).
    pub fps: f64,
    /// Frame width (px).
    pub width: u32,
    /// Frame height (px).
    pub height: u32,
    /// GL backend used, when rendering.
    pub gl: Option<String>,
    /// What GL rendered with (`GL_RENDERER`, `GL_VERSION`), when rendering.
    pub gl_renderer: Option<String>,
    /// Whether it rendered on a hardware device (a GPU), when rendering.
    pub gpu: Option<bool>,
    /// GL contexts that drew the frames, when rendering.
    pub render_threads: Option<usize>,
    /// Multisamples per pixel (`--aa`; 0 is none), when rendering.
    pub multisamples: Option<u32>,
    /// Model camera rendered from, if any.
    pub camera: Option<String>,
    /// Whether frames carry the time and error overlay.
    pub overlay: bool,
}

/// One task of a trajectory of tasks, as `summary.json` records it.
#[derive(Debug, Clone, Serialize)]
pub struct TaskParameters {
    /// The site it steers, when it names one.
    pub site: Option<String>,
    /// The body it steers, when it names one.
    pub body: Option<String>,
    /// Its goal path: in world coordinates, or relative to another frame.
    pub path: TaskPath,
    /// The orientation it holds, `w, x, y, z` (a relative task's in its frame's axes).
    pub orientation: Option<[f64; 4]>,
    /// Its weight as the file gives it. Weights trade between tasks that share joints; the
    /// loop scales each such group so its heaviest task weighs 1.
    pub weight: f64,
}

/// A task's goal path.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum TaskPath {
    /// A path in world coordinates.
    World(GoalPath),
    /// `kind = "relative"`: the task's frame held at `offset` (m, world axes) from `frame`.
    Relative {
        /// `"relative"`.
        kind: &'static str,
        /// The other frame: a site of this name, else a body.
        frame: String,
        /// The offset (m).
        offset: [f64; 3],
    },
}

impl TaskParameters {
    /// In words, as the report lists it: `site S: circle of radius … m at … Hz around (…) m,
    /// weight 1`.
    pub fn describe(&self) -> String {
        let frame = match (&self.site, &self.body) {
            (Some(s), _) => format!("site {s}"),
            (None, b) => format!("body {}", b.as_deref().unwrap_or("")),
        };
        let path = match &self.path {
            TaskPath::World(p) => p.to_string(),
            TaskPath::Relative { frame, offset, .. } => format!(
                "held at ({:.4}, {:.4}, {:.4}) m from {frame}",
                offset[0], offset[1], offset[2]
            ),
        };
        let held = self.orientation.map_or(String::new(), |q| {
            format!(", orientation ({}, {}, {}, {})", q[0], q[1], q[2], q[3])
        });
        format!("{frame}: {path}{held}, weight {}", self.weight)
    }
}

impl From<&crate::traj::Task> for TaskParameters {
    fn from(task: &crate::traj::Task) -> TaskParameters {
        use crate::traj::{Frame, TaskGoal};
        let (site, body) = match &task.frame {
            Some(Frame::Site(s)) => (Some(s.clone()), None),
            Some(Frame::Body(b) | Frame::Any(b)) => (None, Some(b.clone())),
            None => (None, None),
        };
        let path = match &task.goal {
            TaskGoal::Relative { to, offset } => TaskPath::Relative {
                kind: "relative",
                frame: to.name().to_string(),
                offset: *offset,
            },
            TaskGoal::World(path) => TaskPath::World(path.clone()),
        };
        TaskParameters {
            site,
            body,
            path,
            orientation: task.orientation.map(|q| crate::kin::wxyz(&q)),
            weight: task.weight,
        }
    }
}

/// A built-in trajectory's placement: every point `g` became `to + scale · Rz(yaw) · (g − from)`.
#[derive(Debug, Clone, Serialize)]
pub struct Placed {
    /// The built-in UR5e's first joint anchor (m).
    pub from: [f64; 3],
    /// This arm's first joint anchor (m).
    pub to: [f64; 3],
    /// Ratio of this arm's reach to the UR5e's.
    pub scale: f64,
    /// Turn about the vertical (rad).
    pub yaw_rad: f64,
    /// Turn of a held orientation about the end effector's own z axis (rad); left out when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub tool_turn_rad: f64,
    /// When the placement rule put the path beyond what the arm can follow: how far it was
    /// moved into the arm's workspace, and why (`to` then includes the move).
    pub fitted: Option<String>,
}

impl From<&crate::traj::Placement> for Placed {
    fn from(p: &crate::traj::Placement) -> Placed {
        Placed {
            from: p.from.into(),
            to: p.to.into(),
            scale: p.scale,
            yaw_rad: p.yaw,
            tool_turn_rad: p.tool_turn,
            fitted: None,
        }
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The whole of `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// simrun's version.
    pub simrun_version: &'static str,
    /// MuJoCo's version, as the library reports it.
    pub mujoco_version: String,
    /// The run's parameters.
    pub parameters: Parameters,
    /// Its summary figures: with several tasks, the worst task's at each tick.
    pub metrics: Metrics,
    /// Each task's figures, for a trajectory of several tasks (absent for one).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tasks: Vec<crate::sim::TaskMetrics>,
    /// Frames rendered.
    pub frames: usize,
    /// The GIF's file name, when rendered.
    pub gif: Option<String>,
    /// The MP4's file name, when written.
    pub mp4: Option<String>,
    /// The plot's file name.
    pub plot: &'static str,
    /// Wall time per stage.
    pub wall_time: StageTimes,
}

impl Summary {
    /// Writes the summary as pretty JSON, keys in alphabetical order.
    pub fn write(&self, path: &std::path::Path) -> Result<(), Error> {
        let value = serde_json::to_value(self).map_err(|e| Error::output(path, e))?;
        super::write_json(path, &value)
    }
}

/// A file's name, as the summary records outputs beside it.
pub fn file_name(path: Option<&PathBuf>) -> Option<String> {
    path.and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
}
