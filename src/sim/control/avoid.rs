//! Keeping the arm clear of the world: the tick's step as one constrained problem.
//!
//! The step Δ the target update made (IK, nullspace motion, limits) is kept when it keeps
//! every near pair ([`Proximity`]) clear; that is the constrained problem's own solution,
//! so free space runs exactly as without avoidance. Otherwise the step becomes the solution
//! of the QP
//!
//! minimise ½ (Δ − Δ₀)ᵀ (JᵀJ + λI) (Δ − Δ₀)
//! subject to gᵢᵀΔ ≥ −ξ max(dᵢ − d_min, 0) for each near pair i, and each joint's step within its
//! reachable range and its speed and acceleration limits,
//!
//! where Δ₀ is the update's step, J the task Jacobian and λ LM's damping: up to a constant
//! this is the update's own LM cost ½‖JΔ − e‖² + ½λ‖Δ‖² when Δ₀ is its LM step. `gᵢ` is how the
//! pair's distance `dᵢ` changes with the joints, so `d + gᵀΔ` is the distance after the step.
//! ξ = gain · dt (at most 1) is the share of the room above the margin that one tick may
//! close: the pair closes in no faster than `gain · (d − d_min)` m/s. A pair inside the
//! margin may come no closer (the room counts as 0), so holding still always satisfies
//! every row. Δ is a displacement per tick, so the room is not
//! divided by dt (the units mink's velocity-damper row mixes).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::{DMatrix, DVector};

use crate::world::Proximity;

/// d_min by default (m): what mink uses, a few millimetres of clearance.
pub const DEFAULT_MARGIN: f64 = 0.005;
/// The rate (1/s) at which the room above the margin may close, by default: a time constant
/// of 50 ms, so a pair that comes within [`crate::world::DETECTION`] at 1 m/s is slowed in
/// time.
pub const DEFAULT_GAIN: f64 = 20.0;
/// The metric's damping (m²) for solvers without one of their own (Gauss-Newton, gradient
/// descent): enough to make `JᵀJ + λI` definite on a redundant arm.
pub const METRIC_DAMPING: f64 = 1e-4;

/// How the arm keeps clear of the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Avoidance {
    /// d_min (m): the distance kept between pairs.
    pub margin: f64,
    /// The rate (1/s) at which the room above the margin may close.
    pub gain: f64,
}

impl Default for Avoidance {
    fn default() -> Self {
        Avoidance {
            margin: DEFAULT_MARGIN,
            gain: DEFAULT_GAIN,
        }
    }
}

impl Avoidance {
    /// The least `gᵀΔ` pair `p` allows this tick: a share of its room above the margin, and
    /// inside the margin none (no closer; a pair need not be pushed out, which no motion may
    /// manage: a link whose distance to the floor no joint changes). Never above 0, so that
    /// holding still always keeps every pair.
    pub fn floor(&self, p: &Proximity, dt: f64) -> f64 {
        -(self.gain * dt).min(1.0) * (p.distance - self.margin).max(0.0)
    }
}

/// Each joint's step bounds this tick: `lower ≤ Δ ≤ upper` (±∞ for none).
#[derive(Debug, Clone, PartialEq)]
pub struct StepBox {
    /// Per joint.
    pub lower: Vec<f64>,
    /// Per joint.
    pub upper: Vec<f64>,
}

/// The QP had no solution within its rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Infeasible;

/// Keeps `step` (in: the update's Δ₀; out: the step taken) clear of the pairs `near`: returns
/// the index of the pair that bound (the one Δ₀ came closest into), or `None` when Δ₀ already
/// kept every pair clear (`step` untouched). `metric` gives `JᵀJ + λI`, asked for only when
/// the QP must be solved; `bounds` are the joints' own.
/// Without a solution inside `bounds`, the speed and acceleration part of the box is dropped
/// (`relaxed`, the ranges kept); failing that too, the targets hold where they are (a zero
/// step closes in on no pair).
pub fn keep_clear(
    step: &mut DVector<f64>,
    metric: impl FnOnce() -> DMatrix<f64>,
    near: &[Proximity],
    avoidance: &Avoidance,
    dt: f64,
    bounds: &StepBox,
    relaxed: &StepBox,
) -> Option<usize> {
    let mut worst = None;
    let mut worst_gap = 0.0;
    for (i, p) in near.iter().enumerate() {
        let gap = p.gradient.dot(step) - avoidance.floor(p, dt);
        if gap < worst_gap {
            worst_gap = gap;
            worst = Some(i);
        }
    }
    let worst = worst?;
    let metric = metric();
    match solve(step, &metric, near, avoidance, dt, bounds)
        .or_else(|_| solve(step, &metric, near, avoidance, dt, relaxed))
    {
        Ok(solved) => step.copy_from(&solved),
        Err(Infeasible) => step.fill(0.0),
    }
    Some(worst)
}

/// The QP itself, solved by clarabel in velocity units (Δ/dt), where its tolerances are
/// well scaled.
fn solve(
    center: &DVector<f64>,
    metric: &DMatrix<f64>,
    near: &[Proximity],
    avoidance: &Avoidance,
    dt: f64,
    bounds: &StepBox,
) -> Result<DVector<f64>, Infeasible> {
    let n = center.len();
    let s = 1.0 / dt;
    let c = center * s;
    let p_upper: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            (0..n)
                .map(|k| if k >= r { metric[(r, k)] } else { 0.0 })
                .collect()
        })
        .collect();
    let q: Vec<f64> = (-(metric * &c)).iter().copied().collect();
    // Rows of A x ≤ b.
    let mut a: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    for p in near {
        a.push(p.gradient.iter().map(|g| -g).collect());
        b.push(-avoidance.floor(p, dt) * s);
    }
    for k in 0..n {
        let unit = |sign: f64| (0..n).map(|j| if j == k { sign } else { 0.0 }).collect();
        if bounds.upper[k].is_finite() {
            a.push(unit(1.0));
            b.push(bounds.upper[k] * s);
        }
        if bounds.lower[k].is_finite() {
            a.push(unit(-1.0));
            b.push(-bounds.lower[k] * s);
        }
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .build()
        .map_err(|_| Infeasible)?;
    let p_csc = CscMatrix::from(&p_upper);
    let a_csc = CscMatrix::from(&a);
    let cones = [NonnegativeConeT(b.len())];
    let mut solver =
        DefaultSolver::new(&p_csc, &q, &a_csc, &b, &cones, settings).map_err(|_| Infeasible)?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(DVector::from_iterator(
            n,
            solver.solution.x.iter().map(|x| x * dt),
        )),
        _ => Err(Infeasible),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mj::GeomId;
    use nalgebra::Vector3;

    fn pair(distance: f64, gradient: &[f64]) -> Proximity {
        Proximity {
            geoms: [GeomId(0), GeomId(1)],
            distance,
            witness: [Vector3::zeros(); 2],
            gradient: DVector::from_column_slice(gradient),
        }
    }

    fn open(n: usize) -> StepBox {
        StepBox {
            lower: vec![f64::NEG_INFINITY; n],
            upper: vec![f64::INFINITY; n],
        }
    }

    #[test]
    fn a_step_that_keeps_clear_is_kept_bit_for_bit() {
        let mut step = DVector::from_vec(vec![1e-3, -2e-3]);
        let before = step.clone();
        let near = [pair(0.02, &[1.0, 0.0])];
        let bound = keep_clear(
            &mut step,
            || DMatrix::identity(2, 2),
            &near,
            &Avoidance::default(),
            0.002,
            &open(2),
            &open(2),
        );
        assert_eq!(bound, None);
        assert_eq!(step, before);
    }

    #[test]
    fn a_step_into_a_pair_stops_at_the_share_of_its_room_and_slides_along() {
        // Joint 0 closes the pair at 1 m/rad; joint 1 is free. The step asks 10 mm closer.
        let (dt, room) = (0.002, 0.01);
        let avoidance = Avoidance::default();
        let near = [pair(avoidance.margin + room, &[1.0, 0.0])];
        let mut step = DVector::from_vec(vec![-0.01, 0.003]);
        let bound = keep_clear(
            &mut step,
            || DMatrix::identity(2, 2),
            &near,
            &avoidance,
            dt,
            &open(2),
            &open(2),
        );
        assert_eq!(bound, Some(0));
        let allowed = avoidance.gain * dt * room;
        assert!((step[0] + allowed).abs() < 1e-9, "closes by {}", -step[0]);
        assert!(
            (step[1] - 0.003).abs() < 1e-9,
            "the free joint keeps its step: {step}"
        );
    }

    #[test]
    fn when_the_box_and_a_pair_conflict_the_rates_give_way_but_not_the_ranges() {
        let dt = 0.002;
        let avoidance = Avoidance::default();
        // Inside the margin, the joint's motion closes the pair further: no closer allowed.
        // The rate box asks for at least 0.5 mm of that motion (braking from its speed); the
        // ranges allow anything within 1 mm.
        let near = [pair(avoidance.margin - 0.002, &[-1.0])];
        let braking = StepBox {
            lower: vec![0.0005],
            upper: vec![0.001],
        };
        let ranges = StepBox {
            lower: vec![-0.001],
            upper: vec![0.001],
        };
        let mut step = DVector::from_vec(vec![0.0008]);
        let bound = keep_clear(
            &mut step,
            || DMatrix::identity(1, 1),
            &near,
            &avoidance,
            dt,
            &braking,
            &ranges,
        );
        assert_eq!(bound, Some(0));
        assert!(
            step[0].abs() < 1e-9,
            "stops: no closer, within the range: {step}"
        );
        assert_eq!(avoidance.floor(&near[0], dt), 0.0);
        // Holding still keeps every pair, so with floors ≤ 0 a solution always exists.
        let far = [pair(0.03, &[-1.0])];
        let mut step = DVector::from_vec(vec![0.001]);
        keep_clear(
            &mut step,
            || DMatrix::identity(1, 1),
            &far,
            &avoidance,
            dt,
            &ranges,
            &ranges,
        );
        let allowed = avoidance.gain * dt * (0.03 - avoidance.margin);
        assert!((step[0] - allowed).abs() < 1e-9, "{step}");
    }
}
