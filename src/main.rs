use std::process::ExitCode;

use simrun::cli::Cli;

fn main() -> ExitCode {
    // `--version` names the MuJoCo library simrun runs on, as well as simrun's own version.
    let version = format!(
        "{} (MuJoCo {})",
        env!("CARGO_PKG_VERSION"),
        simrun::mj::version_text(simrun::mj::library_version())
    );
    let command = simrun::cli::command().version(&*Box::leak(version.into_boxed_str())); // once per process
    let parsed = Cli::parse_with(command, std::env::args_os());
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e)
            if e.kind() == clap::error::ErrorKind::ValueValidation
                && std::error::Error::source(&e).is_some() =>
        {
            // A flag's own parser refused its value and said why, naming the flag.
            let why = std::error::Error::source(&e).map(ToString::to_string);
            eprintln!("simrun: {}", why.unwrap_or_default());
            return ExitCode::from(2);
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
        args: (std::env::args_os())
            .map(|a| a.to_string_lossy().into_owned())
            .collect(),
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
