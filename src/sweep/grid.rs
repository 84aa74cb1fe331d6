//! The grid of a sweep: one table of swept parameters ([`PARAMS`]), value lists parsed by it,
//! the cells of their product, and shards of that product for job arrays.
//!
//! Each parameter is one row of [`PARAMS`]: its name (the flag, the CSV column and the JSON
//! key), its kind (how a list is parsed and checked), where it sits in the grid's nesting, and
//! how it is read from and written into a cell's run. The grid, the results file, the table,
//! the heatmap panels and the cell key all come from that table, so adding a swept parameter
//! means adding a row here and the option it sets.

use std::fmt;

use crate::ik::SolverKind;
use crate::limits::{self, Bounds};
use crate::sim::{LoopParams, PerJoint, Preset};
use crate::Error;

/// Largest grid simrun expands.
pub const MAX_CELLS: usize = 1_000_000;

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
    pub fn to_json(&self) -> serde_json::Value {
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
    /// The loop's parameters (duration and posture are settled per trajectory and model).
    pub params: LoopParams,
}

impl Default for CellRun {
    /// The loop's defaults, with no posture pull (a sweep's posture gain defaults to 0).
    fn default() -> CellRun {
        CellRun {
            traj: String::new(),
            duration: None,
            params: LoopParams {
                posture_gain: 0.0,
                ..LoopParams::default()
            },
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

fn name(v: &Value) -> &str {
    match v {
        Value::Name(n) => n,
        _ => "",
    }
}

/// Every swept parameter, in the order of the results file's columns. Parameters are written
/// into a cell in this order, so the solver comes before its step size and damping.
pub const PARAMS: [Param; 12] = [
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
        help: "Run lengths (s) [default: each trajectory's own]",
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
        help: "Pull toward the model's home keyframe per update (0 to 1); 0 for none",
        kind: Kind::Number(limits::POSTURE_GAIN),
        short: "posture",
        absent: "-",
        column: false,
        nest: 8,
        default_list: None,
        get: |c| Value::Number(c.params.posture_gain),
        set: |c, v| {
            c.params.posture_gain = number_of(v);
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
];

impl Param {
    /// The CSV column (and JSON key): the name with `_` for `-`.
    pub fn column_name(&self) -> String {
        self.name.replace('-', "_")
    }

    /// The flag, e.g. `--damping`.
    pub fn flag(&self) -> String {
        format!("--{}", self.name)
    }

    /// The list a sweep uses without the flag, as text.
    pub fn default_text(&self) -> String {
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
                return Err(Error::Config(format!(
                    "{flag} has an empty value in {text:?}"
                )));
            }
            values.extend(self.parse_item(&flag, item)?);
        }
        Ok(values)
    }

    /// Parses one field of a results file (written by [`Value`]'s `Display`).
    pub fn parse_field(&self, text: &str) -> Option<Value> {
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
                    .map_err(|e| Error::Config(format!("{flag}: {e}")))?;
                vec![Value::Name(kind.name().to_string())]
            }
            Kind::Controller => {
                let c: Preset = item
                    .parse()
                    .map_err(|e| Error::Config(format!("{flag}: {e}")))?;
                vec![Value::Name(c.name().to_string())]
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

/// The swept values, one list per row of [`PARAMS`]; an empty list means the parameter is
/// not swept and keeps its default.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Values per parameter, in [`PARAMS`] order.
    pub lists: Vec<Vec<Value>>,
}

impl Default for Grid {
    /// The sweep without flags: every parameter's default list.
    fn default() -> Grid {
        let lists = PARAMS
            .iter()
            .map(|p| match p.default_list {
                Some(text) => p.parse_list(text).expect("default lists parse"),
                None => Vec::new(),
            })
            .collect();
        Grid { lists }
    }
}

/// One cell of the grid: every parameter's value, in [`PARAMS`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Position in the expanded grid.
    pub index: usize,
    /// Values in [`PARAMS`] order, as the cell's run has them.
    pub values: Vec<Value>,
}

impl Cell {
    /// The parameters as text, the identity of a cell in the results files (its index
    /// excluded, so that a changed grid still recognises cells already run).
    pub fn key(&self) -> String {
        self.values
            .iter()
            .map(Value::to_string)
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The value of parameter `name`.
    pub fn value(&self, name: &str) -> &Value {
        param(name).map_or(&Value::Absent, |i| &self.values[i])
    }

    /// The trajectory.
    pub fn traj(&self) -> &str {
        name(&self.values[0])
    }

    /// The run these values stand for.
    pub fn run(&self) -> Result<CellRun, Error> {
        let mut run = CellRun::default();
        for (p, v) in PARAMS.iter().zip(&self.values) {
            (p.set)(&mut run, v).map_err(Error::Config)?;
        }
        Ok(run)
    }

    /// `name=value` of parameter `i`, or the bare value for names.
    pub fn label_of(&self, i: usize) -> String {
        let p = &PARAMS[i];
        let text = match &self.values[i] {
            Value::Absent => p.absent.to_string(),
            v => v.to_string(),
        };
        if p.short.is_empty() {
            text
        } else {
            format!("{}={text}", p.short)
        }
    }

    /// A short label naming the parameters that vary in `grid`, e.g. `circle λ=0.15 α=0.5`;
    /// damping and step size are always named.
    pub fn label(&self, grid: &Grid) -> String {
        (0..PARAMS.len())
            .filter(|&i| {
                grid.lists[i].len() > 1 || ["damping", "step-size"].contains(&PARAMS[i].name)
            })
            .map(|i| self.label_of(i))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

impl Grid {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.lists.iter().map(|l| l.len().max(1)).product()
    }

    /// Whether the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every cell, in index order: the product of the lists, nested by [`Param::nest`] (the
    /// last varies fastest). A value that does not apply to its cell (damping for a solver
    /// without damping) is an error naming both.
    pub fn cells(&self) -> Result<Vec<Cell>, Error> {
        let mut order: Vec<usize> = (0..PARAMS.len()).collect();
        order.sort_by_key(|&i| PARAMS[i].nest);
        let sizes: Vec<usize> = order.iter().map(|&i| self.lists[i].len().max(1)).collect();
        let n = self.len();
        let mut cells = Vec::with_capacity(n);
        let mut digits = vec![0usize; order.len()];
        for index in 0..n {
            let mut run = CellRun::default();
            let mut chosen: Vec<Option<&Value>> = vec![None; PARAMS.len()];
            for (k, &i) in order.iter().enumerate() {
                chosen[i] = self.lists[i].get(digits[k]);
            }
            for (i, value) in chosen.iter().enumerate() {
                if let Some(v) = value {
                    (PARAMS[i].set)(&mut run, v)
                        .map_err(|e| Error::Config(format!("{} {v}: {e}", PARAMS[i].flag())))?;
                }
            }
            cells.push(Cell {
                index,
                values: PARAMS.iter().map(|p| (p.get)(&run)).collect(),
            });
            // The next combination: the last parameter in nesting order varies fastest.
            for k in (0..digits.len()).rev() {
                digits[k] += 1;
                if digits[k] < sizes[k] {
                    break;
                }
                digits[k] = 0;
            }
        }
        Ok(cells)
    }
}

/// Which slice of the grid a process runs: cells with `index % count == shard`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This slice, 0-based (like `SLURM_ARRAY_TASK_ID` of an array 0..N−1).
    pub index: usize,
    /// Number of slices.
    pub count: usize,
}

impl Shard {
    /// Parses `K/N` (0 ≤ K < N).
    pub fn parse(text: &str) -> Result<Shard, Error> {
        let bad = || {
            Error::Config(format!("--shard must be K/N with 0 ≤ K < N (0-based, like Slurm array task ids), got {text:?}"))
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The shard of a Slurm array task, from `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_MIN`
    /// and `SLURM_ARRAY_TASK_COUNT` (given as a lookup so tests need no environment).
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, Error> {
        let Some(id) = var("SLURM_ARRAY_TASK_ID") else {
            return Ok(None);
        };
        let num = |name: &str, v: Option<String>| -> Result<usize, Error> {
            v.as_deref().unwrap_or("").trim().parse().map_err(|_| {
                Error::Config(format!(
                    "{name}={:?} is not a task number",
                    v.unwrap_or_default()
                ))
            })
        };
        let id = num("SLURM_ARRAY_TASK_ID", Some(id))?;
        let min = match var("SLURM_ARRAY_TASK_MIN") {
            Some(v) => num("SLURM_ARRAY_TASK_MIN", Some(v))?,
            None => 0,
        };
        let count = num("SLURM_ARRAY_TASK_COUNT", var("SLURM_ARRAY_TASK_COUNT"))?;
        Shard::parse(&format!(
            "{}/{count}",
            id.checked_sub(min).unwrap_or(usize::MAX)
        ))
        .map(Some)
        .map_err(|_| {
            Error::Config(format!(
                "Slurm array task {id} (min {min}) is not one of {count} tasks"
            ))
        })
    }

    /// Whether `cell` belongs to this shard.
    pub fn contains(&self, cell: &Cell) -> bool {
        cell.index % self.count == self.index
    }
}

/// Parses a value list: `0.1,0.5,1`, or a range `START:STOP:N` (N linearly spaced values) or
/// `START:STOP:logN` (N log-spaced values, both ends > 0), or a mix, e.g. `0:1:5,2`.
pub fn parse_values(flag: &str, text: &str) -> Result<Vec<f64>, Error> {
    let mut values = Vec::new();
    for item in text.split(',').map(str::trim) {
        if item.is_empty() {
            return Err(Error::Config(format!(
                "{flag} has an empty value in {text:?}"
            )));
        }
        let parts: Vec<&str> = item.split(':').collect();
        match parts.as_slice() {
            [one] => values.push(number(flag, one)?),
            [start, stop, count] => {
                let (a, b) = (number(flag, start)?, number(flag, stop)?);
                let (log, count) = match count.strip_prefix("log") {
                    Some(n) => (true, n),
                    None => (false, *count),
                };
                let n: usize = count.parse().ok().filter(|n| (2..=10_000).contains(n)).ok_or_else(|| {
                    Error::Config(format!("{flag}: range {item:?} needs a count of 2 to 10000 values (START:STOP:N or START:STOP:logN)"))
                })?;
                if log && !(a > 0.0 && b > 0.0) {
                    return Err(Error::Config(format!(
                        "{flag}: log range {item:?} needs START and STOP > 0"
                    )));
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
            _ => {
                return Err(Error::Config(format!(
                    "{flag}: {item:?} is neither a number nor START:STOP:N"
                )))
            }
        }
    }
    Ok(values)
}

fn number(flag: &str, text: &str) -> Result<f64, Error> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| Error::Config(format!("{flag}: {text:?} is not a number")))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::Config(format!(
            "{flag} must be a finite number, got {v}"
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn grid(lists: &[(&str, &str)]) -> Grid {
        let mut g = Grid::default();
        for (name, text) in lists {
            let i = param(name).expect("a parameter");
            g.lists[i] = PARAMS[i].parse_list(text).unwrap();
        }
        g
    }

    #[test]
    fn values_lists_and_ranges() {
        assert_eq!(
            parse_values("--damping", "0.01,0.05,0.15").unwrap(),
            vec![0.01, 0.05, 0.15]
        );
        let log = parse_values("--damping", "0.01:1:log10").unwrap();
        assert_eq!(log.len(), 10);
        assert!((log[0] - 0.01).abs() < 1e-15 && (log[9] - 1.0).abs() < 1e-12);
        assert!(
            (log[1] / log[0] - log[9] / log[8]).abs() < 1e-9,
            "equal ratios"
        );
        assert_eq!(
            parse_values("--step-size", "0:1:5").unwrap(),
            vec![0.0, 0.25, 0.5, 0.75, 1.0]
        );
        assert_eq!(
            parse_values("--step-size", "0:1:3,2").unwrap(),
            vec![0.0, 0.5, 1.0, 2.0]
        );
        for bad in [
            "", "0.1,,0.2", "abc", "0:1", "0:1:1", "0:1:x", "0:1:log5", "1:nan:3", "inf",
        ] {
            assert!(
                parse_values("--damping", bad).is_err(),
                "{bad:?} should be refused"
            );
        }
    }

    #[test]
    fn every_list_is_checked_by_its_bounds() {
        let step = &PARAMS[param("step-size").unwrap()];
        assert!(step.parse_list("0.5,3").is_err());
        let upd = &PARAMS[param("updates-per-tick").unwrap()];
        assert!(upd
            .parse_list("1.5")
            .unwrap_err()
            .to_string()
            .contains("whole numbers"));
        let cap = &PARAMS[param("max-joint-vel").unwrap()];
        assert_eq!(
            cap.parse_list("none,0.01").unwrap(),
            vec![Value::Absent, Value::Number(0.01)]
        );
        let solver = &PARAMS[param("solver").unwrap()];
        assert!(solver.parse_list("lm,xx").is_err());
    }

    #[test]
    fn grid_is_the_product_in_a_fixed_order() {
        let g = grid(&[
            ("damping", "0.01,0.05,0.15,0.5,1"),
            ("step-size", "0.1,0.25,0.5,1"),
        ]);
        let cells = g.cells().unwrap();
        assert_eq!(cells.len(), 40);
        assert_eq!(g.len(), 40);
        assert!(cells.iter().enumerate().all(|(i, c)| c.index == i));
        let at = |c: &Cell| {
            (
                c.traj().to_string(),
                c.value("damping").clone(),
                c.value("step_size").clone(),
            )
        };
        assert_eq!(
            at(&cells[0]),
            ("fixed".into(), Value::Number(0.01), Value::Number(0.1))
        );
        assert_eq!(at(&cells[1]).2, Value::Number(0.25));
        assert_eq!(at(&cells[4]).1, Value::Number(0.05));
        assert_eq!(cells[20].traj(), "circle");
        let keys: HashSet<String> = cells.iter().map(Cell::key).collect();
        assert_eq!(keys.len(), 40);
        assert_eq!(
            cells[0].key(),
            "fixed,default,lm,2,0.01,,0.01,0.1,0.3,,0,40",
            "the results file's key"
        );
    }

    #[test]
    fn a_cell_runs_what_its_values_say() {
        let g = grid(&[
            ("solver", "gn"),
            ("step-size", "0.25"),
            ("max-joint-vel", "2"),
        ]);
        let cell = &g.cells().unwrap()[1];
        let run = cell.run().unwrap();
        assert_eq!(run.traj, "circle");
        assert_eq!(run.params.solver.kind(), SolverKind::Gn);
        assert_eq!(run.params.solver.step_size(), 0.25);
        assert_eq!(run.params.max_joint_vel, Some(PerJoint::All(2.0)));
        assert_eq!(*cell.value("damping"), Value::Absent, "gn has no damping");
    }

    #[test]
    fn damping_for_a_solver_without_damping_is_refused() {
        let g = grid(&[("solver", "lm,gn"), ("damping", "0.01,0.1")]);
        let e = g.cells().unwrap_err().to_string();
        assert!(e.contains("--damping") && e.contains("gn"), "{e}");
        assert!(grid(&[("solver", "lm,gn,gd")]).cells().is_ok());
    }

    #[test]
    fn shards_partition_the_grid() {
        let g = grid(&[
            ("traj", "fixed"),
            ("controller", "default,blog"),
            ("duration", "1"),
            ("damping", "0.1,0.2,0.3"),
            ("step-size", "0.5,1"),
            ("rotation-weight", "0.3,1"),
            ("max-joint-vel", "none,1"),
            ("posture-gain", "0,0.05"),
        ]);
        let cells = g.cells().unwrap();
        for n in 1..=5 {
            let mut seen = vec![0; cells.len()];
            for k in 0..n {
                let s = Shard::parse(&format!("{k}/{n}")).unwrap();
                for c in cells.iter().filter(|c| s.contains(c)) {
                    seen[c.index] += 1;
                }
            }
            assert!(seen.iter().all(|&x| x == 1), "{n} shards");
        }
        for bad in ["5/4", "4/4", "0/0", "-1/4", "1", "a/b", "1/2/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn slurm_variables_give_the_shard() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        assert_eq!(Shard::from_slurm(env(&[])).unwrap(), None);
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap();
        assert_eq!(s, Some(Shard { index: 2, count: 4 }));
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap();
        assert_eq!(s, Some(Shard { index: 2, count: 4 }));
        assert!(Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4")
        ]))
        .is_err());
        assert!(Shard::from_slurm(env(&[("SLURM_ARRAY_TASK_ID", "1")])).is_err());
    }
}
