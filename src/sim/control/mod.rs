//! The controller, by concern. One tick of it:
//!
//! 1. [`target`]: the IK updates move the joint targets toward the goal ([`TargetUpdater`]),
//!    returning what they decided ([`TargetUpdate`]);
//! 2. inside that, [`redundancy`] adds the nullspace motion (posture pull, push back from
//!    range ends) and holds joints at their ranges, [`feedforward`] maps the goal's motion to
//!    the targets' velocity and acceleration, and [`rates`] keeps the step within the speed
//!    and acceleration limits;
//! 3. [`avoid`]: the step kept clear of the pairs near the arm (a QP where one would close in
//!    too fast);
//! 4. [`actuation`]: the input of each actuator from the state and the targets.
//!
//! [`options`] names what can be switched. Every step is pure (no MuJoCo inside) but the mass
//! matrix product of the actuation, which the loop supplies.

pub mod actuation;
pub mod avoid;
pub mod feedforward;
pub mod options;
pub mod rates;
pub mod redundancy;
pub mod target;

pub use actuation::{JointLoop, JointState};
pub use avoid::Avoidance;
pub use options::{LoopOptions, Preset, UnknownPreset, UpdateLaw};
pub use rates::{clamp_to_ranges, Bound, RateLimits};
pub use target::{
    singularity_damping, TargetUpdate, TargetUpdater, TaskGoals, SINGULAR_BELOW, SINGULAR_DAMPING,
};
