//! How simrun reads its command line beyond clap's derive: each bounded flag's range in its
//! help, negative numbers in any notation taken as values, and whole numbers in any notation.

use super::{Cli, SolverDefaults};
use crate::limits;

/// simrun's command line: [`Cli`]'s, with the range of every flag that [`limits::FLAGS`]
/// bounds written at the end of its help, from the same row its values are checked against,
/// and the solver flags' defaults of the run and of `simrun solve` ([`SolverDefaults`]).
pub fn command() -> clap::Command {
    use clap::CommandFactory;
    let command = SolverDefaults::run().apply(Cli::command());
    let command = command.mut_subcommand("solve", |c| SolverDefaults::solve().apply(c));
    with_ranges(command)
}

/// `command` and its subcommands with each bounded flag's range in its help.
fn with_ranges(command: clap::Command) -> clap::Command {
    let names: Vec<String> = (command.get_subcommands())
        .map(|c| c.get_name().to_string())
        .collect();
    let command = command.mut_args(|arg| {
        let bounds = arg
            .get_long()
            .and_then(|l| limits::Bounds::of_flag(&format!("--{l}")));
        let Some(bounds) = bounds else {
            return arg;
        };
        // A list names each of its values (`V[,V...]`, a sweep's `LIST`).
        let value = match arg
            .get_value_names()
            .and_then(|v| v.first())
            .map(|v| v.as_str())
        {
            Some("LIST") | None => "each value".to_string(),
            Some(v) if v.contains('[') => format!("each {}", v.split('[').next().unwrap_or(v)),
            Some(v) => v.to_string(),
        };
        let range = format!("[range: {}]", bounds.range(&value));
        // Before a default the text gives, as clap writes its own defaults after.
        let with = |help: &clap::builder::StyledStr| {
            let help = help.to_string();
            match help.rfind(" [default: ") {
                Some(i) if help.ends_with(']') => format!("{} {range}{}", &help[..i], &help[i..]),
                _ => format!("{help} {range}"),
            }
        };
        let long = arg.get_long_help().map(with);
        let arg = match arg.get_help().map(with) {
            Some(help) => arg.help(help),
            None => arg.help(range.clone()),
        };
        match long {
            Some(long) => arg.long_help(long),
            None => arg,
        }
    });
    names
        .iter()
        .fold(command, |c, name| c.mut_subcommand(name, with_ranges))
}

/// The command line as clap should read it: a value that is a negative number in any
/// notation (`-1e-9`, `-.5`, `-inf`, a list `-1,2`) is joined to the long flag before it
/// (`--collision-margin=-1e-9`), so that clap takes it as that flag's value, and the flag's
/// range check answers it; clap's own rule for negative numbers knows only plain decimals
/// and read `-1e-9` as the short flags `-1`, `-e`, ….
pub fn join_negative_values<I, T>(args: I) -> Vec<std::ffi::OsString>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString>,
{
    let mut out: Vec<std::ffi::OsString> = Vec::new();
    let mut options_end = false;
    for arg in args.into_iter().map(Into::into) {
        let text = arg.to_str();
        let joins = !options_end
            && text.is_some_and(is_negative_number)
            && out.last().and_then(|a| a.to_str()).is_some_and(|flag| {
                flag.starts_with("--") && flag.len() > 2 && !flag.contains('=')
            });
        options_end |= text == Some("--");
        match (joins, out.last_mut()) {
            (true, Some(flag)) => {
                flag.push("=");
                flag.push(&arg);
            }
            _ => out.push(arg),
        }
    }
    out
}

/// The parser of a whole-number flag: any notation Rust reads as a number (`4`, `4.0`, `1e3`,
/// `-1`), refused with the flag's range from [`limits`] unless it is a whole number in it.
pub(super) fn whole<T>(
    bounds: limits::Bounds,
) -> impl Fn(&str) -> Result<T, String> + Clone + Send + Sync
where
    T: TryFrom<u64> + Clone + Send + Sync + 'static,
{
    move |text: &str| {
        let refusal = |v: f64| match bounds.check_count(v) {
            Err(e) => e.to_string(),
            Ok(_) => bounds.refusal(v),
        };
        let v: f64 = text
            .trim()
            .parse()
            .map_err(|_| format!("{} takes a whole number, got {text:?}", bounds.flag))?;
        let n = bounds.check_count(v).map_err(|_| refusal(v))?;
        T::try_from(n).map_err(|_| refusal(v))
    }
}

/// Whether `text` is a negative number, or a list or range of numbers starting with one:
/// a minus sign, then what Rust reads as a number (`1e-9`, `.5`, `inf`) up to the first
/// `,` or `:`.
fn is_negative_number(text: &str) -> bool {
    text.strip_prefix('-').is_some_and(|rest| {
        let first = rest.split([',', ':']).next().unwrap_or("");
        !first.is_empty() && !first.starts_with(['-', '+']) && first.parse::<f64>().is_ok()
    })
}
