//! Why a followed branch breaks, in the report's words.

use crate::world::PairReport;

/// Where a followed branch leaves the conditions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Break {
    /// Static IK did not converge at path time `t`: the branch ran into a range end (or out
    /// of reach) there.
    Unsolved {
        /// Path time (s).
        t: f64,
        /// Position error left (m).
        error: f64,
        /// The chain joint at its range end then, if one was.
        joint_at_range: Option<String>,
    },
    /// A joint moved further than its speed allows between two points: the branch flips.
    Jump {
        /// Path time (s).
        t: f64,
        /// The chain joint.
        joint: String,
        /// Its step (rad or m).
        step: f64,
    },
    /// A joint would accelerate harder than its limit allows between two points.
    TooFast {
        /// Path time (s).
        t: f64,
        /// The chain joint.
        joint: String,
        /// Its acceleration (rad/s² or m/s²).
        accel: f64,
    },
    /// A pair of the arm overlaps, or comes nearer than the loop lets it
    /// ([`Clearance::too_close`](crate::world::Clearance::too_close)).
    Overlap {
        /// Path time (s).
        t: f64,
        /// The pair.
        pair: PairReport,
    },
}

impl std::fmt::Display for Break {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Break::Unsolved {
                t,
                error,
                joint_at_range: Some(j),
            } => write!(
                f,
                "at t = {t:.2} s joint {j} is at its range end, {:.2} mm from the path",
                error * 1e3
            ),
            Break::Unsolved { t, error, .. } => write!(
                f,
                "at t = {t:.2} s static IK stays {:.2} mm from the path",
                error * 1e3
            ),
            Break::Jump { t, joint, step } => {
                write!(
                    f,
                    "at t = {t:.2} s joint {joint} jumps {step:.3} between points"
                )
            }
            Break::TooFast { t, joint, accel } => write!(
                f,
                "at t = {t:.2} s joint {joint} would accelerate at {accel:.1}, beyond its limit"
            ),
            Break::Overlap { t, pair } => {
                let [a, b] = [0, 1].map(|i| format!("{} ({})", pair.geoms[i], pair.bodies[i]));
                match pair.distance < 0.0 {
                    true => write!(
                        f,
                        "at t = {t:.2} s {a} and {b} overlap by {:.2} mm",
                        -pair.distance * 1e3
                    ),
                    false => write!(
                        f,
                        "at t = {t:.2} s {a} and {b} come within the collision margin, {:.2} mm apart",
                        pair.distance * 1e3
                    ),
                }
            }
        }
    }
}
