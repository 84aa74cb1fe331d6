//! Command-line interface: clap types only. Validation lives in [`crate::config`].
// The doc comments of the flags are the terminal's `--help` text, in its notation
// (`out/<run-name>/`, `x,y,z[,qw,…]`), not rustdoc markup.
#![allow(rustdoc::invalid_html_tags, rustdoc::broken_intra_doc_links)]

use std::path::PathBuf;

pub mod manual;
mod parse;
mod solve;
mod solver;
mod sweep;
use parse::whole;
pub use parse::{command, join_negative_values};
pub use solve::SolveArgs;
use solve::SOLVE_EXAMPLES;
pub use solver::{SolverArgs, SolverDefaults};
use sweep::SWEEP_EXAMPLES;
pub use sweep::{RenderWhich, SweepArgs, SweepCommand, SweepLists};

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, ValueEnum};

use crate::limits;
use crate::sim::{
    ApproachMode, LoopParams, Posture, Preset, DEFAULT_MAX_JOINT_ACC, DEFAULT_MAX_JOINT_VEL,
};

/// `--approach`: the names of [`ApproachMode`], parsed by its `FromStr`.
fn approach_parser() -> impl TypedValueParser<Value = ApproachMode> {
    PossibleValuesParser::new([
        PossibleValue::new("plan").help("choose the branch that stays in range and clear along the whole path, and move onto it in joint space first when the local step would not"),
        PossibleValue::new("direct").help("track from the start pose with the local step alone"),
        PossibleValue::new("detour").help("plan, and where no branch keeps clear of the world, plan a detour around what is in the way over the whole path and track it"),
    ])
    .try_map(|s| s.parse::<ApproachMode>())
}

/// `--controller`: the names and help of [`Preset`], parsed by its `FromStr`.
fn preset_parser() -> impl TypedValueParser<Value = Preset> {
    PossibleValuesParser::new(Preset::ALL.map(|p| PossibleValue::new(p.name()).help(p.help())))
        .try_map(|s| s.parse::<Preset>())
}

const EXAMPLES: &str = "\
Quaternions are always w,x,y,z (scalar first), as in MuJoCo.

Examples:
  simrun --traj circle                     follow the blog's circle, write out/circle/
  simrun --traj circle --solver gn         the same loop with Gauss-Newton steps
  simrun --traj fixed --quat 0,1,0,0       reach a pose: position and orientation
  simrun solve --goal 0.4,0.1,0.5 --quat 0,1,0,0 --json
  simrun solve --targets targets.csv       one JSON line per target
  simrun --traj fixed --goal 0.4,0.2,0.5   reach a fixed goal from q = 0
  simrun --traj circle --controller blog   the blog's original loop, for comparison
  simrun --traj trajectories/square.toml --size 1280x720 --out out/square-hd
  simrun --model mujoco_menagerie/universal_robots_ur5e/scene.xml --site attachment_site --traj circle
                                           a Menagerie arm (the current-MuJoCo build)
  MUJOCO_GL=osmesa simrun --traj circle    render with OSMesa instead of EGL";

/// Closed-loop differential-IK simulation of a robot arm on MuJoCo, rendered headlessly.
///
/// Every physics tick reads the arm's state, computes a damped-least-squares IK update from the
/// end effector's Jacobian, sends joint targets to the position servos and steps MuJoCo.
/// Frames are rendered at 60 Hz of simulated time to PNG files and an animated GIF under
/// out/<run-name>/, with metrics.csv, summary.json and report.html, one page to open.
#[derive(Debug, Parser)]
#[command(
    name = "simrun",
    version,
    after_help = EXAMPLES,
    allow_negative_numbers = true,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    /// `solve`, or none for a closed-loop run.
    #[command(subcommand)]
    pub command: Option<Command>,

    /// Options of a closed-loop run.
    #[command(flatten)]
    pub run: RunArgs,
}

impl Cli {
    /// Parses `args` (the program's name first) with `command`, simrun's own or one with a
    /// version line added: negative values are joined to their flags
    /// ([`join_negative_values`]) and what clap leaves out is filled in ([`Cli::from_matches`]).
    pub fn parse_with<I, T>(command: clap::Command, args: I) -> Result<Cli, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString>,
    {
        let m = command.try_get_matches_from(join_negative_values(args))?;
        Cli::from_matches(&m)
    }

    /// The parsed command line, with what clap leaves out filled in: the flags a run was
    /// given ([`RunArgs::given`]), whether the GL backend came from `MUJOCO_GL`, and a sweep's
    /// Slurm array variables ([`SweepArgs::slurm`]). Environment variables are read here, at
    /// the edge, so that a configuration is made from its arguments alone.
    pub fn from_matches(m: &clap::ArgMatches) -> Result<Cli, clap::Error> {
        use clap::FromArgMatches;
        let mut cli = Cli::from_arg_matches(m)?;
        match (&mut cli.command, m.subcommand()) {
            (None, _) => {
                cli.run.given = m
                    .ids()
                    .filter(|id| {
                        m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine)
                    })
                    .filter_map(|id| Flag::named(&id.as_str().replace('_', "-")))
                    .collect();
                cli.run.gl.note_source(m);
            }
            (Some(Command::Solve(args)), Some((_, sub))) => args.gl.note_source(sub),
            (Some(Command::Sweep(args)), Some((_, sub))) => {
                args.gl.note_source(sub);
                if let (Some(SweepCommand::Merge { gl, .. }), Some((_, merge))) =
                    (&mut args.command, sub.subcommand())
                {
                    gl.note_source(merge);
                }
                args.slurm = crate::sweep::SLURM_VARIABLES
                    .iter()
                    .filter_map(|&name| std::env::var(name).ok().map(|v| (name, v)))
                    .collect();
            }
            _ => {}
        }
        Ok(cli)
    }
}

/// Subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Static inverse kinematics: joint angles that put the end effector at a goal.
    #[command(after_help = SOLVE_EXAMPLES, allow_negative_numbers = true)]
    Solve(SolveArgs),
    /// Parameter sweep: a grid of closed-loop runs (no rendering) on all cores.
    #[command(after_help = SWEEP_EXAMPLES, allow_negative_numbers = true, args_conflicts_with_subcommands = true)]
    Sweep(SweepArgs),
    /// Shell completions for simrun's commands and flags, on stdout.
    #[command(
        after_help = "Install, for bash: simrun completions bash > ~/.local/share/bash-completion/completions/simrun\n\
        zsh: simrun completions zsh > ~/.zfunc/_simrun (with ~/.zfunc in $fpath)\n\
        fish: simrun completions fish > ~/.config/fish/completions/simrun.fish"
    )]
    Completions(manual::CompletionsArgs),
    /// The manual page (roff) on stdout: simrun's own, or a subcommand's.
    #[command(
        after_help = "Install: mkdir -p ~/.local/share/man/man1 && simrun man > ~/.local/share/man/man1/simrun.1\n\
        (and simrun man solve > …/simrun-solve.1, simrun man sweep > …/simrun-sweep.1); then: man simrun"
    )]
    Man(manual::ManArgs),
}

/// Which model and end effector.
#[derive(Debug, Clone, clap::Args)]
pub struct ArmArgs {
    /// MJCF scene; the joints from the world to the end effector need position servos, the rest is simulated [default: the built-in UR5e, models/ur5e.xml].
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,

    /// End-effector body.
    #[arg(long, default_value = "wrist_3_link", value_name = "NAME")]
    pub body: String,

    /// End-effector site instead of a body (e.g. attachment_site).
    #[arg(long, value_name = "NAME")]
    pub site: Option<String>,
}

/// Options of a closed-loop run.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Trajectory: a builtin name (fixed, circle, square, circle_down), trajectories/NAME.toml, or a path to a .toml file.
    #[arg(long, default_value = "fixed", value_name = "NAME|FILE")]
    pub traj: String,

    /// Goal position for the fixed trajectory, in metres (world frame).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub goal: Option<String>,

    /// Goal orientation, quaternion w,x,y,z (scalar first), held along the trajectory.
    #[arg(long, value_name = "W,X,Y,Z", allow_hyphen_values = true)]
    pub quat: Option<String>,

    /// Model and end effector.
    #[command(flatten)]
    pub arm: ArmArgs,

    /// Closed-loop update rule.
    #[arg(long, value_parser = preset_parser(), default_value_t = Preset::Default)]
    pub controller: Preset,

    /// The closed loop's IK step and its options.
    #[command(flatten)]
    pub ik: SolverArgs,

    /// Joint target speed limits (help from the code's defaults).
    #[arg(long, value_name = "V[,V...]", help = format!(
        "Joint target speed limit (rad/s; m/s for a slide): one value for every joint, or one per chain joint, comma-separated [default: {} rad/s for a hinge, {} m/s for a slide]",
        DEFAULT_MAX_JOINT_VEL.0, DEFAULT_MAX_JOINT_VEL.1
    ))]
    pub max_joint_vel: Option<String>,

    /// Joint target acceleration limits (help from the code's defaults).
    #[arg(long, value_name = "A[,A...]", help = format!(
        "Joint target acceleration limit (rad/s²; m/s² for a slide), as --max-joint-vel [default: {} rad/s² for a hinge, {} m/s² for a slide]",
        DEFAULT_MAX_JOINT_ACC.0, DEFAULT_MAX_JOINT_ACC.1
    ))]
    pub max_joint_acc: Option<String>,

    /// Removed: use --max-joint-vel (rad/s).
    #[arg(long, hide = true, value_name = "RAD")]
    pub max_joint_step: Option<String>,

    /// Pull the arm toward the model's home keyframe in the directions the target leaves free.
    #[arg(long)]
    pub posture: bool,

    /// Rate of the --posture pull, 1/s: its speed per radian from home.
    #[arg(long, default_value_t = Posture::DEFAULT_GAIN, value_name = "K", requires = "posture")]
    pub posture_gain: f64,

    /// Distance (m) the arm keeps from the world's geometry and from itself.
    #[arg(long, default_value_t = crate::sim::control::avoid::DEFAULT_MARGIN, value_name = "M", conflicts_with = "no_collision")]
    pub collision_margin: f64,

    /// Rate (1/s) at which the room above --collision-margin may close: the arm approaches a
    /// geom no faster than this times the room left.
    #[arg(long, default_value_t = crate::sim::control::avoid::DEFAULT_GAIN, value_name = "K", conflicts_with = "no_collision")]
    pub collision_gain: f64,

    /// Let the arm press into the world's geometry (no collision avoidance; distances are still
    /// measured and reported).
    #[arg(long)]
    pub no_collision: bool,

    /// How the run gets onto its path: plan looks along the whole path for the branch that
    /// stays in range and keeps the collision margin, and moves there in joint space first
    /// when needed.
    #[arg(long, value_parser = approach_parser(), default_value = "plan")]
    pub approach: ApproachMode,

    /// Where a built-in trajectory goes on a model other than the built-in UR5e: auto carries
    /// it over from the UR5e by the placement rule and moves it where the arm follows it the
    /// whole way; none keeps it as written, in world coordinates, with its start pose, as its
    /// file in trajectories/ would be.
    #[arg(long, value_enum, default_value = "auto", value_name = "HOW")]
    pub place: Place,

    /// Orientation error counted as reached, in radians, for a held orientation (--quat or a trajectory's orientation).
    #[arg(long, default_value_t = LoopParams::default().rot_tol, value_name = "RAD")]
    pub rot_tol: f64,

    /// IK updates per physics tick (default controller).
    #[arg(long, default_value_t = LoopParams::default().updates_per_tick, value_name = "N",
          value_parser = whole::<u32>(limits::UPDATES_PER_TICK))]
    pub updates_per_tick: u32,

    /// Natural frequency (rad/s) of the joint loop simrun closes, critically damped, through
    /// the mass matrix (around servos with the default controller, and always around torque
    /// motors).
    #[arg(long, alias = "motor-bandwidth", default_value_t = LoopParams::default().bandwidth, value_name = "RAD_S")]
    pub bandwidth: f64,

    /// Run length (help from the code's default).
    #[arg(long, value_name = "S", help = format!(
        "Run length in seconds of simulated time [default: the trajectory's, else {}]",
        LoopParams::default().duration
    ))]
    pub duration: Option<f64>,

    /// Frame size in pixels.
    #[arg(long, default_value = "640x480", value_name = "WxH")]
    pub size: String,

    /// Frame rate of the PNG frames and the MP4, in Hz of simulated time (the GIF uses every
    /// k-th frame so that its delays are whole centiseconds of at least 2 cs).
    #[arg(long, default_value_t = LoopParams::default().fps, value_name = "HZ")]
    pub fps: f64,

    /// Also write an H.264 MP4 (yuv420p) at exactly --fps, through Debian's ffmpeg.
    #[arg(long)]
    pub mp4: bool,

    /// Draw time and tracking error in the top-left corner of every frame.
    #[arg(long)]
    pub overlay: bool,

    /// Render from this camera of the model instead of the free camera.
    #[arg(long, value_name = "NAME", conflicts_with_all = ["azimuth", "elevation", "distance", "lookat"])]
    pub camera: Option<String>,

    /// Free camera azimuth in degrees [default: the model's visual/global azimuth].
    #[arg(long, value_name = "DEG")]
    pub azimuth: Option<f64>,

    /// Free camera elevation in degrees, negative looks down [default: the model's].
    #[arg(long, value_name = "DEG")]
    pub elevation: Option<f64>,

    /// Free camera distance from --lookat in metres [default: frames the whole motion].
    #[arg(long, value_name = "M")]
    pub distance: Option<f64>,

    /// Point the free camera looks at, in metres [default: the centre of the whole motion].
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub lookat: Option<String>,

    /// Headless OpenGL backend.
    #[command(flatten)]
    pub gl: GlArgs,

    /// GL contexts drawing frames at once, each on its own thread; the output is the same for
    /// any number [default: what measures fastest for this machine's cores].
    #[arg(long, value_name = "N", value_parser = whole::<u32>(limits::RENDER_THREADS))]
    pub render_threads: Option<u32>,

    /// Anti-aliasing of the frames: multisampling with 2, 4 or 8 samples, or none. On llvmpipe
    /// 2, 4 and 8 draw the same picture; see the anti-aliasing table in docs/benchmarks.md.
    #[arg(long, value_enum, default_value_t = AntiAlias::Msaa2, value_name = "MODE")]
    pub aa: AntiAlias,

    /// Refuse to run unless EGL offers a hardware device (a GPU); without one simrun renders
    /// on Mesa's llvmpipe, in software, and says so.
    #[arg(long, conflicts_with = "no_render")]
    pub require_gpu: bool,

    /// Run folder [default: out/<trajectory>, or out/<trajectory>-2, … if taken].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Allow writing into a non-empty --out folder, replacing files of the same names.
    #[arg(long)]
    pub overwrite: bool,

    /// Simulate and write metrics only; no frames, no GIF, no GL needed.
    #[arg(long)]
    pub no_render: bool,

    /// Write no report.html in the run folder.
    #[arg(long)]
    pub no_report: bool,

    /// Print what is happening (GL backend, stage times).
    #[arg(short, long)]
    pub verbose: bool,

    /// Print nothing but errors (no progress bar).
    #[arg(short, long, conflicts_with = "verbose")]
    pub quiet: bool,

    /// The flags given on the command line, which the report names as the source of their
    /// values; filled by [`Cli::from_matches`].
    #[arg(skip)]
    pub given: Vec<Flag>,
}

/// `--aa`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AntiAlias {
    /// No anti-aliasing.
    None,
    /// 2× multisampling (the default).
    Msaa2,
    /// 4× multisampling.
    Msaa4,
    /// 8× multisampling.
    Msaa8,
}

impl AntiAlias {
    /// Multisamples of the offscreen buffer.
    pub fn samples(self) -> u32 {
        match self {
            AntiAlias::None => 0,
            AntiAlias::Msaa2 => 2,
            AntiAlias::Msaa4 => 4,
            AntiAlias::Msaa8 => 8,
        }
    }
}

/// `--place`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Place {
    /// By the placement rule, moved into the arm's workspace where it must be.
    Auto,
    /// As written.
    None,
}

/// `--gl`, or the `MUJOCO_GL` environment variable that stands for it: the headless GL
/// backend of whatever a command renders. The name is checked by [`crate::config`], which
/// can then say where a name it refuses came from.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct GlArgs {
    /// Headless OpenGL backend: auto (EGL, then OSMesa), egl (Mesa's surfaceless platform) or osmesa (software) [default: auto].
    #[arg(long = "gl", id = "gl", env = "MUJOCO_GL", value_name = "BACKEND")]
    pub backend: Option<String>,

    /// Whether [`GlArgs::backend`] came from `MUJOCO_GL` rather than `--gl`; filled by
    /// [`Cli::from_matches`].
    #[arg(skip)]
    pub from_env: bool,
}

impl GlArgs {
    /// Records whether `--gl`'s value in `m` came from the environment.
    fn note_source(&mut self, m: &clap::ArgMatches) {
        self.from_env = m.value_source("gl") == Some(clap::parser::ValueSource::EnvVariable);
    }
}

/// A run flag whose value the report can name as given (see [`crate::config::Provenance`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)] // each is the flag of the same name
pub enum Flag {
    Traj,
    Goal,
    Quat,
    Duration,
    Model,
    Body,
    Site,
    Solver,
    Controller,
    StepSize,
    Damping,
    RotationWeight,
    Tol,
    RotTol,
    UpdatesPerTick,
    MaxJointVel,
    MaxJointAcc,
    Posture,
    PostureGain,
    Bandwidth,
    CollisionMargin,
    CollisionGain,
    NoCollision,
    Approach,
    Place,
    Fps,
    Size,
    Gl,
    Camera,
    Overlay,
}

/// Every flag and its name as typed, in the report's order: the one list of them.
const FLAGS: [(Flag, &str); 30] = [
    (Flag::Traj, "--traj"),
    (Flag::Goal, "--goal"),
    (Flag::Quat, "--quat"),
    (Flag::Duration, "--duration"),
    (Flag::Model, "--model"),
    (Flag::Body, "--body"),
    (Flag::Site, "--site"),
    (Flag::Solver, "--solver"),
    (Flag::Controller, "--controller"),
    (Flag::StepSize, "--step-size"),
    (Flag::Damping, "--damping"),
    (Flag::RotationWeight, "--rotation-weight"),
    (Flag::Tol, "--tol"),
    (Flag::RotTol, "--rot-tol"),
    (Flag::UpdatesPerTick, "--updates-per-tick"),
    (Flag::MaxJointVel, "--max-joint-vel"),
    (Flag::MaxJointAcc, "--max-joint-acc"),
    (Flag::Posture, "--posture"),
    (Flag::PostureGain, "--posture-gain"),
    (Flag::Bandwidth, "--bandwidth"),
    (Flag::CollisionMargin, "--collision-margin"),
    (Flag::CollisionGain, "--collision-gain"),
    (Flag::NoCollision, "--no-collision"),
    (Flag::Approach, "--approach"),
    (Flag::Place, "--place"),
    (Flag::Fps, "--fps"),
    (Flag::Size, "--size"),
    (Flag::Gl, "--gl"),
    (Flag::Camera, "--camera"),
    (Flag::Overlay, "--overlay"),
];

impl Flag {
    /// Every flag, in the report's order.
    pub const ALL: [Flag; 30] = {
        let mut all = [Flag::Traj; 30];
        let mut i = 0;
        while i < all.len() {
            all[i] = FLAGS[i].0;
            i += 1;
        }
        all
    };

    /// The flag as typed: `--step-size`.
    pub fn name(self) -> &'static str {
        (FLAGS.iter())
            .find(|(f, _)| *f == self)
            .map(|(_, name)| *name)
            .expect("every flag has a name")
    }

    /// The flag whose name (with or without the leading `--`) is `name`.
    pub fn named(name: &str) -> Option<Flag> {
        let name = name.trim_start_matches("--");
        Flag::ALL.into_iter().find(|f| &f.name()[2..] == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::SolverKind;
    use clap::CommandFactory;

    /// The values clap offers for a flag.
    fn offered(command: &clap::Command, flag: &str) -> Vec<String> {
        let arg = command
            .get_arguments()
            .find(|a| a.get_id() == flag)
            .unwrap_or_else(|| panic!("no --{flag}"));
        arg.get_possible_values()
            .iter()
            .map(|v| v.get_name().to_string())
            .collect()
    }

    #[test]
    fn every_flag_the_report_names_is_a_flag_of_a_run_and_is_seen_when_given() {
        let command = Cli::command();
        for flag in Flag::ALL {
            let long = &flag.name()[2..];
            assert!(
                command.get_arguments().any(|a| a.get_long() == Some(long)),
                "{} is not a flag of a run",
                flag.name()
            );
        }
        let m = Cli::command()
            .try_get_matches_from(["simrun", "--step-size", "0.3", "--max-joint-vel", "2"])
            .unwrap();
        let cli = Cli::from_matches(&m).unwrap();
        let mut given = cli.run.given.clone();
        given.sort_by_key(|f| f.name());
        assert_eq!(given, [Flag::MaxJointVel, Flag::StepSize]);
    }

    /// The long help of `--flag` in `command`, or in its subcommand named by `path`.
    fn help_of(command: &clap::Command, path: &[&str], flag: &str) -> Option<String> {
        let command = (path.iter()).try_fold(command, |c, name| c.find_subcommand(name))?;
        let arg = command
            .get_arguments()
            .find(|a| a.get_long() == Some(flag))?;
        Some(arg.get_long_help().or(arg.get_help())?.to_string())
    }

    #[test]
    fn every_bounded_flag_shows_the_range_it_is_checked_against() {
        let command = super::command();
        for bounds in limits::FLAGS {
            let long = &bounds.flag[2..];
            let helps: Vec<String> = [&[][..], &["solve"], &["sweep"]]
                .iter()
                .filter_map(|path| help_of(&command, path, long))
                .collect();
            assert!(!helps.is_empty(), "{} is no flag", bounds.flag);
            for help in helps {
                let low = if bounds.above_min { "<" } else { "≤" };
                let shown = format!("[range: {} {low} ", limits::show(bounds.min));
                let top = format!(" ≤ {}]", limits::show(bounds.max));
                assert!(
                    help.contains(&shown) && help.contains(&top),
                    "{}: {help}",
                    bounds.flag
                );
            }
        }
        let step = help_of(&command, &[], "step-size").unwrap();
        assert!(step.ends_with("[range: 0 < S ≤ 2]"), "{step}");
        let sweep = help_of(&command, &["sweep"], "damping").unwrap();
        assert!(
            sweep.contains("[range: 0 ≤ each value ≤ 1000] [default: 0.15]"),
            "{sweep}"
        );
    }

    #[test]
    fn solver_and_controller_names_come_from_the_core_types() {
        let command = Cli::command();
        let solvers: Vec<String> = SolverKind::ALL.iter().map(|k| k.to_string()).collect();
        let presets: Vec<String> = Preset::ALL.iter().map(|p| p.to_string()).collect();
        assert_eq!(offered(&command, "solver"), solvers);
        assert_eq!(offered(&command, "controller"), presets);
        let cli =
            Cli::try_parse_from(["simrun", "--solver", "gd", "--controller", "blog"]).unwrap();
        assert_eq!(
            (cli.run.ik.solver, cli.run.controller),
            (SolverKind::Gd, Preset::Blog)
        );
    }

    #[test]
    fn the_solver_flags_are_one_declaration_with_each_commands_defaults() {
        let command = super::command();
        let (run, solve) = (SolverDefaults::run(), SolverDefaults::solve());
        for (path, d) in [(&[][..], run), (&["solve"][..], solve)] {
            let help = |flag| help_of(&command, path, flag).unwrap();
            assert!(help("damping").ends_with(&format!("[default: {}]", limits::show(d.damping.0))));
            for (flag, default) in [("step-size", d.step_size.0), ("tol", d.tol.0)] {
                let arg = (path.iter())
                    .try_fold(&command, |c, name| c.find_subcommand(name))
                    .and_then(|c| c.get_arguments().find(|a| a.get_long() == Some(flag)))
                    .unwrap();
                assert_eq!(
                    arg.get_default_values(),
                    [default.to_string().as_str()],
                    "{flag}"
                );
            }
        }
        assert_ne!(run.step_size.0, solve.step_size.0);
        assert_ne!(run.damping.0, solve.damping.0);
        // What the flags leave out, each command's configuration takes from the same defaults.
        let bare = Cli::try_parse_from(["simrun", "solve", "--goal", "0.4,0.1,0.5"]).unwrap();
        let Some(Command::Solve(args)) = &bare.command else {
            panic!("simrun solve")
        };
        assert_eq!(args.ik.step_size(&solve), solve.step_size.0);
        let given = Cli::try_parse_from(["simrun", "--step-size", "0.25"]).unwrap();
        assert_eq!(given.run.ik.step_size(&run), 0.25);
    }
}
