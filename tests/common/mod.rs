//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The public models in `../shared/reference`: tests that read them are `#[ignore]`d and
/// `.ci/run` runs them where the folder exists, so a missing file is a failure, not a skip.
pub fn shared_reference(relative: &str) -> PathBuf {
    let p = repo().join("../shared/reference").join(relative);
    assert!(
        p.is_file(),
        "{} is missing: ignored tests need ../shared/reference",
        p.display()
    );
    p
}

/// The public Menagerie UR5e edited for MuJoCo 2.2.
pub fn menagerie_scene() -> PathBuf {
    shared_reference("menagerie_ur5e/scene_blog_era_mj22.xml")
}

/// Runs the real binary with `args` in `cwd`.
pub fn simrun(cwd: &Path, args: &[&str]) -> Output {
    simrun_env(cwd, args, &[])
}

/// Runs the real binary with `args` and extra environment variables.
pub fn simrun_env(cwd: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_simrun"));
    cmd.args(args)
        .current_dir(cwd)
        .env_remove("MUJOCO_GL")
        .env("RUST_BACKTRACE", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("simrun runs")
}

/// Panics with the command's output unless it succeeded.
pub fn assert_success(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A fresh working directory for one test.
pub fn workdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// Every regular file under `dir`, recursively.
pub fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(files_under(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

/// The rows of `DIR/sweep.json` without their wall time, which differs between runs.
pub fn sweep_results(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("sweep.json")).expect("sweep.json");
    let rows: serde_json::Value = serde_json::from_str(&text).expect("sweep.json parses");
    rows.as_array()
        .expect("an array of rows")
        .iter()
        .cloned()
        .map(|mut r| {
            r.as_object_mut().expect("a row object").remove("wall_s");
            r
        })
        .collect()
}

/// Waits until `ready` holds, checking every 10 ms, for at most 60 s (then panics naming
/// `what`): tests wait for an event (N frames written, N cells done), never for a time.
pub fn wait_until(what: &str, mut ready: impl FnMut() -> bool) {
    let began = std::time::Instant::now();
    while !ready() {
        assert!(
            began.elapsed() < std::time::Duration::from_secs(60),
            "waited 60 s for {what}"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}
