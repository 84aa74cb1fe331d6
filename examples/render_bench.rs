//! Render benchmark.
//!
//! - The contexts table: the main job (built-in circle, 640×480, 240 frames) with 1, 2, … GL
//!   contexts up to the machine's cores, whole-run wall time, frames/s and the speed-up over
//!   one context (medians of 3, the counts alternating).
//! - The anti-aliasing table: `--aa none|msaa2|msaa4|msaa8` on the same frames, render +
//!   read-back per frame, and the worst frame's PSNR and edge error against 8× multisampling.
//! - For the default scene at 640×480 and 1280×720 (and a model given with `--model PATH`),
//!   the render floor (render + read-back alone, per frame, one context), the whole run's wall
//!   time and its ratio to the floor, the GIF's size and PSNR, and encode time per frame.
//! - With `--memory`: the peak memory of a 4 s and a 60 s run at 1280×720 (the binary, run
//!   as a child process; needs `cargo build --release` first).
//!
//! `cargo run --release --example render_bench [-- --model PATH] [--contexts] [--memory]`
//! (`--contexts`: the contexts and AA tables only)

use std::time::Instant;

use simrun::cli::Cli;
use simrun::config::RunConfig;
use simrun::kin::EndEffector;
use simrun::mj::{Data, GlRequest, Renderer};
use simrun::sim::{simulate, LoopParams};
use simrun::traj::Trajectory;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut model_arg, mut contexts_only, mut memory) = (None, false, false);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--model" => model_arg = Some(args.next().ok_or("--model needs a path")?),
            "--contexts" => contexts_only = true,
            "--memory" => memory = true,
            _ => return Err("usage: render_bench [--model PATH] [--contexts] [--memory]".into()),
        }
    }
    let scratch = tempfile::tempdir()?;
    contexts_table(scratch.path())?;
    aa_table()?;
    if memory {
        memory_table(scratch.path())?;
    }
    if contexts_only {
        return Ok(());
    }
    let mut cases = vec![(None, 640, 480), (None, 1280, 720)];
    if let Some(m) = &model_arg {
        cases.push((Some(m.clone()), 640, 480));
    }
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
        let cfg = RunConfig::try_from(&Cli::parse_with(simrun::cli::command(), &argv)?.run)?;

        // Floor and run alternate three times; medians keep the ratio steady on a busy machine.
        let (mut floors, mut runs, mut last) = (Vec::new(), Vec::new(), None);
        for _ in 0..3 {
            // The floor: the same frames rendered and read back, nothing else.
            let floor_ms = {
                let mut m = cfg.arm.model.load()?;
                m.ensure_offscreen_size(w, h);
                let (frames, camera) = circle_frames(&m)?;
                let mut renderer = Renderer::new(&m, GlRequest::Auto, w, h, &camera)?;
                // The floor is one context's.
                let mut data = Data::new(&m);
                let mut rgb = Vec::new();
                let t = Instant::now();
                for f in &frames {
                    data.qpos_mut().copy_from_slice(&f.qpos);
                    data.kinematics_for_render();
                    renderer.render(&mut data, &mut rgb).unwrap();
                }
                t.elapsed().as_secs_f64() * 1e3 / frames.len() as f64
            };

            let _ = std::fs::remove_dir_all(&out);
            let t = Instant::now();
            let report = simrun::app::run::run(&cfg, &simrun::app::Context::default())?;
            floors.push(floor_ms);
            runs.push(t.elapsed().as_secs_f64());
            last = Some(report);
        }
        let (floor_ms, run_s) = (median(floors), median(runs));
        let report = last.expect("three runs");
        let frames = report.frames as f64;
        let gif = report.gif.as_ref().expect("rendered");
        let gif_mb = std::fs::metadata(gif)?.len() as f64 / 1e6;
        let psnr = gif_psnr(gif, &report.dir.join("frames"))?;
        let encode_s: f64 = ["png_s", "gif_s"]
            .iter()
            .filter_map(|k| report.times.outputs.get(*k))
            .sum();
        let encode_ms = encode_s * 1e3 / frames;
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

/// The main job's configuration with `extra` flags, writing into `out`.
fn circle(out: &std::path::Path, extra: &[&str]) -> Result<RunConfig, Box<dyn std::error::Error>> {
    let mut argv = vec!["simrun", "--traj", "circle", "-q", "--out"];
    let out = out.display().to_string();
    argv.push(&out);
    argv.extend(extra);
    Ok(RunConfig::try_from(
        &Cli::parse_with(simrun::cli::command(), &argv)?.run,
    )?)
}

/// Whole-run wall time against the number of GL contexts, 1 up to the cores.
fn contexts_table(scratch: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let counts: Vec<usize> = (1..=cores.max(2)).collect();
    let mut walls = vec![Vec::new(); counts.len()];
    let mut renders = vec![Vec::new(); counts.len()];
    let mut frames = 0;
    for _ in 0..3 {
        for (k, &n) in counts.iter().enumerate() {
            let out = scratch.join(format!("contexts-{n}"));
            let _ = std::fs::remove_dir_all(&out);
            let cfg = circle(&out, &["--render-threads", &n.to_string()])?;
            let t = Instant::now();
            let report = simrun::app::run::run(&cfg, &simrun::app::Context::default())?;
            walls[k].push(t.elapsed().as_secs_f64());
            renders[k].push(report.times.render_s);
            frames = report.frames;
        }
    }
    println!(
        "{:<10} {:>8} {:>10} {:>10} {:>9}",
        "contexts", "run s", "render s", "frames/s", "speed-up"
    );
    let base = median(walls[0].clone());
    for (k, n) in counts.iter().enumerate() {
        let wall = median(walls[k].clone());
        println!(
            "{:<10} {:>8.2} {:>10.2} {:>10.1} {:>9.2}",
            n,
            wall,
            median(renders[k].clone()),
            frames as f64 / wall,
            base / wall
        );
    }
    println!(
        "built-in circle, 640x480, {frames} frames, {cores} cores; medians of 3; frames/s and speed-up of the whole run\n"
    );
    Ok(())
}

/// Peak memory of a 4 s and a 60 s run at 1280×720, each the binary in a child process.
fn memory_table(scratch: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let exe = std::env::current_exe()?;
    let bin = exe
        .parent()
        .and_then(|examples| examples.parent())
        .map(|release| release.join("simrun"))
        .filter(|b| b.is_file())
        .ok_or("build the binary first: cargo build --release")?;
    println!(
        "{:<10} {:>8} {:>14}",
        "duration", "frames", "peak memory MB"
    );
    let mut peaks = Vec::new();
    for duration in ["4", "60"] {
        let out = scratch.join(format!("memory-{duration}"));
        let run = std::process::Command::new(&bin)
            .args([
                "--traj",
                "circle",
                "--size",
                "1280x720",
                "--duration",
                duration,
                "-v",
            ])
            .args(["--no-report", "--out"])
            .arg(&out)
            .output()?;
        let stderr = String::from_utf8_lossy(&run.stderr);
        if !run.status.success() {
            return Err(format!("the {duration} s run failed: {stderr}").into());
        }
        let peak: f64 = stderr
            .lines()
            .find_map(|l| l.strip_prefix("simrun: peak memory "))
            .and_then(|v| v.trim_end_matches(" MB").parse().ok())
            .ok_or("no peak memory line")?;
        let frames = std::fs::read_dir(out.join("frames"))?.count();
        println!(
            "{:<10} {:>8} {:>14.1}",
            format!("{duration} s"),
            frames,
            peak
        );
        peaks.push(peak);
        std::fs::remove_dir_all(&out)?;
    }
    println!("60 s / 4 s: {:.2}\n", peaks[1] / peaks[0]);
    Ok(())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Each `--aa` setting on the built-in circle's frames at 640×480 (one context): render +
/// read-back per frame, and against the same frames at 8× multisampling the worst frame's
/// PSNR and its edge error (mean absolute error over the pixels where the reference's
/// luminance steps by more than 24 levels to a neighbour).
fn aa_table() -> Result<(), Box<dyn std::error::Error>> {
    let (w, h) = (640, 480);
    let mut m = simrun::arm::ModelSource::Builtin.load()?;
    m.ensure_offscreen_size(w, h);
    let (frames, camera) = circle_frames(&m)?;
    let settings = [("none", 0), ("msaa2", 2), ("msaa4", 4), ("msaa8", 8)];
    let mut drawn = Vec::new();
    for &(_, samples) in &settings {
        m.set_offsamples(samples);
        let mut renderer = Renderer::new(&m, GlRequest::Auto, w, h, &camera)?;
        let mut data = Data::new(&m);
        let (mut kept, mut rgb) = (Vec::new(), Vec::new());
        let t = Instant::now();
        for (k, f) in frames.iter().enumerate() {
            data.qpos_mut().copy_from_slice(&f.qpos);
            data.kinematics_for_render();
            renderer.render(&mut data, &mut rgb)?;
            if k % 4 == 0 {
                kept.push(rgb.clone());
            }
        }
        drawn.push((t.elapsed().as_secs_f64() * 1e3 / frames.len() as f64, kept));
    }
    let reference = &drawn[settings.len() - 1].1;
    println!(
        "{:<8} {:>12} {:>16} {:>16}",
        "--aa", "ms/frame", "worst PSNR dB", "worst edge err"
    );
    for ((name, _), (ms, frames)) in settings.iter().zip(&drawn) {
        let (mut psnr, mut edge) = (f64::INFINITY, 0.0f64);
        for (a, b) in frames.iter().zip(reference) {
            psnr = psnr.min(psnr_of(a, b));
            edge = edge.max(edge_error(a, b, w as usize));
        }
        let psnr = if psnr.is_finite() {
            format!("{psnr:.2}")
        } else {
            "identical".into()
        };
        println!("{:<8} {:>12.1} {:>16} {:>16.2}", name, ms, psnr, edge);
    }
    println!("built-in circle, 640x480, every 4th of 240 frames against msaa8, one context\n");
    Ok(())
}

fn psnr_of(a: &[u8], b: &[u8]) -> f64 {
    let mse = a
        .iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    if mse == 0.0 {
        return f64::INFINITY;
    }
    10.0 * (255.0f64.powi(2) / mse).log10()
}

/// Mean absolute error (levels, over channels) of `a` against `reference` on the reference's
/// edge pixels.
fn edge_error(a: &[u8], reference: &[u8], width: usize) -> f64 {
    let luma = |img: &[u8], p: usize| {
        0.299 * img[3 * p] as f64 + 0.587 * img[3 * p + 1] as f64 + 0.114 * img[3 * p + 2] as f64
    };
    let pixels = reference.len() / 3;
    let (mut sum, mut count) = (0.0, 0usize);
    for p in 0..pixels {
        let here = luma(reference, p);
        let right = (p % width + 1 < width).then(|| luma(reference, p + 1));
        let below = (p + width < pixels).then(|| luma(reference, p + width));
        let step = [right, below]
            .into_iter()
            .flatten()
            .map(|v| (v - here).abs())
            .fold(0.0, f64::max);
        if step > 24.0 {
            sum += (0..3)
                .map(|c| (a[3 * p + c] as f64 - reference[3 * p + c] as f64).abs())
                .sum::<f64>()
                / 3.0;
            count += 1;
        }
    }
    sum / count.max(1) as f64
}

/// The built-in circle's frames on `m` (the built-in UR5e or a model of the same names), and
/// the camera that frames them.
fn circle_frames(
    m: &simrun::mj::Model,
) -> Result<(Vec<simrun::sim::FrameState>, simrun::mj::Camera), Box<dyn std::error::Error>> {
    let traj = Trajectory::find("circle")?;
    let ee = EndEffector::find(m, "wrist_3_link", None)?;
    let sim = simulate(
        m,
        &traj,
        ee,
        traj.start.as_deref().unwrap(),
        &LoopParams::default(),
    )?;
    let camera = simrun::render::frame_the_motion(m, &sim.frames, &Default::default());
    Ok((sim.frames, camera))
}
