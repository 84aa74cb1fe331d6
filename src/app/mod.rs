//! The subcommands: a closed-loop run ([`run`]), `simrun solve` ([`solve`]) and
//! `simrun sweep` ([`sweep`]). Each validates its flags through [`crate::config`], does its
//! work through the layers below and prints what it did.

pub mod compare;
pub mod run;
pub mod solve;
pub mod sweep;

use crate::cli::{Cli, Command};
use crate::config::solve::SolveConfig;
use crate::config::RunConfig;
use crate::{Error, Stop};

/// What the process gives a command besides its arguments: read once, in `main`.
#[derive(Debug, Clone, Default)]
pub struct Context {
    /// The `MUJOCO_GL` environment variable's value, when set.
    pub mujoco_gl: Option<String>,
    /// Ctrl-C and SIGTERM.
    pub stop: Stop,
}

/// What `simrun` does with its parsed command line.
pub fn execute(cli: &Cli, ctx: &Context) -> Result<(), Error> {
    crate::mj::init()?;
    let mujoco_gl = ctx.mujoco_gl.as_deref();
    match &cli.command {
        Some(Command::Solve(args)) => {
            let mut cfg = SolveConfig::from_args(args, mujoco_gl)?;
            if let Some(compare) = &mut cfg.compare {
                compare.command_line = invocation(mujoco_gl);
            }
            solve::main(&cfg, &ctx.stop)
        }
        Some(Command::Sweep(args)) => sweep::main(args, ctx),
        None => {
            let mut cfg = RunConfig::from_cli(&cli.run, mujoco_gl)?;
            cfg.provenance.command_line = invocation(cfg.provenance.mujoco_gl.as_deref());
            let report = run::run(&cfg, &ctx.stop)?;
            run::print_report(&cfg, &report);
            Ok(())
        }
    }
}

/// The process's exit code for `error`: 2 for bad input, 3 for a missing system capability
/// (GL, ffmpeg for `--mp4`, a library/header mismatch), 4 for output failures, 5 for a
/// diverging simulation, 6 for a merged sweep with cells missing, 130 when interrupted.
pub fn exit_code(error: &Error) -> u8 {
    match error {
        Error::Config(_)
        | Error::Ik(_)
        | Error::Model(_)
        | Error::Trajectory(_)
        | Error::NotFound { .. } => 2,
        Error::Gl(_) | Error::Setup(_) => 3,
        Error::Output(_) => 4,
        Error::Unstable(_) => 5,
        Error::Incomplete(_) => 6,
        Error::Interrupted(_) => 130,
    }
}

/// This process's command line, for a report to show how to repeat it; `MUJOCO_GL` in front
/// when it chose the backend.
fn invocation(mujoco_gl: Option<&str>) -> String {
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    crate::output::report::command_line(&args, mujoco_gl)
}
