//! Turns parsed command-line arguments into a validated [`RunConfig`]: every number, size,
//! name and path is checked here, once, before anything is simulated or written.

use std::path::PathBuf;

use crate::cli::{ArmArgs, ControllerArg, GlArg, RunArgs, SolverArg};
use crate::ik::SolverKind;
use crate::mj::GlRequest;
use crate::sim::{Controller, LoopParams};
use crate::traj::Trajectory;
use crate::Error;

/// Largest frame side simrun renders (pixels).
pub const MAX_FRAME_SIDE: u32 = 4096;

/// The values a numeric option accepts: finite, at most `max`, and at least `min` (above it
/// when `above_min`). Every numeric option of a run, a sweep and `simrun solve` is checked
/// against one of the constants below, so the limits live in one place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The option, as the user typed it.
    pub flag: &'static str,
    /// Lowest value.
    pub min: f64,
    /// Whether `min` itself is refused.
    pub above_min: bool,
    /// Highest value.
    pub max: f64,
}

impl Bounds {
    const fn new(flag: &'static str, min: f64, above_min: bool, max: f64) -> Bounds {
        Bounds {
            flag,
            min,
            above_min,
            max,
        }
    }

    /// `v` if it is within bounds, else an error that names the option and the range.
    pub fn check(&self, v: f64) -> Result<f64, Error> {
        let low_ok = if self.above_min {
            v > self.min
        } else {
            v >= self.min
        };
        if v.is_finite() && low_ok && v <= self.max {
            return Ok(v);
        }
        let open = if self.above_min { "(" } else { "[" };
        Err(Error::Config(format!(
            "{} must be a number in {open}{}, {}], got {}",
            self.flag,
            show(self.min),
            show(self.max),
            show(v)
        )))
    }
}

/// IK step size α: above 2 every update overshoots by more than it corrects.
pub const STEP_SIZE: Bounds = Bounds::new("--step-size", 0.0, true, 2.0);
/// LM damping λ (m²): 0 is Gauss-Newton; beyond 1000 the arm barely moves.
pub const DAMPING: Bounds = Bounds::new("--damping", 0.0, false, 1e3);
/// Tolerance (m, and rad for `simrun solve`); the arm reaches about 1 m.
pub const TOL: Bounds = Bounds::new("--tol", 0.0, true, 1.0);
/// Metres per radian of orientation error.
pub const ROTATION_WEIGHT: Bounds = Bounds::new("--rotation-weight", 0.0, true, 100.0);
/// Cap on a joint target's change per tick (rad).
pub const MAX_JOINT_STEP: Bounds = Bounds::new("--max-joint-step", 0.0, true, 3.0);
/// Nullspace posture gain per update.
pub const POSTURE_GAIN: Bounds = Bounds::new("--posture-gain", 0.0, false, 1.0);
/// Run length (s of simulated time): at most an hour.
pub const DURATION: Bounds = Bounds::new("--duration", 0.0, true, 3600.0);
/// Frame rate (Hz of simulated time).
pub const FPS: Bounds = Bounds::new("--fps", 0.0, true, 240.0);
/// Free camera azimuth (deg).
pub const AZIMUTH: Bounds = Bounds::new("--azimuth", -360.0, false, 360.0);
/// Free camera elevation (deg).
pub const ELEVATION: Bounds = Bounds::new("--elevation", -90.0, false, 90.0);
/// Free camera distance (m).
pub const DISTANCE: Bounds = Bounds::new("--distance", 0.0, true, 100.0);
/// A coordinate of a point (m), for `--goal` and `--lookat`. A goal out of reach is a valid run (the
/// arm stretches toward it); a kilometre away is a typo.
pub const COORDINATE: Bounds = Bounds::new("a coordinate", -1e3, false, 1e3);
/// `simrun solve`'s time budget per target (ms).
pub const BUDGET_MS: Bounds = Bounds::new("--budget-ms", 0.0, true, 3.6e6);

/// A number as an error message shows it: short, also when huge or tiny.
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// How frames are framed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraSpec {
    /// A camera of the model, by name.
    pub name: Option<String>,
    /// Free camera azimuth (deg).
    pub azimuth: Option<f64>,
    /// Free camera elevation (deg).
    pub elevation: Option<f64>,
    /// Free camera distance (m).
    pub distance: Option<f64>,
    /// Free camera target (m).
    pub lookat: Option<[f64; 3]>,
}

/// Where the model comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSource {
    /// The UR5e shipped inside the binary (`models/ur5e.xml`).
    Builtin,
    /// An MJCF file.
    File(PathBuf),
}

/// Text of the built-in model.
pub const BUILTIN_MODEL: &str = include_str!("../models/ur5e.xml");

/// Everything a run needs, validated.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Goal trajectory (with `--goal` applied).
    pub trajectory: Trajectory,
    /// The arm.
    pub model: ModelSource,
    /// End-effector body name.
    pub body: String,
    /// End-effector site name, used instead of the body when given.
    pub site: Option<String>,
    /// Pull toward the model's `home` keyframe in the nullspace.
    pub posture: bool,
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
}

impl RunConfig {
    /// Validates `cli`. `mujoco_gl` is the value of the `MUJOCO_GL` environment variable.
    pub fn from_cli(cli: &RunArgs, mujoco_gl: Option<&str>) -> Result<RunConfig, Error> {
        let step_size = STEP_SIZE.check(cli.step_size)?;
        let damping = DAMPING.check(cli.damping)?;
        let tol = TOL.check(cli.tol)?;
        if !(1..=1000).contains(&cli.updates_per_tick) {
            return Err(Error::Config(format!(
                "--updates-per-tick must be 1 to 1000, got {}",
                cli.updates_per_tick
            )));
        }
        let (width, height) = parse_size(&cli.size)?;
        let controller = match cli.controller {
            ControllerArg::Default => Controller::Default,
            ControllerArg::Blog => Controller::Blog,
        };
        let fps = FPS.check(cli.fps)?;
        let camera = CameraSpec {
            name: cli.camera.clone(),
            azimuth: cli.azimuth.map(|v| AZIMUTH.check(v)).transpose()?,
            elevation: cli.elevation.map(|v| ELEVATION.check(v)).transpose()?,
            distance: cli.distance.map(|v| DISTANCE.check(v)).transpose()?,
            lookat: cli
                .lookat
                .as_deref()
                .map(|v| parse_point("--lookat", v))
                .transpose()?,
        };
        if cli.mp4 && !cli.no_render {
            find_program("ffmpeg").ok_or_else(|| {
                Error::Setup(
                    "--mp4 needs ffmpeg: install Debian's ffmpeg (apt-get install ffmpeg)".into(),
                )
            })?;
        }
        let mut trajectory = Trajectory::find(&cli.traj)?;
        if let Some(goal) = &cli.goal {
            trajectory.set_fixed_goal(parse_point("--goal", goal)?)?;
        }
        if let Some(q) = &cli.quat {
            trajectory.orientation = Some(parse_quat("--quat", q)?);
        }
        let rotation_weight = ROTATION_WEIGHT.check(cli.rotation_weight)?;
        let max_joint_step = cli
            .max_joint_step
            .map(|v| MAX_JOINT_STEP.check(v))
            .transpose()?;
        let posture_gain = POSTURE_GAIN.check(cli.posture_gain)?;
        let duration = match cli.duration {
            Some(d) => DURATION.check(d)?,
            None => trajectory.duration.unwrap_or(4.0),
        };
        let gl = gl_request(cli.gl, mujoco_gl)?;
        check_arm(&cli.arm)?;
        Ok(RunConfig {
            trajectory,
            model: model_source(&cli.arm),
            body: cli.arm.body.clone(),
            site: cli.arm.site.clone(),
            posture: cli.posture,
            params: LoopParams {
                controller,
                options: controller.options(),
                solver: solver_kind(cli.solver),
                rotation_weight,
                max_joint_step,
                posture: None,
                posture_gain,
                step_size,
                damping,
                tol,
                updates_per_tick: cli.updates_per_tick,
                duration,
                fps,
            },
            width,
            height,
            mp4: cli.mp4,
            overlay: cli.overlay,
            camera,
            gl,
            out: cli.out.clone(),
            overwrite: cli.overwrite,
            render: !cli.no_render,
            verbose: cli.verbose,
            quiet: cli.quiet,
        })
    }
}

/// The GL backend from `--gl`, else from the `MUJOCO_GL` variable's value, else auto.
pub fn gl_request(flag: Option<GlArg>, mujoco_gl: Option<&str>) -> Result<GlRequest, Error> {
    Ok(match flag {
        Some(GlArg::Auto) => GlRequest::Auto,
        Some(GlArg::Egl) => GlRequest::Egl,
        Some(GlArg::Osmesa) => GlRequest::OsMesa,
        None => match mujoco_gl.map(str::trim).filter(|v| !v.is_empty()) {
            None => GlRequest::Auto,
            Some(v) if v.eq_ignore_ascii_case("egl") => GlRequest::Egl,
            Some(v) if v.eq_ignore_ascii_case("osmesa") => GlRequest::OsMesa,
            Some(v) if v.eq_ignore_ascii_case("auto") => GlRequest::Auto,
            Some(v) => {
                return Err(Error::Config(format!(
                    "MUJOCO_GL={v} is not supported: simrun renders headlessly with egl or osmesa"
                )))
            }
        },
    })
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

/// The model a set of arm flags names.
pub fn model_source(arm: &ArmArgs) -> ModelSource {
    arm.model
        .clone()
        .map_or(ModelSource::Builtin, ModelSource::File)
}

/// Names must not be empty.
pub fn check_arm(arm: &ArmArgs) -> Result<(), Error> {
    if arm.body.is_empty() {
        return Err(Error::Config("--body needs a body name".into()));
    }
    if arm.site.as_deref() == Some("") {
        return Err(Error::Config("--site needs a site name".into()));
    }
    Ok(())
}

/// `--solver` as the IK module's kind.
pub fn solver_kind(arg: SolverArg) -> SolverKind {
    match arg {
        SolverArg::Lm => SolverKind::Lm,
        SolverArg::Gn => SolverKind::Gn,
        SolverArg::Gd => SolverKind::Gd,
    }
}

/// Checks that `v` is finite.
pub fn finite(flag: &str, v: f64) -> Result<f64, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::Config(format!(
            "{flag} must be a finite number, got {v}"
        )))
    }
}

/// Parses `WxH`, each side 1 to [`MAX_FRAME_SIDE`].
pub fn parse_size(text: &str) -> Result<(u32, u32), Error> {
    let bad = || Error::Config(format!("--size must look like 640x480, got {text:?}"));
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 || w > MAX_FRAME_SIDE || h > MAX_FRAME_SIDE {
        return Err(Error::Config(format!(
            "--size {w}x{h} is out of range: each side must be 1 to {MAX_FRAME_SIDE} pixels"
        )));
    }
    Ok((w, h))
}

/// Parses comma-separated finite numbers; `expect` says what was wanted (when `count` is set).
pub fn parse_list(
    flag: &str,
    text: &str,
    count: Option<usize>,
    expect: &str,
) -> Result<Vec<f64>, Error> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if count.is_some_and(|n| parts.len() != n) {
        return Err(Error::Config(format!(
            "{flag} needs {expect}, got {text:?}"
        )));
    }
    parts
        .iter()
        .map(|part| {
            let v: f64 = part
                .parse()
                .map_err(|_| Error::Config(format!("{flag}: {part:?} is not a number")))?;
            finite(flag, v)
        })
        .collect()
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
        Some(c) => Err(Error::Config(format!(
            "{flag} coordinates must be within ±{} m, got {}",
            show(COORDINATE.max),
            show(*c)
        ))),
        None => Ok(v),
    }
}

/// Parses `w,x,y,z` into a unit quaternion (scalar first).
pub fn parse_quat(flag: &str, text: &str) -> Result<nalgebra::UnitQuaternion<f64>, Error> {
    let v = parse_list(flag, text, Some(4), "a quaternion w,x,y,z (scalar first)")?;
    crate::ik::quaternion_wxyz([v[0], v[1], v[2], v[3]])
        .map_err(|e| Error::Config(format!("{flag}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        assert_eq!(parse_size("640x480").unwrap(), (640, 480));
        assert!(parse_size("0x480").is_err());
        assert!(parse_size("100000x100000").is_err());
        assert!(parse_size("640").is_err());
        assert!(parse_size("-1x5").is_err());
    }

    #[test]
    fn vectors() {
        assert_eq!(
            parse_vec3("--goal", "0.4, 0.2,0.5").unwrap(),
            [0.4, 0.2, 0.5]
        );
        assert!(parse_vec3("--goal", "1,2").is_err());
        assert!(parse_vec3("--goal", "1,nan,2").is_err());
        assert!(parse_vec3("--goal", "1,inf,2").is_err());
        assert!(parse_vec3("--goal", "1,a,2").is_err());
    }
}
