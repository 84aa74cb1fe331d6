//! What a run watches and sums up as it goes: the pairs near the simulated arm, its joints
//! at their range ends, and the summary figures.

use super::control::Avoidance;
use super::metrics::{BlockedTime, MetricsAccumulator};
use super::{Plant, RateLimits};
use crate::drive::JointDrive;
use crate::mj::GeomId;
use crate::world::{Clearance, Proximity};

/// How close (rad or m) a joint or its target must be to a range end for the run's status to
/// call the arm held there.
const HELD_MARGIN: f64 = 1e-3;

/// How far (m) beyond the collision margin a pair that holds the arm back may be for the
/// arm to count as held at it.
const HELD_BAND: f64 = 1e-3;

/// The longest break (s) in the arm's being held at the margin that still counts as one
/// spell of it (the pair's distance wavers about the band's edge as the arm presses on).
const SPELL_GAP: f64 = 0.02;

/// How many of the pairs that held the arm back a run's summary names.
const BLOCKED_LISTED: usize = 5;

/// What the run watches and sums up: the pairs near the simulated arm, measured on it every
/// tick, what held it at its joints and actuators, and the summary figures.
pub(super) struct Monitor<'a> {
    pub(super) summary: MetricsAccumulator,
    pub(super) clearance: Clearance<'a>,
    /// Whether the loop measures its pairs each tick (avoidance on, and the arm has pairs).
    pub(super) measures: bool,
    /// The pairs that overlap in the start pose, with their distance then.
    pub(super) start_overlaps: Vec<([GeomId; 2], f64)>,
    /// This tick's nearest pair, and the pair that held the step back (geoms, distance).
    pub(super) nearest_now: Option<([GeomId; 2], f64)>,
    pub(super) blocked_now: Option<([GeomId; 2], f64)>,
    /// Each pair that came near: the nearest it came over the run, and when.
    pub(super) closest: Vec<([GeomId; 2], f64, f64)>,
    /// The chain joint at its range end, and the chain actuator at its force limit, in the
    /// latest tick.
    pub(super) at_range_now: Option<usize>,
    pub(super) at_force_now: Option<usize>,
    /// The chain joint last held at its range end, and when (s).
    pub(super) last_held: Option<(usize, f64)>,
    /// Each pair that held the arm back on the path: for how many ticks, and from when (s,
    /// on the path's clock).
    pub(super) blocked_time: Vec<([GeomId; 2], usize, f64)>,
    /// The arm's latest spell held at the margin: the pair that held it last, since when and
    /// until when (s, on the path's clock) it was held, with no break longer than
    /// [`SPELL_GAP`].
    pub(super) held_spell: Option<([GeomId; 2], f64, f64)>,
}

impl Monitor<'_> {
    /// What the actuation keeps the arm clear of this tick: the pairs measured on it, with
    /// the avoidance's terms; `None` with avoidance off or nothing measured.
    pub(super) fn guard<'s, 'a>(
        &'s self,
        avoidance: Option<&'a Avoidance>,
    ) -> Option<(&'s [Proximity], &'a Avoidance)> {
        avoidance
            .filter(|_| self.measures)
            .map(|a| (self.clearance.near(), a))
    }

    /// Measures the pairs near the simulated arm where it is now (every tick, the approach's
    /// and the last included): what the tick reports, and what the controller keeps clear.
    pub(super) fn measure(&mut self, plant: &Plant<'_>, rates: &RateLimits, t: f64) {
        if !self.measures {
            self.nearest_now = None;
            return;
        }
        // What the arm can reach before its joints stop from their speeds: each joint
        // braking at its acceleration limit takes |q̇|/a_max.
        let horizon = (plant.qvel.iter().zip(&rates.acceleration))
            .map(|(v, a)| v.abs() / a)
            .fold(0.0, f64::max);
        let near = self
            .clearance
            .measure_moving(&plant.data, &plant.q, &plant.qvel, horizon);
        self.nearest_now = near.first().map(|p| (p.geoms, p.distance));
        for p in near {
            match self.closest.iter_mut().find(|c| c.0 == p.geoms) {
                Some(c) if p.distance < c.1 => (c.1, c.2) = (p.distance, t),
                Some(_) => {}
                None => self.closest.push((p.geoms, p.distance, t)),
            }
        }
    }

    /// Whether a pair holds the arm back at the collision `margin` now (within
    /// [`HELD_BAND`] of it: pressed against what is in its way, not only slowed on its way
    /// there); if so, adds this tick of the path, at `t` on its clock, to that pair's time.
    pub(super) fn note_held(&mut self, margin: f64, t: f64) -> bool {
        let Some((geoms, _)) = self.blocked_now.filter(|b| b.1 <= margin + HELD_BAND) else {
            return false;
        };
        let since = (self.held_spell)
            .filter(|s| t - s.2 <= SPELL_GAP)
            .map_or(t, |s| s.1);
        self.held_spell = Some((geoms, since, t));
        match self.blocked_time.iter_mut().find(|b| b.0 == geoms) {
            Some(b) => b.1 += 1,
            None => self.blocked_time.push((geoms, 1, t)),
        }
        true
    }

    /// The time each pair held the arm back, ticks of `dt` (s), longest first (up to
    /// [`BLOCKED_LISTED`]); and the total.
    pub(super) fn blocked_time(&self, dt: f64) -> (f64, Vec<BlockedTime>) {
        let total = self.blocked_time.iter().map(|b| b.1).sum::<usize>() as f64 * dt;
        let mut each = self.blocked_time.clone();
        each.sort_by(|a, b| b.1.cmp(&a.1).then(a.2.total_cmp(&b.2)));
        let world = self.clearance.world();
        let listed = (each.iter().take(BLOCKED_LISTED))
            .map(|&(geoms, ticks, from_t)| {
                let [a, b] = geoms.map(|g| world.describe(g));
                BlockedTime {
                    geoms: [a.0, b.0],
                    bodies: [a.1, b.1],
                    seconds: ticks as f64 * dt,
                    from_t,
                }
            })
            .collect();
        (total, listed)
    }

    /// Notes the chain joints at their range ends, or whose targets are held there.
    pub(super) fn note_ranges(&mut self, plant: &Plant<'_>, target: &[f64], t: f64) {
        // A limit is hit when a joint reaches its range, or when the controller had to hold
        // its target at the range's end (the servo then keeps the joint a hair inside).
        let at_range = |(d, (q, t)): (&JointDrive, (&f64, &f64))| {
            d.range.is_some_and(|(lo, hi)| {
                *q <= lo + 1e-6 || *q >= hi - 1e-6 || *t <= lo + 1e-9 || *t >= hi - 1e-9
            })
        };
        let joints = || plant.drives.iter().zip(plant.q.iter().zip(target));
        self.summary.hit_joint_limit |= joints().any(at_range);
        // Held at a range end: the joint or its target within a milliradian (or a
        // millimetre) of it, where the soft joint limit and the braking before it keep them.
        let held = |(d, (q, t)): (&JointDrive, (&f64, &f64))| {
            d.range.is_some_and(|(lo, hi)| {
                q.min(*t) <= lo + HELD_MARGIN || q.max(*t) >= hi - HELD_MARGIN
            })
        };
        self.at_range_now = joints().position(held);
        if let Some(k) = self.at_range_now {
            self.last_held = Some((k, t));
        }
    }
}
