//! simrun: closed-loop differential-IK simulation of a robot arm on MuJoCo 2.2, rendered
//! headlessly to PNG frames and an animated GIF.
//!
//! Data flows model → controller → simulation loop → renderer → outputs:
//!
//! - [`mj`]: the safe wrapper over MuJoCo and headless GL (the only `unsafe` code);
//! - [`ik`]: IK solvers (LM, Gauss-Newton, gradient descent), pure math; [`kin`] feeds them
//!   MuJoCo's kinematics; [`solve`] is the `simrun solve` command;
//! - [`traj`]: goal trajectories, builtin and from TOML files;
//! - [`sim`]: the closed loop and its metrics;
//! - [`output`]: PNG, GIF, CSV and JSON writers that never leave partial files;
//! - [`config`] and [`cli`]: flags into a validated [`config::RunConfig`]; [`run`] ties it together.
//!
//! ```no_run
//! use simrun::mj::{Data, Model};
//! let model = Model::from_xml_string(simrun::config::BUILTIN_MODEL, "ur5e.xml")?;
//! let mut data = Data::new(&model);
//! data.reset_to_key(model.key("home").unwrap());
//! data.forward();
//! let ee = data.body_pos(model.body("wrist_3_link").unwrap());
//! println!("end effector at {ee:?}");
//! # Ok::<(), simrun::Error>(())
//! ```
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod cli;
pub mod config;
pub mod ik;
pub mod kin;
#[allow(unsafe_code)]
pub mod mj;
pub mod output;
pub mod run;
pub mod sim;
pub mod solve;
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
}

impl Error {
    /// Process exit code: 2 for bad input, 3 for a missing system capability (GL, library
    /// mismatch), 4 for output failures, 5 for a diverging simulation, 130 when interrupted.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Config(_) | Error::Model(_) | Error::Trajectory(_) => 2,
            Error::Gl(_) | Error::Setup(_) => 3,
            Error::Output(_) => 4,
            Error::Unstable(_) => 5,
            Error::Interrupted(_) => 130,
        }
    }
}
