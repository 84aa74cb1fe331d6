//! One run end to end: load the arm, simulate, render, encode, write the run folder.

use std::path::PathBuf;
use std::time::Instant;

use crate::arm::Arm;
use crate::config::RunConfig;
use crate::mj::{Camera, GlBackend, Renderer};
use crate::output::plot::{JointAxis, JointSeries, PlotSeries};
use crate::output::report::{self as page, Animation, JointRow, ModelInfo, Parameter, Source};
use crate::output::summary::{file_name, Parameters, StageTimes, Summary};
use crate::output::{self, MetricsCsv};
use crate::render::{frame_the_motion, render_frames, RenderJob, RenderTimes};
use crate::sim::{self, FrameState, Metrics, Observer, Tick};
use crate::{Error, Stop};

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
pub fn run(cfg: &RunConfig, stop: &Stop) -> Result<RunReport, Error> {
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
    let joint_axes = joint_axes(&arm.servos);
    let model_info = model_info(cfg, &arm, &setup);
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
        joints: JointSeries::new(
            sim::tick_count(params.duration, model.timestep()) + 1,
            joint_axes.len(),
        ),
        frames: renderer.is_some().then(Vec::new),
    };
    let t = Instant::now();
    let metrics = sim::simulate_with(&model, trajectory, ee, start, &params, &mut observer, stop)?;
    let simulate_s = t.elapsed().as_secs_f64();
    let RunObserver {
        csv,
        plot,
        joints,
        frames,
    } = observer;
    let frames = frames.unwrap_or_default();

    let mut times = StageTimes {
        load_s,
        simulate_s,
        ..StageTimes::default()
    };
    let (mut gif, mut mp4, mut backend, mut gl_renderer) = (None, None, None, None);
    if let Some(mut renderer) = renderer {
        gl_renderer = Some(renderer.gl_renderer().to_string());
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
            stop,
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
    let plot = plot.finish();
    output::plot::write_plot(&dir.path().join("plot.png"), &plot, params.tol, &title)?;
    times.total_s = started.elapsed().as_secs_f64();
    let mut summary = Summary {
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
    if cfg.report {
        let t = Instant::now();
        let animation = match (&summary.gif, &summary.mp4) {
            (Some(gif), Some(mp4)) => Some(Animation::Mp4 {
                mp4: mp4.clone(),
                gif: gif.clone(),
            }),
            (Some(gif), None) => Some(Animation::Gif(gif.clone())),
            _ => None,
        };
        let charts = page::RunCharts {
            error: output::plot::error_svg(&plot, params.tol)?,
            paths: output::plot::paths_svg(&plot)?,
            joints: output::plot::joint_svgs(&joints.finish(), &joint_axes)?,
        };
        let html = page::run_page(&page::RunPage {
            summary: &summary,
            animation,
            charts,
            parameters: parameter_rows(cfg, &summary.parameters, &setup.trajectory),
            model: model_info,
            gl_renderer,
            command_line: cfg.provenance.command_line.clone(),
        });
        page::write(&dir.path().join("report.html"), &html)?;
        times.report_s = t.elapsed().as_secs_f64();
        times.total_s = started.elapsed().as_secs_f64();
        summary.wall_time = times.clone();
    }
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

/// The chain joints as the report's charts label them.
fn joint_axes(servos: &[crate::drive::JointDrive]) -> Vec<JointAxis> {
    servos
        .iter()
        .map(|s| JointAxis {
            name: s.joint.clone(),
            unit: if s.hinge { "rad" } else { "m" },
            range: s.range,
            force_range: s.force_range,
        })
        .collect()
}

/// The model part of the report.
fn model_info(cfg: &RunConfig, arm: &Arm, setup: &crate::arm::Setup) -> ModelInfo {
    let start = arm.chain_q(&setup.start);
    let range = |r: Option<(f64, f64)>, unit: &str| {
        r.map_or("unlimited".to_string(), |(lo, hi)| {
            format!("{lo:.4} … {hi:.4} {unit}")
        })
    };
    let joints = arm
        .servos
        .iter()
        .zip(start)
        .map(|(s, start)| {
            let unit = if s.hinge { "rad" } else { "m" };
            let force_unit = if s.hinge { "N·m" } else { "N" };
            let kind = match s.motor_gain {
                Some(g) => format!("torque motor, gain {g}"),
                None => format!("position servo, kp {} kv {}", s.kp, s.kv),
            };
            let mut actuator = format!(
                "{} ({kind}, gear {}, force {})",
                arm.model.actuator_name(s.actuator),
                s.gear,
                range(s.force_range, force_unit)
            );
            if let Some((lo, hi)) = s.ctrl_range {
                actuator.push_str(&format!(", ctrl {lo:.4} … {hi:.4}"));
            }
            JointRow {
                name: s.joint.clone(),
                kind: if s.hinge { "hinge" } else { "slide" },
                range: range(s.range, unit),
                actuator,
                start,
            }
        })
        .collect();
    ModelInfo {
        file: cfg.arm.model.describe(),
        end_effector: match &cfg.arm.site {
            Some(site) => format!("site {site} on body {}", cfg.arm.body),
            None => format!("body {}", cfg.arm.body),
        },
        joints,
        start_from: setup.start_from.to_string(),
    }
}

/// Every parameter of the run, with where its value came from.
fn parameter_rows(
    cfg: &RunConfig,
    p: &crate::output::summary::Parameters,
    trajectory: &crate::traj::Trajectory,
) -> Vec<Parameter> {
    let given = &cfg.provenance;
    // The flag when it was given, else `otherwise`.
    let flag_or = |id: &str, flag: &'static str, otherwise: Source| {
        if given.given(id) {
            Source::Flag(flag)
        } else {
            otherwise
        }
    };
    let from = |id: &str, flag: &'static str| flag_or(id, flag, Source::Default);
    let file_if = |set: bool| {
        if set {
            Source::Trajectory
        } else {
            Source::Default
        }
    };
    // Six decimals: π shows as 3.141593, not all seventeen digits.
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{}", (x * 1e6).round() / 1e6))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let row = |name, value: String, source| Parameter {
        name,
        value,
        source,
    };
    let mut rows = vec![
        row("trajectory", p.trajectory.clone(), from("traj", "--traj")),
        row(
            "goal path",
            serde_json::to_string(&p.path).unwrap_or_default(),
            flag_or("goal", "--goal", Source::Trajectory),
        ),
        row(
            "orientation (w, x, y, z)",
            p.orientation
                .map_or("free (position only)".into(), |q| list(&q)),
            flag_or("quat", "--quat", file_if(p.orientation.is_some())),
        ),
        row(
            "duration",
            format!("{} s", p.duration_s),
            flag_or(
                "duration",
                "--duration",
                file_if(trajectory.duration.is_some()),
            ),
        ),
        row("model", p.model.clone(), from("model", "--model")),
        row("body", p.body.clone(), from("body", "--body")),
        row(
            "site",
            p.site.clone().unwrap_or("none".into()),
            from("site", "--site"),
        ),
        row("solver", p.solver.to_string(), from("solver", "--solver")),
        row(
            "controller",
            p.controller.to_string(),
            from("controller", "--controller"),
        ),
        row(
            "step size",
            p.step_size.to_string(),
            from("step_size", "--step-size"),
        ),
        row(
            "damping",
            p.damping
                .map_or("none (this solver has none)".into(), |d| d.to_string()),
            from("damping", "--damping"),
        ),
        row(
            "rotation weight",
            format!("{} m/rad", p.rotation_weight),
            from("rotation_weight", "--rotation-weight"),
        ),
        row("tol", format!("{} m", p.tol), from("tol", "--tol")),
        row(
            "IK updates per tick",
            p.updates_per_tick.to_string(),
            from("updates_per_tick", "--updates-per-tick"),
        ),
        row(
            "max joint speed",
            list(&p.max_joint_vel),
            from("max_joint_vel", "--max-joint-vel"),
        ),
        row(
            "max joint acceleration",
            list(&p.max_joint_acc),
            from("max_joint_acc", "--max-joint-acc"),
        ),
        row(
            "posture gain",
            p.posture_gain.map_or("off".into(), |g| g.to_string()),
            flag_or(
                "posture_gain",
                "--posture-gain",
                from("posture", "--posture"),
            ),
        ),
        row(
            "joint loop bandwidth",
            p.bandwidth
                .map_or("none (the servos close their own loop)".into(), |b| {
                    format!("{b} rad/s")
                }),
            from("bandwidth", "--bandwidth"),
        ),
        row(
            "physics timestep",
            format!("{} s", p.timestep_s),
            Source::Model,
        ),
        row("frame rate", format!("{} Hz", p.fps), from("fps", "--fps")),
        row(
            "frame size",
            format!("{}×{}", p.width, p.height),
            from("size", "--size"),
        ),
        row(
            "GL backend",
            p.gl.clone().unwrap_or("none".into()),
            flag_or(
                "gl",
                "--gl",
                match given.mujoco_gl.as_deref().map(str::trim) {
                    Some(v) if !v.is_empty() => Source::Environment("MUJOCO_GL"),
                    _ => Source::Default,
                },
            ),
        ),
        row(
            "camera",
            p.camera
                .clone()
                .unwrap_or("free, framed to the motion".into()),
            from("camera", "--camera"),
        ),
    ];
    let camera = &cfg.camera;
    let look_at = camera.lookat.map(|v| list(v.as_slice()));
    for (value, flag, name) in [
        (
            camera.azimuth.map(|v| format!("{v}°")),
            "--azimuth",
            "camera azimuth",
        ),
        (
            camera.elevation.map(|v| format!("{v}°")),
            "--elevation",
            "camera elevation",
        ),
        (
            camera.distance.map(|v| format!("{v} m")),
            "--distance",
            "camera distance",
        ),
        (look_at, "--lookat", "camera look-at"),
    ] {
        if let Some(value) = value {
            rows.push(row(name, value, Source::Flag(flag)));
        }
    }
    rows.push(row(
        "overlay",
        if p.overlay { "on" } else { "off" }.into(),
        from("overlay", "--overlay"),
    ));
    rows
}

/// Where a run's ticks and frames go: `metrics.csv` row by row, the thinned plot series, and
/// the frame states when rendering.
struct RunObserver {
    csv: MetricsCsv,
    plot: PlotSeries,
    joints: JointSeries,
    frames: Option<Vec<FrameState>>,
}

impl Observer for RunObserver {
    fn tick(&mut self, tick: &Tick<'_>) -> Result<(), Error> {
        self.plot.add(tick);
        self.joints.add(tick);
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
            "simrun: load {:.3} s, simulate {:.3} s, render {:.3} s, png {:.3} s, gif {:.3} s, report {:.3} s, total {:.3} s",
            t.load_s, t.simulate_s, t.render_s, t.png_s, t.gif_s, t.report_s, t.total_s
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
