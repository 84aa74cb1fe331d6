//! Turns parsed command-line arguments into a validated [`RunConfig`]: every number, size,
//! name and path is checked here, once, before anything is simulated or written.

use std::path::PathBuf;

use crate::cli::{Cli, ControllerArg, GlArg};
use crate::mj::GlRequest;
use crate::sim::{Controller, LoopParams};
use crate::traj::Trajectory;
use crate::Error;

/// Largest frame side simrun renders (pixels).
pub const MAX_FRAME_SIDE: u32 = 4096;
/// Longest run simrun simulates (s of simulated time).
pub const MAX_DURATION: f64 = 3600.0;
/// GIF frame rates that divide 60 Hz into whole frames of at least 3 cs.
pub const GIF_RATES: [u32; 5] = [30, 20, 15, 12, 10];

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
    /// Loop parameters.
    pub params: LoopParams,
    /// Frame size (pixels).
    pub width: u32,
    /// Frame size (pixels).
    pub height: u32,
    /// GIF frame rate (Hz).
    pub gif_fps: u32,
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
    pub fn from_cli(cli: &Cli, mujoco_gl: Option<&str>) -> Result<RunConfig, Error> {
        let step_size = positive("--step-size", cli.step_size)?;
        let damping = finite("--damping", cli.damping)?;
        if damping < 0.0 {
            return Err(Error::Config(format!(
                "--damping must be ≥ 0, got {damping}"
            )));
        }
        let tol = positive("--tol", cli.tol)?;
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
        if !GIF_RATES.contains(&cli.gif_fps) {
            return Err(Error::Config(format!(
                "--gif-fps must be one of {} (whole centisecond delays of at least 3 cs), got {}",
                GIF_RATES.map(|r| r.to_string()).join(", "),
                cli.gif_fps
            )));
        }
        let mut trajectory = Trajectory::find(&cli.traj)?;
        if let Some(goal) = &cli.goal {
            trajectory.set_fixed_goal(parse_vec3("--goal", goal)?)?;
        }
        let duration = match cli.duration {
            Some(d) => positive("--duration", d)?,
            None => trajectory.duration.unwrap_or(4.0),
        };
        if duration > MAX_DURATION {
            return Err(Error::Config(format!(
                "--duration {duration} s is over the limit of {MAX_DURATION} s"
            )));
        }
        let gl = match cli.gl {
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
        };
        if cli.body.is_empty() {
            return Err(Error::Config("--body needs a body name".into()));
        }
        Ok(RunConfig {
            trajectory,
            model: cli
                .model
                .clone()
                .map_or(ModelSource::Builtin, ModelSource::File),
            body: cli.body.clone(),
            params: LoopParams {
                controller,
                options: controller.options(),
                step_size,
                damping,
                tol,
                updates_per_tick: cli.updates_per_tick,
                duration,
                fps: 60.0,
            },
            width,
            height,
            gif_fps: cli.gif_fps,
            gl,
            out: cli.out.clone(),
            overwrite: cli.overwrite,
            render: !cli.no_render,
            verbose: cli.verbose,
            quiet: cli.quiet,
        })
    }
}

fn finite(flag: &str, v: f64) -> Result<f64, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::Config(format!(
            "{flag} must be a finite number, got {v}"
        )))
    }
}

fn positive(flag: &str, v: f64) -> Result<f64, Error> {
    let v = finite(flag, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(Error::Config(format!("{flag} must be > 0, got {v}")))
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

/// Parses `x,y,z` into three finite numbers.
pub fn parse_vec3(flag: &str, text: &str) -> Result<[f64; 3], Error> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(Error::Config(format!(
            "{flag} needs three comma-separated numbers x,y,z, got {text:?}"
        )));
    }
    let mut out = [0.0; 3];
    for (slot, part) in out.iter_mut().zip(&parts) {
        let v: f64 = part
            .parse()
            .map_err(|_| Error::Config(format!("{flag}: {part:?} is not a number")))?;
        *slot = finite(flag, v)?;
    }
    Ok(out)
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
