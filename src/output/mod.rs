//! Everything a run writes: PNG frames, the GIF, `metrics.csv`, `summary.json`, `report.html`;
//! the formats that take the frames are [`sink::FrameSink`]s.
//!
//! Every file is written to a temporary file in its destination folder and renamed into place
//! once complete, so an interrupted or failed run never leaves a truncated file under a final
//! name.

pub mod gif;
pub mod mp4;
pub mod plot;
pub mod report;
pub mod sink;
pub mod summary;
pub mod words;

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::sim::Tick;
use crate::Error;

/// Writes `path` atomically: `fill` writes into a temporary file next to it, which is renamed
/// to `path` only when `fill` succeeds. On failure the temporary file is removed.
pub(crate) fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Error> {
    let shown = path.display();
    let tmp =
        partial_file_for(path).map_err(|e| Error::Output(format!("cannot write {shown}: {e}")))?;
    let mut writer = BufWriter::new(tmp);
    fill(&mut writer)
        .and_then(|_| writer.flush())
        .map_err(|e| Error::Output(format!("cannot write {shown}: {e}")))?;
    let tmp = writer
        .into_inner()
        .map_err(|e| Error::Output(format!("cannot write {shown}: {}", e.error())))?;
    // No fsync: the rename alone guarantees that a killed run never leaves a partial file
    // under the final name; syncing every frame cost more than encoding it.
    tmp.persist(path)
        .map_err(|e| Error::Output(format!("cannot write {shown}: {}", e.error)))?;
    Ok(())
}

/// The temporary file an output is written to before it is renamed to `path`: hidden, named
/// `.simrun-*.partial`, in `path`'s folder (so the rename stays on one file system), removed
/// when dropped.
pub(crate) fn partial_file_for(path: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    tempfile::Builder::new()
        .prefix(".simrun-")
        .suffix(".partial")
        .permissions(output_permissions())
        .tempfile_in(dir)
}

/// Outputs are ordinary files (rw-r--r--), not the 0600 of a temporary file.
pub(crate) fn output_permissions() -> std::fs::Permissions {
    use std::os::unix::fs::PermissionsExt;
    std::fs::Permissions::from_mode(0o644)
}

/// A run folder that is removed again, with everything in it, if the run fails before
/// [`RunDir::keep`] — but only the folders this run created: a folder the user had is left.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// The outermost folder `create_dir_all` made, if any.
    created: Option<PathBuf>,
    keep: bool,
    /// Unfinished files of an earlier run that was killed (`.simrun-*.partial`), removed.
    pub stale: Vec<PathBuf>,
}

impl RunDir {
    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run succeeded (or has finished files worth keeping): leave the folder.
    pub fn keep(mut self) -> PathBuf {
        self.keep = true;
        self.path.clone()
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if let (false, Some(top)) = (self.keep, &self.created) {
            let _ = std::fs::remove_dir_all(top);
        }
    }
}

/// Chooses and creates the run folder.
///
/// With an explicit `--out`, the folder may exist only if it is empty or `overwrite` is set.
/// Without one, the first free name of `out/NAME`, `out/NAME-2`, `out/NAME-3`, … is used, so
/// running the same command twice never replaces earlier results.
pub(crate) fn prepare_run_dir(
    explicit: Option<&Path>,
    default_name: &str,
    overwrite: bool,
) -> Result<RunDir, Error> {
    let dir = match explicit {
        Some(dir) => {
            if dir.exists() {
                if !dir.is_dir() {
                    return Err(Error::Output(format!(
                        "--out {} is a file, not a folder",
                        dir.display()
                    )));
                }
                // Unfinished files of a killed run do not count: they are removed below.
                let non_empty = holds_results(dir)
                    .map_err(|e| Error::Output(format!("cannot read {}: {e}", dir.display())))?;
                if non_empty && !overwrite {
                    return Err(Error::Output(format!(
                        "{} already holds files; pass --overwrite to replace them or choose another --out",
                        dir.display()
                    )));
                }
            }
            dir.to_path_buf()
        }
        None => return claim_free_name(Path::new("out"), default_name),
    };
    let created = dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .last()
        .map(Path::to_path_buf);
    // The guard comes first, so a folder made before a failure further down is removed too.
    let mut dir = RunDir {
        path: dir,
        created,
        keep: false,
        stale: Vec::new(),
    };
    std::fs::create_dir_all(dir.path())
        .map_err(|e| Error::Output(format!("cannot create {}: {e}", dir.path().display())))?;
    for file in stale_partials(dir.path()) {
        if std::fs::remove_file(&file).is_ok() {
            dir.stale.push(file);
        }
    }
    probe_writable(dir.path())?;
    Ok(dir)
}

/// Creates the first free folder of `base/NAME`, `base/NAME-2`, … Each candidate is created
/// with one `mkdir`, which fails if it exists: two runs started at once get two folders.
fn claim_free_name(base: &Path, name: &str) -> Result<RunDir, Error> {
    let base_created = (!base.exists()).then(|| base.to_path_buf());
    std::fs::create_dir_all(base)
        .map_err(|e| Error::Output(format!("cannot create {}: {e}", base.display())))?;
    for n in 1.. {
        let candidate = match n {
            1 => base.join(name),
            n => base.join(format!("{name}-{n}")),
        };
        match std::fs::create_dir(&candidate) {
            Ok(()) => {
                let dir = RunDir {
                    created: base_created.or_else(|| Some(candidate.clone())),
                    path: candidate,
                    keep: false,
                    stale: Vec::new(),
                };
                probe_writable(dir.path())?;
                return Ok(dir);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => {
                return Err(Error::Output(format!(
                    "cannot create {}: {e}",
                    candidate.display()
                )))
            }
        }
    }
    unreachable!("some name of base/NAME-n is free")
}

/// Files an earlier run left unfinished when it was killed: `.simrun-*.partial` in `dir` and
/// `dir/frames`.
fn stale_partials(dir: &Path) -> Vec<PathBuf> {
    [dir.to_path_buf(), dir.join("frames")]
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flatten()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| is_partial(p))
        .collect()
}

/// Whether `dir` holds anything but a killed run's unfinished files (in it or in its
/// `frames` folder).
fn holds_results(dir: &Path) -> std::io::Result<bool> {
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if is_partial(&path) {
            continue;
        }
        if path.file_name() == Some("frames".as_ref()) && path.is_dir() {
            if holds_results(&path)? {
                return Ok(true);
            }
            continue;
        }
        return Ok(true);
    }
    Ok(false)
}

fn is_partial(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with(".simrun-") && n.ends_with(".partial"))
}

fn probe_writable(dir: &Path) -> Result<(), Error> {
    tempfile::Builder::new()
        .prefix(".simrun-probe")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|e| Error::Output(format!("cannot write in {}: {e}", dir.display())))
}

/// `metrics.csv`, written row by row as the run goes: one row per tick, `t, q0..qn,
/// ctrl0..ctrln, target0..targetn, force0..forcen` (each chain joint's actuator force over the
/// step that led to the row's state, 0 in the first row, in the actuator's units as its
/// `forcerange`: the joint feels gear times it; every force on the arm's joints other than
/// gravity, contacts and its own passive forces is one of these), `ee_x, ee_y, ee_z, goal_x, goal_y, goal_z, error`, and `rot_error` (rad) for
/// pose targets, and `clearance` (m, the simulated arm's nearest pair's distance at the tick's q; `inf` when
/// none is within the margin plus [`crate::world::DETECTION`]) where the run measures it. Rows go to a temporary file in the run folder, which [`MetricsCsv::finish`]
/// renames into place; dropped unfinished, it is removed.
pub struct MetricsCsv {
    path: PathBuf,
    writer: BufWriter<tempfile::NamedTempFile>,
    /// Whether rows carry `rot_error` and `clearance`, once the first row said.
    with_rotation: Option<(bool, bool)>,
}

impl MetricsCsv {
    /// Starts `path`'s temporary file.
    pub fn create(path: &Path) -> Result<MetricsCsv, Error> {
        let tmp = partial_file_for(path)
            .map_err(|e| Error::Output(format!("cannot write {}: {e}", path.display())))?;
        Ok(MetricsCsv {
            path: path.to_path_buf(),
            writer: BufWriter::with_capacity(1 << 16, tmp),
            with_rotation: None,
        })
    }

    /// Appends one tick; the first one also writes the header.
    pub fn row(&mut self, r: &Tick<'_>) -> Result<(), Error> {
        self.write_row(r)
            .map_err(|e| Error::Output(format!("cannot write {}: {e}", self.path.display())))
    }

    fn write_row(&mut self, r: &Tick<'_>) -> std::io::Result<()> {
        let w = &mut self.writer;
        let (with_rotation, with_clearance) = match self.with_rotation {
            Some(with) => with,
            None => {
                let mut header = vec!["t".to_string()];
                header.extend((0..r.q.len()).map(|i| format!("q{i}")));
                header.extend((0..r.ctrl.len()).map(|i| format!("ctrl{i}")));
                header.extend((0..r.target.len()).map(|i| format!("target{i}")));
                header.extend((0..r.force.len()).map(|i| format!("force{i}")));
                header.extend(
                    [
                        "ee_x", "ee_y", "ee_z", "goal_x", "goal_y", "goal_z", "error",
                    ]
                    .map(String::from),
                );
                // Pose targets add the orientation error (rad).
                let with = (r.rot_error.is_some(), r.clearance.is_some());
                if with.0 {
                    header.push("rot_error".into());
                }
                if with.1 {
                    header.push("clearance".into());
                }
                // Several tasks: one group of columns each, after the worst task's above.
                for (i, task) in r.tasks.iter().enumerate() {
                    header.extend(
                        [
                            "ee_x", "ee_y", "ee_z", "goal_x", "goal_y", "goal_z", "error",
                        ]
                        .map(|c| format!("task{i}_{c}")),
                    );
                    if task.rot_error.is_some() {
                        header.push(format!("task{i}_rot_error"));
                    }
                }
                writeln!(w, "{}", header.join(","))?;
                *self.with_rotation.insert(with)
            }
        };
        // Shortest representation that round-trips, so re-reading gives identical numbers.
        write!(w, "{}", r.t)?;
        for v in
            r.q.iter()
                .chain(r.ctrl)
                .chain(r.target)
                .chain(r.force)
                .chain(r.ee.iter())
                .chain(r.goal.iter())
        {
            write!(w, ",{v}")?;
        }
        write!(w, ",{}", r.error)?;
        if with_rotation {
            write!(w, ",{}", r.rot_error.unwrap_or(f64::NAN))?;
        }
        if with_clearance {
            write!(w, ",{}", r.clearance.unwrap_or(f64::INFINITY))?;
        }
        for task in r.tasks {
            for v in task.ee.iter().chain(task.goal.iter()) {
                write!(w, ",{v}")?;
            }
            write!(w, ",{}", task.error)?;
            if let Some(rot) = task.rot_error {
                write!(w, ",{rot}")?;
            }
        }
        writeln!(w)
    }

    /// Flushes and renames the file into place.
    pub fn finish(self) -> Result<(), Error> {
        let shown = self.path.display();
        let tmp = self
            .writer
            .into_inner()
            .map_err(|e| Error::Output(format!("cannot write {shown}: {}", e.error())))?;
        tmp.persist(&self.path)
            .map_err(|e| Error::Output(format!("cannot write {shown}: {}", e.error)))?;
        Ok(())
    }
}

/// Writes `value` as pretty JSON.
pub(crate) fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), Error> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(std::io::Error::other)?;
        writeln!(w)
    })
}

/// Encodes an RGB frame as PNG (fast compression: ~1.6 ms at 640×480).
pub(crate) fn write_png(path: &Path, rgb: &[u8], width: u32, height: u32) -> Result<(), Error> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    write_atomic(path, |w| {
        PngEncoder::new_with_quality(w, CompressionType::Fast, FilterType::Adaptive)
            .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
            .map_err(std::io::Error::other)
    })
}
