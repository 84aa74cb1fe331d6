//! One run end to end: load the arm, simulate, render, encode, write the run folder.

use std::path::PathBuf;
use std::time::Instant;

use crate::arm::Arm;
use crate::config::RunConfig;
use crate::mj::{Camera, GlBackend, Renderer};
use crate::output::plot::PlotSeries;
use crate::output::summary::{file_name, Parameters, StageTimes, Summary};
use crate::output::{self, MetricsCsv};
use crate::render::{frame_the_motion, render_frames, RenderJob, RenderTimes};
use crate::sim::{self, FrameState, Metrics, Observer, Tick};
use crate::Error;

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

/// Runs `cfg` and writes the run folder.
///
/// Everything that can fail on bad input or a missing capability (model, names, start pose,
/// camera, GL context, plot font) is settled before the run folder is created. The loop then
/// streams `metrics.csv` into it, so memory does not grow with the run's length; a run that
/// fails after that (an unstable simulation, a full disk) removes the folder again if it made
/// it. Only an interrupted render keeps it, for the frames it finished.
pub fn run(cfg: &RunConfig) -> Result<RunReport, Error> {
    let started = Instant::now();
    let mut arm = Arm::load(&cfg.arm)?;
    let setup = arm.setup(&cfg.trajectory)?;
    if cfg.verbose {
        eprintln!("simrun: starting from {}", setup.start_from);
    }
    let (trajectory, start) = (&setup.trajectory, &setup.start);
    let mut params = cfg.params.clone();
    if cfg.posture {
        params.posture = Some(arm.posture_target("--posture")?);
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
    }
    let motors = arm.servos.iter().any(|s| s.motor_gain.is_some());
    let rates = sim::rate_limits(&arm.servos, &cfg.params)?;
    let Arm { model, ee, .. } = arm;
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
    if cfg.verbose && !dir.stale.is_empty() {
        eprintln!(
            "simrun: removed {} unfinished file(s) an earlier, killed run left in {}",
            dir.stale.len(),
            dir.path().display()
        );
    }
    let mut observer = RunObserver {
        csv: MetricsCsv::create(&dir.path().join("metrics.csv"))?,
        plot: PlotSeries::new(sim::tick_count(params.duration, model.timestep()) + 1),
        frames: renderer.is_some().then(Vec::new),
    };
    let t = Instant::now();
    let metrics = sim::simulate_with(&model, trajectory, ee, start, &params, &mut observer)?;
    let simulate_s = t.elapsed().as_secs_f64();
    let RunObserver { csv, plot, frames } = observer;
    let frames = frames.unwrap_or_default();

    let mut times = StageTimes {
        load_s,
        simulate_s,
        ..StageTimes::default()
    };
    let (mut gif, mut mp4, mut backend) = (None, None, None);
    if let Some(mut renderer) = renderer {
        let camera = match fixed_camera {
            Some(id) => Camera::Fixed(id),
            None => frame_the_motion(&model, &frames, &cfg.camera),
        };
        renderer.set_camera(&camera);
        let gif_path = dir.path().join(format!("{}.gif", cfg.trajectory.name));
        let mp4_path = cfg
            .mp4
            .then(|| dir.path().join(format!("{}.mp4", cfg.trajectory.name)));
        let job = RenderJob {
            dir: dir.path(),
            gif: &gif_path,
            mp4: mp4_path.as_deref(),
            fps: params.fps,
            duration: sim::simulated_duration(params.duration, model.timestep()),
            overlay: cfg.overlay,
            progress: !cfg.quiet,
        };
        let mut render_times = RenderTimes::default();
        let result = render_frames(&job, renderer, ee, &frames, &mut render_times);
        times.render_s = render_times.render_s;
        times.png_s = render_times.png_s;
        times.gif_s = render_times.gif_s;
        times.mp4_s = render_times.mp4_s;
        match result {
            Ok(b) => backend = Some(b),
            Err(e @ Error::Interrupted(_)) => {
                dir.keep();
                return Err(e);
            }
            Err(e) => return Err(e),
        }
        gif = Some(gif_path);
        mp4 = mp4_path;
    }
    csv.finish()?;
    let title = format!(
        "simrun: {} ({} controller, {} steps)",
        cfg.trajectory.name,
        params.controller_name(),
        params.solver.kind()
    );
    output::plot::write_plot(
        &dir.path().join("plot.png"),
        &plot.finish(),
        params.tol,
        &title,
    )?;
    times.total_s = started.elapsed().as_secs_f64();
    let summary = Summary {
        simrun_version: env!("CARGO_PKG_VERSION"),
        mujoco_version: crate::mj::version_text(crate::mj::library_version()),
        parameters: parameters(
            motors,
            &rates,
            cfg,
            trajectory,
            &params,
            model.timestep(),
            backend,
        ),
        metrics: metrics.clone(),
        frames: frames.len(),
        gif: file_name(gif.as_ref()),
        mp4: file_name(mp4.as_ref()),
        plot: "plot.png",
        wall_time: times.clone(),
    };
    summary.write(&dir.path().join("summary.json"))?;
    Ok(RunReport {
        dir: dir.keep(),
        metrics,
        frames: frames.len(),
        times,
        backend,
        gif,
    })
}

/// The run's parameters as the summary records them; `params` are the loop's, with the
/// posture resolved.
fn parameters(
    motors: bool,
    rates: &sim::RateLimits,
    cfg: &RunConfig,
    trajectory: &crate::traj::Trajectory,
    params: &sim::LoopParams,
    timestep_s: f64,
    backend: Option<GlBackend>,
) -> Parameters {
    Parameters {
        trajectory: trajectory.name.clone(),
        path: trajectory.path.clone(),
        model: cfg.arm.model.describe(),
        body: cfg.arm.body.clone(),
        site: cfg.arm.site.clone(),
        solver: params.solver.kind(),
        orientation: trajectory.orientation.map(|q| crate::kin::wxyz(&q)),
        rotation_weight: params.rotation_weight,
        max_joint_vel: rates.velocity.clone(),
        max_joint_acc: rates.acceleration.clone(),
        posture_gain: cfg.posture.then_some(params.posture_gain),
        controller: params.controller_name(),
        step_size: params.solver.step_size(),
        damping: params.solver.damping(),
        tol: params.tol,
        updates_per_tick: params.updates_per_tick,
        bandwidth: (motors || params.options.computed_torque)
            .then(|| params.effective_bandwidth(timestep_s)),
        duration_s: sim::simulated_duration(params.duration, timestep_s),
        timestep_s,
        fps: params.fps,
        width: cfg.width,
        height: cfg.height,
        gl: backend.map(|b| b.to_string()),
        camera: cfg.camera.name.clone(),
        overlay: cfg.overlay,
    }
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
