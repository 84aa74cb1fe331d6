//! Keeping the arm clear of the world, in two places of the tick, both on the pairs measured
//! on the simulated arm: the targets' step ([`keep_clear`], the pairs moved on to the targets
//! along their gradients) and the simulated arm's own acceleration ([`keep_plant_clear`]),
//! which brakes within the joints' acceleration limits before the margin, so that the arm the
//! physics moves, not only its targets, stays out.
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
//! every row. A pair that starts inside the margin takes somewhat less than its start
//! distance as its d_min ([`crate::world::kept_apart`]). Δ is a displacement per tick, so
//! the room is not divided by dt (the units mink's velocity-damper row mixes).
//!
//! The QP ([`Qp`]) is solved by a dense primal active-set method from a feasible start, which
//! on these 6–30 variables is 11–29× faster than clarabel's interior point and exact where
//! clarabel stops within its tolerance; clarabel (pure Rust, maintained) takes over when no
//! start is feasible or the method stalls. `collision_bench` measures both.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::{DMatrix, DVector};

use crate::world::Proximity;

/// d_min by default (m): what mink uses, a few millimetres of clearance.
pub(crate) const DEFAULT_MARGIN: f64 = 0.005;
/// The rate (1/s) at which the room above the margin may close, by default: a time constant
/// of 50 ms, so a pair that comes within [`crate::world::DETECTION`] at 1 m/s is slowed in
/// time.
pub const DEFAULT_GAIN: f64 = 20.0;
/// The metric's damping (m²) for solvers without one of their own (Gauss-Newton, gradient
/// descent): enough to make `JᵀJ + λI` definite on a redundant arm.
pub(crate) const METRIC_DAMPING: f64 = 1e-4;

/// A pair whose distance changes by less than this (m) per radian (or metre) of every joint
/// gets no row: no motion of the arm moves it (a link turning about its own axis above the
/// floor), and a row of rounding noise would take a random direction out of the step.
pub const UNMOVED: f64 = 1e-9;

/// Whether the arm's joints move pair `p`'s distance at all ([`UNMOVED`]).
fn moved(p: &Proximity) -> bool {
    p.gradient.amax() > UNMOVED
}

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
    /// The least `gᵀΔ` pair `p` allows this tick: a share of its room above the distance it
    /// keeps ([`Proximity::keep`]: the margin, or somewhat less than a pair's start distance
    /// when it started inside the margin), and below that none (no closer; a pair need not be pushed out,
    /// which no motion may manage: a link whose distance to the floor no joint changes).
    /// Never above 0, so that holding still always keeps every pair.
    pub fn floor(&self, p: &Proximity, dt: f64) -> f64 {
        -(self.gain * dt).min(1.0) * (p.distance - p.keep).max(0.0)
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
    let worst = most_violated(step, near, avoidance, dt)?;
    let metric = metric();
    let s = 1.0 / dt;
    let solved = [bounds, relaxed].into_iter().find_map(|b| {
        let qp = Qp::new(&metric, &(&*step * s), near, avoidance, dt, b);
        qp.solve().map(|x| x * dt)
    });
    match solved {
        Some(x) => step.copy_from(&x),
        None => step.fill(0.0),
    }
    Some(worst)
}

/// The pair whose row the step `step` violates most (it would close in faster than
/// [`Avoidance::floor`] lets it), if any.
pub(crate) fn most_violated(
    step: &DVector<f64>,
    near: &[Proximity],
    avoidance: &Avoidance,
    dt: f64,
) -> Option<usize> {
    let mut worst = None;
    let mut worst_gap = 0.0;
    for (i, p) in near.iter().enumerate().filter(|(_, p)| moved(p)) {
        let gap = p.gradient.dot(step) - avoidance.floor(p, dt);
        if gap < worst_gap {
            worst_gap = gap;
            worst = Some(i);
        }
    }
    worst
}

/// Keeps the simulated arm itself clear of the pairs `near`, measured on its own state:
/// `accel` (in: the joint accelerations the joint loop asks for, chain order; out: the
/// ones to apply) is changed where the velocity it gives after the tick, `v' = q̇ + a·dt`,
/// would close a pair faster than the arm can still brake before the pair's kept distance.
/// Each joint's acceleration stays within `boxes` (its acceleration and speed limits), the
/// same step's constraints, so the braking asked for is one the joints can give.
///
/// A pair with room `r = d − keep` may close at no more than the smaller of `gain · r` (the
/// targets' own rule) and the speed from which half the arm's braking along the pair's
/// gradient still stops it within `r` (`rates::braking_speed`); a pair closing
/// faster than that, or at the kept distance, is braked as hard as the box allows. The
/// change is the least in joint space (the QP of [`Qp`], identity metric). Returns the
/// pair that bound, or `None` with `accel` untouched.
pub fn keep_plant_clear(
    accel: &mut DVector<f64>,
    qvel: &DVector<f64>,
    boxes: &[(f64, f64)],
    near: &[Proximity],
    avoidance: &Avoidance,
    dt: f64,
) -> Option<usize> {
    let n = accel.len();
    let asked = qvel + &*accel * dt;
    // Per pair: -g·v' ≤ cap.
    let mut caps: Vec<(usize, f64)> = near
        .iter()
        .enumerate()
        .filter(|(_, p)| moved(p))
        .map(|(i, p)| (i, plant_cap(p, boxes, avoidance, dt)))
        .collect();
    let mut worst = None;
    let mut worst_gap = 0.0;
    for &(i, cap) in &caps {
        let gap = cap + near[i].gradient.dot(&asked);
        if gap < worst_gap {
            (worst, worst_gap) = (Some(i), gap);
        }
    }
    let worst = worst?;
    let bounds: Vec<(f64, f64)> = (0..n)
        .map(|k| (qvel[k] + boxes[k].0 * dt, qvel[k] + boxes[k].1 * dt))
        .collect();
    // The hardest braking along the worst pair's gradient. A pair it leaves closing faster
    // than its cap (the arm came in too fast to brake in time) may close no faster than
    // that: so this point keeps every row, and the QP starts from it.
    let brake = DVector::from_fn(n, |k, _| match near[worst].gradient[k] > 0.0 {
        true => bounds[k].1,
        false => bounds[k].0,
    });
    for (i, cap) in &mut caps {
        *cap = cap.max(-near[*i].gradient.dot(&brake));
    }
    let mut rows: Vec<(DVector<f64>, f64)> = caps
        .iter()
        .map(|&(i, cap)| (-&near[i].gradient, cap))
        .collect();
    for (k, &(lo, hi)) in bounds.iter().enumerate() {
        let unit = |sign: f64| DVector::from_fn(n, |j, _| if j == k { sign } else { 0.0 });
        rows.push((unit(1.0), hi));
        rows.push((unit(-1.0), -lo));
    }
    let qp = Qp {
        metric: DMatrix::identity(n, n),
        center: asked,
        rows,
        bounds,
    };
    let velocity = qp
        .solve()
        .or_else(|| qp.active_set(brake.clone()))
        .unwrap_or(brake);
    for k in 0..n {
        accel[k] = (velocity[k] - qvel[k]) / dt;
    }
    Some(worst)
}

/// The fastest pair `p` may close (m/s) after this tick ([`keep_plant_clear`]).
fn plant_cap(p: &Proximity, boxes: &[(f64, f64)], avoidance: &Avoidance, dt: f64) -> f64 {
    let g = &p.gradient;
    // How much one tick can slow the closing down at most (m/s): every joint braking.
    let slowing: f64 = (0..g.len())
        .map(|k| (g[k] * boxes[k].0).max(g[k] * boxes[k].1) * dt)
        .sum();
    let room = (p.distance - p.keep).max(0.0);
    let braking = 0.5 * slowing.max(0.0) / dt;
    match braking > 0.0 {
        true => (avoidance.gain * room).min(super::rates::braking_speed(braking, room, dt, 1.5)),
        false => 0.0,
    }
}

/// The tick's QP in velocity units (Δ/dt), where the solvers' tolerances are well scaled:
/// minimise ½ (x − c)ᵀ H (x − c) subject to `aᵢᵀx ≤ bᵢ`.
#[derive(Debug, Clone)]
pub struct Qp {
    /// H, symmetric positive definite.
    pub metric: DMatrix<f64>,
    /// c.
    pub center: DVector<f64>,
    /// The rows `(aᵢ, bᵢ)`: one per near pair, then the box's finite bounds.
    pub rows: Vec<(DVector<f64>, f64)>,
    /// Per joint, the box the rows hold (velocity units), for a starting point.
    bounds: Vec<(f64, f64)>,
}

impl Qp {
    /// The QP of [`keep_clear`] for the step box `bounds` (displacements), with `center` and
    /// the rows in velocity units.
    pub fn new(
        metric: &DMatrix<f64>,
        center: &DVector<f64>,
        near: &[Proximity],
        avoidance: &Avoidance,
        dt: f64,
        bounds: &StepBox,
    ) -> Qp {
        let n = center.len();
        let s = 1.0 / dt;
        let mut rows: Vec<(DVector<f64>, f64)> = near
            .iter()
            .filter(|p| moved(p))
            .map(|p| (-&p.gradient, -avoidance.floor(p, dt) * s))
            .collect();
        for k in 0..n {
            let unit = |sign: f64| DVector::from_fn(n, |j, _| if j == k { sign } else { 0.0 });
            if bounds.upper[k].is_finite() {
                rows.push((unit(1.0), bounds.upper[k] * s));
            }
            if bounds.lower[k].is_finite() {
                rows.push((unit(-1.0), -bounds.lower[k] * s));
            }
        }
        Qp {
            metric: metric.clone(),
            center: center.clone(),
            rows,
            bounds: (0..n)
                .map(|k| (bounds.lower[k] * s, bounds.upper[k] * s))
                .collect(),
        }
    }

    /// The solution: by the dense active-set method from a feasible start (the box's point
    /// nearest 0, or its middle), else (or when that method stalls) by clarabel; `None` when
    /// there is none.
    pub fn solve(&self) -> Option<DVector<f64>> {
        let n = self.center.len();
        // Holding still where the box allows it; else the box's middle, which is last tick's
        // velocity when the acceleration limit sets the box (a pair the arm was sliding along
        // stays clear at it).
        let nearest_zero = DVector::from_iterator(
            n,
            self.bounds
                .iter()
                .map(|&(lo, hi)| 0.0f64.clamp(lo, hi.max(lo))),
        );
        let middle = DVector::from_iterator(
            n,
            self.bounds.iter().map(|&(lo, hi)| {
                if lo.is_finite() && hi.is_finite() {
                    0.5 * (lo + hi)
                } else {
                    0.0f64.clamp(lo, hi.max(lo))
                }
            }),
        );
        [nearest_zero, middle]
            .into_iter()
            .find(|x| self.feasible(x, 1e-11))
            .and_then(|x| self.active_set(x))
            .or_else(|| self.clarabel())
    }

    /// Whether `x` satisfies every row, to `tol`.
    fn feasible(&self, x: &DVector<f64>, tol: f64) -> bool {
        self.rows
            .iter()
            .all(|(a, b)| a.dot(x) <= b + tol * (1.0 + b.abs()))
    }

    /// The primal active-set method (Nocedal and Wright, Algorithm 16.3) from the feasible
    /// point `x`: each iteration solves the equality-constrained step on the working set by
    /// one dense LU of the KKT matrix, then either steps to the first blocking row or drops
    /// the row with the most negative multiplier. `None` when `x` is infeasible, a KKT
    /// matrix is singular (degenerate rows) or 100 iterations do not finish.
    pub fn active_set(&self, mut x: DVector<f64>) -> Option<DVector<f64>> {
        const TOL: f64 = 1e-11;
        if !self.feasible(&x, TOL) {
            return None;
        }
        let n = x.len();
        let mut working: Vec<usize> = Vec::new();
        for _ in 0..100 {
            let m = working.len();
            let mut kkt = DMatrix::zeros(n + m, n + m);
            kkt.view_mut((0, 0), (n, n)).copy_from(&self.metric);
            for (r, &i) in working.iter().enumerate() {
                let a = &self.rows[i].0;
                kkt.view_mut((n + r, 0), (1, n)).copy_from(&a.transpose());
                kkt.view_mut((0, n + r), (n, 1)).copy_from(a);
            }
            let gradient = &self.metric * (&x - &self.center);
            let mut rhs = DVector::zeros(n + m);
            rhs.rows_mut(0, n).copy_from(&(-&gradient));
            let sol = kkt.lu().solve(&rhs)?;
            if sol.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let step = sol.rows(0, n).into_owned();
            let scale = 1.0 + x.amax().max(self.center.amax());
            if step.amax() <= TOL * scale {
                // At the working set's minimum: done unless a multiplier is negative.
                let (worst, lambda) = (0..m)
                    .map(|r| (r, sol[n + r]))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                if lambda >= -TOL * scale {
                    return Some(x);
                }
                working.remove(worst);
                continue;
            }
            // The longest step along `step` that keeps every other row.
            let mut alpha = 1.0;
            let mut blocking = None;
            for (i, (a, b)) in self.rows.iter().enumerate() {
                if working.contains(&i) {
                    continue;
                }
                let rate = a.dot(&step);
                if rate > TOL * scale {
                    let room = ((b - a.dot(&x)) / rate).max(0.0);
                    if room < alpha {
                        alpha = room;
                        blocking = Some(i);
                    }
                }
            }
            x.axpy(alpha, &step, 1.0);
            if let Some(i) = blocking {
                working.push(i);
            }
        }
        None
    }

    /// The same QP by clarabel's interior-point method.
    pub fn clarabel(&self) -> Option<DVector<f64>> {
        let n = self.center.len();
        let h = &self.metric;
        let p_upper: Vec<Vec<f64>> = (0..n)
            .map(|r| {
                (0..n)
                    .map(|k| if k >= r { h[(r, k)] } else { 0.0 })
                    .collect()
            })
            .collect();
        let q: Vec<f64> = (-(h * &self.center)).iter().copied().collect();
        let a: Vec<Vec<f64>> = self
            .rows
            .iter()
            .map(|(a, _)| a.iter().copied().collect())
            .collect();
        let b: Vec<f64> = self.rows.iter().map(|(_, b)| *b).collect();
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .build()
            .ok()?;
        let cones = [NonnegativeConeT(b.len())];
        let mut solver = DefaultSolver::new(
            &CscMatrix::from(&p_upper),
            &q,
            &CscMatrix::from(&a),
            &b,
            &cones,
            settings,
        )
        .ok()?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                Some(DVector::from_column_slice(&solver.solution.x))
            }
            _ => None,
        }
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
            keep: Avoidance::default().margin,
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

    #[test]
    fn a_pair_no_joint_moves_gets_no_row_and_a_pair_that_one_moves_does() {
        // At the margin, no closer allowed. A gradient of rounding noise (a link turning
        // about its own axis above the floor) must not take its direction out of the step;
        // one a joint really moves, however little, must.
        let dt = 0.002;
        let avoidance = Avoidance::default();
        let step0 = DVector::from_vec(vec![1e-3, -2e-3]);
        let noise = [pair(avoidance.margin, &[-3e-17, 1e-17])];
        let mut step = step0.clone();
        let bound = keep_clear(
            &mut step,
            || DMatrix::identity(2, 2),
            &noise,
            &avoidance,
            dt,
            &open(2),
            &open(2),
        );
        assert_eq!((bound, &step), (None, &step0));
        let slight = [pair(avoidance.margin, &[-1e-6, 0.0])];
        let bound = keep_clear(
            &mut step,
            || DMatrix::identity(2, 2),
            &slight,
            &avoidance,
            dt,
            &open(2),
            &open(2),
        );
        assert_eq!(bound, Some(0));
        assert!(
            step[0].abs() < 1e-12 && (step[1] + 2e-3).abs() < 1e-12,
            "{step}"
        );
    }

    #[test]
    fn the_simulated_arm_brakes_within_its_limits_and_stops_at_the_margin() {
        // One joint closing a pair at 1 m/m, 0.1 m away and closing at 1 m/s, pushed on at
        // its full acceleration; it may brake at 20 m/s², stopping in 25 mm.
        let (dt, avoidance) = (0.002, Avoidance::default());
        let (mut x, mut v) = (0.0f64, 1.0f64);
        let mut nearest = f64::INFINITY;
        for _ in 0..1000 {
            let p = pair(0.1 - x, &[-1.0]);
            let mut accel = DVector::from_vec(vec![20.0]);
            keep_plant_clear(
                &mut accel,
                &DVector::from_vec(vec![v]),
                &[(-20.0, 20.0)],
                std::slice::from_ref(&p),
                &avoidance,
                dt,
            );
            assert!(accel[0].abs() <= 20.0 + 1e-9, "{accel}");
            v += accel[0] * dt;
            x += v * dt;
            nearest = nearest.min(0.1 - x);
        }
        assert!(
            nearest >= avoidance.margin - 1e-9,
            "came within {:.3} mm",
            nearest * 1e3
        );
        assert!(
            0.1 - x < avoidance.margin + 1e-3,
            "ends near the margin: {x}"
        );
        // Far from the pair and slow, the asked acceleration is kept as it is.
        let mut accel = DVector::from_vec(vec![3.0]);
        let kept = keep_plant_clear(
            &mut accel,
            &DVector::from_vec(vec![0.1]),
            &[(-20.0, 20.0)],
            &[pair(0.05, &[-1.0])],
            &avoidance,
            dt,
        );
        assert_eq!((kept, accel[0]), (None, 3.0));
    }

    /// Random QPs of the tick's shape (6 to 30 joints, a few pair rows, a box): the dense
    /// active-set method's solution is feasible and at least as good as clarabel's, whose
    /// interior point stops within its tolerance (the objectives agree to 1e-5).
    #[test]
    fn the_active_set_method_solves_what_clarabel_solves() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rand = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut solved, mut worst) = (0, 0.0f64);
        for case in 0..300 {
            let n = [6, 7, 12, 30][case % 4];
            let j = DMatrix::from_fn(3, n, |_, _| rand());
            let metric = j.tr_mul(&j) + DMatrix::identity(n, n) * 0.15;
            let center = DVector::from_fn(n, |_, _| rand());
            let mut rows: Vec<(DVector<f64>, f64)> = (0..1 + case % 5)
                .map(|_| (DVector::from_fn(n, |_, _| rand()), 0.1 * rand().abs()))
                .collect();
            for k in 0..n {
                let unit = |sign: f64| DVector::from_fn(n, |i, _| if i == k { sign } else { 0.0 });
                rows.push((unit(1.0), 0.5));
                rows.push((unit(-1.0), 0.5));
            }
            let qp = Qp {
                metric,
                center,
                rows,
                bounds: vec![(-0.5, 0.5); n],
            };
            let (a, b) = (qp.active_set(DVector::zeros(n)), qp.clarabel());
            let (Some(a), Some(b)) = (a.clone(), b.clone()) else {
                panic!("case {case}: active set {a:?}, clarabel {b:?}");
            };
            let f = |x: &DVector<f64>| {
                let d = x - &qp.center;
                0.5 * d.dot(&(&qp.metric * &d))
            };
            let violation = |x: &DVector<f64>| {
                qp.rows
                    .iter()
                    .map(|(r, b)| r.dot(x) - b)
                    .fold(f64::MIN, f64::max)
            };
            assert!(violation(&a) < 1e-12, "case {case}: {}", violation(&a));
            assert!(violation(&b) < 1e-6, "case {case}: {}", violation(&b));
            assert!(
                f(&a) <= f(&b) + 1e-12,
                "case {case}: {} against {}",
                f(&a),
                f(&b)
            );
            worst = worst.max((f(&b) - f(&a)) / f(&b).max(1e-12));
            solved += 1;
        }
        assert_eq!(solved, 300);
        assert!(worst < 1e-5, "clarabel's objective is {worst} above");
    }
}
