//! The frames a run hands out: due at a fixed rate of simulated time, each interpolated
//! between the ticks around it.

use super::observe::FrameState;
use super::{Observer, Tasks};
use crate::Error;

/// The frames due at a fixed rate of simulated time.
pub(super) struct FrameSampler {
    pub(super) count: usize,
    pub(super) done: usize,
    pub(super) fps: f64,
    /// When the path's clock starts (s).
    pub(super) lead: f64,
}

impl FrameSampler {
    /// Hands `observer` the frames whose time falls in `[t, t + dt)`, each interpolated
    /// between this tick's state `now` and the next one's, `next`; a relative task's goal is
    /// this tick's (`tasks`' samples).
    pub(super) fn emit(
        &mut self,
        (t, dt): (f64, f64),
        (now, next): (&[f64], &[f64]),
        tasks: &Tasks<'_>,
        observer: &mut dyn Observer,
    ) -> Result<(), Error> {
        while self.done < self.count {
            let t_frame = self.done as f64 / self.fps;
            if t_frame >= t + dt - 1e-12 {
                break;
            }
            let w = ((t_frame - t) / dt).clamp(0.0, 1.0);
            let qpos = now.iter().zip(next).map(|(a, b)| a + (b - a) * w).collect();
            // A relative task's goal moves with its other frame: this tick's.
            let goals: Vec<_> = (tasks.each.iter().zip(&tasks.samples))
                .map(|(state, sample)| match state.task.relative_to() {
                    Some(_) => sample.goal,
                    None => state.task.motion((t_frame - self.lead).max(0.0)).position,
                })
                .collect();
            observer.frame(FrameState {
                index: self.done,
                t: t_frame,
                qpos,
                goal: goals[0],
                goals,
            })?;
            self.done += 1;
        }
        Ok(())
    }
}
