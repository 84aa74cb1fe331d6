//! A sweep's results: one row per finished cell in `sweep.csv` (or a shard's part), the
//! sweep's definition in `grid.json`, and merging the parts of a job array.
//!
//! The columns are `index`, one per row of [`PARAMS`], then the outcome's; a row is written
//! with one `write` on an append-only file, so a kill can cut only the row in flight, and a
//! cut last line is dropped when the file is read again.

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::grid::{Cell, Grid};
use super::params::{Value, PARAMS};
use crate::arm::{ArmSpec, ModelSource};
use crate::limits::Invalid;
use crate::sim::Metrics;
use crate::Error;

/// One finished cell: its parameters and metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The cell.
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
    /// Why the run failed, for a cell that is not finite (on one line: line breaks become
    /// spaces, so that a row is one line of the results file).
    pub error: Option<String>,
    /// The run's status as summary.json names it (`reached`, `held_back`, `blocked`, …),
    /// `unstable` for a cell that is not finite; empty for a row of an earlier results file.
    pub status: String,
    /// What held or blocked the arm, for `held_back` and `blocked` (on one line).
    pub held_by: Option<String>,
}

/// The outcome's columns, after the parameters'. Files written before the status columns end
/// at `error`.
const OUTCOME: [&str; 12] = [
    "finite",
    "final_error",
    "time_to_tol",
    "rms_error_after_1s",
    "max_error_after_1s",
    "fraction_within_tol",
    "hit_joint_limit",
    "hit_force_limit",
    "wall_s",
    "error",
    "status",
    "held_by",
];

/// The outcome's columns of the files written before `status` and `held_by`.
const EARLIER_OUTCOME: usize = 10;

/// The header of a results file.
pub fn header() -> String {
    let mut columns = vec!["index".to_string()];
    columns.extend(PARAMS.iter().map(|p| p.column_name()));
    columns.extend(OUTCOME.iter().map(|c| c.to_string()));
    columns.join(",")
}

impl Row {
    /// The row of a finished cell; `Err` with the reason for a run that became unstable.
    pub fn new(cell: Cell, m: Result<&Metrics, &str>, wall_s: f64) -> Row {
        match m {
            Ok(m) => Row {
                cell,
                finite: true,
                final_error: m.final_error,
                time_to_tol: m.time_to_tol,
                rms_error_after_1s: m.rms_error_after_1s.unwrap_or(f64::NAN),
                max_error_after_1s: m.max_error_after_1s.unwrap_or(f64::NAN),
                fraction_within_tol: m.fraction_within_tol,
                hit_joint_limit: m.hit_joint_limit,
                hit_force_limit: m.hit_force_limit,
                wall_s,
                error: None,
                status: m.status.name().to_string(),
                held_by: m
                    .held_by()
                    .map(|h| h.to_string().replace(['\n', '\r'], " ")),
            },
            Err(why) => Row {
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
                error: Some(why.replace(['\n', '\r'], " ")),
                status: "unstable".to_string(),
                held_by: None,
            },
        }
    }

    /// The outcome's fields as text, in [`OUTCOME`] order.
    fn outcome(&self) -> [String; 12] {
        [
            self.finite.to_string(),
            self.final_error.to_string(),
            self.time_to_tol.map_or(String::new(), |t| t.to_string()),
            self.rms_error_after_1s.to_string(),
            self.max_error_after_1s.to_string(),
            self.fraction_within_tol.to_string(),
            self.hit_joint_limit.to_string(),
            self.hit_force_limit.to_string(),
            self.wall_s.to_string(),
            self.error.clone().unwrap_or_default(),
            self.status.clone(),
            self.held_by.clone().unwrap_or_default(),
        ]
    }

    /// The row as one CSV line (no newline). Numbers use the shortest text that reads back
    /// exactly; an error message is quoted when it holds a comma or a quote.
    pub fn to_csv(&self) -> String {
        let mut fields = vec![self.cell.index.to_string()];
        fields.extend(self.cell.values.iter().map(Value::to_string));
        fields.extend(self.outcome());
        csv_line(&fields)
    }

    /// Parses a line written by [`Row::to_csv`]; `None` for anything else (a partial line).
    /// Lines of the earlier formats, without the `error` column or with commas in errors
    /// written as semicolons, read too.
    pub(crate) fn from_csv(line: &str) -> Option<Row> {
        let fields = csv_fields(line)?;
        let f: Vec<&str> = fields.iter().map(String::as_str).collect();
        // Rows of the current format, or of an earlier one (their missing parameters take
        // their defaults).
        // The current outcome columns, or those before `status` (with or without `error`).
        let outcome_lengths = |error: bool| match error {
            true => [OUTCOME.len(), EARLIER_OUTCOME],
            false => [EARLIER_OUTCOME - 1; 2],
        };
        // Two formats can have a line's length (14 parameters and 10 outcome columns, 12 and
        // 12): the first whose fields parse is the line's.
        super::params::FORMATS
            .into_iter()
            .filter(|&(n, error)| outcome_lengths(error).iter().any(|o| 1 + n + o == f.len()))
            .find_map(|(params, _)| Row::from_fields(&f, params))
    }

    /// The row of `f`, the fields of a results line with `params` parameters, if they parse.
    fn from_fields(f: &[&str], params: usize) -> Option<Row> {
        let defaults = super::params::CellRun::default();
        let values = PARAMS
            .iter()
            .enumerate()
            .map(|(i, p)| match f.get(1 + i).filter(|_| i < params) {
                Some(text) => p.parse_field(text),
                None => Some((p.get)(&defaults)),
            })
            .collect::<Option<Vec<Value>>>()?;
        let o = &f[1 + params..];
        let num = |s: &str| s.parse::<f64>().ok();
        Some(Row {
            cell: Cell {
                index: f[0].parse().ok()?,
                values,
            },
            finite: o[0].parse().ok()?,
            final_error: num(o[1])?,
            time_to_tol: if o[2].is_empty() {
                None
            } else {
                Some(num(o[2])?)
            },
            rms_error_after_1s: num(o[3])?,
            max_error_after_1s: num(o[4])?,
            fraction_within_tol: num(o[5])?,
            hit_joint_limit: o[6].parse().ok()?,
            hit_force_limit: o[7].parse().ok()?,
            wall_s: num(o[8])?,
            error: o.get(9).filter(|e| !e.is_empty()).map(|e| e.to_string()),
            status: o.get(10).map_or(String::new(), |s| s.to_string()),
            held_by: o.get(11).filter(|h| !h.is_empty()).map(|h| h.to_string()),
        })
    }

    /// The row as `sweep.json` holds it: the index, every parameter and the outcome.
    pub(crate) fn to_json(&self) -> serde_json::Value {
        let mut map = serde_json::Map::new();
        map.insert("index".into(), self.cell.index.into());
        for (p, v) in PARAMS.iter().zip(&self.cell.values) {
            map.insert(p.column_name(), v.to_json());
        }
        let number = |v: f64| serde_json::json!(v);
        map.insert("finite".into(), self.finite.into());
        map.insert("final_error".into(), number(self.final_error));
        map.insert("time_to_tol".into(), serde_json::json!(self.time_to_tol));
        map.insert("rms_error_after_1s".into(), number(self.rms_error_after_1s));
        map.insert("max_error_after_1s".into(), number(self.max_error_after_1s));
        map.insert(
            "fraction_within_tol".into(),
            number(self.fraction_within_tol),
        );
        map.insert("hit_joint_limit".into(), self.hit_joint_limit.into());
        map.insert("hit_force_limit".into(), self.hit_force_limit.into());
        map.insert("wall_s".into(), number(self.wall_s));
        map.insert("error".into(), serde_json::json!(self.error));
        map.insert("status".into(), serde_json::json!(self.status));
        map.insert("held_by".into(), serde_json::json!(self.held_by));
        serde_json::Value::Object(map)
    }
}

/// `fields` as one CSV line, without its newline, quoted where a field needs it.
fn csv_line(fields: &[String]) -> String {
    let mut writer = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = writer.write_record(fields);
    let mut bytes = writer.into_inner().unwrap_or_default();
    if bytes.last() == Some(&b'\n') {
        bytes.pop();
    }
    String::from_utf8(bytes).unwrap_or_default()
}

/// The fields of one CSV line; `None` when it is not one well-formed record.
fn csv_fields(line: &str) -> Option<Vec<String>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(line.as_bytes());
    let record = reader.records().next()?.ok()?;
    Some(record.iter().map(str::to_string).collect())
}

/// Reads the complete rows of a results file. A last line without its newline (a write cut
/// short by a kill) is dropped and, with `repair`, the file truncated to the last complete
/// row, so appends continue from a clean end; a damaged line elsewhere is an error.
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
    let header = header();
    let mut rows = Vec::new();
    for (i, line) in text[..complete].lines().enumerate() {
        if i == 0 && line == header {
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
pub(crate) struct RowWriter {
    file: Mutex<std::fs::File>,
    path: PathBuf,
}

impl RowWriter {
    /// Opens `path` for appending; a new or empty file gets the header first.
    pub fn open(path: &Path) -> Result<RowWriter, Error> {
        let fresh = std::fs::metadata(path).map_or(true, |m| m.len() == 0);
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| Error::output(path, e))?;
        if fresh {
            writeln!(file, "{}", header()).map_err(|e| Error::output(path, e))?;
        }
        Ok(RowWriter {
            file: Mutex::new(file),
            path: path.to_path_buf(),
        })
    }

    /// Appends one row.
    pub fn append(&self, row: &Row) -> Result<(), Error> {
        // One write per row on an O_APPEND file: a kill can cut only the row in flight.
        let line = format!("{}\n", row.to_csv());
        let mut file = self.file.lock().expect("row writer poisoned");
        file.write_all(line.as_bytes())
            .map_err(|e| Error::output(&self.path, e))
    }
}

/// Rewrites a results file in grid order (atomically).
pub(crate) fn write_rows_sorted(path: &Path, rows: &[Row]) -> Result<(), Error> {
    crate::output::write_atomic(path, |w| {
        writeln!(w, "{}", header())?;
        for r in rows {
            writeln!(w, "{}", r.to_csv())?;
        }
        Ok(())
    })
}

/// `sweep.json`: every row.
pub(crate) fn write_json_rows(path: &Path, rows: &[Row]) -> Result<(), Error> {
    let value = serde_json::Value::Array(rows.iter().map(Row::to_json).collect());
    crate::output::write_json(path, &value)
}

/// `grid.json` as written: each parameter's list as the flag would take it.
#[derive(Debug, Serialize, Deserialize)]
struct GridFile {
    lists: BTreeMap<String, Vec<String>>,
    model: String,
    body: String,
    site: Option<String>,
    /// Digests of what the results depend on besides the cells' values
    /// ([`super::runner::input_digests`]); absent in folders of older versions.
    #[serde(default)]
    inputs: BTreeMap<String, String>,
}

/// Refuses to add to a sweep folder whose results were made with other inputs (another
/// model's contents, end effector, trajectory content, simrun or MuJoCo version): old and new
/// cells would mix. A folder without results yet, or without a `grid.json`, is fine.
pub(crate) fn check_inputs(dir: &Path, inputs: &BTreeMap<String, String>) -> Result<(), Error> {
    let path = dir.join("grid.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let has_rows = std::fs::read_dir(dir).is_ok_and(|d| {
        d.filter_map(|e| e.ok()).any(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            (name == "sweep.csv" || name == "parts") && e.metadata().is_ok_and(|m| m.len() > 0)
        })
    });
    if !has_rows {
        return Ok(());
    }
    let old: GridFile = serde_json::from_str(&text).map_err(|e| Error::output(&path, e))?;
    let refuse = |what: String| {
        Err(Invalid::refused("--out", format!(
            "{} holds results made with {what}; resuming would mix them: choose another --out or remove the folder",
            dir.display()
        ))
        .into())
    };
    if old.inputs.is_empty() {
        return refuse("an older simrun that did not record its inputs".into());
    }
    for (key, digest) in inputs {
        match old.inputs.get(key) {
            Some(d) if d == digest => {}
            Some(_) => return refuse(format!("another {key}")),
            None if key.starts_with("trajectory ") => {} // a trajectory new to the grid
            None => return refuse(format!("no record of the {key}")),
        }
    }
    Ok(())
}

/// Writes the sweep's definition into `dir/grid.json`.
pub(crate) fn write_grid(
    dir: &Path,
    grid: &Grid,
    arm: &ArmSpec,
    inputs: &BTreeMap<String, String>,
) -> Result<(), Error> {
    let lists = PARAMS
        .iter()
        .zip(&grid.lists)
        .filter(|(_, l)| !l.is_empty())
        .map(|(p, l)| {
            let texts = l
                .iter()
                .map(|v| match v {
                    Value::Absent => "none".to_string(),
                    v => v.to_string(),
                })
                .collect();
            (p.name.to_string(), texts)
        })
        .collect();
    let file = GridFile {
        lists,
        model: match &arm.model {
            ModelSource::Builtin => String::new(),
            ModelSource::File(p) => p.display().to_string(),
        },
        body: arm.body.clone(),
        site: arm.site.clone(),
        inputs: inputs.clone(),
    };
    let path = dir.join("grid.json");
    let value = serde_json::to_value(&file).map_err(|e| Error::output(&path, e))?;
    crate::output::write_json(&path, &value)
}

/// Reads the grid and arm a sweep folder was made with.
pub(crate) fn read_grid(dir: &Path) -> Result<(Grid, ArmSpec), Error> {
    let path = dir.join("grid.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        Invalid::file(
            &path,
            format!(
                "cannot read {}: {e} (is {} a sweep folder?)",
                path.display(),
                dir.display()
            ),
        )
    })?;
    let file: GridFile = serde_json::from_str(&text).map_err(|e| {
        Invalid::file(
            &path,
            format!("{}: {e} (made by another simrun version?)", path.display()),
        )
    })?;
    let mut grid = Grid {
        lists: vec![Vec::new(); PARAMS.len()],
    };
    for (name, texts) in &file.lists {
        let i = super::params::param(name).ok_or_else(|| {
            Invalid::file(
                &path,
                format!("{}: unknown parameter {name:?}", path.display()),
            )
        })?;
        grid.lists[i] = PARAMS[i].parse_list(&texts.join(","))?;
    }
    let model = if file.model.is_empty() {
        ModelSource::Builtin
    } else {
        ModelSource::File(file.model.into())
    };
    Ok((
        grid,
        ArmSpec {
            model,
            body: file.body,
            site: file.site,
        },
    ))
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
    let (grid, _) = read_grid(dir)?;
    let parts_dir = dir.join("parts");
    let mut parts: Vec<PathBuf> = std::fs::read_dir(&parts_dir)
        .map_err(|e| {
            Invalid::file(
                &parts_dir,
                format!("cannot read {}: {e}", parts_dir.display()),
            )
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    parts.sort();
    let keys: BTreeMap<String, usize> = grid
        .cells()?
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

/// The best row of each trajectory by RMS error after 1 s (finite runs only, whatever their
/// status: the table and sweep.csv give each cell's); a cell shorter than 1 s, which has no
/// such figure, is ranked by its final error.
pub fn best_per_trajectory(rows: &[Row]) -> BTreeMap<String, &Row> {
    let rank = |r: &Row| match r.rms_error_after_1s {
        rms if rms.is_finite() => rms,
        _ => r.final_error,
    };
    let mut best: BTreeMap<String, &Row> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.finite && rank(r).is_finite()) {
        let slot = best.entry(r.cell.traj().to_string()).or_insert(r);
        if rank(r) < rank(slot) {
            *slot = r;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_through_csv() {
        let mut grid = Grid::default();
        let i = super::super::params::param("max-joint-vel").unwrap();
        grid.lists[i] = PARAMS[i].parse_list("2").unwrap();
        let cell = grid.cells().unwrap().remove(1);
        let row = Row::new(cell, Err("unstable at t = 0.1, \"NaN\"\nin qacc"), 0.125);
        let line = row.to_csv();
        let back = Row::from_csv(&line).unwrap();
        assert_eq!(back.cell, row.cell);
        assert!(!back.finite && back.final_error.is_nan());
        assert_eq!(
            back.error.as_deref(),
            Some("unstable at t = 0.1, \"NaN\" in qacc"),
            "the message keeps its commas and quotes: {line}"
        );
        // A line of the format before the error column (and the collision parameters) still
        // reads.
        let without_error: Vec<&str> = line[..line.rfind(",\"").unwrap()].split(',').collect();
        let old = [
            &without_error[..1 + super::super::params::EARLIER_PARAMS],
            &without_error[1 + PARAMS.len()..],
        ]
        .concat()
        .join(",");
        assert!(Row::from_csv(&old).is_some_and(|r| r.error.is_none()));
        // And one of the format that wrote commas in errors as semicolons.
        let semicolons = format!("{old},unstable at t = 0.1; NaN in qacc");
        assert_eq!(
            Row::from_csv(&semicolons).and_then(|r| r.error).as_deref(),
            Some("unstable at t = 0.1; NaN in qacc")
        );
        // A line of the format before the collision parameters reads with their defaults.
        let fields: Vec<&str> = line.split(',').collect();
        let earlier = [
            &fields[..1 + super::super::params::EARLIER_PARAMS],
            &fields[1 + PARAMS.len()..],
        ]
        .concat()
        .join(",");
        let read = Row::from_csv(&earlier).expect("an earlier line reads");
        assert_eq!(read.cell, row.cell, "{earlier}");
        // And one of the format before the approach parameter.
        let before_approach = [&fields[..PARAMS.len()], &fields[1 + PARAMS.len()..]]
            .concat()
            .join(",");
        let read = Row::from_csv(&before_approach).expect("a line before approach reads");
        assert_eq!(read.cell, row.cell, "{before_approach}");
        // A finished cell's line is what it was before the csv crate wrote it.
        let fine = Row::new(back.cell.clone(), Err("x"), 0.5);
        assert!(!fine.to_csv().contains('"'));
        assert!(Row::from_csv("7,circle,blog,gd,4,0.01,,0.3").is_none());
        assert_eq!(
            header(),
            "index,traj,controller,solver,updates_per_tick,tol,duration,damping,step_size,rotation_weight,max_joint_vel,posture_gain,bandwidth,collision_margin,collision_gain,approach,finite,final_error,time_to_tol,rms_error_after_1s,max_error_after_1s,fraction_within_tol,hit_joint_limit,hit_force_limit,wall_s,error,status,held_by"
        );
    }
}
