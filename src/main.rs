use std::process::ExitCode;

use clap::Parser;
use simrun::cli::Cli;
use simrun::config::RunConfig;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            let text = e.to_string();
            let first = text
                .lines()
                .next()
                .unwrap_or("invalid arguments")
                .trim_start_matches("error: ");
            eprintln!("simrun: {first} (see simrun --help)");
            return ExitCode::from(2);
        }
    };
    let result = simrun::mj::init()
        .and_then(|_| RunConfig::from_cli(&cli, std::env::var("MUJOCO_GL").ok().as_deref()))
        .and_then(|cfg| {
            simrun::run::run(&cfg).map(|report| simrun::run::print_report(&cfg, &report))
        });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("simrun: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
