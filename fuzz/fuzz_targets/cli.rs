//! Command-line parsing and validation on arbitrary arguments: clap either rejects them or
//! they become a validated configuration or a one-line error; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use simrun::cli::{Cli, Command};
use simrun::config::solve::SolveConfig;
use simrun::config::sweep::SweepJob;
use simrun::config::RunConfig;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let args = std::iter::once("simrun").chain(text.split('\0'));
    let Ok(cli) = Cli::parse_with(simrun::cli::command(), args) else {
        return;
    };
    let result = match &cli.command {
        None => RunConfig::try_from(&cli.run).map(drop),
        Some(Command::Sweep(sweep)) => SweepJob::try_from(sweep).map(drop),
        Some(Command::Solve(solve)) => SolveConfig::try_from(solve).map(drop),
        Some(Command::Completions(_) | Command::Man(_)) => Ok(()),
    };
    if let Err(e) = result {
        assert!(!e.to_string().contains('\n'), "{e}");
    }
});
