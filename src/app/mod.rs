//! The subcommands: a closed-loop run ([`run`]), `simrun solve` ([`solve`]) and
//! `simrun sweep` ([`sweep`]); `simrun completions` and `simrun man` print what
//! [`crate::cli::manual`] makes. Each validates its flags through [`crate::config`], does its
//! work through the layers below and prints what it did.

pub mod compare;
pub mod run;
pub mod solve;
pub mod sweep;

use std::io::Write;
use std::path::Path;

use crate::cli::{manual, Cli, Command};
use crate::config::solve::SolveConfig;
use crate::config::sweep::SweepJob;
use crate::config::RunConfig;
use crate::{Error, Stop};

/// What the process gives a command besides its configuration: read once, in `main`.
#[derive(Debug, Clone, Default)]
pub struct Context {
    /// The process's command line as typed, for a report to show how to repeat it.
    pub args: Vec<String>,
    /// Ctrl-C and SIGTERM.
    pub stop: Stop,
}

impl Context {
    /// The command line as one shell line, with `MUJOCO_GL` set in front when it chose the
    /// backend.
    pub fn command_line(&self, mujoco_gl: Option<&str>) -> String {
        crate::output::report::command_line(&self.args, mujoco_gl)
    }
}

/// What `simrun` does with its parsed command line: each subcommand's configuration is
/// made from its arguments (`XConfig::try_from(&args)`), then run with the context.
pub fn execute(cli: &Cli, ctx: &Context) -> Result<(), Error> {
    // What the command line says of itself needs no MuJoCo.
    let describes_itself = matches!(cli.command, Some(Command::Completions(_) | Command::Man(_)));
    if !describes_itself {
        crate::mj::init()?;
    }
    let to_stdout = |write: &dyn Fn(&mut dyn Write) -> std::io::Result<()>| {
        let mut out = std::io::stdout().lock();
        (write(&mut out).and_then(|()| out.flush()))
            .map_err(|e| Error::output(Path::new("stdout"), e))
    };
    match &cli.command {
        Some(Command::Completions(args)) => to_stdout(&|out| manual::completions(args.shell, out)),
        Some(Command::Man(args)) => to_stdout(&|out| manual::man_page(args.page, out)),
        Some(Command::Solve(args)) => solve::run(&SolveConfig::try_from(args)?, ctx),
        Some(Command::Sweep(args)) => sweep::run(&SweepJob::try_from(args)?, ctx),
        None => {
            let mut cfg = RunConfig::try_from(&cli.run)?;
            cfg.provenance.command_line = ctx.command_line(cfg.provenance.mujoco_gl.as_deref());
            let report = run::run(&cfg, ctx)?;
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
        | Error::OutOfRange(_)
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
