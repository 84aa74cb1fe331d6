//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod browser;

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

/// The one way the tests start the binary: `simrun` in `cwd`, without the caller's
/// `MUJOCO_GL`, with backtraces on (a panic then shows where).
pub fn command(cwd: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_simrun"));
    cmd.current_dir(cwd)
        .env_remove("MUJOCO_GL")
        .env("RUST_BACKTRACE", "1");
    cmd
}

/// Runs the real binary with `args` in `cwd`.
pub fn simrun(cwd: &Path, args: &[&str]) -> Output {
    simrun_env(cwd, args, &[])
}

/// Runs the real binary with `args` and extra environment variables.
pub fn simrun_env(cwd: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = command(cwd);
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("simrun runs")
}

/// `summary.json` of the run folder `dir`.
pub fn summary(dir: &Path) -> serde_json::Value {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// `metrics.csv` of a run folder: its columns' names and one row of numbers per tick.
pub struct MetricsTable {
    /// The columns' names, in order.
    pub header: Vec<String>,
    /// One row per tick (and the final state), every value parsed.
    pub rows: Vec<Vec<f64>>,
}

impl MetricsTable {
    /// `metrics.csv` of the run folder `dir`.
    pub fn read(dir: &Path) -> MetricsTable {
        let path = dir.join("metrics.csv");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines();
        let header: Vec<String> = (lines.next().expect("metrics.csv has a header"))
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .map(|l| {
                let row: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
                assert_eq!(row.len(), header.len(), "a row of metrics.csv: {l}");
                row
            })
            .collect();
        MetricsTable { header, rows }
    }

    /// The column named `name`'s index.
    pub fn index(&self, name: &str) -> usize {
        (self.header.iter().position(|h| h == name))
            .unwrap_or_else(|| panic!("metrics.csv has no column {name}: {:?}", self.header))
    }

    /// The column named `name`, every row's.
    pub fn column(&self, name: &str) -> Vec<f64> {
        let i = self.index(name);
        self.rows.iter().map(|r| r[i]).collect()
    }

    /// The last row, by column name.
    pub fn last(&self) -> std::collections::HashMap<String, f64> {
        let last = self.rows.last().expect("metrics.csv has rows");
        self.header
            .iter()
            .cloned()
            .zip(last.iter().copied())
            .collect()
    }

    /// Each row's time and joint positions (the `q0`, `q1`, … columns).
    pub fn times_and_q(&self) -> Vec<(f64, Vec<f64>)> {
        let q: Vec<usize> = (self.header.iter().enumerate())
            .filter(|(_, h)| h.starts_with('q') && h[1..].parse::<usize>().is_ok())
            .map(|(i, _)| i)
            .collect();
        let t = self.index("t");
        (self.rows.iter())
            .map(|r| (r[t], q.iter().map(|&i| r[i]).collect()))
            .collect()
    }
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

/// Two renderers of different models and sizes on one thread, used in turn, then each dropped
/// while the other goes on drawing: every picture equals the one its renderer drew alone.
/// A renderer that drew into the other's GL context, or lost its own when the other was
/// dropped, gives another picture (or none).
pub fn two_renderers_on_one_thread(gl: simrun::mj::GlRequest) {
    use simrun::mj::{Camera, Data, Model, Renderer};
    let mut ur5e = Model::from_xml_string(simrun::arm::BUILTIN_MODEL, "ur5e.xml").unwrap();
    ur5e.ensure_offscreen_size(320, 240);
    let mut arm7 = Model::from_xml_path(&repo().join("tests/models/arm7.xml")).unwrap();
    arm7.ensure_offscreen_size(200, 150);
    let mut ur5e_data = Data::new(&ur5e);
    ur5e_data.reset_to_key(ur5e.key("home").unwrap());
    ur5e_data.kinematics_for_render();
    let mut arm7_data = Data::new(&arm7);
    arm7_data.reset_to_key(arm7.key("home").unwrap());
    arm7_data.kinematics_for_render();
    fn draw<'m>(r: &mut Renderer<'m>, data: &mut Data<'m>) -> Vec<u8> {
        let mut rgb = Vec::new();
        r.render(data, &mut rgb).unwrap();
        rgb
    }

    let (ur5e_alone, arm7_alone) = {
        let mut a = Renderer::new(&ur5e, gl, 320, 240, &Camera::ModelDefault).unwrap();
        let ur5e_alone = draw(&mut a, &mut ur5e_data);
        drop(a);
        let mut b = Renderer::new(&arm7, gl, 200, 150, &Camera::ModelDefault).unwrap();
        (ur5e_alone, draw(&mut b, &mut arm7_data))
    };
    assert_ne!(ur5e_alone.len(), arm7_alone.len());
    // Every context's first picture is drawn and thrown away when it is made (the first
    // differs from later ones on llvmpipe), so a renderer's pictures depend on the state
    // alone: the same bytes whichever context drew them. A picture from the wrong context
    // differs in most of them.
    let same = |what: &str, got: &[u8], want: &[u8]| {
        assert_eq!(got.len(), want.len(), "{what}: frame size");
        let differing = got.iter().zip(want).filter(|(g, w)| g != w).count();
        assert!(
            differing == 0,
            "{what}: {differing} of {} bytes differ from the renderer drawing alone",
            want.len()
        );
    };

    // Alternately, the second made after the first; then the second dropped first.
    let mut a = Renderer::new(&ur5e, gl, 320, 240, &Camera::ModelDefault).unwrap();
    let mut b = Renderer::new(&arm7, gl, 200, 150, &Camera::ModelDefault).unwrap();
    for round in 0..2 {
        same(
            &format!("first, round {round}"),
            &draw(&mut a, &mut ur5e_data),
            &ur5e_alone,
        );
        same(
            &format!("second, round {round}"),
            &draw(&mut b, &mut arm7_data),
            &arm7_alone,
        );
    }
    drop(b);
    same(
        "first, after the second was dropped",
        &draw(&mut a, &mut ur5e_data),
        &ur5e_alone,
    );

    // The first dropped while the second goes on drawing.
    let mut b = Renderer::new(&arm7, gl, 200, 150, &Camera::ModelDefault).unwrap();
    same(
        "second, made anew",
        &draw(&mut b, &mut arm7_data),
        &arm7_alone,
    );
    drop(a);
    same(
        "second, after the first was dropped",
        &draw(&mut b, &mut arm7_data),
        &arm7_alone,
    );
    same("second, again", &draw(&mut b, &mut arm7_data), &arm7_alone);
}
