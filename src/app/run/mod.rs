//! One run end to end: load the arm, simulate, render, encode, write the run folder.

use std::path::PathBuf;
use std::time::Instant;

use crate::arm::Arm;
use crate::config::RunConfig;
use crate::mj::{Camera, GlBackend, Renderer};
use crate::output::plot::{JointAxis, JointSeries, PlotSeries};
use crate::output::report::{self as page, Animation, ModelInfo};
use crate::output::summary::{file_name, StageTimes, Summary};
use crate::output::{self, MetricsCsv};
use crate::output::{gif::GifSink, mp4::Mp4Writer, sink::FrameSink, sink::PngFrames};
use crate::render::{frame_the_motion, render_frames, RenderJob, RenderTimes};
use crate::sim::{self, FrameState, Metrics};
use crate::{Error, Stop};

mod describe;
mod observer;

use describe::{joint_axes, model_info, parameter_rows, parameters};
use observer::RunObserver;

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
    /// What drew the frames, when rendering: contexts, hardware or software, `GL_RENDERER`.
    pub drawn_by: Option<String>,
    /// The GIF, when rendering.
    pub gif: Option<PathBuf>,
    /// How the built-in path was moved off where it is drawn by default (for the world or
    /// the arm's reach), when it was: said on the run's one line.
    pub moved: Option<String>,
}

/// Runs `cfg` and writes the run folder: prepare → simulate → render → write.
///
/// Everything that can fail on bad input or a missing capability (model, names, start pose,
/// camera, GL context, plot font) is settled before the run folder is created. The loop then
/// streams `metrics.csv` into it, so memory does not grow with the run's length; a run that
/// fails after that (an unstable simulation, a full disk) removes the folder again if it made
/// it. Only an interrupted render keeps it, for the frames it finished.
pub fn run(cfg: &RunConfig, ctx: &crate::app::Context) -> Result<RunReport, Error> {
    let stop = &ctx.stop;
    let started = Instant::now();
    let prepared = prepare(cfg)?;
    let renderer = match cfg.render {
        true => Some(Renderer::new(
            &prepared.model,
            cfg.gl,
            cfg.width,
            cfg.height,
            &Camera::ModelDefault,
        )?),
        false => None,
    };
    if let Some(renderer) = renderer
        .as_ref()
        .filter(|r| cfg.require_gpu && !r.hardware())
    {
        return Err(Error::Gl(format!(
            "--require-gpu: no hardware GPU found; only the software renderer {} is available",
            renderer.gl_renderer()
        )));
    }
    let mut times = StageTimes {
        load_s: started.elapsed().as_secs_f64(),
        ..StageTimes::default()
    };
    let dir = output::prepare_run_dir(cfg.out.as_deref(), &cfg.trajectory.name, cfg.overwrite)?;
    if cfg.verbose && !dir.stale.is_empty() {
        eprintln!(
            "simrun: removed {} unfinished file(s) an earlier, killed run left in {}",
            dir.stale.len(),
            dir.path().display()
        );
    }
    let t = Instant::now();
    let simulated = simulate(cfg, &prepared, dir.path(), renderer.is_some(), stop)?;
    times.simulate_s = t.elapsed().as_secs_f64();
    let rendered = match renderer {
        Some(renderer) => match render(cfg, &prepared, dir.path(), renderer, &simulated, stop) {
            Ok((rendered, render_times)) => {
                times.render_s = render_times.render_s;
                times.outputs = (render_times.sinks.iter())
                    .map(|(name, s)| (format!("{name}_s"), *s))
                    .collect();
                Some(rendered)
            }
            Err(e @ Error::Interrupted(_)) => {
                dir.keep();
                return Err(e);
            }
            Err(e) => return Err(e),
        },
        None => None,
    };
    let report = write(
        cfg,
        &prepared,
        dir.path(),
        simulated,
        rendered,
        times,
        started,
    )?;
    dir.keep();
    Ok(report)
}

/// What a run settles before it creates its folder.
struct Prepared {
    model: crate::mj::Model,
    ee: crate::kin::EndEffector,
    /// Every end effector the trajectory steers (`ee` first).
    ees: Vec<crate::kin::EndEffector>,
    setup: crate::arm::Setup,
    params: sim::LoopParams,
    fixed_camera: Option<crate::mj::CameraId>,
    motors: bool,
    rates: sim::RateLimits,
    joint_axes: Vec<JointAxis>,
    model_info: ModelInfo,
}

/// Loads the arm and settles the trajectory, start pose, posture, camera, plot font and the
/// model's offscreen size.
fn prepare(cfg: &RunConfig) -> Result<Prepared, Error> {
    let mut arm = Arm::load_for(&cfg.arm, &cfg.trajectory)?;
    let setup = arm.setup(&cfg.trajectory)?;
    if cfg.verbose {
        eprintln!("simrun: starting from {}", setup.start_from);
        if let Some(p) = &setup.placement {
            eprintln!(
                "simrun: built-in trajectory {} placed for this arm (scale {:.3}, turned {:.1}°): {}",
                cfg.trajectory.name,
                p.scale,
                p.yaw.to_degrees(),
                setup.trajectory.first().goal
            );
        }
        if let Some(note) = &setup.fitted {
            eprintln!(
                "simrun: built-in trajectory {}: {note}",
                cfg.trajectory.name
            );
        }
    }
    let mut params = cfg.params.clone();
    if cfg.provenance.given(crate::config::Flag::Bandwidth) {
        sim::LoopParams::check_bandwidth(params.bandwidth, arm.model.timestep())?;
    }
    if let Some(gain) = cfg.posture {
        let target = arm.posture_target("--posture")?;
        params.posture = Some(sim::Posture { target, gain });
    }
    let fixed_camera = match &cfg.camera.name {
        Some(name) => Some(arm.model.camera(name).ok_or_else(|| Error::NotFound {
            kind: "camera",
            name: name.clone(),
            available: arm.model.camera_names(),
        })?),
        None => None,
    };
    output::plot::ensure_font()?;
    if cfg.render {
        arm.model.ensure_offscreen_size(cfg.width, cfg.height);
        arm.model.set_offsamples(cfg.offsamples);
    }
    let motors = arm.servos.iter().any(|s| s.motor_gain.is_some());
    let rates = sim::rate_limits(&arm.servos, &cfg.params)?;
    let joint_axes = joint_axes(&arm.servos);
    let model_info = model_info(cfg, &arm, &setup);
    let Arm { model, ee, ees, .. } = arm;
    Ok(Prepared {
        model,
        ee,
        ees,
        setup,
        params,
        fixed_camera,
        motors,
        rates,
        joint_axes,
        model_info,
    })
}

/// What the closed loop left: metrics, the open metrics.csv, the series for the plot and the
/// report, and the frames to render.
struct Simulated {
    metrics: Metrics,
    csv: MetricsCsv,
    plot: PlotSeries,
    joints: JointSeries,
    frames: Vec<FrameState>,
}

/// Runs the closed loop, streaming `metrics.csv` into `dir` and keeping the frames when
/// `keep_frames`.
fn simulate(
    cfg: &RunConfig,
    prepared: &Prepared,
    dir: &std::path::Path,
    keep_frames: bool,
    stop: &Stop,
) -> Result<Simulated, Error> {
    let (model, params) = (&prepared.model, &prepared.params);
    let ticks = sim::tick_count(params.duration, model.timestep()) + 1;
    let mut observer = RunObserver {
        csv: MetricsCsv::create(&dir.join("metrics.csv"))?,
        plot: PlotSeries::new(ticks),
        joints: JointSeries::new(ticks, prepared.joint_axes.len()),
        frames: keep_frames.then(Vec::new),
        verbose: cfg.verbose,
        quiet: cfg.quiet,
    };
    let setup = &prepared.setup;
    let metrics = sim::simulate_with(
        model,
        &setup.trajectory,
        prepared.ee,
        &setup.start,
        params,
        &mut observer,
        stop,
    )?;
    Ok(Simulated {
        metrics,
        csv: observer.csv,
        plot: observer.plot,
        joints: observer.joints,
        frames: observer.frames.unwrap_or_default(),
    })
}

/// What rendering wrote.
struct Rendered {
    gif: PathBuf,
    mp4: Option<PathBuf>,
    backend: GlBackend,
    gl_renderer: String,
    /// Drawn on a hardware device.
    hardware: bool,
    /// GL contexts that drew the frames.
    threads: usize,
}

impl Rendered {
    /// What drew the frames: "2 GL context(s), software: llvmpipe (…), OpenGL 4.5 (…)".
    fn drawn_by(&self) -> String {
        let kind = if self.hardware {
            "hardware"
        } else {
            "software"
        };
        format!(
            "{} GL context(s), {kind}: {}",
            self.threads, self.gl_renderer
        )
    }
}

/// Frames the camera and renders `frames` into PNGs, the GIF and (with `--mp4`) the MP4.
fn render(
    cfg: &RunConfig,
    prepared: &Prepared,
    dir: &std::path::Path,
    renderer: Renderer<'_>,
    simulated: &Simulated,
    stop: &Stop,
) -> Result<(Rendered, RenderTimes), Error> {
    let frames = &simulated.frames;
    let (gl_renderer, hardware) = (renderer.gl_renderer().to_string(), renderer.hardware());
    let camera = match prepared.fixed_camera {
        Some(id) => Camera::Fixed(id),
        None => frame_the_motion(&prepared.model, frames, &cfg.camera),
    };
    let gif = dir.join(format!("{}.gif", cfg.trajectory.name));
    let mp4 = cfg
        .mp4
        .then(|| dir.join(format!("{}.mp4", cfg.trajectory.name)));
    let params = &prepared.params;
    let duration = sim::simulated_duration(params.duration, prepared.model.timestep())
        + simulated.metrics.approach.duration_s;
    // The formats the frames go to, each a sink of its own.
    let size = renderer.size();
    let mut sinks: Vec<Box<dyn FrameSink>> = vec![
        Box::new(PngFrames::new(dir, size.0, size.1)?),
        Box::new(GifSink::new(
            &gif,
            size,
            frames.len(),
            params.fps,
            duration,
        )?),
    ];
    if let Some(mp4) = &mp4 {
        sinks.push(Box::new(Mp4Writer::new(mp4, size.0, size.1, params.fps)?));
    }
    let job = RenderJob {
        dir,
        fps: params.fps,
        overlay: cfg.overlay,
        progress: !cfg.quiet,
        stop,
        camera: &camera,
        threads: cfg.render_threads,
    };
    let (backend, times) = render_frames(&job, renderer, &prepared.ees, frames, sinks)?;
    Ok((
        Rendered {
            gif,
            mp4,
            backend,
            gl_renderer,
            hardware,
            threads: cfg.render_threads.clamp(1, frames.len().max(1)),
        },
        times,
    ))
}

/// Finishes `metrics.csv` and writes the plot, `report.html` and `summary.json`.
fn write(
    cfg: &RunConfig,
    prepared: &Prepared,
    dir: &std::path::Path,
    simulated: Simulated,
    rendered: Option<Rendered>,
    mut times: StageTimes,
    started: Instant,
) -> Result<RunReport, Error> {
    let Simulated {
        metrics,
        csv,
        plot,
        joints,
        frames,
    } = simulated;
    let params = &prepared.params;
    csv.finish()?;
    let title = format!(
        "simrun: {} ({} controller, {} steps)",
        cfg.trajectory.name,
        params.controller_name(),
        params.solver.kind()
    );
    let mut plot = plot.finish();
    plot.task_names = (metrics.tasks.iter()).map(|t| t.name.clone()).collect();
    output::plot::write_plot(&dir.join("plot.png"), &plot, params.tol, &title)?;
    times.total_s = started.elapsed().as_secs_f64();
    let backend = rendered.as_ref().map(|r| r.backend);
    let mut summary = Summary {
        simrun_version: env!("CARGO_PKG_VERSION"),
        mujoco_version: crate::mj::version_text(crate::mj::library_version()),
        parameters: parameters(
            prepared.motors,
            &prepared.rates,
            cfg,
            &prepared.setup,
            params,
            prepared.model.timestep(),
            rendered.as_ref(),
        ),
        metrics: metrics.clone(),
        tasks: metrics.tasks.clone(),
        frames: frames.len(),
        gif: file_name(rendered.as_ref().map(|r| &r.gif)),
        mp4: file_name(rendered.as_ref().and_then(|r| r.mp4.as_ref())),
        plot: "plot.png",
        wall_time: times.clone(),
    };
    if cfg.report {
        let t = Instant::now();
        let page = page::RunPage {
            summary: &summary,
            animation: animation(&summary),
            charts: page::RunCharts {
                error: output::plot::error_svg(&plot, params.tol)?,
                paths: output::plot::paths_svg(&plot)?,
                clearance: output::plot::clearance_svg(
                    &plot,
                    params.avoidance.map_or(0.0, |a| a.margin),
                )?,
                joints: output::plot::joint_svgs(&joints.finish(), &prepared.joint_axes)?,
            },
            parameters: parameter_rows(cfg, &summary.parameters, &prepared.setup.trajectory),
            model: prepared.model_info.clone(),
            gl_renderer: rendered.as_ref().map(Rendered::drawn_by),
            command_line: cfg.provenance.command_line.clone(),
        };
        page::write(&dir.join("report.html"), &page::run_page(&page))?;
        times.report_s = t.elapsed().as_secs_f64();
        times.total_s = started.elapsed().as_secs_f64();
        summary.wall_time = times.clone();
    }
    summary.write(&dir.join("summary.json"))?;
    Ok(RunReport {
        dir: dir.to_path_buf(),
        metrics,
        frames: frames.len(),
        times,
        backend,
        drawn_by: rendered.as_ref().map(Rendered::drawn_by),
        gif: rendered.map(|r| r.gif),
        moved: (prepared.setup.fitted.as_ref())
            .map(|note| format!("built-in {} {}", cfg.trajectory.name, note)),
    })
}

/// The report's animation: the MP4 with the GIF as its fallback, or the GIF.
fn animation(summary: &Summary) -> Option<Animation> {
    match (&summary.gif, &summary.mp4) {
        (Some(gif), Some(mp4)) => Some(Animation::Mp4 {
            mp4: mp4.clone(),
            gif: gif.clone(),
        }),
        (Some(gif), None) => Some(Animation::Gif(gif.clone())),
        _ => None,
    }
}

/// Prints what a run wrote: one line on stdout, stage details on stderr with `-v`.
pub fn print_report(cfg: &RunConfig, report: &RunReport) {
    if cfg.quiet {
        return;
    }
    let m = &report.metrics;
    let t = &report.times;
    if cfg.verbose {
        if let (Some(b), Some(by)) = (report.backend, &report.drawn_by) {
            eprintln!("simrun: rendered with {b} on {by}");
        }
        match (&cfg.params.avoidance, m.collision_pairs) {
            (None, _) => eprintln!("simrun: collision avoidance off (--no-collision)"),
            (Some(_), 0) => {
                eprintln!("simrun: collision avoidance: the arm has no collidable pairs")
            }
            (Some(a), n) => eprintln!(
                "simrun: collision avoidance: {n} pairs kept {} m apart; nearest {}",
                a.margin,
                m.closest_pair
                    .as_ref()
                    .map_or("never within the margin + 0.05 m".into(), |p| {
                        format!(
                            "{:.2} mm ({} of {} and {} of {}) at t = {:.3} s",
                            p.distance * 1e3,
                            p.geoms[0],
                            p.bodies[0],
                            p.geoms[1],
                            p.bodies[1],
                            p.t
                        )
                    })
            ),
        }
        for p in &m.start_overlaps {
            eprintln!(
                "simrun: {} of {} and {} of {} overlap by {:.2} mm in the start pose: left alone",
                p.geoms[0],
                p.bodies[0],
                p.geoms[1],
                p.bodies[1],
                -p.distance * 1e3
            );
        }
        let margin = cfg.params.avoidance.map_or(0.0, |a| a.margin);
        for p in &m.start_inside_margin {
            eprintln!(
                "simrun: {} of {} and {} of {} start {:.2} mm apart, inside the margin: kept {:.2} mm apart",
                p.geoms[0],
                p.bodies[0],
                p.geoms[1],
                p.bodies[1],
                p.distance * 1e3,
                crate::world::kept_apart(p.distance, margin) * 1e3
            );
        }
        let outputs: String = (t.outputs.iter())
            .map(|(key, s)| format!("{} {s:.3} s, ", key.trim_end_matches("_s")))
            .collect();
        eprintln!(
            "simrun: load {:.3} s, simulate {:.3} s, render {:.3} s, {outputs}report {:.3} s, total {:.3} s",
            t.load_s, t.simulate_s, t.render_s, t.report_s, t.total_s
        );
        if let Some(mb) = peak_memory_mb() {
            eprintln!("simrun: peak memory {mb:.1} MB");
        }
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
    // How long pairs held the arm back, last: the line's other parts read as before.
    let blocked = crate::output::words::time_held(m);
    println!(
        "{}: {} ticks, {} frames{gif}; final error {:.2} mm, RMS after 1 s {}, tol reached {}; {}{}{}{}{blocked}",
        report.dir.display(),
        m.ticks,
        report.frames,
        m.final_error * 1e3,
        m.rms_error_after_1s
            .map_or("none (shorter than 1 s)".to_string(), |r| format!("{:.2} mm", r * 1e3)),
        m.time_to_tol.map_or("never".to_string(), |t| format!("at {t:.3} s")),
        m.status.name().replace('_', " "),
        m.held_by().map_or(String::new(), |by| format!(" by {by}")),
        m.unreachable_because
            .as_ref()
            .map_or(String::new(), |why| format!(": {why}")),
        report.moved.as_ref().map_or(String::new(), |moved| {
            // The why, in brackets, is -v's.
            let what = moved.split(" (placed by the rule").next().unwrap_or(moved);
            format!("; {what} (-v says why)")
        })
    );
}

/// The process's peak resident memory (MB), from Linux's `/proc/self/status` (`VmHWM`).
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
