//! The table of swept parameters, [`PARAMS`]: pure data below the command line.
//!
//! Each parameter is one row: its name (the flag, the CSV column and the JSON key), its kind
//! (how a list is parsed and checked), where it sits in the grid's nesting, and how it is read
//! from and written into a cell's run. The grid, the results file, the table, the heatmap
//! panels and the cell key all come from that table, so adding a swept parameter means adding
//! a row here and the option it sets.

use std::fmt;

use crate::ik::SolverKind;
use crate::limits::{self, Bounds, Invalid};
use crate::sim::{ApproachMode, LoopParams, PerJoint, Preset};
use crate::Error;

/// One value of a swept parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A real number.
    Number(f64),
    /// A whole number.
    Count(u32),
    /// A name: a trajectory, a solver, a controller.
    Name(String),
    /// No value: the default of what the parameter sets (no cap, the trajectory's duration,
    /// no damping for solvers without one).
    Absent,
}

impl fmt::Display for Value {
    /// The value as the results file and the cell key write it: the shortest text that reads
    /// back exactly, and nothing for [`Value::Absent`].
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Number(v) => write!(f, "{v}"),
            Value::Count(v) => write!(f, "{v}"),
            Value::Name(v) => f.write_str(v),
            Value::Absent => Ok(()),
        }
    }
}

impl Value {
    /// The number, for numeric values.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Number(v) => Some(*v),
            Value::Count(v) => Some(f64::from(*v)),
            _ => None,
        }
    }

    /// The value in JSON: a number, a string, or `null` when absent.
    pub(crate) fn to_json(&self) -> serde_json::Value {
        match self {
            Value::Number(v) => serde_json::json!(v),
            Value::Count(v) => serde_json::json!(v),
            Value::Name(v) => serde_json::json!(v),
            Value::Absent => serde_json::Value::Null,
        }
    }
}

/// How a parameter's values are written and checked.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    /// Names without commas, checked where they are used (trajectories).
    Names,
    /// Solver names (`lm`, `gn`, `gd`).
    Solver,
    /// Controller names (`default`, `blog`).
    Controller,
    /// Approach names (`plan`, `direct`).
    Approach,
    /// Whole numbers within bounds.
    Count(Bounds),
    /// Numbers within bounds; lists may hold ranges (`START:STOP:N`, `START:STOP:logN`).
    Number(Bounds),
    /// As [`Kind::Number`], and `none` for [`Value::Absent`].
    OptionalNumber(Bounds),
}

/// What a cell runs: a trajectory and the loop's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CellRun {
    /// Trajectory name or file.
    pub traj: String,
    /// Run length (s); `None` for the trajectory's own.
    pub duration: Option<f64>,
    /// The gain (1/s) of the pull toward the model's `home` keyframe; `None` (0 in the grid)
    /// for none. The target is settled per model.
    pub posture: Option<f64>,
    /// The loop's parameters (duration and posture are settled per trajectory and model).
    pub params: LoopParams,
}

impl Default for CellRun {
    /// The loop's defaults, with no posture pull (a sweep's posture gain defaults to 0).
    fn default() -> CellRun {
        CellRun {
            traj: String::new(),
            duration: None,
            posture: None,
            params: LoopParams::default(),
        }
    }
}

/// One swept parameter.
pub struct Param {
    /// Flag (without `--`), CSV column and JSON key.
    pub name: &'static str,
    /// The flag's help.
    pub help: &'static str,
    /// How its values are parsed and checked.
    pub kind: Kind,
    /// Its values' label in the table and on contact-sheet tiles, e.g. `λ=0.15`; empty for
    /// names, which stand for themselves.
    pub short: &'static str,
    /// What the table prints for [`Value::Absent`].
    pub absent: &'static str,
    /// Whether the table has a column for it (else it is listed under "other" when it varies).
    pub column: bool,
    /// Position in the grid's nesting: the cells vary fastest in the highest.
    pub nest: u8,
    /// The list a sweep uses without the flag; `None` for the run's default.
    pub default_list: Option<&'static str>,
    /// Reads the value from a cell's run.
    pub get: fn(&CellRun) -> Value,
    /// Writes the value into a cell's run; an error when it does not apply there.
    pub set: fn(&mut CellRun, &Value) -> Result<(), String>,
}

fn number_of(v: &Value) -> f64 {
    v.number().unwrap_or(f64::NAN)
}

pub(super) fn name(v: &Value) -> &str {
    match v {
        Value::Name(n) => n,
        _ => "",
    }
}

/// Every swept parameter, in the order of the results file's columns. Parameters are written
/// into a cell in this order, so the solver comes before its step size and damping.
pub const PARAMS: [Param; 15] = [
    Param {
        name: "traj",
        help: "Trajectories (names or .toml files)",
        kind: Kind::Names,
        short: "",
        absent: "-",
        column: true,
        nest: 0,
        default_list: Some("fixed,circle"),
        get: |c| Value::Name(c.traj.clone()),
        set: |c, v| {
            c.traj = name(v).to_string();
            Ok(())
        },
    },
    Param {
        name: "controller",
        help: "Controllers: default, blog",
        kind: Kind::Controller,
        short: "",
        absent: "-",
        column: true,
        nest: 1,
        default_list: None,
        get: |c| Value::Name(c.params.controller_name().to_string()),
        set: |c, v| {
            let preset: Preset = name(v).parse().map_err(|e: crate::sim::control::UnknownPreset| e.to_string())?;
            c.params.options = preset.options();
            Ok(())
        },
    },
    Param {
        name: "solver",
        help: "Solvers: lm, gn, gd",
        kind: Kind::Solver,
        short: "",
        absent: "-",
        column: true,
        nest: 2,
        default_list: None,
        get: |c| Value::Name(c.params.solver.kind().name().to_string()),
        set: |c, v| {
            let kind: SolverKind = name(v).parse().map_err(|e| format!("{e}"))?;
            c.params.solver = c.params.solver.with_kind(kind);
            Ok(())
        },
    },
    Param {
        name: "updates-per-tick",
        help: "IK updates per tick",
        kind: Kind::Count(limits::UPDATES_PER_TICK),
        short: "upd",
        absent: "-",
        column: false,
        nest: 3,
        default_list: None,
        get: |c| Value::Count(c.params.updates_per_tick),
        set: |c, v| {
            c.params.updates_per_tick = number_of(v) as u32;
            Ok(())
        },
    },
    Param {
        name: "tol",
        help: "Tolerances (m)",
        kind: Kind::Number(limits::TOL),
        short: "tol",
        absent: "-",
        column: false,
        nest: 4,
        default_list: None,
        get: |c| Value::Number(c.params.tol),
        set: |c, v| {
            c.params.tol = number_of(v);
            Ok(())
        },
    },
    Param {
        name: "duration",
        help: "Run lengths (s); none is each trajectory's own",
        kind: Kind::OptionalNumber(limits::DURATION),
        short: "T",
        absent: "-",
        column: false,
        nest: 5,
        default_list: None,
        get: |c| c.duration.map_or(Value::Absent, Value::Number),
        set: |c, v| {
            c.duration = v.number();
            Ok(())
        },
    },
    Param {
        name: "damping",
        help: "Levenberg-Marquardt damping values (lm only: Gauss-Newton with damping is Levenberg-Marquardt)",
        kind: Kind::OptionalNumber(limits::DAMPING),
        short: "λ",
        absent: "-",
        column: true,
        nest: 10,
        default_list: None,
        get: |c| c.params.solver.damping().map_or(Value::Absent, Value::Number),
        set: |c, v| {
            if let Some(d) = v.number() {
                c.params.solver = c.params.solver.with_damping(d).map_err(|e| e.to_string())?;
            }
            Ok(())
        },
    },
    Param {
        name: "step-size",
        help: "Step sizes",
        kind: Kind::Number(limits::STEP_SIZE),
        short: "α",
        absent: "-",
        column: true,
        nest: 11,
        default_list: None,
        get: |c| Value::Number(c.params.solver.step_size()),
        set: |c, v| {
            c.params.solver = c.params.solver.with_step_size(number_of(v));
            Ok(())
        },
    },
    Param {
        name: "rotation-weight",
        help: "Metres per radian of orientation error (trajectories with an orientation)",
        kind: Kind::Number(limits::ROTATION_WEIGHT),
        short: "w",
        absent: "-",
        column: false,
        nest: 6,
        default_list: None,
        get: |c| Value::Number(c.params.rotation_weight),
        set: |c, v| {
            c.params.rotation_weight = number_of(v);
            Ok(())
        },
    },
    Param {
        name: "max-joint-vel",
        help: "Joint target speed limits (rad/s, one value for every joint); `none` for the defaults (π rad/s for a hinge)",
        kind: Kind::OptionalNumber(limits::MAX_JOINT_VEL),
        short: "vmax",
        absent: "none",
        column: false,
        nest: 7,
        default_list: None,
        get: |c| match &c.params.max_joint_vel {
            Some(PerJoint::All(v)) => Value::Number(*v),
            _ => Value::Absent,
        },
        set: |c, v| {
            c.params.max_joint_vel = v.number().map(PerJoint::All);
            Ok(())
        },
    },
    Param {
        name: "posture-gain",
        help: "Rates of the pull toward the model's home keyframe (1/s, 0 to 100); 0 for none",
        kind: Kind::Number(limits::POSTURE_GAIN),
        short: "posture",
        absent: "-",
        column: false,
        nest: 8,
        default_list: None,
        get: |c| Value::Number(c.posture.unwrap_or(0.0)),
        set: |c, v| {
            c.posture = Some(number_of(v)).filter(|&gain| gain > 0.0);
            Ok(())
        },
    },
    Param {
        name: "bandwidth",
        help: "Natural frequencies (rad/s) of the joint loop simrun closes",
        kind: Kind::Number(limits::BANDWIDTH),
        short: "ω",
        absent: "-",
        column: false,
        nest: 9,
        default_list: None,
        get: |c| Value::Number(c.params.bandwidth),
        set: |c, v| {
            c.params.bandwidth = number_of(v);
            Ok(())
        },
    },
    Param {
        name: "collision-margin",
        help: "Distances (m) the arm keeps from the world's geometry",
        kind: Kind::Number(limits::COLLISION_MARGIN),
        short: "dmin",
        absent: "-",
        column: false,
        nest: 12,
        default_list: None,
        get: |c| c.params.avoidance.map_or(Value::Absent, |a| Value::Number(a.margin)),
        set: |c, v| {
            c.params.avoidance.get_or_insert_default().margin = number_of(v);
            Ok(())
        },
    },
    Param {
        name: "collision-gain",
        help: "Rates (1/s) at which the room above the collision margin may close",
        kind: Kind::Number(limits::COLLISION_GAIN),
        short: "ξ",
        absent: "-",
        column: false,
        nest: 13,
        default_list: None,
        get: |c| c.params.avoidance.map_or(Value::Absent, |a| Value::Number(a.gain)),
        set: |c, v| {
            c.params.avoidance.get_or_insert_default().gain = number_of(v);
            Ok(())
        },
    },
    Param {
        name: "approach",
        help: "Approaches: plan, direct, detour",
        kind: Kind::Approach,
        short: "",
        absent: "-",
        column: false,
        nest: 14,
        default_list: None,
        get: |c| Value::Name(c.params.approach.name().to_string()),
        set: |c, v| {
            c.params.approach = name(v).parse()?;
            Ok(())
        },
    },
];

/// The results files' formats, newest first: how many of [`PARAMS`] their rows have, and
/// whether they have the `error` column. Rows of an earlier format read with the later
/// parameters at their defaults: before `approach` (14), and before the collision
/// parameters (12), written with and without the error column.
pub(crate) const FORMATS: [(usize, bool); 4] = [
    (15, true),
    (14, true),
    (EARLIER_PARAMS, true),
    (EARLIER_PARAMS, false),
];

/// How many of [`PARAMS`] the results files before the collision parameters have.
pub(crate) const EARLIER_PARAMS: usize = 12;

impl Param {
    /// The CSV column (and JSON key): the name with `_` for `-`.
    pub(crate) fn column_name(&self) -> String {
        self.name.replace('-', "_")
    }

    /// The flag, e.g. `--damping`.
    pub fn flag(&self) -> String {
        format!("--{}", self.name)
    }

    /// The list a sweep uses without the flag, as text.
    pub(crate) fn default_text(&self) -> String {
        match self.default_list {
            Some(list) => list.to_string(),
            None => match (self.get)(&CellRun::default()) {
                Value::Absent => "none".to_string(),
                v => v.to_string(),
            },
        }
    }

    /// Parses a list as the flag takes it: comma-separated values, ranges for numbers.
    pub fn parse_list(&self, text: &str) -> Result<Vec<Value>, Error> {
        let flag = self.flag();
        let mut values = Vec::new();
        for item in text.split(',').map(str::trim) {
            if item.is_empty() {
                return Err(Invalid::form(&flag, "a value between each two commas", text).into());
            }
            for v in self.parse_item(&flag, item)? {
                if values.contains(&v) {
                    return Err(Invalid::refused(
                        &flag,
                        format!("{flag} lists {v} twice: each value makes one cell, give it once"),
                    )
                    .into());
                }
                values.push(v);
            }
        }
        Ok(values)
    }

    /// Parses one field of a results file (written by [`Value`]'s `Display`).
    pub(crate) fn parse_field(&self, text: &str) -> Option<Value> {
        match (self.kind, text) {
            (Kind::OptionalNumber(_), "") => Some(Value::Absent),
            (_, "") => None,
            _ => self
                .parse_item(&self.flag(), text)
                .ok()
                .filter(|v| v.len() == 1)
                .and_then(|mut v| v.pop()),
        }
    }

    fn parse_item(&self, flag: &str, item: &str) -> Result<Vec<Value>, Error> {
        let numbers = |bounds: Bounds| -> Result<Vec<f64>, Error> {
            let values = parse_values(flag, item)?;
            for &v in &values {
                bounds.check(v)?;
            }
            Ok(values)
        };
        Ok(match self.kind {
            Kind::Names => vec![Value::Name(item.to_string())],
            Kind::Solver => {
                let kind: SolverKind = item
                    .parse()
                    .map_err(|e| Invalid::refused(flag, format!("{flag}: {e}")))?;
                vec![Value::Name(kind.name().to_string())]
            }
            Kind::Controller => {
                let c: Preset = item
                    .parse()
                    .map_err(|e| Invalid::refused(flag, format!("{flag}: {e}")))?;
                vec![Value::Name(c.name().to_string())]
            }
            Kind::Approach => {
                let a: ApproachMode = item
                    .parse()
                    .map_err(|e| Invalid::refused(flag, format!("{flag}: {e}")))?;
                vec![Value::Name(a.name().to_string())]
            }
            Kind::Count(bounds) => parse_values(flag, item)?
                .into_iter()
                .map(|v| bounds.check_whole(v).map(Value::Count))
                .collect::<Result<_, _>>()?,
            Kind::Number(bounds) => numbers(bounds)?.into_iter().map(Value::Number).collect(),
            Kind::OptionalNumber(_) if item == "none" => vec![Value::Absent],
            Kind::OptionalNumber(bounds) => {
                numbers(bounds)?.into_iter().map(Value::Number).collect()
            }
        })
    }
}

/// The parameter called `name` (its flag without `--`, or its column).
pub fn param(name: &str) -> Option<usize> {
    PARAMS
        .iter()
        .position(|p| p.name == name || p.column_name() == name)
}

/// Significant digits a grid value keeps: a range's steps land on round numbers
/// (`0.01:1:log3` is 0.01, 0.1, 1, not 0.010000000000000004), and a results file written
/// before the rounding still matches its cells on resume, since its fields are read through
/// the same rounding.
pub const GRID_DIGITS: usize = 12;

/// `v` rounded to [`GRID_DIGITS`] significant digits.
pub(crate) fn round_grid_value(v: f64) -> f64 {
    format!("{v:.*e}", GRID_DIGITS - 1).parse().unwrap_or(v)
}

/// Parses a value list: `0.1,0.5,1`, or a range `START:STOP:N` (N linearly spaced values) or
/// `START:STOP:logN` (N log-spaced values, both ends > 0), or a mix, e.g. `0:1:5,2`. Every
/// value is rounded to [`GRID_DIGITS`] significant digits.
pub fn parse_values(flag: &str, text: &str) -> Result<Vec<f64>, Error> {
    Ok(parse_unrounded(flag, text)?
        .into_iter()
        .map(round_grid_value)
        .collect())
}

fn parse_unrounded(flag: &str, text: &str) -> Result<Vec<f64>, Error> {
    let mut values = Vec::new();
    for item in text.split(',').map(str::trim) {
        if item.is_empty() {
            return Err(Invalid::form(flag, "a value between each two commas", text).into());
        }
        let parts: Vec<&str> = item.split(':').collect();
        match parts.as_slice() {
            [one] => values.push(limits::number(flag, one)?),
            [start, stop, count] => {
                let (a, b) = (limits::number(flag, start)?, limits::number(flag, stop)?);
                let (log, count) = match count.strip_prefix("log") {
                    Some(n) => (true, n),
                    None => (false, *count),
                };
                let n: usize = count.parse().ok().filter(|n| (2..=10_000).contains(n)).ok_or_else(|| {
                    Invalid::form(flag, "a range START:STOP:N or START:STOP:logN with a count of 2 to 10000 values", item)
                })?;
                if log && !(a > 0.0 && b > 0.0) {
                    return Err(
                        Invalid::form(flag, "a log range with START and STOP > 0", item).into(),
                    );
                }
                for i in 0..n {
                    let f = i as f64 / (n - 1) as f64;
                    values.push(if log {
                        (a.ln() + (b.ln() - a.ln()) * f).exp()
                    } else {
                        a + (b - a) * f
                    });
                }
            }
            _ => return Err(Invalid::form(flag, "a number or START:STOP:N", item).into()),
        }
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newest_results_format_has_every_parameter() {
        assert_eq!(FORMATS[0], (PARAMS.len(), true));
    }

    #[test]
    fn grid_values_are_rounded_to_twelve_significant_digits() {
        let v = parse_values("--damping", "0.01:1:log10").unwrap();
        assert_eq!(v[0], 0.01, "{v:?}");
        assert_eq!(v[9], 1.0, "{v:?}");
        assert_eq!(v[1], 0.0166810053720, "{v:?}");
        assert_eq!(
            parse_values("--step-size", "0:0.3:4").unwrap(),
            [0.0, 0.1, 0.2, 0.3]
        );
        // A field written before the rounding reads back as the rounded value: resume
        // recognises the cell.
        let damping = &PARAMS[param("damping").unwrap()];
        assert_eq!(
            damping.parse_field("0.010000000000000004"),
            Some(Value::Number(0.01))
        );
    }

    #[test]
    fn a_value_listed_twice_is_refused() {
        let damping = &PARAMS[param("damping").unwrap()];
        let e = damping.parse_list("0.1,0.1").unwrap_err().to_string();
        assert!(e.contains("--damping lists 0.1 twice"), "{e}");
        // A range's value listed again.
        let e = damping
            .parse_list("0.1:0.2:3,0.15")
            .unwrap_err()
            .to_string();
        assert!(e.contains("--damping lists 0.15 twice"), "{e}");
    }
}
