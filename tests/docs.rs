//! The documents say what simrun does: README.md, CHANGELOG.md and every page of docs/.
//!
//! - The figures they quote from runs are what those runs print. In an `sh` block, a `simrun`
//!   command whose comment holds `→ QUOTE` states what the run prints: QUOTE's pieces, split
//!   at ` … `, must each be in the run's output. Every such command is run here from the
//!   repository (as the documents say to), without frames or a report, which change no
//!   figure.
//! - Every `simrun` command the documents show runs and exits 0, on a short duration, into a
//!   folder of the test's own; one that names a file the repository does not have says in its
//!   comment that the file is the reader's.
//! - Every relative link and image resolves: the file exists, and a `#anchor` is a heading of
//!   it.
//! - The README is a front page of at most 200 lines, and every page of docs/ is listed in
//!   docs/README.md.

use std::path::{Path, PathBuf};

use crate::common;

/// The documents: README.md, CHANGELOG.md and docs/*.md, as paths in the repository.
fn documents() -> Vec<PathBuf> {
    let repo = common::repo();
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo.join("docs"))
        .expect("docs/")
        .map(|e| e.expect("an entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    docs.insert(0, repo.join("CHANGELOG.md"));
    docs.insert(0, repo.join("README.md"));
    docs
}

/// The lines of `text` outside fenced code blocks, with their numbers (1-based).
fn prose(text: &str) -> Vec<(usize, &str)> {
    let mut fenced = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            out.push((i + 1, line));
        }
    }
    out
}

/// The anchor GitHub gives a heading: lower case, letters, digits, `-` and `_` kept, spaces
/// made `-`, everything else left out.
fn anchor(heading: &str) -> String {
    (heading.trim().to_lowercase().chars())
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of `text`'s headings.
fn anchors(text: &str) -> Vec<String> {
    (prose(text).into_iter())
        .filter_map(|(_, l)| l.strip_prefix('#'))
        .map(|l| anchor(l.trim_start_matches('#')))
        .collect()
}

/// Every link and image target in `text`'s prose, with its line: `[..](TARGET)`.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in prose(text) {
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else {
                break;
            };
            out.push((n, after[..end].to_string()));
            rest = &after[end..];
        }
    }
    out
}

/// Where `target`, a relative link in `doc`, points: the file and the anchor, if any; `None`
/// for a link off the repository (a URL or mail address).
fn resolve(doc: &Path, target: &str) -> Option<(PathBuf, Option<String>)> {
    if target.contains("://") || target.starts_with("mailto:") {
        return None;
    }
    let (file, anchor) = match target.split_once('#') {
        Some((f, a)) => (f, Some(a.to_string())),
        None => (target, None),
    };
    let path = match file {
        "" => doc.to_path_buf(),
        f => doc.parent().expect("a folder").join(f),
    };
    Some((path, anchor))
}

/// The link problems of the document `doc` with text `text`: each a line naming it.
fn broken_links(doc: &Path, text: &str) -> Vec<String> {
    let mut broken = Vec::new();
    for (line, target) in links(text) {
        let Some((path, anchor)) = resolve(doc, &target) else {
            continue;
        };
        let at = format!("{}:{line}: {target}", doc.display());
        let linked = match path == doc {
            true => text.to_string(),
            false => match std::fs::read(&path) {
                Ok(bytes) => String::from_utf8_lossy(&bytes).into_owned(),
                Err(_) => {
                    broken.push(format!("{at}: no such file"));
                    continue;
                }
            },
        };
        if let Some(anchor) = anchor {
            if !anchors(&linked).contains(&anchor) {
                broken.push(format!("{at}: no heading with that anchor"));
            }
        }
    }
    broken
}

#[test]
fn every_relative_link_and_image_in_the_documents_resolves() {
    let mut broken = Vec::new();
    let mut count = 0;
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).expect("a document");
        count += links(&text).len();
        broken.extend(broken_links(&doc, &text));
    }
    assert!(count > 30, "{count} links in the documents");
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}

#[test]
fn a_dead_link_or_a_missing_anchor_is_found() {
    let dir = common::workdir();
    let doc = dir.path().join("page.md");
    std::fs::write(dir.path().join("other.md"), "# Other page\n\n## A part\n").unwrap();
    let text = "[ok](other.md#a-part) [here](#top-of-it) ![pic](missing.png)\n\
                [gone](other.md#no-part) [web](https://example.org/x)\n\
                ```sh\n[not a link](nowhere.md)\n```\n# Top of it\n";
    let broken = broken_links(&doc, text);
    assert_eq!(broken.len(), 2, "{broken:?}");
    assert!(
        broken[0].contains("missing.png: no such file"),
        "{broken:?}"
    );
    assert!(
        broken[1].contains("other.md#no-part: no heading"),
        "{broken:?}"
    );
    assert_eq!(anchor("What a run writes"), "what-a-run-writes");
    assert_eq!(anchor("`simrun tune`: a search"), "simrun-tune-a-search");
}

#[test]
fn the_readme_is_a_front_page_and_the_guide_lists_every_page() {
    let repo = common::repo();
    let readme = std::fs::read_to_string(repo.join("README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(lines <= 200, "README.md is {lines} lines");
    let guide = std::fs::read_to_string(repo.join("docs/README.md")).unwrap();
    assert!(
        readme.contains("(docs/README.md)"),
        "the README links the guide"
    );
    for doc in documents().iter().skip(2) {
        let name = doc.file_name().unwrap().to_str().unwrap();
        if name == "README.md" {
            continue;
        }
        assert!(
            guide.contains(&format!("]({name})")),
            "docs/README.md does not list {name}"
        );
        assert!(
            readme.contains(&format!("(docs/{name})")),
            "README.md does not link docs/{name}"
        );
        // Each page starts with what a user does with it: a title, then a sentence.
        let text = std::fs::read_to_string(doc).unwrap();
        let mut first = text.lines();
        assert!(first.next().is_some_and(|l| l.starts_with("# ")), "{name}");
        assert_eq!(first.next(), Some(""), "{name}");
        assert!(
            first
                .next()
                .is_some_and(|l| !l.starts_with('#') && !l.is_empty()),
            "{name}"
        );
    }
}

/// The lines of `text`'s `sh` blocks, with their indices (0-based).
fn sh_lines(text: &str) -> Vec<(usize, &str)> {
    let mut in_sh = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let fence = line.trim_start();
        if fence.starts_with("```") {
            in_sh = !in_sh && fence.trim() == "```sh";
            continue;
        }
        if in_sh {
            out.push((i, line));
        }
    }
    out
}

/// One `simrun` command a document shows: where, the environment it sets, its arguments (after
/// `simrun`), and its comment.
#[derive(Debug)]
struct Shown {
    line: usize,
    env: Vec<(String, String)>,
    args: Vec<String>,
    comment: String,
}

/// The `simrun` commands of the `sh` blocks of `text`: each line's commands joined by `&&`
/// that run `simrun` (after any `NAME=value` settings), up to a redirection or the comment.
fn shown_commands(text: &str) -> Vec<Shown> {
    let mut found = Vec::new();
    for (i, line) in sh_lines(text) {
        let (command, comment) = line.split_once(" # ").unwrap_or((line, ""));
        for part in command.split("&&") {
            let part = part.split('>').next().unwrap_or_default();
            let mut words = part.split_whitespace().peekable();
            let mut env = Vec::new();
            while let Some((name, value)) = words.peek().and_then(|w| w.split_once('=')) {
                env.push((name.to_string(), value.to_string()));
                words.next();
            }
            if words.next() != Some("simrun") {
                continue;
            }
            found.push(Shown {
                line: i + 1,
                env,
                args: words.map(str::to_string).collect(),
                comment: comment.to_string(),
            });
        }
    }
    found
}

/// The input files `args` names (a model, a trajectory or targets file, a sweep folder to
/// merge) that are not in the repository.
fn missing_inputs(repo: &Path, args: &[String]) -> Vec<String> {
    let mut missing = Vec::new();
    for (k, arg) in args.iter().enumerate() {
        let merged = k > 0 && args[k - 1] == "merge";
        let file = [".xml", ".toml", ".csv"].iter().any(|e| arg.ends_with(e));
        if (file || merged) && !repo.join(arg).exists() {
            missing.push(arg.clone());
        }
    }
    missing
}

/// `args` as the test runs them: what they write goes under `out` (a run's and a sweep's
/// folder, a solve's PNG and --compare folder), and a run or a sweep lasts 0.2 s, whose length
/// does not matter to whether the command works.
fn into_scratch(args: &[String], out: &Path) -> Vec<String> {
    let mut args = args.to_vec();
    for k in 1..args.len() {
        match args[k - 1].as_str() {
            "--out" => args[k] = out.join("out").display().to_string(),
            "--png" => args[k] = out.join("solve.png").display().to_string(),
            _ => {}
        }
    }
    let sub = args.first().cloned().unwrap_or_default();
    let runs = !matches!(sub.as_str(), "solve" | "completions" | "man");
    let writes = runs || args.iter().any(|a| a == "--compare");
    if writes && !args.iter().any(|a| a == "--out") && !args.iter().any(|a| a == "merge") {
        args.extend(["--out".into(), out.join("out").display().to_string()]);
    }
    if runs && !args.iter().any(|a| a == "--duration" || a == "merge") {
        args.extend(["--duration".into(), "0.2".into()]);
    }
    args
}

#[test]
fn every_command_the_documents_show_runs() {
    let repo = common::repo();
    let dir = common::workdir();
    let (mut ran, mut yours) = (0, 0);
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let name = doc.strip_prefix(&repo).unwrap().display().to_string();
        for (k, shown) in shown_commands(&text).into_iter().enumerate() {
            let at = format!(
                "{name} line {}: simrun {}",
                shown.line,
                shown.args.join(" ")
            );
            // A file the repository does not have is the reader's own, and the comment
            // says so.
            let missing = missing_inputs(&repo, &shown.args);
            if !missing.is_empty() {
                assert!(shown.comment.contains("your"), "{at}: {missing:?} is not in the repository, and the comment does not say it is the reader's");
                yours += 1;
                continue;
            }
            let out = dir.path().join(format!("{}-{k}", name.replace('/', "-")));
            std::fs::create_dir_all(&out).unwrap();
            let args = into_scratch(&shown.args, &out);
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let mut command = common::command(&repo);
            command.args(&args);
            for (key, value) in &shown.env {
                command.env(key, value);
            }
            let run = command.output().expect("simrun starts");
            common::assert_success(&run, &at);
            ran += 1;
        }
    }
    assert!(
        ran >= 30 && yours <= 4,
        "{ran} commands ran, {yours} need the reader's files"
    );
}

/// One quoted command: its line in its document, its arguments and the pieces it quotes.
struct Quoted {
    line: usize,
    args: Vec<String>,
    pieces: Vec<String>,
}

/// Every `simrun … # … → QUOTE` line of the `sh` blocks of `text`.
fn quoted_commands(text: &str) -> Vec<Quoted> {
    let mut found = Vec::new();
    for (i, line) in sh_lines(text) {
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
            "line {}: a quoted command runs simrun",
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
fn every_figure_the_documents_quote_from_a_run_is_what_the_run_prints() {
    let repo = common::repo();
    let quoted: Vec<(String, Quoted)> = (documents().iter())
        .flat_map(|doc| {
            let text = std::fs::read_to_string(doc).expect("a document");
            let name = doc.strip_prefix(&repo).unwrap().display().to_string();
            (quoted_commands(&text).into_iter()).map(move |q| (name.clone(), q))
        })
        .collect();
    assert!(
        quoted.len() >= 5,
        "the documents' quoted runs: {}",
        quoted.len()
    );
    let dir = common::workdir();
    for (k, (doc, q)) in quoted.iter().enumerate() {
        let out_dir = dir.path().join(format!("run{k}"));
        let mut args: Vec<&str> = q.args.iter().map(String::as_str).collect();
        args.extend([
            "--no-render",
            "--no-report",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let out = common::simrun(&repo, &args);
        common::assert_success(&out, &format!("{doc} line {}", q.line));
        let printed = String::from_utf8_lossy(&out.stdout);
        for piece in &q.pieces {
            assert!(
                printed.contains(piece.as_str()),
                "{doc} line {} quotes {piece:?}; the run printed {printed}",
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

#[test]
fn the_option_tables_are_the_command_lines_own() {
    let page = common::repo().join("docs/usage.md");
    let text = std::fs::read_to_string(&page).unwrap();
    let made = simrun::cli::manual::with_option_tables(&text).expect("the tables' markers");
    assert!(
        made == text,
        "docs/usage.md's option tables differ from simrun --help's definitions: run `cargo run --release --example usage_tables -- --write`"
    );
    for command in ["simrun", "simrun solve", "simrun sweep"] {
        assert!(
            text.contains(&format!("<!-- options: {command} -->")),
            "no table of {command}"
        );
    }
    // A default the code changes, the page no longer says.
    let stale = text.replace(
        "| `--step-size <S>` | `0.5` |",
        "| `--step-size <S>` | `0.4` |",
    );
    assert_ne!(stale, text, "the run's --step-size row");
    assert_ne!(
        simrun::cli::manual::with_option_tables(&stale).unwrap(),
        stale
    );
}

#[test]
fn completions_and_man_pages_come_from_the_same_flags() {
    let repo = common::repo();
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let out = common::simrun(&repo, &["completions", shell]);
        common::assert_success(&out, shell);
        let script = String::from_utf8_lossy(&out.stdout);
        for flag in ["collision-margin", "approach", "step-size"] {
            assert!(script.contains(flag), "{shell}: no {flag}");
        }
    }
    let pages = [
        (vec!["man"], ".TH simrun 1", "collision\\-margin"),
        (
            vec!["man", "solve"],
            ".TH simrun-solve 1",
            "all\\-solutions",
        ),
        (
            vec!["man", "sweep"],
            ".TH simrun-sweep 1",
            "contact\\-sheet",
        ),
    ];
    for (args, title, flag) in pages {
        let out = common::simrun(&repo, &args);
        common::assert_success(&out, &args.join(" "));
        let page = String::from_utf8_lossy(&out.stdout);
        assert!(
            page.contains(title),
            "{args:?}: {}",
            &page[..page.len().min(300)]
        );
        assert!(page.contains(flag), "{args:?}: no {flag}");
    }
    for bad in [
        vec!["completions", "tcsh"],
        vec!["man", "fly"],
        vec!["completions"],
    ] {
        let out = common::simrun(&repo, &bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{bad:?}: {err}");
    }
}

/// The cells of a Markdown table row, trimmed, without its outer bars.
fn cells(row: &str) -> Vec<String> {
    let inner = row.trim().trim_start_matches('|').trim_end_matches('|');
    inner.split(" | ").map(|c| c.trim().to_string()).collect()
}

/// A figure cell as the benchmark prints it: backticks, bold and footnote marks left out.
fn figure(cell: &str) -> String {
    cell.replace(['`', '*'], "")
        .trim_end_matches(['¹', '²', '³'])
        .to_string()
}

/// docs/collisions.md's detour table states what `examples/detour_bench.rs` prints for each
/// scene and approach: the tracking figures and the time held, which do not depend on the
/// machine (the planning's wall time does, and is left out). `cargo test` builds the example
/// beside the binary.
#[test]
fn the_detour_table_is_what_detour_bench_prints() {
    let exe = Path::new(env!("CARGO_BIN_EXE_simrun"));
    let bench = exe.parent().unwrap().join("examples/detour_bench");
    let out = std::process::Command::new(&bench)
        .arg("1")
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", bench.display()));
    common::assert_success(&out, "detour_bench");
    let printed = String::from_utf8_lossy(&out.stdout);
    // Scene and approach, then RMS after 1 s, away, worst nearer, held, RMS where clear.
    let measured: Vec<Vec<String>> = (printed.lines())
        .filter(|l| l.starts_with("| ") && !l.starts_with("| scene"))
        .map(cells)
        .collect();
    assert!(measured.len() >= 18, "{printed}");
    let page = std::fs::read_to_string(common::repo().join("docs/collisions.md")).unwrap();
    let table = (page.lines())
        .skip_while(|l| !l.starts_with("| scene | approach | RMS after 1 s |"))
        .skip(2)
        .take_while(|l| l.starts_with("| "));
    // The table is Debian's MuJoCo 2.2.2's, to the digit; on current MuJoCo, whose contacts
    // differ a little, within 2% and a tenth of the unit.
    let on_2_2 = simrun::mj::library_version() < 1000;
    let mut checked = 0;
    for row in table.map(cells) {
        let approach = figure(&row[1]);
        let Some(approach) = ["plan", "detour"]
            .into_iter()
            .find(|a| approach.starts_with(a))
        else {
            continue;
        };
        let scene = figure(&row[0]);
        let Some(bench_row) = measured.iter().find(|m| m[0] == scene && m[1] == approach) else {
            panic!("docs/collisions.md: no benchmark row for {scene}, {approach}");
        };
        for column in 2..7 {
            let (stated, printed) = (figure(&row[column]), &bench_row[column]);
            let at = format!("docs/collisions.md, {scene}, {approach}, column {column}: the benchmark prints {bench_row:?}");
            match on_2_2 {
                true => assert_eq!(&stated, printed, "{at}"),
                false => {
                    let number =
                        |c: &str| -> f64 { c.split_whitespace().next().unwrap().parse().unwrap() };
                    let (a, b) = (number(&stated), number(printed));
                    assert!((a - b).abs() <= 0.02 * a.abs() + 0.1, "{at}");
                }
            }
        }
        checked += 1;
    }
    assert!(checked >= 12, "{checked} rows checked");
}
