use std::process::ExitCode;

use clap::Parser;
use simrun::cli::Cli;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // clap's message spans lines (the missing argument, a tip, the usage); keep the
            // first paragraph on one line.
            let text = e.to_string();
            let first: Vec<&str> = text
                .lines()
                .take_while(|l| !l.trim().is_empty())
                .map(str::trim)
                .collect();
            let message = first.join(" ");
            eprintln!(
                "simrun: {} (see simrun --help)",
                message.trim_start_matches("error: ")
            );
            return ExitCode::from(2);
        }
    };
    let result = simrun::app::execute(&cli, std::env::var("MUJOCO_GL").ok().as_deref());
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("simrun: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
