//! What the controller is asked to do: the named presets, the switchable ingredients of an
//! update, and the part of the loop's parameters the update reads.

use super::RateLimits;

/// A named preset of [`LoopOptions`]: what `--controller` chooses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Kinematic target solve + velocity feed-forward + gravity compensation. Solves for the
    /// joint *targets* kinematically: the IK update is applied to the target configuration
    /// itself (its own forward kinematics, warm-started from the last tick), the target
    /// velocity is fed forward through the servo (`ctrl = target + kv/kp · q̇_target`), and
    /// gravity and Coriolis forces are cancelled through each joint's actuator. Keeps refining
    /// below `tol`; there `tol` only marks success in the metrics.
    Default,
    /// The blog's loop: Jacobian at the goal, targets from measured q, no update below tol,
    /// no compensation. It sags under gravity.
    Blog,
}

impl Preset {
    /// Every preset, in the order `--help` lists them.
    pub(crate) const ALL: [Preset; 2] = [Preset::Default, Preset::Blog];

    /// The name users type: `default` or `blog`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Default => "default",
            Preset::Blog => "blog",
        }
    }

    /// What `--help` says of the preset.
    pub fn help(self) -> &'static str {
        match self {
            Preset::Default => "kinematic targets, feed-forward, computed torque, gravity compensation",
            Preset::Blog => "the blog's loop: Jacobian at the goal, targets from the measured arm, no compensation",
        }
    }

    /// The options this preset stands for.
    pub fn options(self) -> LoopOptions {
        match self {
            Preset::Default => LoopOptions {
                jacobian_at_goal: false,
                kinematic_targets: true,
                gravity_compensation: true,
                velocity_feedforward: true,
                acceleration_feedforward: true,
                computed_torque: true,
                implicit_inertia: true,
                singularity_damping: true,
                hold_below_tol: false,
                friction_feedforward: true,
            },
            Preset::Blog => LoopOptions {
                jacobian_at_goal: true,
                kinematic_targets: false,
                gravity_compensation: false,
                velocity_feedforward: false,
                acceleration_feedforward: false,
                computed_torque: false,
                implicit_inertia: false,
                singularity_damping: false,
                hold_below_tol: true,
                friction_feedforward: false,
            },
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a preset.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller {0:?} (default, blog)")]
pub struct UnknownPreset(pub String);

impl std::str::FromStr for Preset {
    type Err = UnknownPreset;
    fn from_str(s: &str) -> Result<Preset, UnknownPreset> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| UnknownPreset(s.to_string()))
    }
}

/// The ingredients of a closed-loop update, each switchable so its effect can be measured
/// (`cargo run --release --example controller_study`). [`Preset`] names two presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LoopOptions {
    /// Take the Jacobian at the goal point instead of at the end effector (the blog's choice).
    pub jacobian_at_goal: bool,
    /// Apply the IK update to the target configuration itself, using the target's own
    /// forward kinematics warm-started from the last tick, instead of to the measured q.
    pub kinematic_targets: bool,
    /// Cancel gravity, Coriolis and passive forces through each chain joint's own actuator
    /// (within its force range).
    pub gravity_compensation: bool,
    /// Feed the targets' velocity forward: through the servo (`ctrl = target + kv/kp ·
    /// q̇_target`), or into the joint loop of [`LoopOptions::computed_torque`].
    pub velocity_feedforward: bool,
    /// Feed the targets' acceleration forward as the torque `M_eff · q̈_target`, through the
    /// mass matrix (armature included).
    pub acceleration_feedforward: bool,
    /// Close each joint's loop in simrun at `--bandwidth` instead of living with the servo's
    /// own pole: the servo is sent the input that makes it apply `τ = M_eff (q̈_t + 2ω(q̇_t −
    /// q̇) + ω²(q_t − q))`. A torque motor is always driven this way (it has no loop of its own).
    pub computed_torque: bool,
    /// Take `M_eff = M + dt·D`, the inertia the integrator gives the arm when it treats the
    /// damping `D` (joint damping, the servo's `kv`) implicitly; plain `M` without.
    pub implicit_inertia: bool,
    /// Damping that grows as the arm nears a singularity, from the smallest singular value of
    /// the Jacobian (see [`super::singularity_damping`]), on top of the solver's own.
    pub singularity_damping: bool,
    /// Leave the targets alone while ‖error‖ < tol (the blog's choice).
    pub hold_below_tol: bool,
    /// Feed forward the force the joints' dry friction (`frictionloss`) will take this tick,
    /// as MuJoCo's soft friction constraint takes it ([`crate::drive::DryFriction::force`]).
    pub friction_feedforward: bool,
}

impl LoopOptions {
    /// The preset these options are, if any.
    pub fn preset(&self) -> Option<Preset> {
        Preset::ALL.into_iter().find(|c| c.options() == *self)
    }
}

impl Default for LoopOptions {
    fn default() -> LoopOptions {
        Preset::Default.options()
    }
}

/// What shapes the target update besides the state: the part of the loop's parameters it reads.
#[derive(Debug, Clone, Copy)]
pub struct UpdateLaw<'a> {
    /// The update's ingredients.
    pub options: LoopOptions,
    /// Metres per radian when the goal has an orientation.
    pub rotation_weight: f64,
    /// Error (m) below which the blog holds its targets.
    pub tol: f64,
    /// IK updates per tick, with kinematic targets (one otherwise).
    pub updates_per_tick: u32,
    /// Physics timestep (s).
    pub dt: f64,
    /// Velocity and acceleration limits of the joint targets, one per chain joint.
    pub rates: &'a RateLimits,
    /// Posture pulled toward in the nullspace (chain coordinates).
    pub posture: Option<&'a crate::sim::Posture>,
    /// How the targets keep clear of the world; `None` for not at all.
    pub avoidance: Option<super::Avoidance>,
}

impl UpdateLaw<'_> {
    /// IK updates this tick: `updates_per_tick` with kinematic targets, one from the measured
    /// arm. Every rule that spreads a per-tick budget over the updates divides by this.
    pub fn updates(&self) -> u32 {
        if self.options.kinematic_targets {
            self.updates_per_tick
        } else {
            1
        }
    }
}
