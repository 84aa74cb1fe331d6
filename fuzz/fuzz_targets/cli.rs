//! Command-line parsing and validation on arbitrary arguments: clap either rejects them or
//! they become a validated configuration or a one-line error; never a panic.
#![no_main]

use clap::Parser;
use libfuzzer_sys::fuzz_target;
use simrun::cli::{Cli, Command};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let args = std::iter::once("simrun").chain(text.split('\0'));
    let Ok(cli) = Cli::try_parse_from(simrun::cli::join_negative_values(args)) else {
        return;
    };
    let result = match &cli.command {
        None => simrun::config::RunConfig::from_cli(&cli.run, None).map(drop),
        Some(Command::Sweep(sweep)) => simrun::config::sweep::sweep_config(sweep, |_| None).map(drop),
        Some(Command::Solve(_)) => Ok(()),
    };
    if let Err(e) = result {
        assert!(!e.to_string().contains('\n'), "{e}");
    }
});
