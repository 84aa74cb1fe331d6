//! Wall time of the main job, `simrun --traj circle`, split by stage, over several runs.
//!
//! `cargo run --release --example bench [-- RUNS]` (default 3). Prints the median of each
//! stage, the per-frame costs and the GIF's size.

use std::time::Instant;

use simrun::cli::Cli;
use simrun::config::RunConfig;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(3);
    let scratch = tempfile::tempdir()?;
    let mut rows = Vec::new();
    let mut frames = 0;
    for i in 0..runs {
        let out = scratch.path().join(format!("run{i}"));
        let cli = Cli::parse_with(
            simrun::cli::command(),
            [
                "simrun",
                "--traj",
                "circle",
                "-q",
                "--out",
                out.to_str().unwrap(),
            ],
        )?;
        let cfg = RunConfig::try_from(&cli.run)?;
        let t = Instant::now();
        let report = simrun::app::run::run(&cfg, &simrun::app::Context::default())?;
        let wall = t.elapsed().as_secs_f64();
        let gif_bytes = std::fs::metadata(report.gif.as_ref().expect("rendered"))?.len();
        frames = report.frames;
        rows.push(Row {
            times: report.times,
            wall,
            gif_bytes,
        });
    }
    let median = |f: Stat| {
        let mut v: Vec<f64> = rows.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!("simrun --traj circle, 640x480, {frames} frames, median of {runs} runs");
    println!("{:<28} {:>10} {:>14}", "stage", "seconds", "ms per frame");
    let stages: [(&str, Stat); 6] = [
        ("load model", |r| r.times.load_s),
        ("simulate (2000 ticks)", |r| r.times.simulate_s),
        ("render + read back", |r| r.times.render_s),
        ("PNG encode (own thread)", |r| r.times.outputs["png_s"]),
        ("GIF encode (own thread)", |r| r.times.outputs["gif_s"]),
        ("whole run", |r| r.wall),
    ];
    for (name, f) in stages {
        let s = median(f);
        println!("{:<28} {:>10.3} {:>14.2}", name, s, s * 1e3 / frames as f64);
    }
    println!("GIF size: {:.2} MB", median(|r| r.gif_bytes as f64) / 1e6);
    Ok(())
}

struct Row {
    times: simrun::output::summary::StageTimes,
    wall: f64,
    gif_bytes: u64,
}

/// Reads one figure off a run.
type Stat = fn(&Row) -> f64;
