//! The closed loop's parameters, their defaults and the per-joint limits they resolve to.

use super::approach::ApproachMode;
use super::control::{Avoidance, LoopOptions, Preset, RateLimits, UpdateLaw};
use crate::drive::JointDrive;
use crate::ik::SolverOptions;
use crate::Error;

/// Parameters of the closed loop; `LoopParams::default()` gives the defaults each field names.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopParams {
    /// What the update does; [`Preset`] names the presets. Default: `Preset::Default`.
    pub options: LoopOptions,
    /// The IK step and its options (step size α: too small lags, too large overshoots near
    /// singularities; LM's damping λ in m²: too little gives huge steps near singular poses,
    /// too much slow convergence). Default LM, α 0.5, λ 0.15.
    pub solver: SolverOptions,
    /// Error (m) counted as reached; the blog controller stops updating below it. Default 0.01.
    pub tol: f64,
    /// Orientation error (rad) counted as reached, for pose goals. Default 0.01.
    pub rot_tol: f64,
    /// Metres per radian when a trajectory has an orientation. Default 0.3.
    pub rotation_weight: f64,
    /// Largest speed of each joint target (rad/s, m/s for a slide); `None` for
    /// [`DEFAULT_MAX_JOINT_VEL`].
    pub max_joint_vel: Option<PerJoint>,
    /// Largest acceleration of each joint target (rad/s², m/s²); `None` for
    /// [`DEFAULT_MAX_JOINT_ACC`].
    pub max_joint_acc: Option<PerJoint>,
    /// The pull toward a posture in the directions the target leaves free; `None` for none.
    pub posture: Option<Posture>,
    /// IK updates per physics tick, with kinematic targets (one otherwise). Default 2: more
    /// track closer at a small cost each (docs/controllers.md's table has the figures).
    pub updates_per_tick: u32,
    /// Run length (s).
    pub duration: f64,
    /// Frame rate for rendering (Hz of simulated time). Default 60.
    pub fps: f64,
    /// Natural frequency ω (rad/s) of the joint loop simrun closes (through a servo with
    /// [`LoopOptions::computed_torque`], and always around a torque motor): the joint error
    /// obeys ë + 2ωė + ω²e = 0, critically damped. Default 40: higher tracks closer (the
    /// error on the circle halves as ω doubles) but the loop is explicit, so ω·timestep must
    /// stay well below 1.
    pub bandwidth: f64,
    /// How the targets keep clear of the world's geometry (`--collision-margin`,
    /// `--collision-gain`); `None` (`--no-collision`) to let the arm press into it. Default:
    /// [`Avoidance::default`].
    pub avoidance: Option<Avoidance>,
    /// How the run gets onto its path ([`ApproachMode`]). Default: plan.
    pub approach: ApproachMode,
}

/// A pull toward a posture in the directions the task leaves free (the nullspace of J).
#[derive(Debug, Clone, PartialEq)]
pub struct Posture {
    /// Where it pulls: every joint position of the model (`nq` values, rad or m) in
    /// [`LoopParams`]; the chain joints' only inside the loop.
    pub target: Vec<f64>,
    /// Rate (1/s): the speed per radian (or metre) from the target, before the cap at half
    /// the speed limit; full-turn hinges aim at the target's nearest equivalent angle.
    pub gain: f64,
}

impl Posture {
    /// The gain `--posture-gain` defaults to (1/s).
    pub const DEFAULT_GAIN: f64 = 1.0;
}

/// One value for every joint, or one per joint (chain order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same for every joint.
    All(f64),
    /// One per chain joint.
    Each(Vec<f64>),
}

impl PerJoint {
    /// The values for `n` joints; `what` names the option in the error.
    pub fn resolve(&self, n: usize, what: &str) -> Result<Vec<f64>, Error> {
        match self {
            PerJoint::All(v) => Ok(vec![*v; n]),
            PerJoint::Each(v) if v.len() == n => Ok(v.clone()),
            PerJoint::Each(v) => Err(crate::limits::Invalid::refused(what, format!(
                "{what} gives {} values; the arm has {n} joints (give one value for all, or one per joint)",
                v.len()
            ))
            .into()),
        }
    }
}

/// Largest ω·timestep of the joint loop (see [`LoopParams::effective_bandwidth`]).
pub const MAX_BANDWIDTH_TIMESTEP: f64 = 0.25;

pub use crate::limits::{DEFAULT_MAX_JOINT_ACC, DEFAULT_MAX_JOINT_VEL};

impl LoopParams {
    /// The controller preset's name, or `custom` for options that match none.
    pub(crate) fn controller_name(&self) -> &'static str {
        self.options.preset().map_or("custom", Preset::name)
    }

    /// The joint loop's natural frequency on a model stepping at `dt`: `bandwidth`, at most
    /// `MAX_BANDWIDTH_TIMESTEP / dt`. The loop is explicit (its torque is computed from the
    /// state at the start of the tick), so a coarse timestep needs a slower loop to stay
    /// stable; 40 rad/s needs dt ≤ 6 ms.
    pub fn effective_bandwidth(&self, dt: f64) -> f64 {
        self.bandwidth.min(MAX_BANDWIDTH_TIMESTEP / dt)
    }

    /// Refuses a `bandwidth` the model's timestep `dt` cannot hold: above
    /// `MAX_BANDWIDTH_TIMESTEP / dt` the explicit loop is unstable, and simrun would run with
    /// the cap instead of the number given. Runs and sweeps check a given bandwidth here;
    /// the default is capped on a coarse timestep, and the summary records the value used.
    pub(crate) fn check_bandwidth(bandwidth: f64, dt: f64) -> Result<(), Error> {
        let cap = MAX_BANDWIDTH_TIMESTEP / dt;
        if bandwidth > cap {
            return Err(crate::limits::Invalid::refused("--bandwidth", format!(
                "--bandwidth {} is above what this model's timestep allows: at most {} rad/s ({MAX_BANDWIDTH_TIMESTEP} / {} s)",
                crate::limits::show(bandwidth),
                crate::limits::show(cap),
                crate::limits::show(dt)
            ))
            .into());
        }
        Ok(())
    }

    /// The part of the parameters the update law reads.
    pub fn law<'a>(&'a self, rates: &'a RateLimits, dt: f64) -> UpdateLaw<'a> {
        UpdateLaw {
            options: self.options,
            rotation_weight: self.rotation_weight,
            tol: self.tol,
            updates_per_tick: self.updates_per_tick,
            dt,
            rates,
            posture: None,
            avoidance: self.avoidance,
        }
    }
}

impl Default for LoopParams {
    fn default() -> Self {
        LoopParams {
            options: LoopOptions::default(),
            solver: SolverOptions::default(),
            rotation_weight: 0.3,
            max_joint_vel: None,
            max_joint_acc: None,
            posture: None,
            tol: 0.01,
            rot_tol: 0.01,
            updates_per_tick: 2,
            duration: 4.0,
            fps: 60.0,
            bandwidth: 40.0,
            avoidance: Some(Avoidance::default()),
            approach: ApproachMode::Plan,
        }
    }
}

/// The chain joints' target speed and acceleration limits: from the flags, else the defaults
/// for hinges and slides.
pub fn rate_limits(servos: &[JointDrive], params: &LoopParams) -> Result<RateLimits, Error> {
    let n = servos.len();
    let default = |(hinge, slide): (f64, f64)| -> Vec<f64> {
        servos
            .iter()
            .map(|s| if s.hinge { hinge } else { slide })
            .collect()
    };
    let velocity = match &params.max_joint_vel {
        Some(v) => v.resolve(n, "--max-joint-vel")?,
        None => default(DEFAULT_MAX_JOINT_VEL),
    };
    let acceleration = match &params.max_joint_acc {
        Some(v) => v.resolve(n, "--max-joint-acc")?,
        None => default(DEFAULT_MAX_JOINT_ACC),
    };
    for (what, values) in [
        ("--max-joint-vel", &velocity),
        ("--max-joint-acc", &acceleration),
    ] {
        if let Some(v) = values.iter().find(|v| v.is_nan() || **v <= 0.0) {
            return Err(crate::limits::Invalid::refused(
                what,
                format!("{what} {v} must be above 0"),
            )
            .into());
        }
    }
    Ok(RateLimits {
        velocity,
        acceleration,
    })
}

/// Physics ticks of a run of `duration` at timestep `dt` (the loop records one more, the
/// final state).
pub fn tick_count(duration: f64, dt: f64) -> usize {
    (duration / dt).round() as usize
}

/// The time a run of `duration` actually simulates at timestep `dt`: a whole number of ticks.
pub fn simulated_duration(duration: f64, dt: f64) -> f64 {
    tick_count(duration, dt) as f64 * dt
}

/// Frames of a run: frame k at t = k/fps for every t < duration (240 for 4 s at 60 Hz).
pub fn frame_count(duration: f64, fps: f64) -> usize {
    ((duration * fps - 1e-9).floor() as usize) + 1
}
