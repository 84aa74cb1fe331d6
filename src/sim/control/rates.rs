//! The joint targets' rate limits: each joint's speed and acceleration, and braking before
//! the ends of its range. Steps are scaled as whole vectors, so that the direction of travel
//! is kept.

use nalgebra::DVector;

/// Per-joint limits on the joint targets' motion: speed (rad/s or m/s) and acceleration
/// (rad/s² or m/s²), one entry per chain joint, every entry > 0 (infinite for none).
#[derive(Debug, Clone, PartialEq)]
pub struct RateLimits {
    /// Largest |q̇_target| per joint.
    pub velocity: Vec<f64>,
    /// Largest |q̈_target| per joint.
    pub acceleration: Vec<f64>,
}

impl RateLimits {
    /// No limit on `n` joints.
    pub fn none(n: usize) -> RateLimits {
        RateLimits {
            velocity: vec![f64::INFINITY; n],
            acceleration: vec![f64::INFINITY; n],
        }
    }
}

/// Which limit shaped this tick's target step, if any: the joint whose limit set the scale.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Bound {
    /// The joint whose velocity limit (or braking distance to its range) bound.
    pub velocity: Option<usize>,
    /// The joint whose acceleration limit bound: the change of velocity from last tick was
    /// scaled down to it.
    pub acceleration: Option<usize>,
    /// The joint whose braking distance set the rate at which the targets catch up on their
    /// lag behind the IK (it shapes the step, but is neither limit binding; not counted in
    /// `limit_ticks`).
    pub catch_up: Option<usize>,
}

/// This tick's reachable ranges: `ranges` (the joint ranges), narrowed around the targets `q`
/// to where each joint can still brake before the ends. A joint that would go further is held
/// there like one at its range, and the others take over its share of the task. Where braking
/// allows the joint's full speed, its range is left as it is: the speed limit then scales the
/// whole step instead.
pub(crate) fn reachable_ranges(
    ranges: &[(f64, f64)],
    q: &DVector<f64>,
    rates: &RateLimits,
    dt: f64,
    out: &mut [(f64, f64)],
) {
    for (k, r) in out.iter_mut().enumerate() {
        let (lo, hi) = ranges[k];
        let (a, v, q) = (rates.acceleration[k], rates.velocity[k], q[k]);
        let reach = |room: f64| {
            let brake = braking_speed(a, room.max(0.0), dt, 1.5);
            if brake < v {
                brake * dt
            } else {
                f64::INFINITY
            }
        };
        *r = (
            lo.max(q - reach(q - lo)).min(q),
            hi.min(q + reach(hi - q)).max(q),
        );
    }
}

/// Limits `step` (in: the change of the targets the IK asks for this tick, starting at `from`;
/// out: the change made) given the targets' velocity along the goal, `track` (rad/s), and last
/// tick's velocity `last`. The step becomes `v·dt` for the velocity
///
/// `v = track + c·lag`, `lag = step − track·dt`,
///
/// where `c` ≤ 1/dt is the largest rate at which every joint can still brake to a stop over its
/// share of the lag at its acceleration limit (so catching up never overshoots), and then:
/// - speed: `v` scaled as a whole to |v| ≤ v_max, and toward a range's end to no more than
///   the joint can still brake from before it;
/// - acceleration: the change from `last` to `v` scaled as a whole to |Δv| ≤ a_max·dt.
///
/// Scaling whole vectors keeps the direction of travel (and of its change): no joint is
/// clipped on its own. Returns the joints whose limits set each scale.
pub(crate) fn limit_step(
    step: &mut DVector<f64>,
    track: &DVector<f64>,
    last: &DVector<f64>,
    from: &DVector<f64>,
    ranges: &[(f64, f64)],
    rates: &RateLimits,
    dt: f64,
) -> Bound {
    let n = step.len();
    let mut bound = Bound::default();
    // Catching up on the lag at a rate every joint can brake from.
    let mut rate = 1.0 / dt;
    for k in 0..n {
        let lag = (step[k] - track[k] * dt).abs();
        let c = braking_speed(rates.acceleration[k], lag, dt, 0.5) / lag;
        if c < rate {
            rate = c;
            bound.catch_up = Some(k);
        }
    }
    for k in 0..n {
        step[k] = track[k] + (step[k] - track[k] * dt) * rate; // now a velocity
    }
    // Speed, and braking before the ranges' ends.
    let mut scale = 1.0;
    for k in 0..n {
        let (lo, hi) = ranges[k];
        let room = if step[k] > 0.0 {
            hi - from[k]
        } else {
            from[k] - lo
        };
        let cap =
            rates.velocity[k].min(braking_speed(rates.acceleration[k], room.max(0.0), dt, 1.5));
        let s = cap / step[k].abs();
        if s < scale {
            scale = s;
            bound.velocity = Some(k);
        }
    }
    if scale < 1.0 {
        *step *= scale;
    }
    // Acceleration: blend from the last velocity toward the new one.
    let mut scale = 1.0;
    for k in 0..n {
        let s = rates.acceleration[k] * dt / (step[k] - last[k]).abs();
        if s < scale {
            scale = s;
            bound.acceleration = Some(k);
        }
    }
    for k in 0..n {
        step[k] = (last[k] + (step[k] - last[k]) * scale.min(1.0)) * dt;
    }
    bound
}

/// The speed from which a joint decelerating at `a` per tick of `dt` still stops within
/// `distance`, counting this tick's own motion: the largest `v` with
/// `v²/(2a) + 3/2·v·dt ≤ distance` (stepping down by `a·dt` a tick covers `v²/(2a) + v·dt/2`;
/// the extra `v·dt` is the tick about to be taken); infinite without a limit.
pub(crate) fn braking_speed(a: f64, distance: f64, dt: f64, margin: f64) -> f64 {
    if !a.is_finite() || !distance.is_finite() {
        return f64::INFINITY;
    }
    let h = margin * a * dt;
    // −h + √(h² + 2ad), written so that a tiny distance does not cancel to 0.
    2.0 * a * distance / (h + (h * h + 2.0 * a * distance).sqrt())
}

/// Scales `v` as a whole so that |v_k| ≤ cap_k for every k.
pub(crate) fn scale_into(v: &mut DVector<f64>, caps: &[f64]) {
    let scale = v
        .iter()
        .zip(caps)
        .map(|(x, cap)| cap / x.abs())
        .fold(1.0, f64::min);
    if scale < 1.0 {
        *v *= scale;
    }
}

/// Clamps each joint into its range.
pub fn clamp_to_ranges(q: &mut DVector<f64>, limits: &[(f64, f64)]) {
    for (v, (lo, hi)) in q.iter_mut().zip(limits) {
        *v = v.clamp(*lo, *hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.002;

    #[test]
    fn a_limited_step_keeps_the_direction_of_travel() {
        let rates = RateLimits {
            velocity: vec![1.0, 1.0, 1.0],
            acceleration: vec![f64::INFINITY; 3],
        };
        let ranges = [(-10.0, 10.0); 3];
        let mut step = DVector::from_vec(vec![0.01, -0.004, 0.002]);
        let asked = step.clone();
        let zero = DVector::zeros(3);
        let bound = limit_step(&mut step, &zero, &zero, &zero, &ranges, &rates, DT);
        assert_eq!(bound.velocity, Some(0));
        assert!((step[0] - DT).abs() < 1e-15, "joint 0 at its limit: {step}");
        assert!(
            (&step / step[0] - &asked / asked[0]).amax() < 1e-12,
            "same direction"
        );
    }

    #[test]
    fn a_joint_brakes_before_the_end_of_its_range() {
        let rates = RateLimits {
            velocity: vec![10.0],
            acceleration: vec![50.0],
        };
        let ranges = [(-1.0, 1.0)];
        // Running at 3 rad/s toward the upper end, asked to go far past it.
        let (mut q, mut v) = (0.5, DVector::from_vec(vec![3.0]));
        for _ in 0..500 {
            let mut step = DVector::from_vec(vec![1.0]);
            let from = DVector::from_vec(vec![q]);
            limit_step(
                &mut step,
                &DVector::zeros(1),
                &v,
                &from,
                &ranges,
                &rates,
                DT,
            );
            let v_new = step[0] / DT;
            assert!((v_new - v[0]).abs() <= 50.0 * DT * (1.0 + 1e-9));
            q += step[0];
            v[0] = v_new;
            assert!(q <= 1.0 + 1e-12, "overshot to {q}");
        }
        assert!(q > 0.99, "still gets close: {q}");
    }
}
