//! Command-line interface: clap types only. Validation lives in `config.rs`.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};

const EXAMPLES: &str = "\
Examples:
  simrun --traj circle                     follow the blog's circle, write out/circle/
  simrun --traj fixed --goal 0.4,0.2,0.5   reach a fixed goal from q = 0
  simrun --traj circle --controller blog   the blog's original loop, for comparison
  simrun --traj trajectories/square.toml --size 1280x720 --out out/square-hd
  simrun --model ../shared/reference/menagerie_ur5e/scene_blog_era_mj22.xml --traj circle
  MUJOCO_GL=osmesa simrun --traj circle    render with OSMesa instead of EGL";

/// Closed-loop differential-IK simulation of a robot arm on MuJoCo 2.2, rendered headlessly.
///
/// Every physics tick reads the arm's state, computes a damped-least-squares IK update from the
/// end effector's Jacobian, sends joint targets to the position servos and steps MuJoCo.
/// Frames are rendered at 60 Hz of simulated time to PNG files and an animated GIF under
/// out/<run-name>/, with metrics.csv and summary.json.
#[derive(Debug, Parser)]
#[command(name = "simrun", version, after_help = EXAMPLES, allow_negative_numbers = true)]
pub struct Cli {
    /// Trajectory: a builtin name (fixed, circle, square), trajectories/NAME.toml, or a path to a .toml file.
    #[arg(long, default_value = "fixed", value_name = "NAME|FILE")]
    pub traj: String,

    /// Goal position for the fixed trajectory, in metres (world frame).
    #[arg(long, value_name = "X,Y,Z")]
    pub goal: Option<String>,

    /// MJCF model of an arm whose joints are driven by position servos [default: the built-in UR5e, models/ur5e.xml].
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,

    /// End-effector body.
    #[arg(long, default_value = "wrist_3_link", value_name = "NAME")]
    pub body: String,

    /// Closed-loop update rule.
    #[arg(long, value_enum, default_value_t = ControllerArg::Default)]
    pub controller: ControllerArg,

    /// Fraction of each IK step applied (0 < s ≤ 1 is sensible).
    #[arg(long, default_value_t = 0.5, value_name = "S")]
    pub step_size: f64,

    /// Levenberg-Marquardt damping λ (m², ≥ 0).
    #[arg(long, default_value_t = 0.15, value_name = "LAMBDA")]
    pub damping: f64,

    /// Error counted as reached, in metres.
    #[arg(long, default_value_t = 0.01, value_name = "M")]
    pub tol: f64,

    /// IK updates per physics tick (default controller).
    #[arg(long, default_value_t = 4, value_name = "N")]
    pub updates_per_tick: u32,

    /// Run length in seconds of simulated time [default: the trajectory's, else 4].
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,

    /// Frame size in pixels.
    #[arg(long, default_value = "640x480", value_name = "WxH")]
    pub size: String,

    /// GIF frame rate (Hz): 30, 20, 15, 12 or 10 (GIF delays are whole centiseconds; PNG frames stay at 60 Hz).
    #[arg(long, default_value_t = 30, value_name = "HZ")]
    pub gif_fps: u32,

    /// Headless OpenGL backend [env: MUJOCO_GL; default: auto = EGL, then OSMesa].
    #[arg(long, value_enum, value_name = "BACKEND")]
    pub gl: Option<GlArg>,

    /// Run folder [default: out/<trajectory>, or out/<trajectory>-2, … if taken].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Allow writing into a non-empty --out folder, replacing files of the same names.
    #[arg(long)]
    pub overwrite: bool,

    /// Simulate and write metrics only; no frames, no GIF, no GL needed.
    #[arg(long)]
    pub no_render: bool,

    /// Print what is happening (GL backend, stage times).
    #[arg(short, long)]
    pub verbose: bool,

    /// Print nothing but errors.
    #[arg(short, long, conflicts_with = "verbose")]
    pub quiet: bool,
}

/// `--controller`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// Kinematic target solve + velocity feed-forward + gravity compensation.
    Default,
    /// The blog's loop: Jacobian at the goal, targets from measured q, no update below tol.
    Blog,
}

/// `--gl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GlArg {
    /// EGL, then OSMesa.
    Auto,
    /// EGL, Mesa surfaceless platform.
    Egl,
    /// OSMesa software rendering.
    Osmesa,
}
