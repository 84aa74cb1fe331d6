//! A run's summary figures, accumulated tick by tick.

use super::Tick;

/// Summary figures of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// Error at the end of the run (m).
    pub final_error: f64,
    /// RMS of the error over ticks with t ≥ 1 s (m); over the whole run if shorter.
    pub rms_error_after_1s: f64,
    /// Largest error over ticks with t ≥ 1 s (m).
    pub max_error_after_1s: f64,
    /// First time the error fell below tol (s); `None` when it never did.
    pub time_to_tol: Option<f64>,
    /// Fraction of ticks with error < tol.
    pub fraction_within_tol: f64,
    /// Whether any joint reached the end of its range.
    pub hit_joint_limit: bool,
    /// Whether any actuator reached its force limit.
    pub hit_force_limit: bool,
    /// Physics ticks simulated.
    pub ticks: usize,
}

/// The summary figures, accumulated tick by tick.
pub(crate) struct MetricsAccumulator {
    tol: f64,
    within: usize,
    time_to_tol: Option<f64>,
    final_error: f64,
    /// (sum of squared errors, largest error, ticks) over ticks with t ≥ 1 s, and over all
    /// ticks (for runs shorter than that, and the tick count).
    late: (f64, f64, usize),
    all: (f64, f64, usize),
    pub(crate) hit_joint_limit: bool,
    pub(crate) hit_force_limit: bool,
}

impl MetricsAccumulator {
    pub(crate) fn new(tol: f64) -> MetricsAccumulator {
        MetricsAccumulator {
            tol,
            within: 0,
            time_to_tol: None,
            final_error: f64::NAN,
            late: (0.0, 0.0, 0),
            all: (0.0, 0.0, 0),
            hit_joint_limit: false,
            hit_force_limit: false,
        }
    }

    pub(crate) fn add(&mut self, tick: &Tick<'_>) {
        let e = tick.error;
        if e < self.tol {
            self.within += 1;
            self.time_to_tol.get_or_insert(tick.t);
        }
        self.final_error = e;
        let add_to = |(sum, max, n): &mut (f64, f64, usize)| {
            *sum += e * e;
            *max = f64::max(*max, e);
            *n += 1;
        };
        add_to(&mut self.all);
        if tick.t >= 1.0 - 1e-9 {
            add_to(&mut self.late);
        }
    }

    pub(crate) fn finish(self) -> Metrics {
        let (sum, max, n) = if self.late.2 > 0 { self.late } else { self.all };
        Metrics {
            final_error: self.final_error,
            rms_error_after_1s: (sum / n as f64).sqrt(),
            max_error_after_1s: max,
            time_to_tol: self.time_to_tol,
            fraction_within_tol: self.within as f64 / self.all.2 as f64,
            hit_joint_limit: self.hit_joint_limit,
            hit_force_limit: self.hit_force_limit,
            ticks: self.all.2.saturating_sub(1),
        }
    }
}
