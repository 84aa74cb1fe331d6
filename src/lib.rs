//! simrun: closed-loop differential-IK simulation of a robot arm on MuJoCo (Debian's 2.2.2, or
//! current MuJoCo from PyPI), rendered headlessly to PNG frames and an animated GIF.
//!
//! Data flows model → controller → simulation loop → renderer → outputs. Modules, from the
//! top of the dependency order to the bottom (a module uses only those below it):
//!
//! - [`app`]: one file per subcommand (a run, `simrun solve`, `simrun sweep`): orchestration
//!   and printing, each `run(&XConfig, &Context)`. `main.rs` parses the command line (with
//!   `MUJOCO_GL`, which stands for `--gl`), installs the Ctrl-C [`Stop`] token and calls
//!   [`app::execute`].
//! - [`config`]: every check and default of a run, a sweep and `simrun solve`, once: flags
//!   in, validated configurations out (`XConfig::try_from(&XArgs)`).
//! - [`cli`]: clap types only, and the run flags a report names ([`cli::Flag`]); the sweep's
//!   list flags come from [`sweep::PARAMS`].
//! - [`sweep`]: grids of runs ([`sweep::grid`], from one table of swept parameters), the
//!   cells on the pool ([`sweep::runner`]), results files and merging ([`sweep::results`]), the
//!   table, heatmaps and the contact sheet.
//! - [`render`]: framing the camera and drawing a run's frames on one or more GL contexts into
//!   the encoders, in order.
//! - [`output`]: writers of files that never leave partial files: PNG, GIF, MP4, plot,
//!   `metrics.csv`, the typed `summary.json`, the report pages.
//! - [`sim`]: the closed loop as named steps ([`sim::simulate_with`]), the controller by
//!   concern ([`sim::control`]: target update, feed-forward, rate limits, redundancy,
//!   actuation) and the run's metrics ([`sim::metrics`]).
//! - [`arm`]: the model, its end effector and its start pose: one copy of each rule.
//! - `branch` (inside the crate): branches of solutions along a path (inside the ranges,
//!   continuous, clear): what the approach chooses among and the placement of built-in
//!   trajectories asks for.
//! - [`world`]: the arm among the world's geometry: the pairs near it each tick.
//! - [`kin`]: the end effector's chain kinematics for the solvers; with several end
//!   effectors (a trajectory's tasks), the tree of their chains, the tasks' rows stacked.
//! - [`drive`]: which actuator drives each chain joint, and how (servo or motor).
//! - [`traj`]: goal trajectories, built in and from TOML files.
//! - [`ik`]: IK solvers (LM, Gauss-Newton, gradient descent), pure math on nalgebra types.
//! - `pool` (inside the crate): the one worker pool (rayon's), for a sweep's cells and
//!   `solve --targets`.
//! - `linalg` (inside the crate): the damped least-squares solve and the singular-value
//!   figures `ik` and the controller share.
//! - [`limits`]: the range of every numeric option.
//! - [`mj`]: the safe wrapper over MuJoCo and headless GL (the only `unsafe` code).
//!
//! A closed loop from Rust: the built-in UR5e's wrist sent to the built-in fixed goal from the
//! trajectory's start, two seconds of simulated time, every tick kept.
//!
//! ```
//! use simrun::arm::BUILTIN_MODEL;
//! use simrun::kin::EndEffector;
//! use simrun::mj::Model;
//! use simrun::sim::{simulate, LoopParams, Status};
//! use simrun::traj::Trajectory;
//!
//! let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?;
//! let wrist = EndEffector::find(&model, "wrist_3_link", None)?;
//! let fixed = Trajectory::find("fixed")?;
//! let params = LoopParams {
//!     duration: 2.0,
//!     ..LoopParams::default()
//! };
//! let run = simulate(&model, &fixed, wrist, fixed.start.as_deref().unwrap(), &params)?;
//! // Measured on the simulated arm after the last step.
//! assert_eq!(run.metrics.status, Status::Reached);
//! assert!(run.metrics.final_error < 1e-4, "{} m off", run.metrics.final_error);
//! // 2 s at the model's 2 ms timestep, and the state at the end.
//! assert_eq!(run.ticks.len(), 1001);
//! # Ok::<(), simrun::Error>(())
//! ```
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod app;
pub mod arm;
pub(crate) mod branch;
pub mod cli;
pub mod config;
pub mod drive;
pub mod ik;
pub mod kin;
pub mod limits;
pub(crate) mod linalg;
#[allow(unsafe_code)]
pub mod mj;
pub mod output;
pub(crate) mod pool;
pub mod render;
pub mod sim;
pub mod sweep;
pub mod traj;
pub mod world;

#[cfg(test)]
mod layering;

/// A request to stop, passed down to the loops that can take long (the closed loop, static
/// IK, rendering, sweeps): they check it between ticks, attempts, frames or cells and end
/// with [`Error::Interrupted`], their finished outputs intact. Clones share one flag.
#[derive(Debug, Clone, Default)]
pub struct Stop(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Stop {
    /// A token that nothing sets (until [`Stop::request`] is called on it or a clone).
    pub fn never() -> Stop {
        Stop::default()
    }

    /// Asks every holder of this token (and its clones) to stop.
    pub fn request(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Whether a stop was requested.
    pub fn requested(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Ctrl-C and SIGTERM as a [`Stop`]: `main` installs it once and passes the token down.
pub mod interrupt {
    use super::Stop;

    /// Routes SIGINT and SIGTERM to the returned token. The first call installs the handler;
    /// later calls return a token of their own that no signal sets.
    pub fn install() -> Stop {
        let stop = Stop::never();
        let on_signal = stop.clone();
        let _ = ctrlc::set_handler(move || on_signal.request());
        stop
    }
}

/// Everything that can go wrong, each with a one-line message.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An input is refused: a value not in its option's form, options that do not go
    /// together, an input file simrun cannot use, an output that exists.
    #[error(transparent)]
    Config(#[from] limits::Invalid),
    /// A number is outside the range its option takes ([`limits::Bounds`]).
    #[error(transparent)]
    OutOfRange(#[from] limits::OutOfRange),
    /// A static IK solve was given bad input (a start, goal or option it cannot use).
    #[error(transparent)]
    Ik(#[from] ik::IkError),
    /// The model cannot be loaded or is not an arm simrun can drive.
    #[error("{0}")]
    Model(String),
    /// A trajectory cannot be found or parsed.
    #[error("{0}")]
    Trajectory(String),
    /// No headless OpenGL context.
    #[error("{0}")]
    Gl(String),
    /// The installation is inconsistent (library and header versions), or the machine
    /// cannot start the workers asked for.
    #[error("{0}")]
    Setup(String),
    /// An output file cannot be written.
    #[error("{0}")]
    Output(String),
    /// The closed loop broke down: the simulation diverged or the IK step failed.
    #[error(transparent)]
    Unstable(#[from] sim::LoopError),
    /// A merged sweep lacks cells: its shards have not all run (exit code 6).
    #[error("{0}")]
    Incomplete(String),
    /// Stopped by SIGINT or SIGTERM (exit code 130).
    #[error("{0}")]
    Interrupted(String),
    /// A name (body, site, camera, keyframe) that the model does not have; `available` lists
    /// what it has, so a caller can offer the closest.
    #[error("no {kind} named {name:?} in the model ({}: {})", plural(kind), if available.is_empty() { "none".to_string() } else { available.join(", ") })]
    NotFound {
        /// What was looked up: `body`, `site`, `camera`.
        kind: &'static str,
        /// The name asked for.
        name: String,
        /// The names the model has.
        available: Vec<String>,
    },
}

/// `bodies`, `sites`, `cameras`.
fn plural(kind: &str) -> String {
    match kind.strip_suffix('y') {
        Some(stem) => format!("{stem}ies"),
        None => format!("{kind}s"),
    }
}

impl From<mj::Error> for Error {
    fn from(e: mj::Error) -> Error {
        match e {
            mj::Error::Model(why) => Error::Model(why),
            mj::Error::Gl(why) => Error::Gl(why),
            mj::Error::Setup(why) => Error::Setup(why),
            mj::Error::Invalid(why) => Error::Config(limits::Invalid::refused("--size", why)),
        }
    }
}

impl Error {
    /// An output that cannot be written: the path and the reason, once.
    pub fn output(path: &std::path::Path, e: impl std::fmt::Display) -> Error {
        Error::Output(format!("cannot write {}: {e}", path.display()))
    }
}
