//! What the controller does with the joints a task leaves free, and with joints that reach the
//! ends of their ranges: the posture pull in the nullspace, the push back from the range ends
//! on a redundant arm, and holding a joint at its range while the others take over its share.

use nalgebra::{DMatrix, DVector};

use super::rates::scale_into;
use super::UpdateLaw;
use crate::ik::{IkError, Solver};

/// How close to a range's end (rad or m) a joint of a redundant arm starts being pushed back.
pub const END_MARGIN: f64 = 0.3;

/// Adds to `dq` the nullspace motion of one update at `q` with task Jacobian `jac`: the
/// posture pull (when the law has one), then the push back from the range ends `joint_ranges`
/// (on a redundant arm near one). Both are capped by `nullspace_posture`'s one rule. Returns
/// the posture pull's part, when there is one.
pub(crate) fn add_nullspace_motion(
    dq: &mut DVector<f64>,
    jac: &DMatrix<f64>,
    q: &DVector<f64>,
    law: &UpdateLaw<'_>,
    joint_ranges: &[(f64, f64)],
    hinges: &[bool],
) -> Option<DVector<f64>> {
    let pull = law.posture.map(|posture| {
        // The gain is a rate (1/s): over one update the pull covers gain · (home − q) · the
        // update's share of the tick.
        let per_update = law.dt / f64::from(law.updates().max(1));
        let toward = nearest_equivalent(&posture.target, q, joint_ranges, hinges);
        let pull = nullspace_posture(jac, q, toward.as_slice(), posture.gain * per_update, law);
        *dq += &pull;
        pull
    });
    if let Some(away) = away_from_ends(joint_ranges, q, jac.nrows()) {
        *dq += nullspace_posture(jac, q, away.as_slice(), 1.0, law);
    }
    pull
}

/// `home` as the pull should aim at it from `q`: a hinge whose range spans a full turn (or
/// more) aims at the equivalent angle nearest to where it is, inside its range, since home and
/// home + 2π are the same pose; every other joint at `home` as given.
fn nearest_equivalent(
    home: &[f64],
    q: &DVector<f64>,
    ranges: &[(f64, f64)],
    hinges: &[bool],
) -> DVector<f64> {
    use std::f64::consts::{PI, TAU};
    DVector::from_iterator(
        home.len(),
        home.iter().enumerate().map(|(k, &h)| {
            let (lo, hi) = ranges[k];
            if !hinges.get(k).copied().unwrap_or(false) || hi - lo < TAU {
                return h;
            }
            let near = q[k] + (h - q[k] + PI).rem_euclid(TAU) - PI;
            // The nearest one may lie past a range's end; the next one over is then inside.
            if near > hi {
                near - TAU
            } else if near < lo {
                near + TAU
            } else {
                near
            }
        }),
    )
}

/// For an arm with joints to spare (more joints than task rows), the configuration a joint
/// within [`END_MARGIN`] of a range's end is pushed toward: back from the end by 5% of how far
/// it is inside the margin, per update; `None` when no joint is that close, or the arm has no
/// joints to spare. Used as a posture in the nullspace, it steers the redundancy away from the
/// ends before a joint must be held there (the iiwa 14's elbow on the circle).
fn away_from_ends(ranges: &[(f64, f64)], q: &DVector<f64>, rows: usize) -> Option<DVector<f64>> {
    if q.len() <= rows {
        return None;
    }
    // The push on each joint within END_MARGIN of a range's end; most ticks have none, and
    // then nothing is allocated.
    let push = |k: usize, &(lo, hi): &(f64, f64)| {
        let margin = END_MARGIN.min(0.25 * (hi - lo));
        let (to_lo, to_hi) = (q[k] - lo, hi - q[k]);
        if to_lo < margin {
            0.05 * (margin - to_lo)
        } else if to_hi < margin {
            -0.05 * (margin - to_hi)
        } else {
            0.0
        }
    };
    if ranges.iter().enumerate().all(|(k, r)| push(k, r) == 0.0) {
        return None;
    }
    let mut away = q.clone();
    for (k, range) in ranges.iter().enumerate() {
        away[k] += push(k, range);
    }
    Some(away)
}

/// Motion toward `home` that leaves the end effector (to first order) where it is:
/// `(I − J⁺J) · gain · (home − q)`, scaled as a whole so that over a tick of
/// [`UpdateLaw::updates`] updates it moves no joint faster than half its speed limit: the
/// other half is the task's, so that the pull never slows the end effector down.
fn nullspace_posture(
    jac: &DMatrix<f64>,
    q: &DVector<f64>,
    home: &[f64],
    gain: f64,
    law: &UpdateLaw<'_>,
) -> DVector<f64> {
    let n = q.len();
    let pinv = jac
        .clone()
        .pseudo_inverse(1e-9)
        .unwrap_or_else(|_| DMatrix::zeros(n, jac.nrows()));
    let projector = DMatrix::identity(n, n) - pinv * jac;
    let mut pull = projector * (DVector::from_column_slice(home) - q) * gain;
    let per_update = law.dt / f64::from(law.updates().max(1));
    let caps: Vec<f64> = law
        .rates
        .velocity
        .iter()
        .map(|v| 0.5 * v * per_update)
        .collect();
    scale_into(&mut pull, &caps);
    pull
}

/// One IK step's linear system: the task Jacobian and residual at the targets, and the damping
/// added on top of the solver's own.
pub(crate) struct StepSystem<'a> {
    /// The solver that turns the system into a step.
    pub solver: &'a dyn Solver,
    /// Task Jacobian at the targets (rotation rows weighted).
    pub jacobian: &'a DMatrix<f64>,
    /// Task residual.
    pub residual: &'a DVector<f64>,
    /// Extra damping (m²), from the singularity rule.
    pub extra_damping: f64,
}

/// Keeps `dq` inside `ranges` (this tick's reachable ranges) without giving up the task: a
/// joint the step would take past its range is held at the range's end, its column taken out
/// of J, and the step solved again over the other joints (which, on a redundant arm, take over
/// its share, with the same nullspace motion as a free step). Repeats until no joint is pushed
/// out. Allocates only when a joint is pushed out.
pub(crate) fn hold_at_limits(
    system: &StepSystem<'_>,
    law: &UpdateLaw<'_>,
    joint_ranges: &[(f64, f64)],
    hinges: &[bool],
    ranges: &[(f64, f64)],
    target: &DVector<f64>,
    dq: &mut DVector<f64>,
) -> Result<(), IkError> {
    let n = target.len();
    let outside = |k: usize, step: f64| {
        let (lo, hi) = ranges[k];
        let v = target[k] + step;
        v < lo || v > hi
    };
    if !(0..n).any(|k| outside(k, dq[k])) {
        return Ok(());
    }
    let mut held: Vec<Option<f64>> = vec![None; n];
    for _ in 0..n {
        let mut newly = false;
        for k in 0..n {
            if held[k].is_none() && outside(k, dq[k]) {
                let (lo, hi) = ranges[k];
                held[k] = Some((target[k] + dq[k]).clamp(lo, hi) - target[k]);
                newly = true;
            }
        }
        if !newly {
            break;
        }
        let mut jacobian = system.jacobian.clone();
        let mut residual = system.residual.clone();
        for (k, step) in held.iter().enumerate() {
            if let Some(step) = step {
                residual -= jacobian.column(k) * *step;
                jacobian.column_mut(k).fill(0.0);
            }
        }
        let mut free = system
            .solver
            .step(&jacobian, &residual, system.extra_damping)?;
        add_nullspace_motion(&mut free, &jacobian, target, law, joint_ranges, hinges);
        for (k, step) in held.iter().enumerate() {
            if let Some(step) = step {
                free[k] = *step;
            }
        }
        *dq = free;
    }
    Ok(())
}
