//! One run end to end: load the model, simulate, render, encode, write the run folder.

use std::path::{Path, PathBuf};
use std::sync::mpsc::sync_channel;
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::json;

use crate::cli::{Cli, Command};
use crate::config::{ModelSource, RunConfig, BUILTIN_MODEL};
use crate::kin::EndEffector;
use crate::mj::{Camera, Data, GlBackend, Model, Renderer};
use crate::output::{self, gif::GifWriter};
use crate::sim::{self, SimResult};
use crate::Error;

/// Wall time per stage of a run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct StageTimes {
    /// Model loading and validation (s).
    pub load_s: f64,
    /// The closed loop (s).
    pub simulate_s: f64,
    /// Rendering and read-back (s), on the render thread.
    pub render_s: f64,
    /// PNG encoding and writing (s), on its own thread.
    pub png_s: f64,
    /// GIF encoding and writing (s), on its own thread.
    pub gif_s: f64,
    /// The whole run (s).
    pub total_s: f64,
}

/// What a run produced.
#[derive(Debug)]
pub struct RunReport {
    /// The run folder.
    pub dir: PathBuf,
    /// Simulation output.
    pub sim: SimResult,
    /// Stage times.
    pub times: StageTimes,
    /// GL backend used, when rendering.
    pub backend: Option<GlBackend>,
    /// The GIF, when rendering.
    pub gif: Option<PathBuf>,
}

/// What `simrun` does with its parsed command line: a closed-loop run, or `simrun solve`.
/// `mujoco_gl` is the value of the `MUJOCO_GL` environment variable.
pub fn execute(cli: &Cli, mujoco_gl: Option<&str>) -> Result<(), Error> {
    crate::mj::init()?;
    match &cli.command {
        Some(Command::Solve(args)) => crate::solve::main(args),
        None => {
            let cfg = RunConfig::from_cli(&cli.run, mujoco_gl)?;
            let report = run(&cfg)?;
            print_report(&cfg, &report);
            Ok(())
        }
    }
}

/// Loads the configured model.
pub fn load_model(source: &ModelSource) -> Result<Model, Error> {
    match source {
        ModelSource::Builtin => Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml"),
        ModelSource::File(path) => Model::from_xml_path(path),
    }
}

/// Start configuration: the trajectory's, else the model's `home` keyframe, else all zeros.
fn start_pose(cfg: &RunConfig, model: &Model) -> Result<Vec<f64>, Error> {
    let start = match &cfg.trajectory.start {
        Some(start) => start.clone(),
        None => model
            .key("home")
            .map_or_else(|| vec![0.0; model.nq()], |k| model.key_qpos(k)),
    };
    if start.len() != model.nq() {
        return Err(Error::Config(format!(
            "trajectory {} gives {} start joint angles; the model has {}",
            cfg.trajectory.name,
            start.len(),
            model.nq()
        )));
    }
    Ok(start)
}

/// Runs `cfg` and writes the run folder.
///
/// Everything that can fail on bad input or a missing capability (model, names, start pose,
/// GL context, an unstable simulation) is settled before the run folder is created, so a
/// failed run leaves nothing behind.
pub fn run(cfg: &RunConfig) -> Result<RunReport, Error> {
    let started = Instant::now();
    let mut model = load_model(&cfg.model)?;
    model.position_servos()?;
    let ee = EndEffector::find(&model, &cfg.body, cfg.site.as_deref())?;
    let start = start_pose(cfg, &model)?;
    if cfg.render {
        model.ensure_offscreen_size(cfg.width, cfg.height);
    }
    let model = model;
    let load_s = started.elapsed().as_secs_f64();
    let renderer = if cfg.render {
        Some(Renderer::new(
            &model,
            cfg.gl,
            cfg.width,
            cfg.height,
            &Camera::ModelDefault,
        )?)
    } else {
        None
    };

    let t = Instant::now();
    let mut params = cfg.params.clone();
    if cfg.posture {
        let home = model.key("home").ok_or_else(|| {
            Error::Config(
                "--posture pulls toward the keyframe \"home\", which the model does not have"
                    .into(),
            )
        })?;
        params.posture = Some(model.key_qpos(home));
    }
    let sim = sim::simulate(&model, &cfg.trajectory, ee, &start, &params)?;
    let simulate_s = t.elapsed().as_secs_f64();

    let dir = output::prepare_run_dir(cfg.out.as_deref(), &cfg.trajectory.name, cfg.overwrite)?;
    let mut times = StageTimes {
        load_s,
        simulate_s,
        ..StageTimes::default()
    };
    let (mut backend, mut gif) = (None, None);
    if let Some(renderer) = renderer {
        let gif_path = dir.join(format!("{}.gif", cfg.trajectory.name));
        backend = Some(render_frames(
            cfg, renderer, &sim, &dir, &gif_path, &mut times,
        )?);
        gif = Some(gif_path);
    }
    output::write_metrics_csv(&dir.join("metrics.csv"), &sim.ticks)?;
    times.total_s = started.elapsed().as_secs_f64();
    let summary = summary_json(cfg, &model, &sim, &times, backend, gif.as_deref());
    output::write_json(&dir.join("summary.json"), &summary)?;
    Ok(RunReport {
        dir,
        sim,
        times,
        backend,
        gif,
    })
}

/// Renders every frame on this thread while PNG and GIF encoding run on their own threads.
fn render_frames<'m>(
    cfg: &RunConfig,
    mut renderer: Renderer<'m>,
    sim: &SimResult,
    dir: &Path,
    gif_path: &Path,
    times: &mut StageTimes,
) -> Result<GlBackend, Error> {
    let frames_dir = dir.join("frames");
    std::fs::create_dir_all(&frames_dir)
        .map_err(|e| Error::Output(format!("cannot create {}: {e}", frames_dir.display())))?;
    let (width, height) = (cfg.width, cfg.height);
    let schedule = output::gif::schedule(
        sim.frames.len(),
        cfg.params.fps,
        cfg.gif_fps as f64,
        cfg.params.duration,
    );
    let mut gif_delays = vec![None; sim.frames.len()];
    for (k, delay) in &schedule {
        gif_delays[*k] = Some(*delay);
    }
    let mut gif_writer = GifWriter::new(gif_path, width, height)?;

    std::thread::scope(|scope| {
        // Bounded queues: rendering never runs far ahead of encoding, so memory stays flat.
        let (png_tx, png_rx) = sync_channel::<(usize, Arc<Vec<u8>>)>(8);
        let (gif_tx, gif_rx) = sync_channel::<(Arc<Vec<u8>>, u16)>(8);
        let png_thread = scope.spawn(move || -> Result<Duration, Error> {
            let mut busy = Duration::ZERO;
            for (k, rgb) in png_rx {
                let t = Instant::now();
                output::write_png(&frames_dir.join(format!("{k:05}.png")), &rgb, width, height)?;
                busy += t.elapsed();
            }
            Ok(busy)
        });
        let gif_thread = scope.spawn(move || -> Result<Duration, Error> {
            let mut busy = Duration::ZERO;
            for (rgb, delay) in gif_rx {
                let t = Instant::now();
                gif_writer.add_frame(&rgb, delay)?;
                busy += t.elapsed();
            }
            let t = Instant::now();
            gif_writer.finish()?;
            Ok(busy + t.elapsed())
        });

        let mut render_busy = Duration::ZERO;
        {
            let model = renderer.model();
            let mut data = Data::new(model);
            let mocap = model.body("goal").and_then(|b| model.mocap_index(b));
            let mut rgb = Vec::new();
            for frame in &sim.frames {
                data.qpos_mut().copy_from_slice(&frame.qpos);
                if let Some(i) = mocap {
                    data.set_mocap_pos(i, &frame.goal);
                }
                data.kinematics_for_render();
                let t = Instant::now();
                renderer.render(&mut data, &mut rgb);
                render_busy += t.elapsed();
                let shared = Arc::new(std::mem::take(&mut rgb));
                // A closed channel means the encoder failed; its error is reported below.
                if png_tx.send((frame.index, shared.clone())).is_err() {
                    break;
                }
                if let Some(delay) = gif_delays[frame.index] {
                    if gif_tx.send((shared, delay)).is_err() {
                        break;
                    }
                }
            }
        }
        drop((png_tx, gif_tx));
        let png = png_thread.join().expect("PNG thread panicked");
        let gif = gif_thread.join().expect("GIF thread panicked");
        times.render_s = render_busy.as_secs_f64();
        times.png_s = png?.as_secs_f64();
        times.gif_s = gif?.as_secs_f64();
        Ok(renderer.backend())
    })
}

fn summary_json(
    cfg: &RunConfig,
    model: &Model,
    sim: &SimResult,
    times: &StageTimes,
    backend: Option<GlBackend>,
    gif: Option<&Path>,
) -> serde_json::Value {
    let p = &cfg.params;
    json!({
        "simrun_version": env!("CARGO_PKG_VERSION"),
        "mujoco_version": crate::mj::version_text(crate::mj::library_version()),
        "parameters": {
            "trajectory": cfg.trajectory.name,
            "path": cfg.trajectory.path,
            "model": match &cfg.model { ModelSource::Builtin => "builtin:models/ur5e.xml".to_string(), ModelSource::File(f) => f.display().to_string() },
            "body": cfg.body,
            "site": cfg.site,
            "solver": p.solver,
            "orientation": cfg.trajectory.orientation.map(|q| crate::kin::wxyz(&q)),
            "rotation_weight": p.rotation_weight,
            "max_joint_step": p.max_joint_step,
            "posture_gain": cfg.posture.then_some(p.posture_gain),
            "controller": p.controller,
            "step_size": p.step_size,
            "damping": p.damping,
            "tol": p.tol,
            "updates_per_tick": p.updates_per_tick,
            "duration_s": p.duration,
            "timestep_s": model.timestep(),
            "fps": p.fps,
            "gif_fps": cfg.gif_fps,
            "width": cfg.width,
            "height": cfg.height,
            "gl": backend.map(|b| b.to_string()),
        },
        "metrics": sim.metrics,
        "frames": sim.frames.len(),
        "gif": gif.and_then(|g| g.file_name()).map(|n| n.to_string_lossy().into_owned()),
        "wall_time": times,
    })
}

/// Prints what a run wrote: one line on stdout, stage details on stderr with `-v`.
pub fn print_report(cfg: &RunConfig, report: &RunReport) {
    if cfg.quiet {
        return;
    }
    let m = &report.sim.metrics;
    let t = &report.times;
    if cfg.verbose {
        if let Some(b) = report.backend {
            eprintln!("simrun: rendered with {b}");
        }
        eprintln!(
            "simrun: load {:.3} s, simulate {:.3} s, render {:.3} s, png {:.3} s, gif {:.3} s, total {:.3} s",
            t.load_s, t.simulate_s, t.render_s, t.png_s, t.gif_s, t.total_s
        );
    }
    let gif = report
        .gif
        .as_ref()
        .and_then(|g| {
            std::fs::metadata(g)
                .ok()
                .map(|meta| format!(", {} ({:.2} MB)", g.display(), meta.len() as f64 / 1e6))
        })
        .unwrap_or_default();
    println!(
        "{}: {} ticks, {} frames{gif}; final error {:.2} mm, RMS after 1 s {:.2} mm, tol reached {}",
        report.dir.display(),
        m.ticks,
        if cfg.render { report.sim.frames.len() } else { 0 },
        m.final_error * 1e3,
        m.rms_error_after_1s * 1e3,
        m.time_to_tol.map_or("never".to_string(), |t| format!("at {t:.3} s"))
    );
}
