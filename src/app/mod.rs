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
use crate::Error;

/// What `simrun` does with its parsed command line. `mujoco_gl` is the value of the
/// `MUJOCO_GL` environment variable.
pub fn execute(cli: &Cli, mujoco_gl: Option<&str>) -> Result<(), Error> {
    crate::mj::init()?;
    crate::interrupt::install();
    match &cli.command {
        Some(Command::Solve(args)) => {
            let mut cfg = SolveConfig::from_args(args)?;
            if let Some(compare) = &mut cfg.compare {
                compare.command_line = invocation(mujoco_gl);
            }
            solve::main(&cfg)
        }
        Some(Command::Sweep(args)) => sweep::main(args),
        None => {
            let mut cfg = RunConfig::from_cli(&cli.run, mujoco_gl)?;
            cfg.provenance.command_line = invocation(cfg.provenance.mujoco_gl.as_deref());
            let report = run::run(&cfg)?;
            run::print_report(&cfg, &report);
            Ok(())
        }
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
