//! simrun: closed-loop differential-IK simulation of a robot arm on MuJoCo 2.2, rendered
//! headlessly to PNG frames and an animated GIF.
//!
//! Data flows model → controller → simulation loop → renderer → outputs. Modules, from the
//! top of the dependency order to the bottom (a module uses only those below it):
//!
//! - [`app`]: one file per subcommand (a run, `simrun solve`, `simrun sweep`): orchestration
//!   and printing. `main.rs` parses the command line and calls [`app::execute`].
//! - [`cli`]: clap types only; the sweep's list flags come from [`sweep::PARAMS`].
//! - [`config`]: every check and default of a run, a sweep and `simrun solve`, once: flags
//!   in, validated configurations out.
//! - [`sweep`]: grids of runs ([`sweep::grid`], from one table of swept parameters), the
//!   worker pool ([`sweep::runner`]), results files and merging ([`sweep::results`]), the
//!   table, heatmaps and the contact sheet.
//! - [`render`]: framing the camera and rendering a run's frames into the encoders.
//! - [`output`]: writers of files that never leave partial files: PNG, GIF, MP4, plot,
//!   `metrics.csv`, the typed `summary.json`.
//! - [`sim`]: the closed loop ([`sim::simulate_with`]), the controller's pure update law
//!   ([`sim::controller`]) and the run's metrics ([`sim::metrics`]).
//! - [`arm`]: the model, its end effector and its start pose: one copy of each rule.
//! - [`kin`]: the end effector's chain kinematics for the solvers.
//! - [`ik`]: IK solvers (LM, Gauss-Newton, gradient descent), pure math on nalgebra types.
//! - [`traj`]: goal trajectories, built in and from TOML files.
//! - [`limits`]: the range of every numeric option.
//! - [`mj`]: the safe wrapper over MuJoCo and headless GL (the only `unsafe` code).
//!
//! ```no_run
//! use simrun::mj::{Data, Model};
//! let model = Model::from_xml_string(simrun::arm::BUILTIN_MODEL, "ur5e.xml")?;
//! let mut data = Data::new(&model);
//! data.reset_to_key(model.key("home").unwrap());
//! data.forward();
//! let ee = data.body_pos(model.body("wrist_3_link").unwrap());
//! println!("end effector at {ee:?}");
//! # Ok::<(), simrun::Error>(())
//! ```
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod app;
pub mod arm;
pub mod cli;
pub mod config;
pub mod ik;
pub mod kin;
pub mod limits;
#[allow(unsafe_code)]
pub mod mj;
pub mod output;
pub mod render;
pub mod sim;
pub mod sweep;
pub mod traj;

/// Ctrl-C and SIGTERM: a flag that long loops (rendering, sweeps) check between frames or
/// cells, so a run stops promptly with its finished outputs intact.
pub mod interrupt {
    use std::sync::atomic::{AtomicBool, Ordering};

    static REQUESTED: AtomicBool = AtomicBool::new(false);

    /// Routes SIGINT and SIGTERM to the flag. Call once, early; later calls do nothing.
    pub fn install() {
        let _ = ctrlc::set_handler(|| REQUESTED.store(true, Ordering::Relaxed));
    }

    /// Whether a stop was requested.
    pub fn requested() -> bool {
        REQUESTED.load(Ordering::Relaxed)
    }
}

/// Everything that can go wrong, each with a one-line message.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A flag or value is invalid.
    #[error("{0}")]
    Config(String),
    /// The model cannot be loaded or is not an arm simrun can drive.
    #[error("{0}")]
    Model(String),
    /// A trajectory cannot be found or parsed.
    #[error("{0}")]
    Trajectory(String),
    /// No headless OpenGL context.
    #[error("{0}")]
    Gl(String),
    /// The installation is inconsistent (library and header versions).
    #[error("{0}")]
    Setup(String),
    /// An output file cannot be written.
    #[error("{0}")]
    Output(String),
    /// The simulation diverged.
    #[error("{0}")]
    Unstable(String),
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

impl Error {
    /// Process exit code: 2 for bad input, 3 for a missing system capability (GL, ffmpeg for
    /// `--mp4`, a library/header mismatch), 4 for output failures, 5 for a diverging simulation, 130 when interrupted.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Config(_) | Error::Model(_) | Error::Trajectory(_) | Error::NotFound { .. } => 2,
            Error::Gl(_) | Error::Setup(_) => 3,
            Error::Output(_) => 4,
            Error::Unstable(_) => 5,
            Error::Interrupted(_) => 130,
        }
    }

    /// An output that cannot be written: the path and the reason, once.
    pub fn output(path: &std::path::Path, e: impl std::fmt::Display) -> Error {
        Error::Output(format!("cannot write {}: {e}", path.display()))
    }
}
