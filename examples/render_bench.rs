//! Render benchmark: for the default scene at 640×480 and 1280×720 (and a model given with
//! `--model PATH`), the render floor (render + read-back alone, per frame), the whole run's
//! wall time and its ratio to the floor, the GIF's size and PSNR, and encode time per frame.
//!
//! `cargo run --release --example render_bench [-- --model PATH]`

use std::time::Instant;

use clap::Parser;
use simrun::cli::Cli;
use simrun::config::RunConfig;
use simrun::kin::EndEffector;
use simrun::mj::{Data, GlRequest, Renderer};
use simrun::run::load_model;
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

        // The floor: the same frames rendered and read back, nothing else.
        let floor_ms = {
            let mut m = load_model(&cfg.model)?;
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
            let camera = simrun::run::frame_the_motion(&m, &sim, &Default::default());
            let mut renderer = Renderer::new(&m, GlRequest::Auto, w, h, &camera)?;
            let mut data = Data::new(&m);
            let mut rgb = Vec::new();
            let t = Instant::now();
            for f in &sim.frames {
                data.qpos_mut().copy_from_slice(&f.qpos);
                data.kinematics_for_render();
                renderer.render(&mut data, &mut rgb);
            }
            t.elapsed().as_secs_f64() * 1e3 / sim.frames.len() as f64
        };

        let t = Instant::now();
        let report = simrun::run::run(&cfg)?;
        let run_s = t.elapsed().as_secs_f64();
        let frames = report.sim.frames.len() as f64;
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

/// Worst PSNR of the composited GIF frames against the PNG frames they show.
fn gif_psnr(
    gif_path: &std::path::Path,
    frames: &std::path::Path,
) -> Result<f64, Box<dyn std::error::Error>> {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(std::fs::File::open(gif_path)?)?;
    let w = decoder.width() as usize;
    let mut canvas = vec![0u8; 3 * w * decoder.height() as usize];
    // Which rendered frame each GIF frame shows: the run's own schedule (4 s at 60 Hz).
    let schedule = simrun::output::gif::schedule(240, 60.0, 4.0);
    let (mut worst, mut j, mut shown) = (f64::INFINITY, 0usize, 0usize);
    while let Some(f) = decoder.read_next_frame()? {
        for y in 0..f.height as usize {
            for x in 0..f.width as usize {
                let src = &f.buffer[4 * (y * f.width as usize + x)..][..4];
                if src[3] != 0 {
                    let dst = 3 * ((f.top as usize + y) * w + f.left as usize + x);
                    canvas[dst..dst + 3].copy_from_slice(&src[..3]);
                }
            }
        }
        if j % 10 == 0 {
            let png = image::open(frames.join(format!("{shown:05}.png")))?.to_rgb8();
            let mse = canvas
                .iter()
                .zip(png.as_raw())
                .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
                .sum::<f64>()
                / canvas.len() as f64;
            worst = worst.min(10.0 * (255.0f64.powi(2) / mse.max(1e-12)).log10());
        }
        j += 1;
        shown = schedule.get(j).map_or(usize::MAX, |(k, _)| *k);
    }
    Ok(worst)
}
