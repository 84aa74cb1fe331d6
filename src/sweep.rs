//! Parameter sweeps: a grid of closed-loop runs (no rendering), run on all cores, resumable,
//! shardable across a Slurm job array, summarised as CSV, JSON, heatmaps and a table.
//!
//! A sweep folder holds `grid.json` (the sweep's definition), `sweep.csv` (one row per cell,
//! appended as cells finish) and, once complete, `sweep.json` and `heatmap-*.png`. A shard
//! writes `parts/shard-K-of-N.csv` instead; `simrun sweep merge DIR` joins the parts.

use std::collections::{BTreeMap, HashSet};
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::{self, finite, ModelSource};
use crate::ik::SolverKind;
use crate::kin::EndEffector;
use crate::mj::Model;
use crate::sim::{simulate_with, Controller, LoopParams, Metrics};
use crate::traj::Trajectory;
use crate::Error;

/// Largest grid simrun expands.
pub const MAX_CELLS: usize = 1_000_000;

/// The swept values; the grid is their product, in this field order (the last varies fastest).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Trajectory names or files.
    pub traj: Vec<String>,
    /// Controllers.
    pub controller: Vec<Controller>,
    /// Solvers.
    pub solver: Vec<SolverKind>,
    /// IK updates per tick.
    pub updates_per_tick: Vec<u32>,
    /// Tolerances (m).
    pub tol: Vec<f64>,
    /// Run lengths (s); empty means each trajectory's own.
    pub duration: Vec<f64>,
    /// Levenberg-Marquardt damping λ.
    pub damping: Vec<f64>,
    /// Step sizes.
    pub step_size: Vec<f64>,
    /// Metres per radian of orientation error (for trajectories with an orientation).
    pub rotation_weight: Vec<f64>,
    /// Caps on a joint target's change per tick (rad); `None` for no cap.
    pub max_joint_step: Vec<Option<f64>>,
    /// Nullspace pull toward the model's `home` keyframe per update; 0 for none.
    pub posture_gain: Vec<f64>,
}

/// One cell of the grid: every parameter of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Position in the expanded grid.
    pub index: usize,
    /// Trajectory.
    pub traj: String,
    /// Controller.
    pub controller: Controller,
    /// Solver.
    pub solver: SolverKind,
    /// IK updates per tick.
    pub updates_per_tick: u32,
    /// Tolerance (m).
    pub tol: f64,
    /// Run length (s), `None` for the trajectory's own.
    pub duration: Option<f64>,
    /// Damping λ.
    pub damping: f64,
    /// Step size.
    pub step_size: f64,
    /// Metres per radian of orientation error.
    pub rotation_weight: f64,
    /// Cap on a joint target's change per tick (rad).
    pub max_joint_step: Option<f64>,
    /// Posture gain, 0 for none.
    pub posture_gain: f64,
}

impl Cell {
    /// The parameters as text, the identity of a cell in the CSV files (its index excluded,
    /// so that a changed grid still recognises cells already run).
    pub fn key(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.traj,
            controller_name(self.controller),
            solver_name(self.solver),
            self.updates_per_tick,
            self.tol,
            self.duration.map_or(String::new(), |d| d.to_string()),
            self.damping,
            self.step_size,
            self.rotation_weight,
            self.max_joint_step.map_or(String::new(), |d| d.to_string()),
            self.posture_gain
        )
    }

    /// A short label, e.g. `circle λ=0.15 α=0.5`.
    pub fn label(&self, grid: &Grid) -> String {
        let mut parts = Vec::new();
        if grid.traj.len() > 1 {
            parts.push(self.traj.clone());
        }
        if grid.controller.len() > 1 {
            parts.push(controller_name(self.controller).to_string());
        }
        if grid.solver.len() > 1 {
            parts.push(solver_name(self.solver).to_string());
        }
        if grid.rotation_weight.len() > 1 {
            parts.push(format!("w={}", self.rotation_weight));
        }
        if grid.max_joint_step.len() > 1 {
            parts.push(match self.max_joint_step {
                Some(cap) => format!("cap={cap}"),
                None => "no cap".to_string(),
            });
        }
        if grid.posture_gain.len() > 1 {
            parts.push(format!("posture={}", self.posture_gain));
        }
        parts.push(format!("λ={} α={}", self.damping, self.step_size));
        parts.join(" ")
    }
}

fn controller_name(c: Controller) -> &'static str {
    match c {
        Controller::Default => "default",
        Controller::Blog => "blog",
    }
}

fn solver_name(s: SolverKind) -> &'static str {
    match s {
        SolverKind::Lm => "lm",
        SolverKind::Gn => "gn",
        SolverKind::Gd => "gd",
    }
}

/// One cell: a single run with [`LoopParams::default`] on the fixed and circle trajectories.
impl Default for Grid {
    fn default() -> Grid {
        let p = LoopParams::default();
        Grid {
            traj: vec!["fixed".into(), "circle".into()],
            controller: vec![p.controller],
            solver: vec![p.solver],
            updates_per_tick: vec![p.updates_per_tick],
            tol: vec![p.tol],
            duration: vec![],
            damping: vec![p.damping],
            step_size: vec![p.step_size],
            rotation_weight: vec![p.rotation_weight],
            max_joint_step: vec![p.max_joint_step],
            posture_gain: vec![0.0],
        }
    }
}

impl Grid {
    /// Number of cells.
    pub fn len(&self) -> usize {
        [
            self.traj.len(),
            self.controller.len(),
            self.solver.len(),
            self.updates_per_tick.len(),
            self.tol.len(),
            self.duration.len().max(1),
            self.damping.len(),
            self.step_size.len(),
            self.rotation_weight.len(),
            self.max_joint_step.len(),
            self.posture_gain.len(),
        ]
        .iter()
        .product()
    }

    /// Whether the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every cell, in index order.
    pub fn cells(&self) -> Vec<Cell> {
        let durations: Vec<Option<f64>> = if self.duration.is_empty() {
            vec![None]
        } else {
            self.duration.iter().map(|d| Some(*d)).collect()
        };
        let mut cells = Vec::with_capacity(self.len());
        for traj in &self.traj {
            for &controller in &self.controller {
                for &solver in &self.solver {
                    for &updates_per_tick in &self.updates_per_tick {
                        for &tol in &self.tol {
                            for &duration in &durations {
                                for &rotation_weight in &self.rotation_weight {
                                    for &max_joint_step in &self.max_joint_step {
                                        for &posture_gain in &self.posture_gain {
                                            for &damping in &self.damping {
                                                for &step_size in &self.step_size {
                                                    cells.push(Cell {
                                                        index: cells.len(),
                                                        traj: traj.clone(),
                                                        controller,
                                                        solver,
                                                        updates_per_tick,
                                                        tol,
                                                        duration,
                                                        damping,
                                                        step_size,
                                                        rotation_weight,
                                                        max_joint_step,
                                                        posture_gain,
                                                    });
                                                }
                                            }
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        cells
    }
}

/// Which slice of the grid a process runs: cells with `index % count == shard`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    finite(flag, v)
}

/// One finished cell: its parameters and metrics, as a `sweep.csv` row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The cell.
    #[serde(flatten)]
    pub cell: Cell,
    /// Whether the run stayed finite (no MuJoCo warning, no NaN).
    pub finite: bool,
    /// Error at the end (m).
    pub final_error: f64,
    /// First time within tol (s); `None` when never.
    pub time_to_tol: Option<f64>,
    /// RMS error after 1 s (m).
    pub rms_error_after_1s: f64,
    /// Largest error after 1 s (m).
    pub max_error_after_1s: f64,
    /// Fraction of ticks within tol.
    pub fraction_within_tol: f64,
    /// A joint reached its range.
    pub hit_joint_limit: bool,
    /// An actuator reached its force limit.
    pub hit_force_limit: bool,
    /// Wall time of the cell (s).
    pub wall_s: f64,
}

/// The CSV columns, in order.
pub const COLUMNS: [&str; 21] = [
    "index",
    "traj",
    "controller",
    "solver",
    "updates_per_tick",
    "tol",
    "duration",
    "damping",
    "step_size",
    "rotation_weight",
    "max_joint_step",
    "posture_gain",
    "finite",
    "final_error",
    "time_to_tol",
    "rms_error_after_1s",
    "max_error_after_1s",
    "fraction_within_tol",
    "hit_joint_limit",
    "hit_force_limit",
    "wall_s",
];

impl Row {
    fn from_metrics(cell: Cell, m: Option<&Metrics>, wall_s: f64) -> Row {
        match m {
            Some(m) => Row {
                cell,
                finite: true,
                final_error: m.final_error,
                time_to_tol: m.time_to_tol,
                rms_error_after_1s: m.rms_error_after_1s,
                max_error_after_1s: m.max_error_after_1s,
                fraction_within_tol: m.fraction_within_tol,
                hit_joint_limit: m.hit_joint_limit,
                hit_force_limit: m.hit_force_limit,
                wall_s,
            },
            None => Row {
                cell,
                finite: false,
                final_error: f64::NAN,
                time_to_tol: None,
                rms_error_after_1s: f64::NAN,
                max_error_after_1s: f64::NAN,
                fraction_within_tol: 0.0,
                hit_joint_limit: false,
                hit_force_limit: false,
                wall_s,
            },
        }
    }

    /// The row as one CSV line (no newline). Numbers use the shortest text that reads back
    /// exactly; no field can hold a comma (trajectory names with commas are refused).
    pub fn to_csv(&self) -> String {
        let optional = |v: Option<f64>| v.map_or(String::new(), |t| t.to_string());
        format!(
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.cell.index,
            self.cell.key(),
            self.finite,
            self.final_error,
            optional(self.time_to_tol),
            self.rms_error_after_1s,
            self.max_error_after_1s,
            self.fraction_within_tol,
            self.hit_joint_limit,
            self.hit_force_limit,
            self.wall_s
        )
    }

    /// Parses a line written by [`Row::to_csv`]; `None` for anything else (a partial line).
    pub fn from_csv(line: &str) -> Option<Row> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != COLUMNS.len() {
            return None;
        }
        let num = |s: &str| s.parse::<f64>().ok();
        let controller = match f[2] {
            "default" => Controller::Default,
            "blog" => Controller::Blog,
            _ => return None,
        };
        let solver = match f[3] {
            "lm" => SolverKind::Lm,
            "gn" => SolverKind::Gn,
            "gd" => SolverKind::Gd,
            _ => return None,
        };
        Some(Row {
            cell: Cell {
                index: f[0].parse().ok()?,
                traj: f[1].to_string(),
                controller,
                solver,
                updates_per_tick: f[4].parse().ok()?,
                tol: num(f[5])?,
                duration: if f[6].is_empty() {
                    None
                } else {
                    Some(num(f[6])?)
                },
                damping: num(f[7])?,
                step_size: num(f[8])?,
                rotation_weight: num(f[9])?,
                max_joint_step: if f[10].is_empty() {
                    None
                } else {
                    Some(num(f[10])?)
                },
                posture_gain: num(f[11])?,
            },
            finite: f[12].parse().ok()?,
            final_error: num(f[13])?,
            time_to_tol: if f[14].is_empty() {
                None
            } else {
                Some(num(f[14])?)
            },
            rms_error_after_1s: num(f[15])?,
            max_error_after_1s: num(f[16])?,
            fraction_within_tol: num(f[17])?,
            hit_joint_limit: f[18].parse().ok()?,
            hit_force_limit: f[19].parse().ok()?,
            wall_s: num(f[20])?,
        })
    }
}

/// Reads the complete rows of a results file. A last line without its newline (a write cut
/// short by a kill) is dropped and the file truncated to the last complete row, so appends
/// continue from a clean end; a damaged line elsewhere is an error.
pub fn read_rows(path: &Path, repair: bool) -> Result<Vec<Row>, Error> {
    let shown = path.display();
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(Error::Output(format!("cannot read {shown}: {e}"))),
    };
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    if complete < text.len() && repair {
        let file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| Error::Output(format!("cannot repair {shown}: {e}")))?;
        file.set_len(complete as u64)
            .map_err(|e| Error::Output(format!("cannot repair {shown}: {e}")))?;
    }
    let mut rows = Vec::new();
    for (i, line) in text[..complete].lines().enumerate() {
        if i == 0 && line == COLUMNS.join(",") {
            continue;
        }
        if i == 0 && line.starts_with("index,") {
            return Err(Error::Output(format!(
                "{shown} has the columns of another simrun version; sweep into a new --out"
            )));
        }
        rows.push(
            Row::from_csv(line)
                .ok_or_else(|| Error::Output(format!("{shown}:{}: not a sweep row", i + 1)))?,
        );
    }
    Ok(rows)
}

/// An append-only results file, written a whole row at a time.
struct RowWriter {
    file: Mutex<std::fs::File>,
    path: PathBuf,
}

impl RowWriter {
    fn open(path: &Path) -> Result<RowWriter, Error> {
        let fresh = std::fs::metadata(path).map_or(true, |m| m.len() == 0);
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| Error::Output(format!("cannot write {}: {e}", path.display())))?;
        if fresh {
            writeln!(file, "{}", COLUMNS.join(","))
                .map_err(|e| Error::Output(format!("cannot write {}: {e}", path.display())))?;
        }
        Ok(RowWriter {
            file: Mutex::new(file),
            path: path.to_path_buf(),
        })
    }

    fn append(&self, row: &Row) -> Result<(), Error> {
        // One write per row on an O_APPEND file: a kill can cut only the row in flight.
        let line = format!("{}\n", row.to_csv());
        let mut file = self.file.lock().expect("row writer poisoned");
        file.write_all(line.as_bytes())
            .map_err(|e| Error::Output(format!("cannot write {}: {e}", self.path.display())))
    }
}

/// Everything a sweep needs besides its grid.
#[derive(Debug, Clone)]
pub struct SweepConfig {
    /// The grid.
    pub grid: Grid,
    /// The arm.
    pub model: ModelSource,
    /// End-effector body.
    pub body: String,
    /// Worker threads.
    pub jobs: usize,
    /// Slice of the grid, for job arrays.
    pub shard: Option<Shard>,
    /// The sweep folder.
    pub dir: PathBuf,
}

/// The loop parameters of `cell`; `posture` is the model's `home` keyframe, which a cell
/// with a posture gain pulls toward.
pub fn cell_params(cell: &Cell, traj: &Trajectory, posture: Option<&[f64]>) -> LoopParams {
    LoopParams {
        controller: cell.controller,
        options: cell.controller.options(),
        solver: cell.solver,
        updates_per_tick: cell.updates_per_tick,
        tol: cell.tol,
        duration: cell.duration.or(traj.duration).unwrap_or(4.0),
        damping: cell.damping,
        step_size: cell.step_size,
        rotation_weight: cell.rotation_weight,
        max_joint_step: cell.max_joint_step,
        posture: posture
            .filter(|_| cell.posture_gain > 0.0)
            .map(<[f64]>::to_vec),
        posture_gain: cell.posture_gain,
        ..LoopParams::default()
    }
}

/// The model's `home` keyframe, which `--posture-gain` pulls toward.
fn home_pose(model: &Model) -> Option<Vec<f64>> {
    model.key("home").map(|k| model.key_qpos(k))
}

/// Runs one cell. An unstable run is a row with `finite = false`, not an error.
pub fn run_cell(
    model: &Model,
    ee: EndEffector,
    traj: &Trajectory,
    cell: &Cell,
) -> Result<Row, Error> {
    let start = match &traj.start {
        Some(s) => s.clone(),
        None => model
            .key("home")
            .map_or_else(|| vec![0.0; model.nq()], |k| model.key_qpos(k)),
    };
    let t = Instant::now();
    let home = home_pose(model);
    let params = cell_params(cell, traj, home.as_deref());
    let result = simulate_with(model, traj, ee, &start, &params, &mut ());
    let wall = t.elapsed().as_secs_f64();
    match result {
        Ok(metrics) => Ok(Row::from_metrics(cell.clone(), Some(&metrics), wall)),
        Err(Error::Unstable(_)) => Ok(Row::from_metrics(cell.clone(), None, wall)),
        Err(e) => Err(e),
    }
}

/// Validates the grid against the model and trajectories before any cell runs.
pub fn check(
    cfg: &SweepConfig,
) -> Result<(Model, EndEffector, BTreeMap<String, Trajectory>), Error> {
    let g = &cfg.grid;
    for (name, empty) in [
        ("--traj", g.traj.is_empty()),
        ("--controller", g.controller.is_empty()),
        ("--solver", g.solver.is_empty()),
        ("--updates-per-tick", g.updates_per_tick.is_empty()),
        ("--tol", g.tol.is_empty()),
        ("--damping", g.damping.is_empty()),
        ("--step-size", g.step_size.is_empty()),
        ("--rotation-weight", g.rotation_weight.is_empty()),
        ("--max-joint-step", g.max_joint_step.is_empty()),
        ("--posture-gain", g.posture_gain.is_empty()),
    ] {
        if empty {
            return Err(Error::Config(format!("{name} has no values")));
        }
    }
    for (bounds, values) in [
        (config::DAMPING, &g.damping),
        (config::STEP_SIZE, &g.step_size),
        (config::TOL, &g.tol),
        (config::DURATION, &g.duration),
        (config::ROTATION_WEIGHT, &g.rotation_weight),
        (config::POSTURE_GAIN, &g.posture_gain),
    ] {
        for &v in values {
            bounds.check(v)?;
        }
    }
    for cap in g.max_joint_step.iter().flatten() {
        config::MAX_JOINT_STEP.check(*cap)?;
    }
    if let Some(u) = g.updates_per_tick.iter().find(|u| !(1..=1000).contains(*u)) {
        return Err(Error::Config(format!(
            "--updates-per-tick must be 1 to 1000, got {u}"
        )));
    }
    if g.len() > MAX_CELLS {
        return Err(Error::Config(format!(
            "the grid has {} cells; the limit is {MAX_CELLS}",
            g.len()
        )));
    }
    let model = crate::run::load_model(&cfg.model)?;
    model.position_servos()?;
    let ee = EndEffector::find(&model, &cfg.body, None)?;
    if g.posture_gain.iter().any(|k| *k > 0.0) && home_pose(&model).is_none() {
        return Err(Error::Config(
            "--posture-gain pulls toward the keyframe \"home\", which the model does not have"
                .into(),
        ));
    }
    let mut trajs = BTreeMap::new();
    for name in &g.traj {
        if name.contains(',') {
            return Err(Error::Config(format!(
                "trajectory name {name:?} contains a comma"
            )));
        }
        let t = Trajectory::find(name)?;
        if let Some(start) = &t.start {
            if start.len() != model.nq() {
                return Err(Error::Config(format!(
                    "trajectory {name} gives {} start joint angles; the model has {}",
                    start.len(),
                    model.nq()
                )));
            }
        }
        trajs.insert(name.clone(), t);
    }
    Ok((model, ee, trajs))
}

/// What [`run_sweep`] did.
#[derive(Debug)]
pub struct SweepReport {
    /// Cells of this process's slice.
    pub cells: usize,
    /// Cells skipped because their rows already existed.
    pub skipped: usize,
    /// Cells run now.
    pub ran: usize,
    /// Wall time of the cells run now (s).
    pub wall_s: f64,
    /// All rows of this slice, in grid order.
    pub rows: Vec<Row>,
}

/// Runs the cells of `cfg` not yet in its results file, on `cfg.jobs` threads.
pub fn run_sweep(cfg: &SweepConfig) -> Result<SweepReport, Error> {
    let (model, ee, trajs) = check(cfg)?;
    std::fs::create_dir_all(&cfg.dir)
        .map_err(|e| Error::Output(format!("cannot create {}: {e}", cfg.dir.display())))?;
    write_grid(cfg)?;
    let results = results_path(cfg);
    if let Some(parent) = results.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|e| Error::Output(format!("cannot create {}: {e}", parent.display())))?;
    }
    let existing = read_rows(&results, true)?;
    let done: HashSet<String> = existing.iter().map(|r| r.cell.key()).collect();
    let mine: Vec<Cell> = cfg
        .grid
        .cells()
        .into_iter()
        .filter(|c| cfg.shard.is_none_or(|s| s.contains(c)))
        .collect();
    let todo: Vec<&Cell> = mine.iter().filter(|c| !done.contains(&c.key())).collect();
    let writer = RowWriter::open(&results)?;
    let next = AtomicUsize::new(0);
    let failure: Mutex<Option<Error>> = Mutex::new(None);
    let started = Instant::now();
    let jobs = cfg.jobs.clamp(1, todo.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                if crate::interrupt::requested() || failure.lock().map_or(true, |f| f.is_some()) {
                    return;
                }
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(cell) = todo.get(i) else { return };
                let result = run_cell(&model, ee, &trajs[&cell.traj], cell)
                    .and_then(|row| writer.append(&row));
                match result {
                    Ok(()) => {}
                    // Ctrl-C reached the cell's own loop: drop the cell, it reruns on resume.
                    Err(Error::Interrupted(_)) => return,
                    Err(e) => {
                        if let Ok(mut f) = failure.lock() {
                            f.get_or_insert(e);
                        }
                        return;
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    let wall_s = started.elapsed().as_secs_f64();
    let ran = next.load(Ordering::Relaxed).min(todo.len());
    // Rows of this slice in grid order; rows of cells no longer in the grid are kept in the
    // file but not reported.
    let keys: BTreeMap<String, usize> = mine.iter().map(|c| (c.key(), c.index)).collect();
    let mut rows: Vec<Row> = read_rows(&results, false)?
        .into_iter()
        .filter_map(|mut r| {
            keys.get(&r.cell.key()).map(|&i| {
                r.cell.index = i;
                r
            })
        })
        .collect();
    rows.sort_by_key(|r| r.cell.index);
    rows.dedup_by_key(|r| r.cell.index);
    Ok(SweepReport {
        cells: mine.len(),
        skipped: mine.len() - todo.len(),
        ran,
        wall_s,
        rows,
    })
}

fn results_path(cfg: &SweepConfig) -> PathBuf {
    match cfg.shard {
        None => cfg.dir.join("sweep.csv"),
        Some(s) => cfg
            .dir
            .join("parts")
            .join(format!("shard-{}-of-{}.csv", s.index, s.count)),
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct GridFile {
    grid: Grid,
    model: String,
    body: String,
}

fn write_grid(cfg: &SweepConfig) -> Result<(), Error> {
    let file = GridFile {
        grid: cfg.grid.clone(),
        model: match &cfg.model {
            ModelSource::Builtin => String::new(),
            ModelSource::File(p) => p.display().to_string(),
        },
        body: cfg.body.clone(),
    };
    let value = serde_json::to_value(&file).map_err(|e| Error::Output(e.to_string()))?;
    crate::output::write_json(&cfg.dir.join("grid.json"), &value)
}

/// Reads the grid a sweep folder was made with.
pub fn read_grid(dir: &Path) -> Result<(Grid, ModelSource, String), Error> {
    let path = dir.join("grid.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        Error::Config(format!(
            "cannot read {}: {e} (is {} a sweep folder?)",
            path.display(),
            dir.display()
        ))
    })?;
    let file: GridFile = serde_json::from_str(&text)
        .map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
    let model = if file.model.is_empty() {
        ModelSource::Builtin
    } else {
        ModelSource::File(file.model.into())
    };
    Ok((file.grid, model, file.body))
}

/// What [`merge`] found.
#[derive(Debug)]
pub struct MergeReport {
    /// Rows merged, in grid order.
    pub rows: Vec<Row>,
    /// Grid cells with no row in any part.
    pub missing: Vec<usize>,
    /// Cells with rows in more than one part (or twice in one).
    pub duplicates: Vec<usize>,
}

/// Joins `DIR/parts/*.csv` into `DIR/sweep.csv`.
pub fn merge(dir: &Path) -> Result<MergeReport, Error> {
    let (grid, _, _) = read_grid(dir)?;
    let parts_dir = dir.join("parts");
    let mut parts: Vec<PathBuf> = std::fs::read_dir(&parts_dir)
        .map_err(|e| Error::Config(format!("cannot read {}: {e}", parts_dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    parts.sort();
    let keys: BTreeMap<String, usize> = grid
        .cells()
        .into_iter()
        .map(|c| (c.key(), c.index))
        .collect();
    let mut by_index: BTreeMap<usize, Row> = BTreeMap::new();
    let mut duplicates = Vec::new();
    for part in &parts {
        for mut row in read_rows(part, false)? {
            let Some(&i) = keys.get(&row.cell.key()) else {
                continue;
            };
            row.cell.index = i;
            if by_index.insert(i, row).is_some() {
                duplicates.push(i);
            }
        }
    }
    let missing: Vec<usize> = (0..grid.len())
        .filter(|i| !by_index.contains_key(i))
        .collect();
    let rows: Vec<Row> = by_index.into_values().collect();
    write_rows_sorted(&dir.join("sweep.csv"), &rows)?;
    Ok(MergeReport {
        rows,
        missing,
        duplicates,
    })
}

/// Rewrites a results file in grid order (atomically).
pub fn write_rows_sorted(path: &Path, rows: &[Row]) -> Result<(), Error> {
    crate::output::write_atomic(path, |w| {
        writeln!(w, "{}", COLUMNS.join(","))?;
        for r in rows {
            writeln!(w, "{}", r.to_csv())?;
        }
        Ok(())
    })
}

/// The best row of each trajectory by RMS error after 1 s (finite runs only).
pub fn best_per_trajectory(rows: &[Row]) -> BTreeMap<String, &Row> {
    let mut best: BTreeMap<String, &Row> = BTreeMap::new();
    for r in rows
        .iter()
        .filter(|r| r.finite && r.rms_error_after_1s.is_finite())
    {
        let slot = best.entry(r.cell.traj.clone()).or_insert(r);
        if r.rms_error_after_1s < slot.rms_error_after_1s {
            *slot = r;
        }
    }
    best
}

/// Parameters the table has no column of.
const EXTRAS: usize = 6;

impl Cell {
    /// The parameters the table has no column of, as `name=value` pairs.
    fn extras(&self) -> [(&'static str, String); EXTRAS] {
        [
            ("upd", self.updates_per_tick.to_string()),
            ("tol", self.tol.to_string()),
            ("T", self.duration.map_or("-".into(), |d| d.to_string())),
            ("w", self.rotation_weight.to_string()),
            (
                "cap",
                self.max_joint_step.map_or("none".into(), |c| c.to_string()),
            ),
            ("posture", self.posture_gain.to_string()),
        ]
    }
}

/// Of the parameters besides trajectory, controller, solver, damping and step size, those
/// that differ between `rows`, as a function giving a cell's `name=value` pairs of them.
pub(crate) fn varying_extras(rows: &[Row]) -> impl Fn(&Cell) -> Vec<String> {
    let varying: Vec<usize> = (0..EXTRAS)
        .filter(|&k| {
            let mut values = rows.iter().map(|r| r.cell.extras()[k].1.clone());
            let first = values.next();
            values.any(|v| Some(v) != first)
        })
        .collect();
    move |c: &Cell| {
        let e = c.extras();
        varying
            .iter()
            .map(|&k| format!("{}={}", e[k].0, e[k].1))
            .collect()
    }
}

/// The table printed at the end of a sweep, best cell of each trajectory marked with `*`.
/// Parameters without a column of their own are listed last when they vary between rows.
pub fn table(rows: &[Row]) -> String {
    let best = best_per_trajectory(rows);
    let extras = varying_extras(rows);
    let any_extras = rows.first().is_some_and(|r| !extras(&r.cell).is_empty());
    let mut out = format!(
        "  {:<8} {:<8} {:<6} {:>8} {:>6} {:>12} {:>12} {:>10} {:>8} {:>7}  {}\n",
        "traj",
        "control",
        "solver",
        "damping",
        "step",
        "final (mm)",
        "RMS>1s (mm)",
        "reach (s)",
        "in tol",
        "limits",
        if any_extras { "other" } else { "" }
    );
    for r in rows {
        let mark = if best.get(&r.cell.traj).is_some_and(|b| std::ptr::eq(*b, r)) {
            "*"
        } else {
            " "
        };
        let limits = match (r.hit_joint_limit, r.hit_force_limit) {
            (false, false) => "-",
            (true, false) => "joint",
            (false, true) => "force",
            (true, true) => "both",
        };
        out += &format!(
            "{mark} {:<8} {:<8} {:<6} {:>8} {:>6} {:>12} {:>12} {:>10} {:>7.0}% {:>7}  {}\n",
            r.cell.traj,
            controller_name(r.cell.controller),
            solver_name(r.cell.solver),
            r.cell.damping,
            r.cell.step_size,
            if r.finite {
                format!("{:.2}", r.final_error * 1e3)
            } else {
                "unstable".into()
            },
            if r.finite {
                format!("{:.2}", r.rms_error_after_1s * 1e3)
            } else {
                "-".into()
            },
            r.time_to_tol.map_or("never".into(), |t| format!("{t:.3}")),
            r.fraction_within_tol * 100.0,
            limits,
            extras(&r.cell).join(" ")
        );
    }
    out
}

/// Runs `simrun sweep` (or `simrun sweep merge`), printing the table to stdout.
pub fn main(args: &crate::cli::SweepArgs) -> Result<(), Error> {
    use crate::cli::SweepCommand;
    if let Some(SweepCommand::Merge { dir }) = &args.command {
        let report = merge(dir)?;
        finish_outputs(dir, &report.rows)?;
        print!("{}", table(&report.rows));
        println!("{}: merged {} cells", dir.display(), report.rows.len());
        if !report.duplicates.is_empty() {
            println!("duplicate cells (kept the last): {:?}", report.duplicates);
        }
        if !report.missing.is_empty() {
            return Err(Error::Output(format!(
                "{} of {} cells are missing: {:?}{}",
                report.missing.len(),
                report.rows.len() + report.missing.len(),
                &report.missing[..report.missing.len().min(20)],
                if report.missing.len() > 20 {
                    " …"
                } else {
                    ""
                }
            )));
        }
        return Ok(());
    }
    let cfg = config_from_args(args, |k| std::env::var(k).ok())?;
    if args.contact_sheet {
        if cfg.shard.is_some() {
            return Err(Error::Config(
                "--contact-sheet needs the whole grid: run it without --shard (or after merging)"
                    .into(),
            ));
        }
        let max = crate::output::contact_sheet::MAX_CELLS;
        if cfg.grid.len() > max {
            return Err(Error::Config(format!(
                "--contact-sheet holds at most {max} cells; this grid has {}",
                cfg.grid.len()
            )));
        }
        crate::output::plot::ensure_font()?;
    }
    let report = run_sweep(&cfg)?;
    // Ctrl-C or SIGTERM stopped handing out cells; the ones in flight finished.
    if crate::interrupt::requested() {
        return Err(Error::Interrupted(format!(
            "sweep interrupted: {} of {} cells done in {}; run the same command again to resume",
            report.rows.len(),
            report.cells,
            cfg.dir.display()
        )));
    }
    let rate = report.ran as f64 / report.wall_s.max(1e-9);
    match cfg.shard {
        Some(s) => {
            println!(
                "{}: shard {}/{}: {} cells ({} run now, {} already done), {:.1} cells/s",
                cfg.dir.display(),
                s.index,
                s.count,
                report.cells,
                report.ran,
                report.skipped,
                rate
            );
        }
        None => {
            write_rows_sorted(&cfg.dir.join("sweep.csv"), &report.rows)?;
            finish_outputs(&cfg.dir, &report.rows)?;
            print!("{}", table(&report.rows));
            println!(
                "{}: {} cells ({} run now, {} already done) on {} threads, {:.1} cells/s; * = best RMS error after 1 s per trajectory",
                cfg.dir.display(),
                report.cells,
                report.ran,
                report.skipped,
                cfg.jobs,
                rate
            );
            if let Some(which) = args.render {
                render_cells(&cfg, &report.rows, which)?;
            }
            if args.contact_sheet {
                let path = write_sheet(&cfg, &report.rows)?;
                println!("contact sheet: {}", path.display());
            }
        }
    }
    Ok(())
}

/// Builds the sweep's configuration from flags; `env` reads Slurm's variables.
pub fn config_from_args(
    args: &crate::cli::SweepArgs,
    env: impl Fn(&str) -> Option<String>,
) -> Result<SweepConfig, Error> {
    crate::config::check_arm(&args.arm)?;
    if args.arm.site.is_some() {
        return Err(Error::Config(
            "sweep steers a body; --site is not supported here".into(),
        ));
    }
    let names = |flag: &str, text: &str| -> Result<Vec<String>, Error> {
        let v: Vec<String> = text.split(',').map(|s| s.trim().to_string()).collect();
        if v.iter().any(String::is_empty) {
            return Err(Error::Config(format!(
                "{flag} has an empty value in {text:?}"
            )));
        }
        Ok(v)
    };
    let controller = names("--controller", &args.controller)?
        .iter()
        .map(|n| match n.as_str() {
            "default" => Ok(Controller::Default),
            "blog" => Ok(Controller::Blog),
            other => Err(Error::Config(format!(
                "--controller: unknown controller {other:?} (default, blog)"
            ))),
        })
        .collect::<Result<_, _>>()?;
    let solver = names("--solver", &args.solver)?
        .iter()
        .map(|n| match n.as_str() {
            "lm" => Ok(SolverKind::Lm),
            "gn" => Ok(SolverKind::Gn),
            "gd" => Ok(SolverKind::Gd),
            other => Err(Error::Config(format!(
                "--solver: unknown solver {other:?} (lm, gn, gd)"
            ))),
        })
        .collect::<Result<_, _>>()?;
    let updates_per_tick = parse_values("--updates-per-tick", &args.updates_per_tick)?
        .into_iter()
        .map(|v| {
            if v.fract() == 0.0 && (1.0..=1000.0).contains(&v) {
                Ok(v as u32)
            } else {
                Err(Error::Config(format!(
                    "--updates-per-tick must be whole numbers 1 to 1000, got {v}"
                )))
            }
        })
        .collect::<Result<_, _>>()?;
    let grid = Grid {
        traj: names("--traj", &args.traj)?,
        controller,
        solver,
        updates_per_tick,
        tol: parse_values("--tol", &args.tol)?,
        duration: args
            .duration
            .as_deref()
            .map(|d| parse_values("--duration", d))
            .transpose()?
            .unwrap_or_default(),
        damping: parse_values("--damping", &args.damping)?,
        step_size: parse_values("--step-size", &args.step_size)?,
        rotation_weight: parse_values("--rotation-weight", &args.rotation_weight)?,
        max_joint_step: args
            .max_joint_step
            .split(',')
            .map(|v| match v.trim() {
                "none" => Ok(vec![None]),
                v => Ok(parse_values("--max-joint-step", v)?
                    .into_iter()
                    .map(Some)
                    .collect()),
            })
            .collect::<Result<Vec<Vec<_>>, Error>>()?
            .concat(),
        posture_gain: parse_values("--posture-gain", &args.posture_gain)?,
    };
    let shard = match &args.shard {
        Some(text) => Some(Shard::parse(text)?),
        None => Shard::from_slurm(env)?,
    };
    let jobs = match args.jobs {
        Some(0) => return Err(Error::Config("--jobs must be at least 1".into())),
        Some(n) => n.min(1024),
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let cfg = SweepConfig {
        grid,
        model: crate::config::model_source(&args.arm),
        body: args.arm.body.clone(),
        jobs,
        shard,
        dir: args.out.clone(),
    };
    if cfg.dir.exists() && !cfg.dir.is_dir() {
        return Err(Error::Output(format!(
            "--out {} is a file, not a folder",
            cfg.dir.display()
        )));
    }
    Ok(cfg)
}

/// `sweep.json` and the heatmaps, from the rows of a complete sweep.
fn finish_outputs(dir: &Path, rows: &[Row]) -> Result<(), Error> {
    let value = serde_json::to_value(rows).map_err(|e| Error::Output(e.to_string()))?;
    crate::output::write_json(&dir.join("sweep.json"), &value)?;
    crate::output::heatmap::write_heatmaps(dir, rows)
}

/// Re-simulates the finite cells and tiles them into `DIR/contact-sheet.gif`.
fn write_sheet(cfg: &SweepConfig, rows: &[Row]) -> Result<PathBuf, Error> {
    let (model, ee, trajs) = check(cfg)?;
    let mut model = model;
    let (tw, th) = crate::output::contact_sheet::TILE;
    model.ensure_offscreen_size(tw, th);
    let home = home_pose(&model);
    let mut cells = Vec::new();
    for row in rows.iter().filter(|r| r.finite) {
        let traj = &trajs[&row.cell.traj];
        let start = traj.start.clone().unwrap_or_else(|| {
            model
                .key("home")
                .map_or_else(|| vec![0.0; model.nq()], |k| model.key_qpos(k))
        });
        let mut frames = Vec::new();
        simulate_with(
            &model,
            traj,
            ee,
            &start,
            &cell_params(&row.cell, traj, home.as_deref()),
            &mut frames,
        )?;
        cells.push((row.cell.label(&cfg.grid), frames));
    }
    let fps = LoopParams::default().fps;
    let frames = cells.iter().map(|(_, f)| f.len()).min().unwrap_or(0);
    let path = cfg.dir.join("contact-sheet.gif");
    let gl = crate::config::gl_request(None, std::env::var("MUJOCO_GL").ok().as_deref())?;
    crate::output::contact_sheet::write_contact_sheet(
        &path,
        &model,
        gl,
        &cells,
        fps,
        frames as f64 / fps,
    )?;
    Ok(path)
}

/// Renders chosen cells as ordinary runs under `DIR/render/`.
fn render_cells(
    cfg: &SweepConfig,
    rows: &[Row],
    which: crate::cli::RenderWhich,
) -> Result<(), Error> {
    let chosen: Vec<&Row> = match which {
        crate::cli::RenderWhich::Best => best_per_trajectory(rows).into_values().collect(),
        crate::cli::RenderWhich::All => rows.iter().collect(),
    };
    for row in chosen {
        let c = &row.cell;
        let mut argv: Vec<String> = vec![
            "simrun".into(),
            "-q".into(),
            "--overwrite".into(),
            "--overlay".into(),
        ];
        argv.extend(["--traj".into(), c.traj.clone()]);
        argv.extend(["--controller".into(), controller_name(c.controller).into()]);
        argv.extend(["--solver".into(), solver_name(c.solver).into()]);
        argv.extend(["--updates-per-tick".into(), c.updates_per_tick.to_string()]);
        argv.extend([
            "--tol".into(),
            c.tol.to_string(),
            "--damping".into(),
            c.damping.to_string(),
        ]);
        argv.extend([
            "--step-size".into(),
            c.step_size.to_string(),
            "--rotation-weight".into(),
            c.rotation_weight.to_string(),
            "--body".into(),
            cfg.body.clone(),
        ]);
        if let Some(cap) = c.max_joint_step {
            argv.extend(["--max-joint-step".into(), cap.to_string()]);
        }
        if c.posture_gain > 0.0 {
            argv.extend([
                "--posture".into(),
                "--posture-gain".into(),
                c.posture_gain.to_string(),
            ]);
        }
        if let Some(d) = c.duration {
            argv.extend(["--duration".into(), d.to_string()]);
        }
        if let ModelSource::File(p) = &cfg.model {
            argv.extend(["--model".into(), p.display().to_string()]);
        }
        let out = cfg.dir.join("render").join(format!("cell-{:05}", c.index));
        argv.extend(["--out".into(), out.display().to_string()]);
        let cli = <crate::cli::Cli as clap::Parser>::try_parse_from(&argv)
            .map_err(|e| Error::Config(e.to_string()))?;
        let run_cfg = crate::config::RunConfig::from_cli(
            &cli.run,
            std::env::var("MUJOCO_GL").ok().as_deref(),
        )?;
        let report = crate::run::run(&run_cfg)?;
        println!(
            "rendered {} -> {}",
            c.label(&cfg.grid),
            report.dir.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn grid_is_the_product_in_a_fixed_order() {
        let g = Grid {
            traj: vec!["fixed".into(), "circle".into()],
            controller: vec![Controller::Default],
            solver: vec![SolverKind::Lm],
            updates_per_tick: vec![4],
            tol: vec![0.01],
            duration: vec![],
            damping: vec![0.01, 0.05, 0.15, 0.5, 1.0],
            step_size: vec![0.1, 0.25, 0.5, 1.0],
            rotation_weight: vec![0.3],
            max_joint_step: vec![None],
            posture_gain: vec![0.0],
        };
        let cells = g.cells();
        assert_eq!(cells.len(), 40);
        assert_eq!(g.len(), 40);
        assert!(cells.iter().enumerate().all(|(i, c)| c.index == i));
        assert_eq!(
            (cells[0].traj.as_str(), cells[0].damping, cells[0].step_size),
            ("fixed", 0.01, 0.1)
        );
        assert_eq!((cells[1].damping, cells[1].step_size), (0.01, 0.25));
        assert_eq!((cells[4].damping, cells[4].step_size), (0.05, 0.1));
        assert_eq!(cells[20].traj, "circle");
        let keys: HashSet<String> = cells.iter().map(Cell::key).collect();
        assert_eq!(keys.len(), 40);
    }

    #[test]
    fn shards_partition_the_grid() {
        let g = Grid {
            traj: vec!["fixed".into()],
            controller: vec![Controller::Default, Controller::Blog],
            solver: vec![SolverKind::Lm],
            updates_per_tick: vec![4],
            tol: vec![0.01],
            duration: vec![1.0],
            damping: vec![0.1, 0.2, 0.3],
            step_size: vec![0.5, 1.0],
            rotation_weight: vec![0.3, 1.0],
            max_joint_step: vec![None, Some(0.01)],
            posture_gain: vec![0.0, 0.05],
        };
        let cells = g.cells();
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

    #[test]
    fn rows_round_trip_through_csv() {
        let cell = Cell {
            index: 7,
            traj: "circle".into(),
            controller: Controller::Blog,
            solver: SolverKind::Gd,
            updates_per_tick: 4,
            tol: 0.01,
            duration: None,
            damping: 0.1 + 0.2,
            step_size: 1.0 / 3.0,
            rotation_weight: 0.3,
            max_joint_step: Some(0.01),
            posture_gain: 0.0,
        };
        let row = Row::from_metrics(cell, None, 0.125);
        let back = Row::from_csv(&row.to_csv()).unwrap();
        assert_eq!(back.cell, row.cell);
        assert!(!back.finite && back.final_error.is_nan());
        assert!(Row::from_csv("7,circle,blog,gd,4,0.01,,0.3").is_none());
    }
}
