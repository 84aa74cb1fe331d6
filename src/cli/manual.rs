//! What the command line says of itself, all from the one definition `--help` reads
//! ([`super::command`]: clap's types with each bounded flag's range from `limits`): shell
//! completions (`simrun completions SHELL`), man pages (`simrun man [PAGE]`), and the option
//! tables of docs/usage.md ([`with_option_tables`]).

use std::io::Write;

/// `simrun completions`: the shell's completion script on stdout.
#[derive(Debug, Clone, clap::Args)]
pub struct CompletionsArgs {
    /// The shell to complete in.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// `simrun man`: a manual page (roff) on stdout.
#[derive(Debug, Clone, clap::Args)]
pub struct ManArgs {
    /// A subcommand's page instead of simrun's own.
    #[arg(value_enum)]
    pub page: Option<ManPage>,
}

/// The manual pages besides simrun's own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ManPage {
    /// simrun-solve(1).
    Solve,
    /// simrun-sweep(1).
    Sweep,
}

/// Writes the completion script for `shell` to `out`. It is made in memory first: clap's
/// generator panics where a write fails (a closed pipe), and a failed write here is an error.
pub fn completions(shell: clap_complete::Shell, out: &mut dyn Write) -> std::io::Result<()> {
    let mut script = Vec::new();
    clap_complete::generate(shell, &mut super::command(), "simrun", &mut script);
    out.write_all(&script)
}

/// Writes simrun's manual page, or `page`'s, to `out`.
pub fn man_page(page: Option<ManPage>, out: &mut dyn Write) -> std::io::Result<()> {
    let command = super::command();
    let command = match page {
        None => command,
        Some(page) => {
            let name = match page {
                ManPage::Solve => "solve",
                ManPage::Sweep => "sweep",
            };
            let sub = command.find_subcommand(name).expect("a subcommand").clone();
            sub.name(format!("simrun-{name}"))
        }
    };
    clap_mangen::Man::new(command).render(out)
}

/// The commands docs/usage.md has a table of options for, by the words that name them in its
/// markers (`<!-- options: simrun solve -->`).
const TABLES: [&str; 3] = ["simrun", "simrun solve", "simrun sweep"];

/// The line that ends a generated table.
const END: &str = "<!-- end of generated options -->";

/// `text` with each generated table (from a `<!-- options: COMMAND -->` line to the
/// `<!-- end of generated options -->` line after it) made anew from the command line's
/// definition; text outside the tables is kept as it is. A table of a command simrun does not
/// have is an error.
pub fn with_option_tables(text: &str) -> Result<String, String> {
    let mut command = super::command();
    // Built, each argument knows how many values it takes.
    command.build();
    let mut out = String::with_capacity(text.len());
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        out.push_str(line);
        out.push('\n');
        let Some(name) =
            (line.strip_prefix("<!-- options: ")).and_then(|rest| rest.strip_suffix(" -->"))
        else {
            continue;
        };
        let sub = match name.strip_prefix("simrun") {
            Some("") => Some(&command),
            Some(rest) => command.find_subcommand(rest.trim()),
            None => None,
        };
        let Some(sub) = sub.filter(|_| TABLES.contains(&name)) else {
            return Err(format!(
                "no command {name:?} to make a table of options for"
            ));
        };
        if !lines.any(|l| l == END) {
            return Err(format!("the table of {name:?} has no {END:?} line"));
        }
        out.push_str(&options_table(sub));
        out.push_str(END);
        out.push('\n');
    }
    Ok(out)
}

/// A Markdown table of `command`'s options (a built command: see [`clap::Command::build`]):
/// each flag with its value's name, its default, and its help (with its range, where it has
/// one, and its choices).
pub fn options_table(command: &clap::Command) -> String {
    let mut table = String::from("| option | default | meaning |\n|---|---|---|\n");
    for arg in command.get_arguments().filter(|a| !a.is_hide_set()) {
        let id = arg.get_id().as_str();
        if id == "help" || id == "version" {
            continue;
        }
        let mut name = match (arg.get_short(), arg.get_long()) {
            (Some(s), Some(l)) => format!("-{s}, --{l}"),
            (None, Some(l)) => format!("--{l}"),
            (Some(s), None) => format!("-{s}"),
            (None, None) => String::new(),
        };
        let takes_value = arg.get_num_args().is_some_and(|n| n.takes_values());
        if let Some(values) = arg.get_value_names().filter(|_| takes_value) {
            let values: Vec<&str> = values.iter().map(|v| v.as_str()).collect();
            let values = values.join(" ");
            name = match name.is_empty() {
                true => format!("<{values}>"),
                false => format!("{name} <{values}>"),
            };
        }
        let defaults: Vec<String> = (arg.get_default_values().iter())
            .map(|v| v.to_string_lossy().into_owned())
            .collect();
        let help = (arg.get_long_help().or(arg.get_help()))
            .map(|h| h.to_string())
            .unwrap_or_default();
        let mut help = help.split_whitespace().collect::<Vec<_>>().join(" ");
        let choices: Vec<String> = (arg.get_possible_values().iter())
            .filter(|v| !v.is_hide_set())
            .map(|v| format!("`{}`", v.get_name()))
            .collect();
        if takes_value && !choices.is_empty() && !arg.is_hide_possible_values_set() {
            let stop = if help.ends_with('.') { "" } else { "." };
            help = format!("{help}{stop} One of {}.", choices.join(", "));
        }
        let cell = |s: &str| s.replace('|', "\\|");
        let default = match defaults.is_empty() {
            true => String::new(),
            false => format!("`{}`", cell(&defaults.join(","))),
        };
        table.push_str(&format!(
            "| `{}` | {} | {} |\n",
            cell(&name),
            default,
            cell(&help)
        ));
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_is_made_anew_between_its_markers_and_the_rest_is_kept() {
        let text = format!("# Usage\n\n<!-- options: simrun solve -->\nstale\n{END}\nafter\n");
        let made = with_option_tables(&text).unwrap();
        assert!(made.starts_with("# Usage\n\n<!-- options: simrun solve -->\n| option |"));
        assert!(made.contains("| `--goal <X,Y,Z>` |"), "{made}");
        assert!(made.ends_with(&format!("{END}\nafter\n")), "{made}");
        assert!(!made.contains("stale"));
        assert_eq!(
            with_option_tables(&made).unwrap(),
            made,
            "made once, the same again"
        );
        let unknown = "<!-- options: simrun fly -->\n<!-- end of generated options -->\n";
        assert!(with_option_tables(unknown).is_err());
        let open = "<!-- options: simrun -->\n| stale |\n";
        assert!(with_option_tables(open).is_err());
    }

    #[test]
    fn the_run_table_gives_each_default_and_range() {
        let mut command = super::super::command();
        command.build();
        let table = options_table(&command);
        let row = |flag: &str| {
            (table.lines())
                .find(|l| l.starts_with(&format!("| `{flag}")))
                .unwrap_or_else(|| panic!("no row for {flag} in\n{table}"))
                .to_string()
        };
        assert!(
            row("--damping").contains("[default: 0.15]"),
            "{}",
            row("--damping")
        );
        assert!(
            row("--damping").contains("[range: 0 ≤ LAMBDA ≤ 1000]"),
            "{}",
            row("--damping")
        );
        assert!(
            row("--approach").contains("`detour`"),
            "{}",
            row("--approach")
        );
        assert!(!table.contains("| `--help"), "{table}");
        assert!(row("--traj <NAME\\|FILE>").contains("`fixed`"), "{table}");
        assert!(!row("--mp4").contains("One of"), "{}", row("--mp4"));
    }
}
