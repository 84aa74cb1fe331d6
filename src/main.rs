use std::process::ExitCode;

use clap::CommandFactory;
use simrun::cli::Cli;

fn main() -> ExitCode {
    // `--version` names the MuJoCo library simrun runs on, as well as simrun's own version.
    let version = format!(
        "{} (MuJoCo {})",
        env!("CARGO_PKG_VERSION"),
        simrun::mj::version_text(simrun::mj::library_version())
    );
    let parsed = Cli::command()
        .version(&*Box::leak(version.into_boxed_str())) // once per process
        .try_get_matches_from(simrun::cli::join_negative_values(std::env::args_os()))
        .and_then(|m| Cli::from_matches(&m));
    let cli = match parsed {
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
    let ctx = simrun::app::Context {
        mujoco_gl: std::env::var("MUJOCO_GL").ok(),
        stop: simrun::interrupt::install(),
    };
    let result = simrun::app::execute(&cli, &ctx);
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("simrun: {e}");
            ExitCode::from(simrun::app::exit_code(&e))
        }
    }
}
