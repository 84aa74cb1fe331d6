//! Running a sweep: every cell of this process's slice not yet in its results file, on the
//! worker pool; the workers share one model (each cell has its own MuJoCo data).

use std::collections::{BTreeMap, HashSet};
use std::path::PathBuf;
use std::time::Instant;

use super::grid::{Cell, Grid, Shard, MAX_CELLS};
use super::params::{param, Value};
use super::results::{check_inputs, read_rows, write_grid, Row, RowWriter};
use crate::arm::{Arm, ArmSpec, Setup};
use crate::pool::Pool;
use crate::sim::{simulate_with, LoopParams, Observer};
use crate::traj::Trajectory;
use crate::{Error, Stop};

/// Everything a sweep needs.
#[derive(Debug, Clone)]
pub struct SweepConfig {
    /// The grid.
    pub grid: Grid,
    /// The arm and its end effector.
    pub arm: ArmSpec,
    /// Worker threads.
    pub jobs: usize,
    /// Slice of the grid, for job arrays.
    pub shard: Option<Shard>,
    /// The sweep folder.
    pub dir: PathBuf,
}

impl SweepConfig {
    /// The results file of this process: `sweep.csv`, or its shard's part.
    pub(crate) fn results_path(&self) -> PathBuf {
        match self.shard {
            None => self.dir.join("sweep.csv"),
            Some(s) => self
                .dir
                .join("parts")
                .join(format!("shard-{}-of-{}.csv", s.index, s.count)),
        }
    }
}

/// A sweep's arm, trajectories and cells, checked before any cell runs.
pub struct Prepared {
    /// The arm.
    pub arm: Arm,
    /// Each trajectory of the grid, by name, made ready for the arm.
    pub trajectories: BTreeMap<String, Setup>,
    /// Every cell of the grid.
    pub cells: Vec<Cell>,
    /// Ends a cell's loop early.
    pub stop: Stop,
}

/// What a sweep's results depend on besides each cell's own values (which its key holds):
/// the compiled model, the end effector, each trajectory as resolved for the arm, and the
/// versions of simrun and MuJoCo. Each is a 64-bit FNV-1a digest, in hex, by name.
pub fn input_digests(cfg: &SweepConfig, prepared: &Prepared) -> BTreeMap<String, String> {
    let hex = |bytes: &[u8]| format!("{:016x}", fnv1a(bytes));
    let mut inputs = BTreeMap::new();
    inputs.insert("model".into(), hex(&prepared.arm.model.to_bytes()));
    let ee = format!("{}|{}", cfg.arm.body, cfg.arm.site.as_deref().unwrap_or(""));
    inputs.insert("end effector".into(), hex(ee.as_bytes()));
    for (name, setup) in &prepared.trajectories {
        let t = &setup.trajectory;
        let text = match t.tasks.as_slice() {
            [task] if task.frame.is_none() => serde_json::json!({
                "path": task.path(),
                "orientation": task.orientation.map(|q| crate::kin::wxyz(&q)),
                "start": setup.start,
                "duration": t.duration,
            }),
            tasks => serde_json::json!({
                "tasks": (tasks.iter())
                    .map(crate::output::summary::TaskParameters::from)
                    .collect::<Vec<_>>(),
                "start": setup.start,
                "duration": t.duration,
            }),
        }
        .to_string();
        inputs.insert(format!("trajectory {name}"), hex(text.as_bytes()));
    }
    inputs.insert("simrun version".into(), env!("CARGO_PKG_VERSION").into());
    inputs.insert(
        "MuJoCo version".into(),
        crate::mj::version_text(crate::mj::library_version()),
    );
    inputs
}

/// 64-bit FNV-1a: a digest that is the same on every machine and Rust version.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Prepared {
    /// Loads the arm and the trajectories and expands the grid.
    pub fn new(cfg: &SweepConfig, stop: &Stop) -> Result<Prepared, Error> {
        if cfg.grid.len() > MAX_CELLS {
            return Err(crate::limits::Invalid::refused(
                "the grid",
                format!(
                    "the grid has {} cells; the limit is {MAX_CELLS}",
                    cfg.grid.len()
                ),
            )
            .into());
        }
        let cells = cfg.grid.cells()?;
        let mut found: Vec<(String, Trajectory)> = Vec::new();
        for cell in &cells {
            let name = cell.traj();
            if !found.iter().any(|(n, _)| n == name) {
                found.push((name.to_string(), Trajectory::find(name)?));
            }
        }
        // A task file's arm is the union of its tasks' chains: every trajectory of the sweep
        // must steer the same frames.
        let first = &found.first().expect("a grid has a cell").1;
        let frames = |t: &Trajectory| -> Vec<_> {
            (t.tasks.iter())
                .map(|k| (k.frame.clone(), k.relative_to().cloned()))
                .collect()
        };
        if let Some((name, _)) = found.iter().find(|(_, t)| frames(t) != frames(first)) {
            return Err(crate::limits::Invalid::refused("--traj", format!(
                "trajectory {name} steers other end effectors than {}: a sweep's trajectories steer the same ones",
                first.name
            ))
            .into());
        }
        let arm = Arm::load_for(&cfg.arm, first)?;
        let mut trajectories = BTreeMap::new();
        for (name, t) in &found {
            trajectories.insert(name.clone(), arm.setup(t)?);
        }
        let swept = &cfg.grid.lists[param("bandwidth").expect("bandwidth is a sweep parameter")];
        for b in swept.iter().filter_map(Value::number) {
            LoopParams::check_bandwidth(b, arm.model.timestep())?;
        }
        let wants_posture = cells
            .iter()
            .any(|c| c.value("posture-gain").number().is_some_and(|k| k > 0.0));
        if wants_posture {
            arm.posture_target("--posture-gain")?;
        }
        Ok(Prepared {
            arm,
            trajectories,
            cells,
            stop: stop.clone(),
        })
    }

    /// The start pose and loop parameters of `cell`.
    pub fn setup(&self, cell: &Cell) -> Result<(&Trajectory, Vec<f64>, LoopParams), Error> {
        let run = cell.run()?;
        let setup = &self.trajectories[&run.traj];
        let (traj, start) = (&setup.trajectory, setup.start.clone());
        let mut params = run.params;
        params.duration = run
            .duration
            .or(traj.duration)
            .unwrap_or(LoopParams::default().duration);
        if let Some(gain) = run.posture {
            let target = self.arm.posture_target("--posture-gain")?;
            params.posture = Some(crate::sim::Posture { target, gain });
        }
        Ok((traj, start, params))
    }

    /// Simulates `cell`, handing its ticks and frames to `observer`.
    pub fn simulate(
        &self,
        cell: &Cell,
        observer: &mut dyn Observer,
    ) -> Result<crate::sim::Metrics, Error> {
        let (traj, start, params) = self.setup(cell)?;
        simulate_with(
            &self.arm.model,
            traj,
            self.arm.ee,
            &start,
            &params,
            observer,
            &self.stop,
        )
    }

    /// Runs one cell. An unstable run is a row with `finite = false`, not an error.
    pub(crate) fn run_cell(&self, cell: &Cell) -> Result<Row, Error> {
        let t = Instant::now();
        let result = self.simulate(cell, &mut ());
        let wall = t.elapsed().as_secs_f64();
        match result {
            Ok(metrics) => Ok(Row::new(cell.clone(), Ok(&metrics), wall)),
            Err(Error::Unstable(why)) => Ok(Row::new(cell.clone(), Err(&why.to_string()), wall)),
            Err(e) => Err(e),
        }
    }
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
pub fn run_sweep(cfg: &SweepConfig, stop: &Stop) -> Result<SweepReport, Error> {
    let prepared = Prepared::new(cfg, stop)?;
    std::fs::create_dir_all(&cfg.dir)
        .map_err(|e| Error::Output(format!("cannot create {}: {e}", cfg.dir.display())))?;
    let inputs = input_digests(cfg, &prepared);
    check_inputs(&cfg.dir, &inputs)?;
    write_grid(&cfg.dir, &cfg.grid, &cfg.arm, &inputs)?;
    let results = cfg.results_path();
    if let Some(parent) = results.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|e| Error::Output(format!("cannot create {}: {e}", parent.display())))?;
    }
    let existing = read_rows(&results, true)?;
    let done: HashSet<String> = existing.iter().map(|r| r.cell.key()).collect();
    let mine: Vec<&Cell> = prepared
        .cells
        .iter()
        .filter(|c| cfg.shard.is_none_or(|s| s.contains(c)))
        .collect();
    let todo: Vec<&Cell> = mine
        .iter()
        .copied()
        .filter(|c| !done.contains(&c.key()))
        .collect();
    let writer = RowWriter::open(&results)?;
    let mut failure: Option<Error> = None;
    let mut ran = 0;
    let started = Instant::now();
    let pool = Pool::new(cfg.jobs.clamp(1, todo.len().max(1)))?;
    pool.run(
        todo.len(),
        || (),
        |(), i| {
            if stop.requested() {
                return Err(Error::Interrupted(String::new()));
            }
            prepared.run_cell(todo[i])
        },
        |_, result| {
            match result.and_then(|row| writer.append(&row)) {
                Ok(()) => ran += 1,
                // Ctrl-C reached the cell's own loop: drop the cell, it reruns on resume.
                Err(Error::Interrupted(_)) => return false,
                Err(e) => {
                    failure.get_or_insert(e);
                    return false;
                }
            }
            true
        },
    );
    if let Some(e) = failure {
        return Err(e);
    }
    let wall_s = started.elapsed().as_secs_f64();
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
