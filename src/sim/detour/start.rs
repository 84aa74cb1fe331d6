//! Which branch of the path a detour starts on: the start pose's, or another of the path's
//! start solutions, reached by a move first, whose local step along the path costs least.

use nalgebra::Vector3;

use super::{first_guess, merit, DetourPlanning, Sampled};
use crate::kin::ArmKinematics;

/// Share of the start pose's cost (of its local step along the path) under which another
/// branch's is worth the move to its start.
const BETTER_BRANCH: f64 = 0.5;
/// Largest joint step (rad) at which a straight move to another branch's start is checked.
const LINE_STEP: f64 = 0.02;

/// A branch the plan may start on: where (chain joints), the local step along the path from
/// there, and its samples.
pub(super) struct Branch {
    pub(super) from: Vec<f64>,
    pub(super) guess: Vec<Vec<f64>>,
    pub(super) sampled: Vec<Sampled>,
}

impl DetourPlanning<'_, '_> {
    /// Another branch the detour may start on, with the local step along the path from it and
    /// its samples: of the path's start solutions (each turned by whole turns to the nearest
    /// the start pose, inside the ranges, clear, and reached by a straight move that keeps the
    /// margin), the one whose local step leaves the path and comes near what is in the way the
    /// least by the optimisation's own cost, when that is under [`BETTER_BRANCH`] of
    /// `own_cost`, the start pose's.
    pub(super) fn other_branch(
        &mut self,
        kin: &mut ArmKinematics,
        own_cost: f64,
        goals: &[Vector3<f64>],
        limits: &[(f64, f64)],
        reach: &[f64],
    ) -> Option<Branch> {
        let inside = |q: &[f64]| {
            (q.iter().zip(limits)).all(|(v, (lo, hi))| (lo - 1e-9..=hi + 1e-9).contains(v))
        };
        let mut best: Option<(f64, Branch)> = None;
        for solution in self.starts {
            let q0 = nearest_turn(solution, self.start, limits);
            if !inside(&q0) {
                continue;
            }
            let guess = first_guess(kin, &q0, goals, limits, reach);
            let sampled = self.sample_all(kin, &guess, goals);
            let cost = merit(&guess, &sampled);
            let short_at_start = sampled[0].pairs.iter().any(|p| p.0 < p.1);
            if cost >= BETTER_BRANCH * own_cost
                || short_at_start
                || best.as_ref().is_some_and(|b| b.0 <= cost)
                || !self.line_is_clear(self.start, &q0)
            {
                continue;
            }
            let from = q0;
            best = Some((
                cost,
                Branch {
                    from,
                    guess,
                    sampled,
                },
            ));
        }
        best.map(|(_, branch)| branch)
    }

    /// Whether the straight joint-space line from `a` to `b` keeps every pair at the margin,
    /// checked every [`LINE_STEP`] rad of the joint that moves most.
    fn line_is_clear(&mut self, a: &[f64], b: &[f64]) -> bool {
        let most = (a.iter().zip(b))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let steps = (most / LINE_STEP).ceil().max(1.0) as usize;
        (0..=steps).all(|i| {
            let f = i as f64 / steps as f64;
            let q: Vec<f64> = (a.iter().zip(b)).map(|(x, y)| x + (y - x) * f).collect();
            self.clearance.too_close(self.state, &q).is_none()
        })
    }
}

/// `q` with each joint turned by whole turns, inside its range, to the nearest of `near`.
fn nearest_turn(q: &[f64], near: &[f64], limits: &[(f64, f64)]) -> Vec<f64> {
    use std::f64::consts::TAU;
    (q.iter().zip(near).zip(limits))
        .map(|((&x, &n), &(lo, hi))| {
            (-3..=3)
                .map(|k| x + k as f64 * TAU)
                .filter(|v| (lo - 1e-9..=hi + 1e-9).contains(v))
                .min_by(|a, b| (a - n).abs().total_cmp(&(b - n).abs()))
                .unwrap_or(x)
        })
        .collect()
}
