//! How a run describes itself: the parameters summary.json records, and the report's
//! parameter rows (each with its source), model and joint axes.

use crate::arm::Arm;
use crate::config::{Flag, RunConfig};
use crate::output::plot::JointAxis;
use crate::output::report::{JointRow, ModelInfo, Parameter, Source};
use crate::output::summary::Parameters;
use crate::output::summary::Placed;
use crate::sim;

/// The run's parameters as the summary records them; `params` are the loop's, with the
/// posture resolved.
pub(super) fn parameters(
    motors: bool,
    rates: &sim::RateLimits,
    cfg: &RunConfig,
    setup: &crate::arm::Setup,
    params: &sim::LoopParams,
    timestep_s: f64,
    rendered: Option<&super::Rendered>,
) -> Parameters {
    let trajectory = &setup.trajectory;
    // One task on the run's end effector is written as its path, held orientation and the
    // run's --body or --site; tasks that name their frames as a list of tasks.
    let own = match trajectory.tasks.as_slice() {
        [task] if task.frame.is_none() => Some(task),
        _ => None,
    };
    let one = own.is_some();
    Parameters {
        trajectory: trajectory.name.clone(),
        path: own.and_then(|t| t.path()).cloned(),
        tasks: match own {
            Some(_) => Vec::new(),
            None => trajectory.tasks.iter().map(Into::into).collect(),
        },
        placement: setup.placement.as_ref().map(|p| Placed {
            fitted: setup.fitted.clone(),
            ..p.into()
        }),
        model: cfg.arm.model.describe(),
        body: (one && cfg.arm.site.is_none()).then(|| cfg.arm.body.clone()),
        site: cfg.arm.site.clone().filter(|_| one),
        solver: params.solver.kind(),
        orientation: own
            .and_then(|t| t.orientation)
            .map(|q| crate::kin::wxyz(&q)),
        rotation_weight: params.rotation_weight,
        max_joint_vel: rates.velocity.clone(),
        max_joint_acc: rates.acceleration.clone(),
        collision: params
            .avoidance
            .map(|a| crate::output::summary::CollisionParameters {
                margin: a.margin,
                gain: a.gain,
            }),
        posture_gain: cfg.posture,
        controller: params.controller_name(),
        step_size: params.solver.step_size(),
        damping: params.solver.damping(),
        tol: params.tol,
        rot_tol: trajectory.holds_orientation().then_some(params.rot_tol),
        updates_per_tick: params.updates_per_tick,
        bandwidth: (motors || params.options.computed_torque)
            .then(|| params.effective_bandwidth(timestep_s)),
        duration_s: sim::simulated_duration(params.duration, timestep_s),
        timestep_s,
        fps: params.fps,
        width: cfg.width,
        height: cfg.height,
        gl: rendered.map(|r| r.backend.to_string()),
        gl_renderer: rendered.map(|r| r.gl_renderer.clone()),
        gpu: rendered.map(|r| r.hardware),
        render_threads: rendered.map(|r| r.threads),
        multisamples: rendered.map(|_| cfg.offsamples),
        camera: cfg.camera.name.clone(),
        overlay: cfg.overlay,
    }
}

/// The chain joints as the report's charts label them.
pub(super) fn joint_axes(servos: &[crate::drive::JointDrive]) -> Vec<JointAxis> {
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
pub(super) fn model_info(cfg: &RunConfig, arm: &Arm, setup: &crate::arm::Setup) -> ModelInfo {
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
        end_effector: arm.describe_end_effector(),
        joints,
        start_from: setup.start_from.to_string(),
    }
}

/// Each of the report's parameters with its value and where the value came from.
pub(super) fn parameter_rows(
    cfg: &RunConfig,
    p: &crate::output::summary::Parameters,
    trajectory: &crate::traj::Trajectory,
) -> Vec<Parameter> {
    let sources = Sources {
        given: &cfg.provenance,
        trajectory,
    };
    let mut rows = goal_rows(&sources, p);
    rows.extend(loop_rows(&sources, p));
    rows.extend(view_rows(&sources, cfg, p));
    rows
}

/// Where a parameter's value came from: a flag, the trajectory file, `MUJOCO_GL`, the model
/// or the default.
struct Sources<'a> {
    given: &'a crate::config::Provenance,
    trajectory: &'a crate::traj::Trajectory,
}

impl Sources<'_> {
    /// `flag` when it was given, else `otherwise`.
    fn flag_or(&self, flag: Flag, otherwise: Source) -> Source {
        if self.given.given(flag) {
            Source::Flag(flag.name())
        } else {
            otherwise
        }
    }

    /// `flag` when it was given, else the default.
    fn from(&self, flag: Flag) -> Source {
        self.flag_or(flag, Source::Default)
    }

    /// `flag` when it was given, else the trajectory file when it sets the value.
    fn flag_or_file(&self, flag: Flag, in_file: bool) -> Source {
        self.flag_or(
            flag,
            if in_file {
                Source::Trajectory
            } else {
                Source::Default
            },
        )
    }
}

fn row(name: &'static str, value: String, source: Source) -> Parameter {
    Parameter {
        name,
        value,
        source,
    }
}

/// Numbers to six decimals: π shows as 3.141593, not all seventeen digits.
fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{}", (x * 1e6).round() / 1e6))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The goal and the arm.
fn goal_rows(s: &Sources<'_>, p: &crate::output::summary::Parameters) -> Vec<Parameter> {
    let mut rows = vec![row("trajectory", p.trajectory.clone(), s.from(Flag::Traj))];
    // A built-in path placed on another arm, or kept where it is by --place none.
    if p.placement.is_some() || s.given.given(Flag::Place) {
        let how = match &p.placement {
            Some(placed) => format!(
                "carried over from the UR5e: scale {:.3}, turned {:.1}°{}",
                placed.scale,
                placed.yaw_rad.to_degrees(),
                placed
                    .fitted
                    .as_ref()
                    .map_or(String::new(), |f| format!("; {f}"))
            ),
            None => "as written, in world coordinates".into(),
        };
        rows.push(row("placement", how, s.from(Flag::Place)));
    }
    rows.extend([
        match p.path.as_ref() {
            Some(path) => row(
                "goal path",
                serde_json::to_string(path).unwrap_or_default(),
                s.flag_or(Flag::Goal, Source::Trajectory),
            ),
            None => row(
                "tasks",
                (p.tasks.iter().map(|t| t.describe()))
                    .collect::<Vec<_>>()
                    .join("; "),
                Source::Trajectory,
            ),
        },
        row(
            "orientation (w, x, y, z)",
            p.orientation
                .map_or("free (position only)".into(), |q| list(&q)),
            s.flag_or_file(Flag::Quat, p.orientation.is_some()),
        ),
        row(
            "duration",
            format!("{} s", p.duration_s),
            s.flag_or_file(Flag::Duration, s.trajectory.duration.is_some()),
        ),
        row("model", p.model.clone(), s.from(Flag::Model)),
        row(
            "body",
            p.body.clone().unwrap_or(match p.tasks.is_empty() {
                true => "none (the site is steered)".into(),
                false => "none (each task names its frame)".into(),
            }),
            s.from(Flag::Body),
        ),
        row(
            "site",
            p.site.clone().unwrap_or("none".into()),
            s.from(Flag::Site),
        ),
    ]);
    rows
}

/// The controller and the solver.
fn loop_rows(s: &Sources<'_>, p: &crate::output::summary::Parameters) -> Vec<Parameter> {
    vec![
        row("solver", p.solver.to_string(), s.from(Flag::Solver)),
        row(
            "controller",
            p.controller.to_string(),
            s.from(Flag::Controller),
        ),
        row("step size", p.step_size.to_string(), s.from(Flag::StepSize)),
        row(
            "damping",
            p.damping
                .map_or("none (this solver has none)".into(), |d| d.to_string()),
            s.from(Flag::Damping),
        ),
        row(
            "rotation weight",
            format!("{} m/rad", p.rotation_weight),
            s.from(Flag::RotationWeight),
        ),
        row("tol", format!("{} m", p.tol), s.from(Flag::Tol)),
        row(
            "IK updates per tick",
            p.updates_per_tick.to_string(),
            s.from(Flag::UpdatesPerTick),
        ),
        row(
            "max joint speed",
            list(&p.max_joint_vel),
            s.from(Flag::MaxJointVel),
        ),
        row(
            "max joint acceleration",
            list(&p.max_joint_acc),
            s.from(Flag::MaxJointAcc),
        ),
        row(
            "posture gain",
            p.posture_gain.map_or("off".into(), |g| g.to_string()),
            s.flag_or(Flag::PostureGain, s.from(Flag::Posture)),
        ),
        row(
            "joint loop bandwidth",
            p.bandwidth
                .map_or("none (the servos close their own loop)".into(), |b| {
                    format!("{b} rad/s")
                }),
            s.from(Flag::Bandwidth),
        ),
        row(
            "collision margin",
            p.collision
                .as_ref()
                .map_or("off (--no-collision)".into(), |c| format!("{} m", c.margin)),
            s.flag_or(Flag::CollisionMargin, s.from(Flag::NoCollision)),
        ),
        row(
            "collision gain",
            p.collision
                .as_ref()
                .map_or("off (--no-collision)".into(), |c| format!("{} 1/s", c.gain)),
            s.flag_or(Flag::CollisionGain, s.from(Flag::NoCollision)),
        ),
        row(
            "physics timestep",
            format!("{} s", p.timestep_s),
            Source::Model,
        ),
    ]
}

/// Frames, GL and the camera.
fn view_rows(
    s: &Sources<'_>,
    cfg: &RunConfig,
    p: &crate::output::summary::Parameters,
) -> Vec<Parameter> {
    let environment = match s.given.mujoco_gl.as_deref().map(str::trim) {
        Some(v) if !v.is_empty() => Source::Environment("MUJOCO_GL"),
        _ => Source::Default,
    };
    let mut rows = vec![
        row("frame rate", format!("{} Hz", p.fps), s.from(Flag::Fps)),
        row(
            "frame size",
            format!("{}×{}", p.width, p.height),
            s.from(Flag::Size),
        ),
        row(
            "GL backend",
            p.gl.clone().unwrap_or("none".into()),
            s.flag_or(Flag::Gl, environment),
        ),
        row(
            "camera",
            p.camera
                .clone()
                .unwrap_or("free, framed to the motion".into()),
            s.from(Flag::Camera),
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
        s.from(Flag::Overlay),
    ));
    rows
}
