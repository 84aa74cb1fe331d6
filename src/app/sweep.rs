//! `simrun sweep` and `simrun sweep merge`: run or join a grid, print its table, and render
//! chosen cells or a contact sheet afterwards.

use std::path::{Path, PathBuf};

use crate::app::Context;
use crate::cli::RenderWhich;
use crate::config::sweep::{Afterwards, SweepJob};
use crate::config::{Flag, RunConfig};
use crate::limits::Invalid;
use crate::render::CameraSpec;
use crate::sim::LoopParams;
use crate::sweep::results::{best_per_trajectory, merge, write_json_rows, write_rows_sorted, Row};
use crate::sweep::{contact_sheet, heatmap, run_sweep, table, Prepared, SweepConfig};
use crate::Error;

/// Runs `simrun sweep` (or `simrun sweep merge`), printing the table to stdout.
pub fn run(job: &SweepJob, ctx: &Context) -> Result<(), Error> {
    let (cfg, after) = match job {
        SweepJob::Merge { dir, after } => return merge_and_finish(dir, after, ctx),
        SweepJob::Grid { cfg, after } => (cfg, after),
    };
    check_sheet(&cfg.grid, after.contact_sheet)?;
    let report = run_sweep(cfg, &ctx.stop)?;
    // Ctrl-C or SIGTERM stopped handing out cells; the ones in flight finished.
    if ctx.stop.requested() {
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
                "{}: {} cells ({} run now, {} already done) on {} threads, {:.1} cells/s; * = best RMS error after 1 s per trajectory, over every finite cell whatever its status",
                cfg.dir.display(),
                report.cells,
                report.ran,
                report.skipped,
                cfg.jobs,
                rate
            );
            afterwards(cfg, &report.rows, after, ctx)?;
        }
    }
    Ok(())
}

/// `simrun sweep merge DIR`: joins the shards' rows, writes the whole grid's outputs and,
/// when every cell is in, renders and tiles as asked.
fn merge_and_finish(dir: &Path, after: &Afterwards, ctx: &Context) -> Result<(), Error> {
    let report = merge(dir)?;
    let (grid, arm) = crate::sweep::results::read_grid(dir)?;
    check_sheet(&grid, after.contact_sheet)?;
    finish_outputs(dir, &report.rows)?;
    print!("{}", table(&report.rows));
    println!("{}: merged {} cells", dir.display(), report.rows.len());
    if !report.duplicates.is_empty() {
        println!("duplicate cells (kept the last): {:?}", report.duplicates);
    }
    let cfg = SweepConfig {
        grid,
        arm,
        jobs: 1,
        shard: None,
        dir: dir.to_path_buf(),
    };
    if !report.missing.is_empty() {
        // The page shows what is in; renders and the sheet wait for the whole grid.
        if after.report {
            write_page(dir, &cfg.grid, &cfg.arm, &report.rows)?;
        }
        return Err(Error::Incomplete(format!(
            "{} of {} cells are missing: {:?}{}; run the shards that wrote them, then merge again",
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
    afterwards(&cfg, &report.rows, after, ctx)
}

/// Refuses a contact sheet the grid is too large for, before any cell runs.
fn check_sheet(grid: &crate::sweep::Grid, contact_sheet: bool) -> Result<(), Error> {
    if !contact_sheet {
        return Ok(());
    }
    let max = contact_sheet::MAX_CELLS;
    if grid.len() > max {
        return Err(Invalid::refused(
            "--contact-sheet",
            format!(
                "--contact-sheet holds at most {max} cells; this grid has {}",
                grid.len()
            ),
        )
        .into());
    }
    crate::output::plot::ensure_font()
}

/// Once the whole grid's rows are in: drops renders and a contact sheet that no longer match
/// the grid, renders and tiles what was asked, and writes the page last, so that it links
/// only what matches.
fn afterwards(
    cfg: &SweepConfig,
    rows: &[Row],
    after: &Afterwards,
    ctx: &Context,
) -> Result<(), Error> {
    drop_stale(&cfg.dir, rows)?;
    if let Some(which) = after.render {
        render_cells(cfg, rows, which, after, ctx)?;
    }
    if after.contact_sheet {
        let path = write_sheet(cfg, rows, after, ctx)?;
        println!("contact sheet: {}", path.display());
    }
    if after.report {
        let t = std::time::Instant::now();
        write_page(&cfg.dir, &cfg.grid, &cfg.arm, rows)?;
        print_page(&cfg.dir.join("report.html"), t);
    }
    Ok(())
}

/// The cells a contact sheet of `rows` tiles, one key per line: kept beside the sheet, so
/// that a later run can tell whether the sheet still shows its grid.
fn sheet_keys(rows: &[Row]) -> String {
    rows.iter()
        .filter(|r| r.finite)
        .map(|r| r.cell.key() + "\n")
        .collect()
}

/// Removes what an earlier run into `dir` made for cells the grid no longer has: rendered
/// cells (`render/NAME`, by the cell's key) and a contact sheet of other cells.
fn drop_stale(dir: &Path, rows: &[Row]) -> Result<(), Error> {
    let current: std::collections::HashSet<String> =
        rows.iter().map(|r| r.cell.render_dir_name()).collect();
    let remove = |path: &Path, what: &str| -> Result<(), Error> {
        let result = match path.is_dir() {
            true => std::fs::remove_dir_all(path),
            false => std::fs::remove_file(path),
        };
        result.map_err(|e| {
            Error::Output(format!(
                "cannot remove the stale {what} {}: {e}",
                path.display()
            ))
        })
    };
    if let Ok(entries) = std::fs::read_dir(dir.join("render")) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !current.contains(&name) {
                remove(&entry.path(), "rendering")?;
            }
        }
    }
    let sheet = dir.join("contact-sheet.gif");
    let keys = dir.join("contact-sheet.keys");
    let matches = std::fs::read_to_string(&keys).is_ok_and(|k| k == sheet_keys(rows));
    if !matches {
        for path in [&sheet, &keys] {
            if path.exists() {
                remove(path, "contact sheet")?;
            }
        }
    }
    Ok(())
}

/// `sweep.json` and the heatmaps, from the rows of a complete sweep.
fn finish_outputs(dir: &Path, rows: &[Row]) -> Result<(), Error> {
    write_json_rows(&dir.join("sweep.json"), rows)?;
    heatmap::write_heatmaps(dir, rows)
}

/// Prints where a page went, its size and how long it took since `started`.
pub(crate) fn print_page(path: &Path, started: std::time::Instant) {
    let bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    println!(
        "report: {} ({bytes} bytes, {:.1} ms)",
        path.display(),
        started.elapsed().as_secs_f64() * 1e3
    );
}

/// `report.html`: heatmaps, the sortable table of cells with links to the rendered cells'
/// own reports, the contact sheet, the failed cells. Written last, so that it links what the
/// sweep made.
fn write_page(
    dir: &Path,
    grid: &crate::sweep::Grid,
    arm: &crate::arm::ArmSpec,
    rows: &[Row],
) -> Result<(), Error> {
    use crate::output::report::{self as page, SweepHeatmap, SweepRow};
    use crate::sweep::{Value, PARAMS};
    let columns: Vec<usize> = (0..PARAMS.len())
        .filter(|&i| grid.lists[i].len() > 1 || ["damping", "step-size"].contains(&PARAMS[i].name))
        .collect();
    let shown = |i: usize, v: &Value| match v {
        Value::Absent => PARAMS[i].absent.to_string(),
        v => v.to_string(),
    };
    let view: Vec<SweepRow> = rows
        .iter()
        .map(|r| {
            let link = format!("render/{}/report.html", r.cell.render_dir_name());
            SweepRow {
                index: r.cell.index,
                params: columns
                    .iter()
                    .map(|&i| shown(i, &r.cell.values[i]))
                    .collect(),
                figures: [
                    r.finite.then_some(r.final_error * 1e3),
                    r.finite
                        .then_some(r.rms_error_after_1s * 1e3)
                        .filter(|v| v.is_finite()),
                    r.finite
                        .then_some(r.max_error_after_1s * 1e3)
                        .filter(|v| v.is_finite()),
                    r.time_to_tol,
                    r.finite.then_some(r.fraction_within_tol * 100.0),
                    Some(r.wall_s),
                ],
                limits: r.hit_joint_limit || r.hit_force_limit,
                status: (r.status.clone(), r.held_by.clone()),
                report: dir.join(&link).is_file().then_some(link),
                error: (!r.finite).then(|| {
                    r.error
                        .clone()
                        .unwrap_or("the simulation became unstable".into())
                }),
            }
        })
        .collect();
    let heatmaps = heatmap::heatmap_svgs(rows)?
        .into_iter()
        .map(|(metric, svg)| SweepHeatmap {
            title: metric.title,
            svg,
            best: heatmap::best(metric, rows).map_or("none (no cell has a value)".into(), |r| {
                let v = (metric.value)(r).unwrap_or(f64::NAN);
                format!("cell {} ({}) at {v:.3}", r.cell.index, r.cell.label(grid))
            }),
        })
        .collect();
    let mut arm_text = format!("{}, end effector {}", arm.model.describe(), arm.body);
    if let Some(site) = &arm.site {
        arm_text.push_str(&format!(" (site {site})"));
    }
    let html = page::sweep_page(&page::SweepPage {
        arm: arm_text,
        swept: (0..PARAMS.len())
            .filter(|&i| grid.lists[i].len() > 1)
            .map(|i| {
                let values: Vec<String> = grid.lists[i].iter().map(|v| shown(i, v)).collect();
                (PARAMS[i].flag(), values.join(", "))
            })
            .collect(),
        columns: columns
            .iter()
            .map(|&i| PARAMS[i].name.to_string())
            .collect(),
        rows: &view,
        heatmaps,
        contact_sheet: dir
            .join("contact-sheet.gif")
            .is_file()
            .then(|| "contact-sheet.gif".to_string()),
    });
    page::write(&dir.join("report.html"), &html)
}

/// Re-simulates the finite cells and tiles them into `DIR/contact-sheet.gif`.
fn write_sheet(
    cfg: &SweepConfig,
    rows: &[Row],
    after: &Afterwards,
    ctx: &Context,
) -> Result<PathBuf, Error> {
    let mut prepared = Prepared::new(cfg, &ctx.stop)?;
    let (tw, th) = contact_sheet::TILE;
    prepared.arm.model.ensure_offscreen_size(tw, th);
    let mut cells = Vec::new();
    for row in rows.iter().filter(|r| r.finite) {
        let mut frames = Vec::new();
        prepared.simulate(&row.cell, &mut frames)?;
        cells.push((row.cell.label(&cfg.grid), frames));
    }
    let fps = LoopParams::default().fps;
    let path = cfg.dir.join("contact-sheet.gif");
    let gl = after.gl;
    contact_sheet::write_contact_sheet(
        &path,
        &prepared.arm.model,
        gl,
        &cells,
        fps,
        crate::render::default_threads(),
        &ctx.stop,
    )?;
    let keys = sheet_keys(rows);
    crate::output::write_atomic(&cfg.dir.join("contact-sheet.keys"), |w| {
        w.write_all(keys.as_bytes())
    })?;
    Ok(path)
}

/// Renders chosen cells as ordinary runs under `DIR/render/`, each built straight from the
/// cell's values.
/// A rendered cell's settings: every swept parameter counts as given, and the command line
/// is the single run that repeats the cell.
fn cell_provenance(
    cfg: &SweepConfig,
    cell: &crate::sweep::Cell,
    mujoco_gl: Option<&str>,
) -> crate::config::Provenance {
    use crate::output::report::shell_quote;
    use crate::sweep::{Value, PARAMS};
    let mut args = vec!["simrun".to_string()];
    let mut given = Vec::new();
    if let crate::arm::ModelSource::File(path) = &cfg.arm.model {
        args.extend(["--model".into(), path.display().to_string()]);
        given.push(Flag::Model);
    }
    args.extend(["--body".into(), cfg.arm.body.clone()]);
    given.push(Flag::Body);
    if let Some(site) = &cfg.arm.site {
        args.extend(["--site".into(), site.clone()]);
        given.push(Flag::Site);
    }
    for (p, value) in PARAMS.iter().zip(&cell.values) {
        if matches!(value, Value::Absent) {
            continue;
        }
        // A gain above 0 is a pull toward `home`, which a run asks for with --posture; 0 is
        // no pull, a run's default, and its --posture-gain needs --posture.
        if p.name == "posture-gain" {
            if !value.number().is_some_and(|g| g > 0.0) {
                continue;
            }
            args.push("--posture".into());
        }
        args.extend([format!("--{}", p.name), value.to_string()]);
        given.extend(Flag::named(p.name));
    }
    args.push("--overlay".into());
    let line = crate::output::report::command_line(&args, mujoco_gl);
    crate::config::Provenance {
        given,
        mujoco_gl: mujoco_gl.map(str::to_string),
        command_line: format!(
            "{line}  # cell {} of the sweep in {}",
            cell.index,
            shell_quote(&cfg.dir.display().to_string())
        ),
    }
}

fn render_cells(
    cfg: &SweepConfig,
    rows: &[Row],
    which: RenderWhich,
    after: &Afterwards,
    ctx: &Context,
) -> Result<(), Error> {
    let chosen: Vec<&Row> = match which {
        RenderWhich::Best => best_per_trajectory(rows).into_values().collect(),
        RenderWhich::All => rows.iter().collect(),
    };
    let prepared = Prepared::new(cfg, &ctx.stop)?;
    let gl = after.gl;
    for row in chosen {
        let c = &row.cell;
        let (traj, _, mut params) = prepared.setup(c)?;
        let posture = params.posture.take().map(|p| p.gain);
        let run_cfg = RunConfig {
            trajectory: traj.clone(),
            arm: cfg.arm.clone(),
            posture,
            params,
            width: 640,
            height: 480,
            mp4: false,
            overlay: true,
            camera: CameraSpec::default(),
            gl,
            render_threads: crate::render::default_threads(),
            require_gpu: false,
            offsamples: crate::cli::AntiAlias::Msaa2.samples(),
            out: Some(cfg.dir.join("render").join(c.render_dir_name())),
            overwrite: true,
            render: true,
            verbose: false,
            quiet: true,
            report: true,
            provenance: cell_provenance(cfg, c, after.mujoco_gl.as_deref()),
        };
        let report = crate::app::run::run(&run_cfg, ctx)?;
        println!(
            "rendered {} -> {}",
            c.label(&cfg.grid),
            report.dir.display()
        );
    }
    Ok(())
}
