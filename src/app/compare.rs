//! `simrun solve --compare`: LM, GN and GD from one start to one goal, side by side — the
//! blog's static IK figure, with a table of iterations, final error and time.

use std::time::{Duration, Instant};

use crate::app::Context;
use crate::arm::Arm;
use crate::config::solve::{Compare, SolveConfig};
use crate::ik::{self, SolveOptions, SolverKind, SolverOptions, Target};
use crate::kin::ArmKinematics;
use crate::output::report::{self as page, CompareRow};
use crate::{Error, Stop};

/// Each solve is repeated for at least this long, so its time is not one clock tick.
const TIMING: Duration = Duration::from_millis(50);

/// Solves `target` with every solver from the same start (`--init`, else q = 0), one attempt
/// each, and writes `compare.png`, `compare.json` and `report.html` into the folder.
pub fn compare(
    cfg: &SolveConfig,
    c: &Compare,
    arm: &mut Arm,
    target: &Target,
    ctx: &Context,
) -> Result<(), Error> {
    let stop = &ctx.stop;
    let started = Instant::now();
    let zeros = vec![0.0; arm.servos.len()];
    let given = cfg.init.as_deref().unwrap_or(&zeros);
    let (start_qpos, _) = arm.start_pose(Some(given), "--init")?;
    let start = arm.chain_q(&start_qpos);
    // One attempt each, no restarts and no clock: each solver's own way from the start.
    let opts = SolveOptions {
        restarts: 0,
        time_budget: None,
        ..cfg.options
    };
    let rows = solve_each(arm, target, &start, &opts, stop)?;
    let solve_s = started.elapsed().as_secs_f64();
    let dir = crate::output::prepare_run_dir(c.out.as_deref(), "solve-compare", c.overwrite)?;
    let t = Instant::now();
    let gl_renderer = figure(arm, c, target, &start_qpos, &rows, dir.path())?;
    let figure_s = t.elapsed().as_secs_f64();
    write_table(
        &dir.path().join("compare.json"),
        target,
        &start,
        &opts,
        &rows,
    )?;
    let page_started = Instant::now();
    if c.report {
        let html = page::compare_page(&page::ComparePage {
            goal: target.position.into(),
            orientation: target.orientation.map(|q| crate::kin::wxyz(&q)),
            start: start.clone(),
            rows: &rows,
            tol: opts.tol,
            max_iters: opts.max_iters,
            model: cfg.arm.model.describe(),
            end_effector: arm.describe_end_effector(),
            gl_renderer: &gl_renderer,
            times: [
                ("solve and time the solvers", solve_s),
                ("render the figure", figure_s),
            ],
            command_line: &ctx.command_line(c.mujoco_gl.as_deref()),
        });
        page::write(&dir.path().join("report.html"), &html)?;
    }
    let dir = dir.keep();
    print_table(&dir, &start, &rows);
    if c.report {
        super::sweep::print_page(&dir.join("report.html"), page_started);
    }
    Ok(())
}

/// Each solver once from `start`, then timed by repetition over [`TIMING`].
fn solve_each(
    arm: &Arm,
    target: &Target,
    start: &[f64],
    opts: &SolveOptions,
    stop: &Stop,
) -> Result<Vec<CompareRow>, Error> {
    let mut kin = ArmKinematics::new(&arm.model, arm.ee)?;
    let mut rows = Vec::new();
    // Every solver, in the order of the panels.
    for kind in SolverKind::ALL {
        let solver = SolverOptions::for_static_ik(kind).build();
        let solve = |kin: &mut ArmKinematics| {
            ik::solve_until(kin, solver.as_ref(), target, start, opts, stop).map_err(Error::from)
        };
        let solution = solve(&mut kin)?;
        let t = Instant::now();
        let mut reps = 0u32;
        while reps < 3 || t.elapsed() < TIMING {
            std::hint::black_box(solve(&mut kin)?);
            reps += 1;
            if stop.requested() {
                return Err(Error::Interrupted(
                    "interrupted while timing the solvers".into(),
                ));
            }
        }
        rows.push(CompareRow {
            solver: kind.name(),
            converged: solution.converged,
            iterations: solution.iterations,
            position_error: solution.position_error,
            rotation_error: solution.rotation_error,
            time_s: t.elapsed().as_secs_f64() / f64::from(reps),
            qpos: solution.qpos,
        });
    }
    Ok(rows)
}

/// Joint angles to two decimals, comma-separated.
fn angles(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{v:.2}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `compare.png` in `dir`: the start and each solver's pose, captioned; returns the GL
/// renderer's name.
fn figure(
    arm: &mut Arm,
    c: &Compare,
    target: &Target,
    start_qpos: &[f64],
    rows: &[CompareRow],
    dir: &std::path::Path,
) -> Result<String, Error> {
    let qpos_of = |q: &[f64]| {
        let mut qpos = start_qpos.to_vec();
        for (servo, v) in arm.servos.iter().zip(q) {
            qpos[servo.qpos_adr] = *v;
        }
        qpos
    };
    let mut poses = vec![(
        start_qpos.to_vec(),
        format!("start\nq = ({})", angles(&arm.chain_q(start_qpos))),
    )];
    for r in rows {
        let verdict = if r.converged {
            "converged"
        } else {
            "not converged"
        };
        poses.push((
            qpos_of(&r.qpos),
            format!(
                "{}: {} iterations, {verdict}\nerror {:.1e} m, {:.3} ms\nq = ({})",
                r.solver,
                r.iterations,
                r.position_error,
                r.time_s * 1e3,
                angles(&r.qpos)
            ),
        ));
    }
    let panels: Vec<(&[f64], &str)> = poses
        .iter()
        .map(|(q, caption)| (q.as_slice(), caption.as_str()))
        .collect();
    crate::render::pose_figure(
        &mut arm.model,
        c.gl,
        &panels,
        &target.position,
        2,
        &dir.join("compare.png"),
    )
}

/// `compare.json`: the goal, the start, the options and each solver's result.
fn write_table(
    path: &std::path::Path,
    target: &Target,
    start: &[f64],
    opts: &SolveOptions,
    rows: &[CompareRow],
) -> Result<(), Error> {
    let table = serde_json::json!({
        "goal": target.position.as_slice(),
        "orientation": target.orientation.map(|q| crate::kin::wxyz(&q)),
        "start": start,
        "tol": opts.tol,
        "max_iters": opts.max_iters,
        "solvers": rows.iter().map(|r| serde_json::json!({
            "solver": r.solver,
            "converged": r.converged,
            "iterations": r.iterations,
            "error": r.position_error,
            "rotation_error": r.rotation_error,
            "time_s": r.time_s,
            "qpos": r.qpos,
        })).collect::<Vec<_>>(),
    });
    crate::output::write_json(path, &table)
}

/// The table on stdout.
fn print_table(dir: &std::path::Path, start: &[f64], rows: &[CompareRow]) {
    println!(
        "{}: {} solvers from q = ({})",
        dir.display(),
        rows.len(),
        angles(start)
    );
    println!("solver  converged  iterations  position error  time");
    for r in rows {
        println!(
            "{:<6}  {:<9}  {:>10}  {:>12.3e} m  {:>8.3} ms",
            r.solver,
            if r.converged { "yes" } else { "no" },
            r.iterations,
            r.position_error,
            r.time_s * 1e3
        );
    }
}
