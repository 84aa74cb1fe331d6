//! Render benchmark: for the default scene at 640×480 and 1280×720 (and a model given with
//! `--model PATH`), the render floor (render + read-back alone, per frame), the whole run's
//! wall time and its ratio to the floor, the GIF's size and PSNR, and encode time per frame.
//!
//! `cargo run --release --example render_bench [-- --model PATH]` (medians of 3)

use std::time::Instant;

use clap::Parser;
use simrun::cli::Cli;
use simrun::config::RunConfig;
use simrun::kin::EndEffector;
use simrun::mj::{Data, GlRequest, Renderer};
use simrun::sim::{simulate, LoopParams};
use simrun::traj::Trajectory;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let model_arg = match args.as_slice() {
        [] => None,
        [flag, path] if flag == "--model" => Some(path.clone()),
        _ => return Err("usage: render_bench [--model PATH]".into()),
    };
    let mut cases = vec![(None, 640, 480), (None, 1280, 720)];
    if let Some(m) = &model_arg {
        cases.push((Some(m.clone()), 640, 480));
    }
    let scratch = tempfile::tempdir()?;
    println!(
        "{:<28} {:>9} {:>13} {:>10} {:>7} {:>9} {:>9} {:>13}",
        "scene (circle, 240 frames)",
        "size",
        "floor ms/fr",
        "run s",
        "ratio",
        "GIF MB",
        "PSNR dB",
        "encode ms/fr"
    );
    for (model, w, h) in cases {
        let mut argv = vec![
            "simrun".to_string(),
            "--traj".into(),
            "circle".into(),
            "-q".into(),
        ];
        argv.extend(["--size".into(), format!("{w}x{h}")]);
        if let Some(m) = &model {
            argv.extend(["--model".into(), m.clone()]);
        }
        let out = scratch.path().join(format!("{w}x{h}-{}", model.is_some()));
        argv.extend(["--out".into(), out.display().to_string()]);
        let cfg = RunConfig::from_cli(
            &Cli::parse_from(&argv).run,
            std::env::var("MUJOCO_GL").ok().as_deref(),
        )?;

        // Floor and run alternate three times; medians keep the ratio steady on a busy machine.
        let (mut floors, mut runs, mut last) = (Vec::new(), Vec::new(), None);
        for _ in 0..3 {
            // The floor: the same frames rendered and read back, nothing else.
            let floor_ms = {
                let mut m = cfg.arm.model.load()?;
                m.ensure_offscreen_size(w, h);
                let traj = Trajectory::find("circle")?;
                let ee = EndEffector::find(&m, "wrist_3_link", None)?;
                let sim = simulate(
                    &m,
                    &traj,
                    ee,
                    traj.start.as_deref().unwrap(),
                    &LoopParams::default(),
                )?;
                let camera = simrun::render::frame_the_motion(&m, &sim.frames, &Default::default());
                let mut renderer = Renderer::new(&m, GlRequest::Auto, w, h, &camera)?;
                let mut data = Data::new(&m);
                let mut rgb = Vec::new();
                let t = Instant::now();
                for f in &sim.frames {
                    data.qpos_mut().copy_from_slice(&f.qpos);
                    data.kinematics_for_render();
                    renderer.render(&mut data, &mut rgb).unwrap();
                }
                t.elapsed().as_secs_f64() * 1e3 / sim.frames.len() as f64
            };

            let _ = std::fs::remove_dir_all(&out);
            let t = Instant::now();
            let report = simrun::app::run::run(&cfg, &simrun::Stop::never())?;
            floors.push(floor_ms);
            runs.push(t.elapsed().as_secs_f64());
            last = Some(report);
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (floor_ms, run_s) = (median(floors), median(runs));
        let report = last.expect("three runs");
        let frames = report.frames as f64;
        let gif = report.gif.as_ref().expect("rendered");
        let gif_mb = std::fs::metadata(gif)?.len() as f64 / 1e6;
        let psnr = gif_psnr(gif, &report.dir.join("frames"))?;
        let encode_ms = (report.times.png_s + report.times.gif_s) * 1e3 / frames;
        let name = model.as_deref().map_or("built-in UR5e".to_string(), |m| {
            std::path::Path::new(m)
                .file_name()
                .map_or(m.to_string(), |n| n.to_string_lossy().into_owned())
        });
        println!(
            "{:<28} {:>9} {:>13.1} {:>10.2} {:>7.3} {:>9.2} {:>9.1} {:>13.2}",
            name,
            format!("{w}x{h}"),
            floor_ms,
            run_s,
            run_s / (floor_ms * frames / 1e3),
            gif_mb,
            psnr,
            encode_ms
        );
    }
    println!("floor = render + read-back per frame; ratio = whole run / (floor × frames);");
    println!("PSNR = worst over sampled GIF frames against the PNG frames; encode = PNG + GIF per frame (own threads).");
    Ok(())
}

/// Worst PSNR of the composited GIF frames against the PNG frames they show (every 10th).
fn gif_psnr(
    gif_path: &std::path::Path,
    frames: &std::path::Path,
) -> Result<f64, Box<dyn std::error::Error>> {
    let decoded = simrun::output::gif::decode(gif_path)?;
    // Which rendered frame each GIF frame shows: the run's own schedule (4 s at 60 Hz).
    let schedule = simrun::output::gif::schedule(240, 60.0, 4.0);
    let mut worst = f64::INFINITY;
    for (canvas, (k, _)) in decoded.frames.iter().zip(&schedule).step_by(10) {
        let png = image::open(frames.join(format!("{k:05}.png")))?.to_rgb8();
        let mse = canvas
            .iter()
            .zip(png.as_raw())
            .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
            .sum::<f64>()
            / canvas.len() as f64;
        worst = worst.min(10.0 * (255.0f64.powi(2) / mse.max(1e-12)).log10());
    }
    Ok(worst)
}
