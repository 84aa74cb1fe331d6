//! The values every numeric option accepts, in one place: a run, a sweep's lists and
//! `simrun solve` check their numbers against these constants.

use crate::Error;

mod invalid;
pub use invalid::Invalid;

/// Largest frame side simrun renders (pixels).
pub const MAX_FRAME_SIDE: u32 = 4096;

/// The values a numeric option accepts: finite, at most `max`, and at least `min` (above it
/// when `above_min`). Every numeric option of a run, a sweep and `simrun solve` is checked
/// against one of the constants below, so the limits live in one place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The option, as the user typed it.
    pub flag: &'static str,
    /// Lowest value.
    pub min: f64,
    /// Whether `min` itself is refused.
    pub above_min: bool,
    /// Highest value.
    pub max: f64,
}

impl Bounds {
    const fn new(flag: &'static str, min: f64, above_min: bool, max: f64) -> Bounds {
        Bounds {
            flag,
            min,
            above_min,
            max,
        }
    }

    /// The same range under another name: a trajectory file's key (`duration`) checked against
    /// its flag's bounds (`--duration`), so that flags and files share one table.
    pub const fn named(self, flag: &'static str) -> Bounds {
        Bounds { flag, ..self }
    }

    /// `v` if it is a whole number within bounds, else an error naming the option and range.
    pub fn check_whole(&self, v: f64) -> Result<u32, OutOfRange> {
        self.check_count(v).map(|n| n as u32)
    }

    /// [`Bounds::check_whole`] for counts beyond `u32` (a seed).
    pub fn check_count(&self, v: f64) -> Result<u64, OutOfRange> {
        if v.fract() == 0.0 && self.check(v).is_ok() {
            return Ok(v as u64);
        }
        Err(OutOfRange {
            bounds: *self,
            value: v,
            whole: true,
        })
    }

    /// `v` if it is within bounds, else an error that names the option and the range.
    pub fn check(&self, v: f64) -> Result<f64, OutOfRange> {
        let low_ok = if self.above_min {
            v > self.min
        } else {
            v >= self.min
        };
        if v.is_finite() && low_ok && v <= self.max {
            return Ok(v);
        }
        Err(OutOfRange {
            bounds: *self,
            value: v,
            whole: false,
        })
    }

    /// Why `v` is refused, naming the limit it passes: `--duration must be at most 3600, got
    /// 4000`.
    pub fn refusal(&self, v: f64) -> String {
        let (flag, got) = (self.flag, show(v));
        if !v.is_finite() {
            let open = if self.above_min { "(" } else { "[" };
            return format!(
                "{flag} must be a finite number in {open}{}, {}], got {got}",
                show(self.min),
                show(self.max)
            );
        }
        if v > self.max {
            return format!("{flag} must be at most {}, got {got}", show(self.max));
        }
        match self.above_min {
            true => format!("{flag} must be above {}, got {got}", show(self.min)),
            false => format!("{flag} must be at least {}, got {got}", show(self.min)),
        }
    }
}

/// A value outside an option's range: the option and its range ([`OutOfRange::bounds`]),
/// and what was given.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{}", self.describe())]
#[non_exhaustive]
pub struct OutOfRange {
    /// The option and the values it takes.
    pub bounds: Bounds,
    /// The value given.
    pub value: f64,
    /// Whether the option takes whole numbers only.
    pub whole: bool,
}

impl OutOfRange {
    fn describe(&self) -> String {
        let b = &self.bounds;
        match self.whole {
            true => format!(
                "{} must be whole numbers {} to {}, got {}",
                b.flag,
                show(b.min),
                show(b.max),
                show(self.value)
            ),
            false => b.refusal(self.value),
        }
    }
}

/// IK step size α: above 2 every update overshoots by more than it corrects.
pub const STEP_SIZE: Bounds = Bounds::new("--step-size", 0.0, true, 2.0);
/// LM damping λ (m²): 0 is Gauss-Newton; beyond 1000 the arm barely moves.
pub const DAMPING: Bounds = Bounds::new("--damping", 0.0, false, 1e3);
/// Tolerance (m, and rad for `simrun solve`); the arm reaches about 1 m.
pub const TOL: Bounds = Bounds::new("--tol", 0.0, true, 1.0);
/// Orientation error counted as reached (rad), for pose goals.
pub const ROT_TOL: Bounds = Bounds::new("--rot-tol", 0.0, true, std::f64::consts::PI);
/// Metres per radian of orientation error.
pub const ROTATION_WEIGHT: Bounds = Bounds::new("--rotation-weight", 0.0, true, 100.0);
/// Joint target speed limit (rad/s or m/s): above 0; 1000 rad/s is no limit at all.
pub const MAX_JOINT_VEL: Bounds = Bounds::new("--max-joint-vel", 0.0, true, 1e3);
/// Joint target acceleration limit (rad/s² or m/s²).
pub const MAX_JOINT_ACC: Bounds = Bounds::new("--max-joint-acc", 0.0, true, 1e6);
/// Nullspace posture gain (1/s): the pull's speed per radian (or metre) from home; at most
/// 100/s, a time constant of 10 ms.
pub const POSTURE_GAIN: Bounds = Bounds::new("--posture-gain", 0.0, false, 100.0);
/// The distance the arm keeps from the world's geometry (m): up to 0.5 m.
pub const COLLISION_MARGIN: Bounds = Bounds::new("--collision-margin", 0.0, false, 0.5);
/// The rate at which the room above that margin may close (1/s): above 0, at most one tick's
/// worth of the whole room at the finest timestep simrun runs (1/dt caps it anyway).
pub const COLLISION_GAIN: Bounds = Bounds::new("--collision-gain", 0.0, true, 1e4);
/// Run length (s of simulated time): at most an hour.
pub const DURATION: Bounds = Bounds::new("--duration", 0.0, true, 3600.0);
/// Frame rate (Hz of simulated time).
pub const FPS: Bounds = Bounds::new("--fps", 0.0, true, 240.0);
/// Free camera azimuth (deg).
pub const AZIMUTH: Bounds = Bounds::new("--azimuth", -360.0, false, 360.0);
/// Free camera elevation (deg).
pub const ELEVATION: Bounds = Bounds::new("--elevation", -90.0, false, 90.0);
/// Free camera distance (m).
pub const DISTANCE: Bounds = Bounds::new("--distance", 0.0, true, 100.0);
/// A coordinate of a point (m), for `--goal` and `--lookat`. A goal out of reach is a valid run (the
/// arm stretches toward it); a kilometre away is a typo.
pub const COORDINATE: Bounds = Bounds::new("a coordinate", -1e3, false, 1e3);
/// A waypoint's time in a trajectory file (s): within the longest run.
pub const WAYPOINT_TIME: Bounds = Bounds::new("a waypoint's time", 0.0, false, DURATION.max);
/// A joint position (rad or m): `--init`, `--goal-at` and a trajectory file's `start`. The
/// joint ranges are checked once the model is loaded; this only catches typos.
pub const JOINT_POSITION: Bounds = Bounds::new("a joint position", -1e3, false, 1e3);
/// A circle's radius in a trajectory file (m).
pub const RADIUS: Bounds = Bounds::new("radius", 0.0, true, 1e3);
/// A task's weight in a trajectory file of several tasks. Weights trade between tasks that
/// share joints (the largest of a group counts as 1); beyond a ratio of 10⁶ the lighter task
/// barely counts, and below the loop's damping it would not move at all.
pub const TASK_WEIGHT: Bounds = Bounds::new("weight", 1e-3, false, 1e3);
/// A circle's revolutions per second in a trajectory file (Hz); negative turns clockwise.
pub const FREQUENCY: Bounds = Bounds::new("frequency", -100.0, false, 100.0);
/// `simrun solve`'s time budget per target (ms).
pub const BUDGET_MS: Bounds = Bounds::new("--budget-ms", 0.0, true, 3.6e6);

/// Natural frequency of the joint loop simrun closes (rad/s).
pub const BANDWIDTH: Bounds = Bounds::new("--bandwidth", 0.0, true, 500.0);
/// IK updates per physics tick: whole numbers.
pub const UPDATES_PER_TICK: Bounds = Bounds::new("--updates-per-tick", 1.0, false, 1000.0);
/// GL contexts drawing frames at once: whole numbers.
pub const RENDER_THREADS: Bounds = Bounds::new("--render-threads", 1.0, false, 64.0);
/// `simrun solve`'s iterations per attempt: whole numbers.
pub const MAX_ITERS: Bounds = Bounds::new("--max-iters", 1.0, false, 1e6);
/// A sweep's worker threads: whole numbers.
pub const JOBS: Bounds = Bounds::new("--jobs", 1.0, false, 1024.0);
/// `simrun solve`'s seed: whole numbers, up to the largest a double holds exactly (2⁵³).
pub const SEED: Bounds = Bounds::new("--seed", 0.0, false, 9007199254740992.0);
/// `simrun solve`'s restarts: whole numbers.
pub const RESTARTS: Bounds = Bounds::new("--restarts", 0.0, false, 1e5);

/// Every flag's bounds, for the flag's help to show its range: one row per flag of a run,
/// `simrun solve` and `simrun sweep` whose values are checked against a row above.
pub const FLAGS: [Bounds; 23] = [
    STEP_SIZE,
    DAMPING,
    TOL,
    ROT_TOL,
    ROTATION_WEIGHT,
    MAX_JOINT_VEL,
    MAX_JOINT_ACC,
    POSTURE_GAIN,
    COLLISION_MARGIN,
    COLLISION_GAIN,
    DURATION,
    FPS,
    AZIMUTH,
    ELEVATION,
    DISTANCE,
    BUDGET_MS,
    BANDWIDTH,
    UPDATES_PER_TICK,
    RENDER_THREADS,
    MAX_ITERS,
    JOBS,
    SEED,
    RESTARTS,
];

impl Bounds {
    /// The bounds of flag `name` (`--step-size`), if it has a row in [`FLAGS`].
    pub fn of_flag(name: &str) -> Option<Bounds> {
        FLAGS.into_iter().find(|b| b.flag == name)
    }

    /// The range as a flag's help shows it, for a value called `value`: `0 < S ≤ 2`.
    pub fn range(&self, value: &str) -> String {
        let low = if self.above_min { "<" } else { "≤" };
        format!("{} {low} {value} ≤ {}", show(self.min), show(self.max))
    }
}

/// A number as an error message shows it: short, also when huge or tiny (`1e300`, not 301
/// digits).
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Parses one finite number of option `what`: the one number parser behind every flag,
/// list, grid and targets file.
pub fn number(what: &str, text: &str) -> Result<f64, Error> {
    let text = text.trim();
    let v: f64 = text
        .parse()
        .map_err(|_| Invalid::form(what, "a number", text))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Invalid::refused(what, format!("{what} must be a finite number, got {text}")).into())
    }
}

/// Parses comma-separated finite numbers of option `what`.
pub fn numbers(what: &str, text: &str) -> Result<Vec<f64>, Error> {
    text.split(',').map(|part| number(what, part)).collect()
}

/// Joint target speed limit when neither a flag nor the model gives one: π rad/s for a hinge
/// (the UR5e's datasheet figure for every joint), 1 m/s for a slide.
pub const DEFAULT_MAX_JOINT_VEL: (f64, f64) = (std::f64::consts::PI, 1.0);
/// Joint target acceleration limit by default: 20 rad/s² for a hinge, 5 m/s² for a slide
/// (docs/controllers.md says why 20).
pub const DEFAULT_MAX_JOINT_ACC: (f64, f64) = (20.0, 5.0);
