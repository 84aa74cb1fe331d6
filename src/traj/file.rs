//! Trajectory files: finding one by name or path, and reading its TOML with errors that name
//! the line and what was expected there.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::{Frame, Given, GoalPath, Interpolation, Task, TaskGoal, Trajectory, BUILTIN};
use crate::limits::{self, Bounds};
use crate::Error;

/// Largest trajectory file simrun reads.
const MAX_FILE_BYTES: u64 = 16 << 20;

/// The `[path]` table as written. Every key is optional here so that a wrong type is reported
/// at its own line (serde's tagged enums lose the position); `kind` then decides which keys
/// are required and which are not allowed.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PathTable {
    kind: Spanned<String>,
    position: Option<Spanned<[f64; 3]>>,
    center: Option<Spanned<[f64; 3]>>,
    radius: Option<Spanned<f64>>,
    frequency: Option<Spanned<f64>>,
    points: Option<Spanned<Vec<[f64; 4]>>>,
    interpolation: Option<Spanned<Interpolation>>,
    orientation: Option<Spanned<[f64; 4]>>,
    /// A relative task's other frame and offset.
    frame: Option<Spanned<String>>,
    offset: Option<Spanned<[f64; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrajectoryFile {
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    start: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    duration: Option<Spanned<f64>>,
    path: Option<Spanned<PathTable>>,
    /// `[[task]]`: several end effectors, each with its own path.
    #[serde(default)]
    task: Option<Spanned<Vec<TaskTable>>>,
}

/// A `[[task]]` table as written: the frame it steers, its weight and its `[task.path]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskTable {
    site: Option<Spanned<String>>,
    body: Option<Spanned<String>>,
    weight: Option<Spanned<f64>>,
    path: Spanned<PathTable>,
}

/// An error at a byte range of the source text.
struct At(std::ops::Range<usize>, String);

impl Trajectory {
    /// Finds a trajectory by name or path: an existing file path (or anything ending in
    /// `.toml`) is read as a file; otherwise `trajectories/NAME.toml` under the working
    /// directory, then the builtins.
    pub fn find(spec: &str) -> Result<Trajectory, Error> {
        let as_path = Path::new(spec);
        if spec.ends_with(".toml") || as_path.is_file() {
            return Self::from_file(as_path);
        }
        let builtin = BUILTIN.iter().any(|(name, _)| *name == spec);
        let local: PathBuf = Path::new("trajectories").join(format!("{spec}.toml"));
        if local.is_file() {
            let mut t = Self::from_file(&local)?;
            t.builtin = builtin;
            return Ok(t);
        }
        match BUILTIN.iter().find(|(name, _)| *name == spec) {
            Some((name, text)) => {
                let mut t = Self::parse(text, name, &format!("builtin trajectory {name}"))?;
                t.builtin = true;
                Ok(t)
            }
            None => Err(Error::Trajectory(format!(
                "unknown trajectory {spec:?}: use one of {} or a path to a .toml file",
                BUILTIN
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))),
        }
    }

    /// Reads a trajectory file.
    pub fn from_file(path: &Path) -> Result<Trajectory, Error> {
        let shown = path.display();
        let meta = std::fs::metadata(path)
            .map_err(|e| Error::Trajectory(format!("cannot read trajectory {shown}: {e}")))?;
        if !meta.is_file() {
            return Err(Error::Trajectory(format!(
                "trajectory {shown} is not a file"
            )));
        }
        if meta.len() > MAX_FILE_BYTES {
            return Err(Error::Trajectory(format!(
                "trajectory {shown} is {} bytes; the limit is {MAX_FILE_BYTES}",
                meta.len()
            )));
        }
        let bytes = std::fs::read(path)
            .map_err(|e| Error::Trajectory(format!("cannot read trajectory {shown}: {e}")))?;
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::Trajectory(format!("{shown}: not UTF-8 text")))?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "trajectory".into());
        Self::parse(&text, &name, &shown.to_string())
    }

    /// Parses trajectory TOML. `origin` names the source in error messages, which read
    /// `origin:line:column: what was expected`.
    pub fn parse(text: &str, name: &str, origin: &str) -> Result<Trajectory, Error> {
        let located = |span: std::ops::Range<usize>, what: &str| {
            let (line, col) = line_col(text, span.start);
            Error::Trajectory(format!("{origin}:{line}:{col}: {what}"))
        };
        let file: TrajectoryFile = toml::from_str(text).map_err(|e| {
            let what = e.message().trim().replace('\n', " ");
            match e.span() {
                Some(span) => located(span, &what),
                None => Error::Trajectory(format!("{origin}: {what}")),
            }
        })?;
        let tasks = match (file.path, file.task) {
            (Some(path), None) => {
                let (path, orientation) =
                    path_and_orientation(path).map_err(|At(span, what)| located(span, &what))?;
                vec![Task::on_run_end_effector(path, orientation)]
            }
            (None, Some(tasks)) => {
                let span = tasks.span();
                let tasks = tasks
                    .into_inner()
                    .into_iter()
                    .map(task_from_table)
                    .collect::<Result<Vec<_>, At>>()
                    .map_err(|At(span, what)| located(span, &what))?;
                if tasks.is_empty() {
                    return Err(located(span, "[[task]] needs at least one task"));
                }
                tasks
            }
            (Some(path), Some(_)) => {
                return Err(located(
                    path.span(),
                    "a trajectory has either one [path] or a list of [[task]], not both",
                ))
            }
            (None, None) => {
                return Err(Error::Trajectory(format!(
                    "{origin}: missing [path] (one end effector) or [[task]] (several)"
                )))
            }
        };
        if let Some(start) = &file.start {
            for &v in start.get_ref() {
                checked(limits::JOINT_POSITION.named("start"), v, start.span())
                    .map_err(|At(span, what)| located(span, &what))?;
            }
        }
        if let Some(d) = &file.duration {
            checked(limits::DURATION.named("duration"), *d.get_ref(), d.span())
                .map_err(|At(span, what)| located(span, &what))?;
        }
        Ok(Trajectory {
            name: name.to_string(),
            description: file.description,
            tasks,
            start: file.start.map(Spanned::into_inner),
            duration: file.duration.map(Spanned::into_inner),
            builtin: false,
            given: Given::default(),
        })
    }
}

/// A `[path]` table's path and held orientation.
fn path_and_orientation(
    table: Spanned<PathTable>,
) -> Result<(GoalPath, Option<nalgebra::UnitQuaternion<f64>>), At> {
    let table = table.into_inner();
    let orientation = orientation_of(&table)?;
    Ok((path_from_table(table)?, orientation))
}

/// A path table's `orientation`, when it has one, as a unit quaternion.
fn orientation_of(table: &PathTable) -> Result<Option<nalgebra::UnitQuaternion<f64>>, At> {
    table
        .orientation
        .as_ref()
        .map(|q| {
            crate::ik::quaternion_wxyz(*q.get_ref()).map_err(|e| {
                At(
                    q.span(),
                    format!("orientation must be a quaternion w, x, y, z: {e}"),
                )
            })
        })
        .transpose()
}

/// A `[[task]]` table: exactly one of `site` and `body`, a weight inside its range.
fn task_from_table(t: TaskTable) -> Result<Task, At> {
    let path_span = t.path.span();
    let frame = match (t.site, t.body) {
        (Some(site), None) => Frame::Site(site.into_inner()),
        (None, Some(body)) => Frame::Body(body.into_inner()),
        (Some(site), Some(_)) => {
            return Err(At(
                site.span(),
                "a task names a site or a body, not both".into(),
            ))
        }
        (None, None) => {
            return Err(At(
                path_span,
                "a task needs the frame it steers: site = \"…\" or body = \"…\"".into(),
            ))
        }
    };
    let weight = match t.weight {
        Some(w) => checked(limits::TASK_WEIGHT, *w.get_ref(), w.span()).map_err(|At(at, why)| {
            At(
                at,
                format!(
                    "{why} (weights trade between tasks that share joints; a task on joints of its own tracks as it would alone)"
                ),
            )
        })?,
        None => 1.0,
    };
    if t.path.get_ref().kind.get_ref() == "relative" {
        let (goal, orientation) = relative_goal(t.path.into_inner())?;
        return Ok(Task {
            frame: Some(frame),
            goal,
            orientation,
            weight,
        });
    }
    let (path, orientation) = path_and_orientation(t.path)?;
    Ok(Task {
        frame: Some(frame),
        goal: TaskGoal::World(path),
        orientation,
        weight,
    })
}

/// A task's `kind = "relative"` path: `frame` (a site, else a body, of the model), `offset`
/// (m) and, optionally, `orientation` (in the frame's axes).
fn relative_goal(t: PathTable) -> Result<(TaskGoal, Option<nalgebra::UnitQuaternion<f64>>), At> {
    let orientation = orientation_of(&t)?;
    let kind_span = t.kind.span();
    let extra = [
        ("position", t.position.map(|v| v.span())),
        ("center", t.center.map(|v| v.span())),
        ("radius", t.radius.map(|v| v.span())),
        ("frequency", t.frequency.map(|v| v.span())),
        ("points", t.points.map(|v| v.span())),
        ("interpolation", t.interpolation.map(|v| v.span())),
    ];
    if let Some((key, Some(span))) = extra.into_iter().find(|(_, s)| s.is_some()) {
        return Err(At(
            span,
            format!(
                "{key} does not apply to a relative path (its keys: frame, offset, orientation)"
            ),
        ));
    }
    let (Some(frame), Some(offset)) = (t.frame, t.offset) else {
        return Err(At(
            kind_span,
            "a relative path needs `frame` (the other site or body) and `offset` (m)".into(),
        ));
    };
    for &x in offset.get_ref() {
        checked(limits::COORDINATE.named("offset"), x, offset.span())?;
    }
    let goal = TaskGoal::Relative {
        to: Frame::Any(frame.into_inner()),
        offset: offset.into_inner(),
    };
    Ok((goal, orientation))
}

fn path_from_table(t: PathTable) -> Result<GoalPath, At> {
    let kind_span = t.kind.span();
    let kind = t.kind.into_inner();
    let present: Vec<(&str, std::ops::Range<usize>)> = [
        ("position", t.position.as_ref().map(|v| v.span())),
        ("center", t.center.as_ref().map(|v| v.span())),
        ("radius", t.radius.as_ref().map(|v| v.span())),
        ("frequency", t.frequency.as_ref().map(|v| v.span())),
        ("points", t.points.as_ref().map(|v| v.span())),
        ("interpolation", t.interpolation.as_ref().map(|v| v.span())),
        ("frame", t.frame.as_ref().map(|v| v.span())),
        ("offset", t.offset.as_ref().map(|v| v.span())),
    ]
    .into_iter()
    .filter_map(|(k, s)| s.map(|s| (k, s)))
    .collect();
    let allowed: &[&str] = match kind.as_str() {
        "fixed" => &["position"],
        "circle" => &["center", "radius", "frequency"],
        "waypoints" => &["points", "interpolation"],
        "relative" => {
            return Err(At(
                kind_span,
                "a relative path belongs to a [[task]]: it holds that task's frame relative to another"
                    .into(),
            ))
        }
        other => {
            return Err(At(
                kind_span,
                format!(
                    "unknown path kind {other:?}, expected \"fixed\", \"circle\", \"waypoints\" or, in a task, \"relative\""
                ),
            ))
        }
    };
    if let Some((key, span)) = present.iter().find(|(k, _)| !allowed.contains(k)) {
        return Err(At(
            span.clone(),
            format!(
                "{key} does not apply to a {kind} path (its keys: {})",
                allowed.join(", ")
            ),
        ));
    }
    if let Some(key) = allowed
        .iter()
        .filter(|k| **k != "interpolation") // optional
        .find(|k| !present.iter().any(|(p, _)| p == *k))
    {
        return Err(At(kind_span, format!("a {kind} path needs `{key}`")));
    }
    let vec3 = |v: Spanned<[f64; 3]>, key: &'static str| -> Result<[f64; 3], At> {
        for &x in v.get_ref() {
            checked(limits::COORDINATE.named(key), x, v.span())?;
        }
        Ok(v.into_inner())
    };
    let number = |v: Spanned<f64>, bounds: Bounds| checked(bounds, *v.get_ref(), v.span());
    match kind.as_str() {
        "fixed" => Ok(GoalPath::Fixed {
            position: vec3(t.position.expect("checked"), "position")?,
        }),
        "circle" => Ok(GoalPath::Circle {
            center: vec3(t.center.expect("checked"), "center")?,
            radius: number(t.radius.expect("checked"), limits::RADIUS)?,
            frequency: number(t.frequency.expect("checked"), limits::FREQUENCY)?,
        }),
        _ => waypoints(
            t.points.expect("checked"),
            t.interpolation.map(Spanned::into_inner).unwrap_or_default(),
        ),
    }
}

/// A waypoint path's points, checked: at least one, the first at t = 0, times increasing,
/// every number inside its range.
fn waypoints(
    spanned: Spanned<Vec<[f64; 4]>>,
    interpolation: Interpolation,
) -> Result<GoalPath, At> {
    let span = spanned.span();
    let points = spanned.into_inner();
    if points.is_empty() {
        return Err(At(
            span,
            "points is empty: give at least one [t, x, y, z]".into(),
        ));
    }
    for (i, p) in points.iter().enumerate() {
        checked(limits::WAYPOINT_TIME, p[0], span.clone())
            .map_err(|At(s, what)| At(s, format!("points[{i}]: {what}")))?;
        for &x in &p[1..] {
            checked(
                limits::COORDINATE.named("a waypoint's coordinate"),
                x,
                span.clone(),
            )
            .map_err(|At(s, what)| At(s, format!("points[{i}]: {what}")))?;
        }
        if i == 0 && p[0] != 0.0 {
            return Err(At(span, "points[0] must be at t = 0".into()));
        }
        if i > 0 && p[0] <= points[i - 1][0] {
            return Err(At(span, format!("points[{i}]: times must increase")));
        }
    }
    Ok(GoalPath::Waypoints {
        points,
        interpolation,
    })
}

/// `v` if `bounds` accept it, else the refusal at `span`: a trajectory file's numbers are
/// checked against the same table as the flags ([`limits`]).
fn checked(bounds: Bounds, v: f64, span: std::ops::Range<usize>) -> Result<f64, At> {
    bounds.check(v).map_err(|_| At(span, bounds.refusal(v)))
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}
