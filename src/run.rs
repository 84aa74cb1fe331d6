//! One run end to end: load the model, simulate, render, encode, write the run folder.

use std::collections::VecDeque;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::mpsc::sync_channel;
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use serde_json::json;

use crate::cli::{Cli, Command};
use crate::config::{CameraSpec, ModelSource, RunConfig, BUILTIN_MODEL};
use crate::kin::EndEffector;
use crate::mj::{Camera, Data, Decorations, GlBackend, Model, Renderer};
use crate::output::plot::PlotSeries;
use crate::output::MetricsCsv;
use crate::output::{self, gif::GifWriter, mp4::Mp4Writer};
use crate::sim::{self, FrameState, Metrics, Observer, Tick};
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
    /// MP4 encoding through ffmpeg (s), on its own thread; 0 without `--mp4`.
    pub mp4_s: f64,
    /// The whole run (s).
    pub total_s: f64,
}

/// What a run produced.
#[derive(Debug)]
pub struct RunReport {
    /// The run folder.
    pub dir: PathBuf,
    /// Summary figures of the closed loop.
    pub metrics: Metrics,
    /// Frames rendered (0 without rendering).
    pub frames: usize,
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
    crate::interrupt::install();
    match &cli.command {
        Some(Command::Solve(args)) => crate::solve::main(args),
        Some(Command::Sweep(args)) => crate::sweep::main(args),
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
/// camera, GL context, plot font) is settled before the run folder is created. The loop then
/// streams `metrics.csv` into it, so memory does not grow with the run's length; a run that
/// fails after that (an unstable simulation, a full disk) removes the folder again if it made
/// it. Only an interrupted render keeps it, for the frames it finished.
pub fn run(cfg: &RunConfig) -> Result<RunReport, Error> {
    let started = Instant::now();
    let mut model = load_model(&cfg.model)?;
    model.position_servos()?;
    let ee = EndEffector::find(&model, &cfg.body, cfg.site.as_deref())?;
    let start = start_pose(cfg, &model)?;
    let fixed_camera = match &cfg.camera.name {
        Some(name) => Some(model.camera(name).ok_or_else(|| {
            let names = model.camera_names();
            Error::Config(format!(
                "no camera named {name:?} in the model (cameras: {})",
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ))
        })?),
        None => None,
    };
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
    output::plot::ensure_font()?;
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

    let dir = output::prepare_run_dir(cfg.out.as_deref(), &cfg.trajectory.name, cfg.overwrite)?;
    let mut observer = RunObserver {
        csv: MetricsCsv::create(&dir.path().join("metrics.csv"))?,
        plot: PlotSeries::new(sim::tick_count(params.duration, model.timestep()) + 1),
        frames: renderer.is_some().then(Vec::new),
    };
    let t = Instant::now();
    let metrics = sim::simulate_with(&model, &cfg.trajectory, ee, &start, &params, &mut observer)?;
    let simulate_s = t.elapsed().as_secs_f64();
    let RunObserver { csv, plot, frames } = observer;
    let frames = frames.unwrap_or_default();

    let mut times = StageTimes {
        load_s,
        simulate_s,
        ..StageTimes::default()
    };
    let mut outputs = Outputs::default();
    if let Some(mut renderer) = renderer {
        let camera = match fixed_camera {
            Some(id) => Camera::Fixed(id),
            None => frame_the_motion(&model, &frames, &cfg.camera),
        };
        renderer.set_camera(&camera);
        outputs.gif = Some(dir.path().join(format!("{}.gif", cfg.trajectory.name)));
        outputs.mp4 = cfg
            .mp4
            .then(|| dir.path().join(format!("{}.mp4", cfg.trajectory.name)));
        match render_frames(cfg, renderer, ee, &frames, dir.path(), &outputs, &mut times) {
            Ok(backend) => outputs.backend = Some(backend),
            Err(e @ Error::Interrupted(_)) => {
                dir.keep();
                return Err(e);
            }
            Err(e) => return Err(e),
        }
    }
    csv.finish()?;
    let title = format!(
        "simrun: {} ({} controller, {} steps)",
        cfg.trajectory.name,
        json!(params.controller).as_str().unwrap_or(""),
        params.solver_name()
    );
    output::plot::write_plot(
        &dir.path().join("plot.png"),
        &plot.finish(),
        params.tol,
        &title,
    )?;
    times.total_s = started.elapsed().as_secs_f64();
    let summary = summary_json(cfg, &model, &metrics, frames.len(), &times, &outputs);
    output::write_json(&dir.path().join("summary.json"), &summary)?;
    Ok(RunReport {
        dir: dir.keep(),
        metrics,
        frames: frames.len(),
        times,
        backend: outputs.backend,
        gif: outputs.gif,
    })
}

/// Where a run's ticks and frames go: `metrics.csv` row by row, the thinned plot series, and
/// the frame states when rendering.
struct RunObserver {
    csv: MetricsCsv,
    plot: PlotSeries,
    frames: Option<Vec<FrameState>>,
}

impl Observer for RunObserver {
    fn tick(&mut self, tick: &Tick<'_>) -> Result<(), Error> {
        self.plot.add(tick);
        self.csv.row(tick)
    }

    fn frame(&mut self, frame: FrameState) -> Result<(), Error> {
        if let Some(frames) = &mut self.frames {
            frames.push(frame);
        }
        Ok(())
    }
}

/// Files a rendered run writes besides the frames.
#[derive(Debug, Default)]
struct Outputs {
    backend: Option<GlBackend>,
    gif: Option<PathBuf>,
    mp4: Option<PathBuf>,
}

/// A free camera that keeps every body and the goal in view for the whole run, at the model's
/// azimuth and elevation; flags replace any part of it.
pub fn frame_the_motion(model: &Model, frames: &[FrameState], spec: &CameraSpec) -> Camera {
    let mut data = Data::new(model);
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    let mut include = |p: Vector3<f64>| {
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    };
    // Every 6th frame is plenty to bound the motion.
    for frame in frames.iter().step_by(6) {
        data.qpos_mut().copy_from_slice(&frame.qpos);
        data.kinematics();
        for body in model.bodies().skip(1) {
            include(data.body_pos(body));
        }
        include(frame.goal);
    }
    include(Vector3::zeros());
    let centre = (lo + hi) / 2.0;
    let radius = ((hi - lo).norm() / 2.0).max(0.1);
    let (fovy, azimuth, elevation) = model.free_camera_angles();
    let distance = 1.1 * radius / (fovy.to_radians() / 2.0).sin();
    Camera::Free {
        lookat: spec.lookat.map_or(centre, Vector3::from),
        distance: spec.distance.unwrap_or(distance),
        azimuth: spec.azimuth.unwrap_or(azimuth),
        elevation: spec.elevation.unwrap_or(elevation),
    }
}

/// One rendered frame on its way to the encoders.
type Frame = Arc<Vec<u8>>;

/// Renders every frame on this thread while PNG, GIF and MP4 encoding run on their own threads.
fn render_frames(
    cfg: &RunConfig,
    mut renderer: Renderer<'_>,
    ee: EndEffector,
    frames: &[FrameState],
    dir: &Path,
    outputs: &Outputs,
    times: &mut StageTimes,
) -> Result<GlBackend, Error> {
    let frames_dir = dir.join("frames");
    std::fs::create_dir_all(&frames_dir)
        .map_err(|e| Error::Output(format!("cannot create {}: {e}", frames_dir.display())))?;
    remove_old_frames(&frames_dir)?;
    let (width, height, fps) = (cfg.width, cfg.height, cfg.params.fps);
    let mut gif_delays = vec![None; frames.len()];
    for (k, delay) in output::gif::schedule(frames.len(), fps, cfg.params.duration) {
        gif_delays[k] = Some(delay);
    }
    let mut gif_writer = GifWriter::new(
        outputs.gif.as_deref().expect("rendering writes a GIF"),
        width,
        height,
    )?;
    let mp4_writer = outputs
        .mp4
        .as_deref()
        .map(|p| Mp4Writer::new(p, width, height, fps))
        .transpose()?;
    let model = renderer.model();
    let mocap = model.body("goal").and_then(|b| model.mocap_index(b));
    let mut progress = Progress::new(frames.len(), !cfg.quiet && std::io::stderr().is_terminal());

    std::thread::scope(|scope| {
        // Bounded queues: rendering never runs far ahead of encoding, so memory stays flat.
        let (png_tx, png_rx) = sync_channel::<(usize, Frame)>(8);
        let (gif_tx, gif_rx) = sync_channel::<(Frame, u16)>(8);
        let (mp4_tx, mp4_rx) = sync_channel::<Frame>(8);
        let png_thread = scope.spawn(move || -> Result<Duration, Error> {
            let mut busy = Duration::ZERO;
            for (k, rgb) in png_rx {
                let t = Instant::now();
                output::write_png(&frames_dir.join(format!("{k:05}.png")), &rgb, width, height)?;
                busy += t.elapsed();
            }
            Ok(busy)
        });
        // The GIF and MP4 threads hand their writers back unfinished: they are completed (moved
        // under their names) only once every frame made it, so a failed run never leaves a
        // short animation that looks whole.
        let gif_thread = scope.spawn(move || -> Result<(GifWriter, Duration), Error> {
            let mut busy = Duration::ZERO;
            for (rgb, delay) in gif_rx {
                let t = Instant::now();
                gif_writer.add_frame(&rgb, delay)?;
                busy += t.elapsed();
            }
            Ok((gif_writer, busy))
        });
        let mp4_thread = scope.spawn(move || -> Result<(Option<Mp4Writer>, Duration), Error> {
            let Some(mut writer) = mp4_writer else {
                return Ok((None, Duration::ZERO));
            };
            let t = Instant::now();
            for rgb in mp4_rx {
                writer.add_frame(&rgb)?;
            }
            Ok((Some(writer), t.elapsed()))
        });

        let mut render_busy = Duration::ZERO;
        let mut data = Data::new(model);
        let mut trail: VecDeque<Vector3<f64>> = VecDeque::with_capacity(TRAIL_FRAMES + 1);
        let mut rgb = Vec::new();
        let mut interrupted = false;
        for frame in frames {
            if crate::interrupt::requested() {
                interrupted = true;
                break;
            }
            data.qpos_mut().copy_from_slice(&frame.qpos);
            if let Some(i) = mocap {
                data.set_mocap_pos(i, &frame.goal);
            }
            data.kinematics_for_render();
            let ee_pos = ee.pose(&data).position;
            trail.push_back(ee_pos);
            if trail.len() > TRAIL_FRAMES {
                trail.pop_front();
            }
            let overlay = cfg.overlay.then(|| {
                format!(
                    "t = {:.2} s\nerror = {:.1} mm",
                    frame.t,
                    (frame.goal - ee_pos).norm() * 1e3
                )
            });
            let decor = Decorations {
                goal_marker: mocap.is_none().then_some(frame.goal),
                trail: trail.make_contiguous(),
                overlay: overlay.as_deref(),
            };
            let t = Instant::now();
            renderer.render_decorated(&mut data, &decor, &mut rgb);
            render_busy += t.elapsed();
            progress.tick();
            let shared = Arc::new(std::mem::take(&mut rgb));
            // A closed channel means that encoder failed; its error is reported below.
            if png_tx.send((frame.index, shared.clone())).is_err() {
                break;
            }
            if let Some(delay) = gif_delays[frame.index] {
                if gif_tx.send((shared.clone(), delay)).is_err() {
                    break;
                }
            }
            if outputs.mp4.is_some() && mp4_tx.send(shared).is_err() {
                break;
            }
        }
        progress.finish();
        drop((png_tx, gif_tx, mp4_tx));
        let png = png_thread.join().expect("PNG thread panicked");
        let gif = gif_thread.join().expect("GIF thread panicked");
        let mp4 = mp4_thread.join().expect("MP4 thread panicked");
        times.render_s = render_busy.as_secs_f64();
        times.png_s = png?.as_secs_f64();
        if interrupted {
            // The unfinished GIF and MP4 are dropped here, which deletes their temporary files.
            return Err(Error::Interrupted(format!(
                "interrupted while rendering: {} finished frames kept in {}",
                std::fs::read_dir(dir.join("frames")).map_or(0, |d| d.count()),
                dir.display()
            )));
        }
        let (gif_writer, gif_busy) = gif?;
        let (mp4_writer, mp4_busy) = mp4?;
        let t = Instant::now();
        gif_writer.finish()?;
        times.gif_s = (gif_busy + t.elapsed()).as_secs_f64();
        let t = Instant::now();
        if let Some(w) = mp4_writer {
            w.finish()?;
        }
        times.mp4_s = (mp4_busy + t.elapsed()).as_secs_f64();
        Ok(renderer.backend())
    })
}

/// With `--overwrite` the folder may hold an earlier run's frames; a shorter run must not
/// leave them mixed in with its own. Only files named like frames (`NNNNN.png`) are removed.
fn remove_old_frames(frames_dir: &Path) -> Result<(), Error> {
    let entries = std::fs::read_dir(frames_dir)
        .map_err(|e| Error::Output(format!("cannot read {}: {e}", frames_dir.display())))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let is_frame = name.len() == 9
            && name.ends_with(".png")
            && name[..5].bytes().all(|b| b.is_ascii_digit());
        if is_frame {
            std::fs::remove_file(entry.path()).map_err(|e| {
                Error::Output(format!("cannot replace {}: {e}", entry.path().display()))
            })?;
        }
    }
    Ok(())
}

/// Frames of end-effector path shown as the trail (1 s at 60 Hz).
const TRAIL_FRAMES: usize = 60;

/// A one-line progress bar on stderr, redrawn in place; silent when disabled.
struct Progress {
    total: usize,
    done: usize,
    started: Instant,
    enabled: bool,
}

impl Progress {
    fn new(total: usize, enabled: bool) -> Progress {
        Progress {
            total,
            done: 0,
            started: Instant::now(),
            enabled,
        }
    }

    fn tick(&mut self) {
        self.done += 1;
        if !self.enabled {
            return;
        }
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = self.done as f64 / elapsed.max(1e-9);
        let left = (self.total - self.done) as f64 / rate.max(1e-9);
        let filled = 30 * self.done / self.total.max(1);
        eprint!(
            "\r[{}{}] {}/{} frames, {:.1} fps, {:.0} s left ",
            "#".repeat(filled),
            ".".repeat(30 - filled),
            self.done,
            self.total,
            rate,
            left
        );
    }

    fn finish(&self) {
        if self.enabled {
            eprint!("\r\x1b[2K");
        }
    }
}

fn summary_json(
    cfg: &RunConfig,
    model: &Model,
    metrics: &Metrics,
    frames: usize,
    times: &StageTimes,
    outputs: &Outputs,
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
            "width": cfg.width,
            "height": cfg.height,
            "gl": outputs.backend.map(|b| b.to_string()),
            "camera": cfg.camera.name,
            "overlay": cfg.overlay,
        },
        "metrics": metrics,
        "frames": frames,
        "gif": outputs.gif.as_deref().and_then(|g| g.file_name()).map(|n| n.to_string_lossy().into_owned()),
        "mp4": outputs.mp4.as_deref().and_then(|g| g.file_name()).map(|n| n.to_string_lossy().into_owned()),
        "plot": "plot.png",
        "wall_time": times,
    })
}

/// Prints what a run wrote: one line on stdout, stage details on stderr with `-v`.
pub fn print_report(cfg: &RunConfig, report: &RunReport) {
    if cfg.quiet {
        return;
    }
    let m = &report.metrics;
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
        report.frames,
        m.final_error * 1e3,
        m.rms_error_after_1s * 1e3,
        m.time_to_tol.map_or("never".to_string(), |t| format!("at {t:.3} s"))
    );
}
