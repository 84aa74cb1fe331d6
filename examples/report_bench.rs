//! Report benchmark: each report's size and the time it adds to its run, and how fast a
//! 1,000-cell sweep's page opens and sorts in Debian's headless Chromium.
//!
//! `cargo run --release --example report_bench` (needs /usr/bin/chromium; writes into a
//! scratch folder, nothing under out/).

#[path = "../tests/common/browser.rs"]
mod browser;

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use browser::Browser;

/// The release binary beside this example.
fn simrun() -> Command {
    let exe = std::env::current_exe().expect("own path");
    let bin = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/release/examples")
        .join("simrun");
    assert!(bin.exists(), "build simrun first: cargo build --release");
    Command::new(bin)
}

/// Runs simrun with `args` in `dir`, returning its stdout and wall time.
fn run(dir: &Path, args: &[&str]) -> (String, f64) {
    let t = Instant::now();
    let out = simrun()
        .args(args)
        .current_dir(dir)
        .output()
        .expect("simrun runs");
    let wall = t.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "simrun {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    (String::from_utf8_lossy(&out.stdout).into_owned(), wall)
}

/// The `(bytes, seconds)` of a `report: PATH (N bytes, T ms)` line.
fn page_line(stdout: &str) -> (u64, f64) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("report: "))
        .expect("a report line");
    let inner = &line[line.rfind('(').unwrap() + 1..line.len() - 1];
    let mut parts = inner.split(", ");
    let bytes = parts
        .next()
        .unwrap()
        .trim_end_matches(" bytes")
        .parse()
        .unwrap();
    let ms: f64 = parts
        .next()
        .unwrap()
        .trim_end_matches(" ms")
        .parse()
        .unwrap();
    (bytes, ms / 1e3)
}

fn main() {
    let scratch = tempfile::tempdir().expect("scratch folder");
    let dir = scratch.path();

    // The main job of the README's first command, with its MP4.
    let (_, wall) = run(dir, &["--traj", "circle", "--mp4", "--out", "circle", "-q"]);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("circle/summary.json")).unwrap()).unwrap();
    let report_s = summary["wall_time"]["report_s"].as_f64().unwrap();
    let bytes = std::fs::metadata(dir.join("circle/report.html"))
        .unwrap()
        .len();
    println!(
        "run report (--traj circle --mp4): {bytes} bytes, {:.1} ms of a {wall:.2} s run ({:.2} %)",
        report_s * 1e3,
        100.0 * report_s / wall
    );

    let (stdout, wall) = run(dir, &["solve", "--compare", "--out", "compare"]);
    let (bytes, seconds) = page_line(&stdout);
    println!(
        "solve --compare report: {bytes} bytes, {:.1} ms of {wall:.2} s",
        seconds * 1e3
    );

    let (stdout, wall) = run(
        dir,
        &[
            "sweep",
            "--damping",
            "0.01,0.05,0.15,0.5,1",
            "--step-size",
            "0.1,0.25,0.5,1",
            "--traj",
            "fixed,circle",
            "--out",
            "sweep40",
        ],
    );
    let (bytes, seconds) = page_line(&stdout);
    println!(
        "sweep report, 40 cells: {bytes} bytes, {:.1} ms of {wall:.2} s",
        seconds * 1e3
    );

    // 1,000 cells: 10 dampings × 10 step sizes × 10 tolerances, 0.2 s each.
    let (stdout, wall) = run(
        dir,
        &[
            "sweep",
            "--damping",
            "0.01:1:log10",
            "--step-size",
            "0.1:1:10",
            "--tol",
            "0.001:0.1:log10",
            "--traj",
            "circle",
            "--duration",
            "0.2",
            "--out",
            "sweep1000",
        ],
    );
    let (bytes, seconds) = page_line(&stdout);
    println!(
        "sweep report, 1000 cells: {bytes} bytes, {:.1} ms of {wall:.2} s",
        seconds * 1e3
    );

    let mut chromium = Browser::launch();
    let report = dir.join("sweep1000/report.html");
    let mut opened = Vec::new();
    let mut sorted = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let page = chromium.open(&report, 1280, false);
        let wall = t.elapsed().as_secs_f64();
        let nav = chromium.eval(
            &page,
            "(() => { const n = performance.getEntriesByType('navigation')[0];\
               const p = performance.getEntriesByName('first-contentful-paint')[0];\
               return [n.domContentLoadedEventEnd, n.loadEventEnd, p ? p.startTime : null]; })()",
        );
        let rows = chromium.eval(&page, "document.querySelectorAll('#cells tbody tr').length");
        assert_eq!(rows, 1000);
        let sort_ms = chromium.eval(
            &page,
            "(() => { const th = document.querySelectorAll('#cells thead th')[5];\
               const t = performance.now(); th.click(); return performance.now() - t; })()",
        );
        opened.push((wall, nav));
        sorted.push(sort_ms.as_f64().unwrap());
        chromium.close(page);
    }
    for (k, ((wall, nav), sort)) in opened.iter().zip(&sorted).enumerate() {
        println!(
            "1000-cell page, opening {}: DOM ready {:.0} ms, load {:.0} ms, first paint {} ms (navigate to load and images, from the test: {:.0} ms); sorting a column {sort:.1} ms",
            k + 1,
            nav[0].as_f64().unwrap_or(f64::NAN),
            nav[1].as_f64().unwrap_or(f64::NAN),
            nav[2].as_f64().map_or("-".into(), |v| format!("{v:.0}")),
            wall * 1e3
        );
    }
}
