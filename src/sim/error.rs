//! How the closed loop fails once it runs. What it is given (a model, a trajectory, options)
//! is checked before the first tick, with the errors of those layers; what remains is the
//! simulation or the IK step breaking down on the way.

use crate::ik::IkError;

/// The closed loop broke down at simulated time `t` (s).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoopError {
    /// The differential-IK update could not be computed.
    #[error("IK step failed at t = {t:.3} s: {source}")]
    IkStep {
        /// When (s).
        t: f64,
        /// Why.
        source: IkError,
    },
    /// MuJoCo raised a warning in the step (a diverging or ill-posed simulation).
    #[error("simulation became unstable at t = {t:.3} s: MuJoCo warning: {warning}")]
    Warning {
        /// When (s).
        t: f64,
        /// MuJoCo's warning, as it names it.
        warning: String,
    },
    /// The joint state stopped being finite.
    #[error("simulation became unstable at t = {t:.3} s: joint state is no longer finite")]
    NotFinite {
        /// When (s).
        t: f64,
    },
}
