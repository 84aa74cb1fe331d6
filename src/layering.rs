//! The layering `lib.rs` describes is checked: each module of its list uses only the modules
//! listed below it. Paths are read from the code (comments left out), as `crate::NAME` and
//! the names inside `use crate::{…}`.

use std::path::{Path, PathBuf};

/// The modules in `lib.rs`'s order, top first: its list of `//! - [`NAME`]` lines (a module
/// the crate keeps to itself is written `` `NAME` ``, not linked).
fn order(lib: &str) -> Vec<String> {
    lib.lines()
        .filter_map(|l| l.strip_prefix("//! - "))
        .filter_map(|l| l.strip_prefix("[`").or(l.strip_prefix('`')))
        .filter_map(|l| l.split_once('`'))
        .map(|(name, _)| name.to_string())
        .collect()
}

/// `text` without its comments: what follows `//` on a line, outside a string.
fn code(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut in_string = false;
        let mut prev = ' ';
        let mut cut = line.len();
        for (i, c) in line.char_indices() {
            if c == '"' && prev != '\\' {
                in_string = !in_string;
            }
            if !in_string && c == '/' && prev == '/' {
                cut = i - 1;
                break;
            }
            prev = c;
        }
        out.push_str(&line[..cut]);
        out.push('\n');
    }
    out
}

/// The crate's modules `code` names: `crate::NAME…` and `use crate::{NAME, …}`.
fn used_modules(code: &str) -> Vec<String> {
    let mut used = Vec::new();
    for (at, _) in code.match_indices("crate::") {
        let rest = &code[at + "crate::".len()..];
        let names: Vec<&str> = match rest.strip_prefix('{') {
            Some(group) => {
                let group = &group[..group.find('}').unwrap_or(group.len())];
                group
                    .split(',')
                    .map(|n| n.trim().split("::").next().unwrap_or(""))
                    .collect()
            }
            None => vec![rest
                .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                .next()
                .unwrap_or("")],
        };
        used.extend(
            names
                .into_iter()
                .filter(|n| !n.is_empty())
                .map(str::to_string),
        );
    }
    used
}

/// The source files of module `name`: `src/NAME.rs` and everything under `src/NAME/`.
fn files_of(src: &Path, name: &str) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let file = src.join(format!("{name}.rs"));
    if file.exists() {
        files.push(file);
    }
    let mut dirs = vec![src.join(name)];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    files
}

/// Every use of a module above the one it is in, as `file: uses NAME (above MODULE)`.
fn upward_uses(src: &Path) -> Vec<String> {
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("src/lib.rs");
    let order = order(&lib);
    let mut found = Vec::new();
    for (i, module) in order.iter().enumerate() {
        let files = files_of(src, module);
        assert!(
            !files.is_empty(),
            "lib.rs lists {module}, which has no source"
        );
        for file in files {
            let text = std::fs::read_to_string(&file).expect("a source file");
            for used in used_modules(&code(&text)) {
                if let Some(j) = order.iter().position(|m| *m == used) {
                    if j < i {
                        found.push(format!(
                            "{}: uses {used} (above {module})",
                            file.strip_prefix(src).unwrap_or(&file).display()
                        ));
                    }
                }
            }
        }
    }
    found.sort();
    found.dedup();
    found
}

#[test]
fn no_module_uses_one_above_it_in_lib_rs_order() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let listed = order(&lib);
    // Every module lib.rs declares is in its list, so none escapes the check.
    for line in lib.lines() {
        if let Some(name) = line
            .strip_prefix("pub mod ")
            .and_then(|l| l.strip_suffix(';'))
        {
            assert!(
                listed.iter().any(|m| m == name),
                "lib.rs does not place {name}"
            );
        }
    }
    let upward = upward_uses(&src);
    assert!(
        upward.is_empty(),
        "uses against the layering:\n{}",
        upward.join("\n")
    );
}

#[test]
fn the_check_sees_paths_and_groups_but_not_comments() {
    let text = "use crate::sim::Tick; // crate::app in a comment\n\
                use crate::{Error, kin::EndEffector};\n\
                let url = \"http://example\"; crate::mj::Model::new();\n\
                /// See [`crate::cli`].\n";
    let used = used_modules(&code(text));
    assert_eq!(used, ["sim", "Error", "kin", "mj"]);
    let lib = "//! - [`app`]: top\n//! - [`mj`]: bottom\n";
    assert_eq!(order(lib), ["app", "mj"]);
}
