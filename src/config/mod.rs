//! Turns parsed command-line arguments into validated configurations: every number, size,
//! name and path of a run is checked here, once, before anything is simulated or written;
//! [`sweep`] and [`solve`] do the same for their subcommands, with the same [`limits`].

pub mod solve;
pub mod sweep;

use std::path::PathBuf;

use crate::arm::{ArmSpec, ModelSource};
pub use crate::cli::Flag;
use crate::cli::{ArmArgs, GlArgs, Place, RunArgs, SolverDefaults};
use crate::ik::SolverOptions;
use crate::limits::{self, show, Invalid, COORDINATE, MAX_FRAME_SIDE};
use crate::mj::GlRequest;
use crate::render::CameraSpec;
use crate::sim::control::Avoidance;
use crate::sim::{LoopParams, PerJoint};
use crate::traj::Trajectory;
use crate::Error;

/// Everything a run needs, validated.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Goal trajectory (with `--goal` applied).
    pub trajectory: Trajectory,
    /// The arm and its end effector.
    pub arm: ArmSpec,
    /// The pull toward the model's `home` keyframe in the nullspace that `--posture` asked
    /// for: its gain (1/s). The run settles its target once the model is loaded.
    pub posture: Option<f64>,
    /// Loop parameters.
    pub params: LoopParams,
    /// Frame size (pixels).
    pub width: u32,
    /// Frame size (pixels).
    pub height: u32,
    /// Also write an MP4.
    pub mp4: bool,
    /// Draw time and error on the frames.
    pub overlay: bool,
    /// Camera choice.
    pub camera: CameraSpec,
    /// GL backend request.
    pub gl: GlRequest,
    /// GL contexts drawing frames at once.
    pub render_threads: usize,
    /// Fail unless GL draws on a hardware device.
    pub require_gpu: bool,
    /// Multisamples of the frames (0: no anti-aliasing).
    pub offsamples: u32,
    /// Explicit run folder.
    pub out: Option<PathBuf>,
    /// Replace files in a non-empty `out`.
    pub overwrite: bool,
    /// Skip rendering.
    pub render: bool,
    /// Print stage details.
    pub verbose: bool,
    /// Print nothing but errors.
    pub quiet: bool,
    /// Write `report.html`.
    pub report: bool,
    /// Where the settings came from, for the report.
    pub provenance: Provenance,
}

/// Where a run's settings came from, as its report shows them.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    /// The flags given on the command line.
    pub given: Vec<Flag>,
    /// `MUJOCO_GL`'s value, when it was set.
    pub mujoco_gl: Option<String>,
    /// The command line that reproduces the run.
    pub command_line: String,
}

impl Provenance {
    /// Whether `flag` was given on the command line.
    pub fn given(&self, flag: Flag) -> bool {
        self.given.contains(&flag)
    }
}

impl TryFrom<&RunArgs> for RunConfig {
    type Error = Error;

    /// Validates a run's flags.
    fn try_from(cli: &RunArgs) -> Result<RunConfig, Error> {
        let mut params = loop_params(cli)?;
        let (width, height) = parse_size(&cli.size)?;
        let camera = camera_spec(cli)?;
        if cli.mp4 && !cli.no_render {
            find_program("ffmpeg").ok_or_else(|| {
                Error::Setup(
                    "--mp4 needs ffmpeg: install Debian's ffmpeg (apt-get install ffmpeg)".into(),
                )
            })?;
        }
        let trajectory = trajectory(cli)?;
        let posture_gain = limits::POSTURE_GAIN.check(cli.posture_gain)?;
        params.duration = match cli.duration {
            Some(d) => limits::DURATION.check(d)?,
            None => trajectory.duration.unwrap_or(params.duration),
        };
        let gl = gl_request(&cli.gl)?;
        let render_threads = match cli.render_threads {
            Some(n) => limits::RENDER_THREADS.check_whole(n as f64)? as usize,
            None => crate::render::default_threads(),
        };
        Ok(RunConfig {
            trajectory,
            arm: arm_spec(&cli.arm)?,
            posture: cli.posture.then_some(posture_gain),
            params,
            width,
            height,
            mp4: cli.mp4,
            overlay: cli.overlay,
            camera,
            gl,
            render_threads,
            require_gpu: cli.require_gpu,
            offsamples: cli.aa.samples(),
            out: cli.out.clone(),
            overwrite: cli.overwrite,
            render: !cli.no_render,
            verbose: cli.verbose,
            quiet: cli.quiet,
            report: !cli.no_report,
            provenance: Provenance {
                given: cli.given.clone(),
                mujoco_gl: mujoco_gl(&cli.gl),
                command_line: String::new(),
            },
        })
    }
}

/// The closed loop's parameters from a run's flags, each checked against its range; the
/// duration is the default's until the trajectory is known.
fn loop_params(cli: &RunArgs) -> Result<LoopParams, Error> {
    let (ik, defaults) = (&cli.ik, SolverDefaults::run());
    let step_size = limits::STEP_SIZE.check(ik.step_size(&defaults))?;
    let damping = ik.damping.map(|d| limits::DAMPING.check(d)).transpose()?;
    let solver = SolverOptions::new(ik.solver, step_size, damping)
        .map_err(|e| Invalid::refused("--damping", e.to_string()))?;
    let tol = limits::TOL.check(ik.tol(&defaults))?;
    let rot_tol = limits::ROT_TOL.check(cli.rot_tol)?;
    let updates_per_tick = limits::UPDATES_PER_TICK.check_whole(cli.updates_per_tick as f64)?;
    let fps = limits::FPS.check(cli.fps)?;
    let rotation_weight = limits::ROTATION_WEIGHT.check(ik.rotation_weight(&defaults))?;
    if cli.max_joint_step.is_some() {
        return Err(Invalid::refused(
            "--max-joint-step",
            "--max-joint-step was replaced by --max-joint-vel (rad/s; the step per tick times the rate of ticks)",
        )
        .into());
    }
    let max_joint_vel = (cli.max_joint_vel.as_deref())
        .map(|v| per_joint("--max-joint-vel", v, limits::MAX_JOINT_VEL))
        .transpose()?;
    let max_joint_acc = (cli.max_joint_acc.as_deref())
        .map(|v| per_joint("--max-joint-acc", v, limits::MAX_JOINT_ACC))
        .transpose()?;
    Ok(LoopParams {
        options: cli.controller.options(),
        solver,
        rotation_weight,
        max_joint_vel,
        max_joint_acc,
        posture: None,
        tol,
        rot_tol,
        updates_per_tick,
        duration: LoopParams::default().duration,
        fps,
        bandwidth: limits::BANDWIDTH.check(cli.bandwidth)?,
        avoidance: match cli.no_collision {
            true => None,
            false => Some(Avoidance {
                margin: limits::COLLISION_MARGIN.check(cli.collision_margin)?,
                gain: limits::COLLISION_GAIN.check(cli.collision_gain)?,
            }),
        },
        approach: cli.approach,
    })
}

/// The camera a run's flags ask for, each value checked against its range.
fn camera_spec(cli: &RunArgs) -> Result<CameraSpec, Error> {
    Ok(CameraSpec {
        name: cli.camera.clone(),
        azimuth: cli.azimuth.map(|v| limits::AZIMUTH.check(v)).transpose()?,
        elevation: (cli.elevation)
            .map(|v| limits::ELEVATION.check(v))
            .transpose()?,
        distance: (cli.distance)
            .map(|v| limits::DISTANCE.check(v))
            .transpose()?,
        lookat: (cli.lookat.as_deref())
            .map(|v| parse_point("--lookat", v))
            .transpose()?,
    })
}

/// The trajectory `--traj` names, with `--goal` and `--quat` applied; a trajectory whose
/// tasks name their frames refuses the flags that steer one end effector.
fn trajectory(cli: &RunArgs) -> Result<Trajectory, Error> {
    let mut trajectory = Trajectory::find(&cli.traj)?;
    if cli.place == Place::None {
        // As written: what its file in trajectories/ would be.
        trajectory.builtin = false;
    }
    if trajectory.names_frames() {
        let steering = [
            (Flag::Site, "--site"),
            (Flag::Body, "--body"),
            (Flag::Goal, "--goal"),
            (Flag::Quat, "--quat"),
        ];
        if let Some((_, flag)) = steering.iter().find(|(f, _)| cli.given.contains(f)) {
            return Err(Invalid::refused(*flag, format!(
                "{flag} is for a trajectory of one end effector; {} names each task's frame and path in its [[task]] tables",
                trajectory.name
            ))
            .into());
        }
    }
    if let Some(goal) = &cli.goal {
        trajectory.set_fixed_goal(parse_point("--goal", goal)?)?;
    }
    if let Some(q) = &cli.quat {
        trajectory.set_orientation(parse_quat("--quat", q)?);
    }
    Ok(trajectory)
}

/// The GL backend `--gl` or `MUJOCO_GL` names (any case; unset or empty is auto).
pub fn gl_request(gl: &GlArgs) -> Result<GlRequest, Error> {
    Ok(match gl.backend.as_deref().map(str::trim).unwrap_or("") {
        "" => GlRequest::Auto,
        v if v.eq_ignore_ascii_case("auto") => GlRequest::Auto,
        v if v.eq_ignore_ascii_case("egl") => GlRequest::Egl,
        v if v.eq_ignore_ascii_case("osmesa") => GlRequest::OsMesa,
        v if gl.from_env => {
            return Err(Invalid::refused(
                "MUJOCO_GL",
                format!(
                    "MUJOCO_GL={v} is not supported: simrun renders headlessly with egl or osmesa"
                ),
            )
            .into())
        }
        v => {
            return Err(Invalid::refused(
                "--gl",
                format!("--gl {v:?} is not a headless backend: use auto, egl or osmesa"),
            )
            .into())
        }
    })
}

/// `MUJOCO_GL`'s value when it is what chose the backend, for a report's command line.
pub fn mujoco_gl(gl: &GlArgs) -> Option<String> {
    gl.from_env.then(|| gl.backend.clone()).flatten()
}

/// The first executable called `name` on `PATH`.
pub fn find_program(name: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(name))
            .find(|p| {
                p.metadata()
                    .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
            })
    })
}

/// The arm that `--model`, `--body` and `--site` name; names must not be empty.
pub fn arm_spec(arm: &ArmArgs) -> Result<ArmSpec, Error> {
    if arm.body.is_empty() {
        return Err(Invalid::form("--body", "a body name", "").into());
    }
    if arm.site.as_deref() == Some("") {
        return Err(Invalid::form("--site", "a site name", "").into());
    }
    Ok(ArmSpec {
        model: ModelSource::from_flag(arm.model.as_ref()),
        body: arm.body.clone(),
        site: arm.site.clone(),
    })
}

/// Parses `WxH`, each side 1 to [`MAX_FRAME_SIDE`].
pub fn parse_size(text: &str) -> Result<(u32, u32), Error> {
    let bad = || Invalid::form("--size", "WxH, like 640x480", text);
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 || w > MAX_FRAME_SIDE || h > MAX_FRAME_SIDE {
        return Err(Invalid::refused(
            "--size",
            format!(
                "--size {w}x{h} is out of range: each side must be 1 to {MAX_FRAME_SIDE} pixels"
            ),
        )
        .into());
    }
    Ok((w, h))
}

/// Parses comma-separated finite numbers ([`limits::numbers`]); `expect` says what was wanted
/// (when `count` is set).
pub fn parse_list(
    flag: &str,
    text: &str,
    count: Option<usize>,
    expect: &str,
) -> Result<Vec<f64>, Error> {
    if count.is_some_and(|n| text.split(',').count() != n) {
        return Err(Invalid::form(flag, expect, text).into());
    }
    limits::numbers(flag, text)
}

/// Parses one joint position per chain joint (`--init`, `--goal-at`), each within
/// [`limits::JOINT_POSITION`].
pub fn parse_joints(flag: &'static str, text: &str) -> Result<Vec<f64>, Error> {
    let bounds = limits::JOINT_POSITION.named(flag);
    limits::numbers(flag, text)?
        .into_iter()
        .map(|v| Ok(bounds.check(v)?))
        .collect()
}

/// Parses a per-joint option: one value for every joint, or a comma-separated value per joint,
/// each within `bounds`.
fn per_joint(flag: &str, text: &str, bounds: limits::Bounds) -> Result<PerJoint, Error> {
    let values = parse_list(flag, text, None, "")?;
    for &v in &values {
        bounds.check(v)?;
    }
    Ok(match values.as_slice() {
        [one] => PerJoint::All(*one),
        _ => PerJoint::Each(values),
    })
}

/// Parses `x,y,z` into three finite numbers.
pub fn parse_vec3(flag: &str, text: &str) -> Result<[f64; 3], Error> {
    let v = parse_list(flag, text, Some(3), "three comma-separated numbers x,y,z")?;
    Ok([v[0], v[1], v[2]])
}

/// Parses `x,y,z` into a point whose coordinates are within [`COORDINATE`] bounds.
pub fn parse_point(flag: &str, text: &str) -> Result<[f64; 3], Error> {
    let v = parse_vec3(flag, text)?;
    match v.iter().find(|c| COORDINATE.check(**c).is_err()) {
        Some(c) => Err(Invalid::refused(
            flag,
            format!(
                "{flag} coordinates must be within ±{} m, got {}",
                show(COORDINATE.max),
                show(*c)
            ),
        )
        .into()),
        None => Ok(v),
    }
}

/// Parses `w,x,y,z` into a unit quaternion (scalar first).
pub fn parse_quat(flag: &str, text: &str) -> Result<nalgebra::UnitQuaternion<f64>, Error> {
    let v = parse_list(flag, text, Some(4), "a quaternion w,x,y,z (scalar first)")?;
    crate::ik::quaternion_wxyz([v[0], v[1], v[2], v[3]])
        .map_err(|e| Invalid::refused(flag, format!("{flag}: {e}")).into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_swept_parameter_with_a_flag_is_a_flag_a_report_can_name() {
        for p in crate::sweep::PARAMS {
            assert!(
                Flag::named(p.name).is_some(),
                "--{} is swept but not a Flag",
                p.name
            );
        }
        for flag in Flag::ALL {
            assert_eq!(Flag::named(flag.name()), Some(flag));
        }
    }

    /// A run's flags, parsed as `simrun` parses them.
    fn run_args(flags: &[&str]) -> RunArgs {
        let args = std::iter::once("simrun").chain(flags.iter().copied());
        crate::cli::Cli::parse_with(crate::cli::command(), args)
            .expect("flags parse")
            .run
    }

    #[test]
    fn the_gl_backend_is_named_in_any_case_and_a_refusal_says_where_the_name_came_from() {
        let gl = |backend: Option<&str>, from_env: bool| GlArgs {
            backend: backend.map(str::to_string),
            from_env,
        };
        assert_eq!(gl_request(&gl(None, false)).unwrap(), GlRequest::Auto);
        assert_eq!(gl_request(&gl(Some(""), true)).unwrap(), GlRequest::Auto);
        assert_eq!(
            gl_request(&gl(Some(" EGL "), true)).unwrap(),
            GlRequest::Egl
        );
        assert_eq!(
            gl_request(&gl(Some("OSMesa"), false)).unwrap(),
            GlRequest::OsMesa
        );
        let from_env = gl_request(&gl(Some("glfw"), true)).unwrap_err().to_string();
        assert!(
            from_env.contains("MUJOCO_GL=glfw is not supported"),
            "{from_env}"
        );
        let from_flag = gl_request(&gl(Some("glfw"), false))
            .unwrap_err()
            .to_string();
        assert!(
            from_flag.contains("--gl \"glfw\" is not a headless backend"),
            "{from_flag}"
        );
        // Only a backend the environment chose goes in front of a report's command line.
        assert_eq!(mujoco_gl(&gl(Some("egl"), true)).as_deref(), Some("egl"));
        assert_eq!(mujoco_gl(&gl(Some("egl"), false)), None);
        let cfg = RunConfig::try_from(&run_args(&["--gl", "osmesa"])).unwrap();
        assert_eq!(
            (cfg.gl, cfg.provenance.mujoco_gl),
            (GlRequest::OsMesa, None)
        );
    }

    #[test]
    fn a_run_config_is_made_from_its_flags_alone() {
        let cfg = RunConfig::try_from(&run_args(&["--step-size", "0.25", "--no-render"])).unwrap();
        assert_eq!(cfg.params.solver.step_size(), 0.25);
        assert!(!cfg.render);
        assert!(cfg.provenance.given(Flag::StepSize));
        let e = RunConfig::try_from(&run_args(&["--step-size", "3"])).unwrap_err();
        assert_eq!(e.to_string(), "--step-size must be at most 2, got 3");
    }

    #[test]
    fn sizes() {
        assert_eq!(parse_size("640x480").unwrap(), (640, 480));
        let why = |text: &str| parse_size(text).unwrap_err().to_string();
        for text in ["0x480", "100000x100000"] {
            assert!(
                why(text).contains("each side must be 1 to 4096 pixels"),
                "{text}"
            );
        }
        for text in ["640", "-1x5"] {
            assert!(
                why(text).contains("--size needs WxH, like 640x480"),
                "{text}"
            );
        }
    }

    #[test]
    fn vectors() {
        assert_eq!(
            parse_vec3("--goal", "0.4, 0.2,0.5").unwrap(),
            [0.4, 0.2, 0.5]
        );
        let why = |text: &str| parse_vec3("--goal", text).unwrap_err().to_string();
        assert!(why("1,2").contains("--goal needs three comma-separated numbers"));
        assert!(why("1,nan,2").contains("--goal must be a finite number, got nan"));
        assert!(why("1,inf,2").contains("--goal must be a finite number, got inf"));
        assert!(why("1,a,2").contains("--goal needs a number, got \"a\""));
    }

    #[test]
    fn a_refused_input_names_its_option_as_a_value() {
        let option = |e: Error| match e {
            Error::Config(invalid) => invalid.option().map(str::to_string),
            other => panic!("not a refused input: {other}"),
        };
        let form = parse_size("640").unwrap_err();
        assert!(matches!(&form, Error::Config(Invalid::Form { given, .. }) if given == "640"));
        assert_eq!(option(form).as_deref(), Some("--size"));
        let e = RunConfig::try_from(&run_args(&["--solver", "gn", "--damping", "0.1"]));
        assert_eq!(option(e.unwrap_err()).as_deref(), Some("--damping"));
        let e = RunConfig::try_from(&run_args(&["--max-joint-step", "0.1"]));
        assert_eq!(option(e.unwrap_err()).as_deref(), Some("--max-joint-step"));
        let e = gl_request(&GlArgs {
            backend: Some("glfw".into()),
            from_env: true,
        });
        assert_eq!(option(e.unwrap_err()).as_deref(), Some("MUJOCO_GL"));
    }
}
