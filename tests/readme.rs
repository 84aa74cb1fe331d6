//! The figures the README quotes from runs are what those runs print. In the README's `sh`
//! blocks, a `simrun` command whose comment holds `→ QUOTE` states what the run prints:
//! QUOTE's pieces, split at ` … `, must each be in the run's output. Every such command is
//! run here from the repository (as the README says to), without frames or a report, which
//! change no figure.

use crate::common;

/// One quoted command: its line in the README, its arguments and the pieces it quotes.
struct Quoted {
    line: usize,
    args: Vec<String>,
    pieces: Vec<String>,
}

/// Every `simrun … # … → QUOTE` line of the `sh` blocks of `text`.
fn quoted_commands(text: &str) -> Vec<Quoted> {
    let mut in_sh = false;
    let mut found = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let fence = line.trim_start();
        if fence.starts_with("```") {
            in_sh = !in_sh && fence.trim() == "```sh";
            continue;
        }
        if !in_sh {
            continue;
        }
        let Some((command, comment)) = line.split_once(" # ") else {
            continue;
        };
        let Some((_, quote)) = comment.split_once("→ ") else {
            continue;
        };
        let mut words = command.split_whitespace();
        assert_eq!(
            words.next(),
            Some("simrun"),
            "README line {}: a quoted command runs simrun",
            i + 1
        );
        found.push(Quoted {
            line: i + 1,
            args: words.map(str::to_string).collect(),
            pieces: quote.split(" … ").map(|p| p.trim().to_string()).collect(),
        });
    }
    found
}

#[test]
fn every_figure_the_readme_quotes_from_a_run_is_what_the_run_prints() {
    let repo = common::repo();
    let readme = std::fs::read_to_string(repo.join("README.md")).expect("the README");
    let quoted = quoted_commands(&readme);
    assert!(
        quoted.len() >= 5,
        "the README's quoted runs: {}",
        quoted.len()
    );
    let dir = common::workdir();
    for (k, q) in quoted.iter().enumerate() {
        let out_dir = dir.path().join(format!("run{k}"));
        let mut args: Vec<&str> = q.args.iter().map(String::as_str).collect();
        args.extend([
            "--no-render",
            "--no-report",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let out = common::simrun(&repo, &args);
        common::assert_success(&out, &format!("README line {}", q.line));
        let printed = String::from_utf8_lossy(&out.stdout);
        for piece in &q.pieces {
            assert!(
                printed.contains(piece.as_str()),
                "README line {} quotes {piece:?}; the run printed {printed}",
                q.line
            );
        }
    }
}

#[test]
fn a_quote_the_run_does_not_print_is_found() {
    let text =
        "```sh\nsimrun --traj fixed   # → reached … 9.99 mm\n```\n```toml\nx = 1 # → no\n```\n";
    let quoted = quoted_commands(text);
    assert_eq!(quoted.len(), 1, "only sh blocks count");
    assert_eq!(quoted[0].args, ["--traj", "fixed"]);
    assert_eq!(quoted[0].pieces, ["reached", "9.99 mm"]);
    let dir = common::workdir();
    let out_dir = dir.path().join("fixed");
    let out = common::simrun(
        dir.path(),
        &[
            "--traj",
            "fixed",
            "--no-render",
            "--no-report",
            "--out",
            out_dir.to_str().unwrap(),
        ],
    );
    common::assert_success(&out, "the fixed goal");
    let printed = String::from_utf8_lossy(&out.stdout);
    assert!(printed.contains(&quoted[0].pieces[0]));
    assert!(!printed.contains(&quoted[0].pieces[1]), "{printed}");
}
