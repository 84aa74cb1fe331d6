//! `simrun solve`: static inverse kinematics for one goal or a file of targets.

use std::borrow::Cow;
use std::io::Write;
use std::time::Instant;

use serde_json::json;

use crate::app::Context;
use crate::arm::Arm;
use crate::config::solve::{read_targets, SolveConfig, Targets};
use crate::ik::{self, ur, Solution, Target};
use crate::kin::ArmKinematics;
use crate::limits::Invalid;
use crate::pool::Pool;
use crate::{Error, Stop};

/// A block of targets solved: their printed lines, how many, and whether all of them were
/// (an interrupt cuts a block short).
struct Block {
    lines: String,
    solved: usize,
    whole: bool,
}

/// Targets a worker takes at a time: big enough that handing out work costs nothing, small
/// enough that the output stays in step with the solving.
const BLOCK: usize = 64;

/// Runs `simrun solve`, printing to stdout; with a targets file, then the solves per second
/// from reading the file to the last line written, on stderr.
pub fn run(cfg: &SolveConfig, ctx: &Context) -> Result<(), Error> {
    let stop = &ctx.stop;
    let mut arm = Arm::load(&cfg.arm)?;
    let read_from = Instant::now();
    let targets = match &cfg.targets {
        Targets::Given(targets) => Cow::Borrowed(targets.as_slice()),
        Targets::File(path) => Cow::Owned(read_targets(path)?),
        Targets::At { q, orientation } => Cow::Owned(vec![target_at(&arm, q, *orientation)?]),
    };
    if let Some(compare) = &cfg.compare {
        return super::compare::compare(cfg, compare, &mut arm, &targets[0], ctx);
    }
    if let Some((path, gl)) = &cfg.png {
        if matches!(cfg.targets, Targets::File(_)) {
            return Err(
                Invalid::refused("--png", "--png draws one --goal, not a targets file").into(),
            );
        }
        return solve_with_figure(cfg, &mut arm, &targets[0], path, *gl);
    }
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let report = solve_all(cfg, &arm, &targets, &mut out, stop)?;
    if matches!(cfg.targets, Targets::File(_)) {
        let seconds = read_from.elapsed().as_secs_f64();
        eprintln!(
            "simrun: {} targets in {seconds:.3} s from reading the file to the last line: {:.0} solves/s on {} thread{}",
            report.solved,
            report.solved as f64 / seconds.max(1e-9),
            report.threads,
            if report.threads == 1 { "" } else { "s" }
        );
    }
    Ok(())
}

/// `simrun solve --png FILE`: the one goal solved; the start pose and the solved pose drawn
/// side by side with the goal marked and the final error on the picture; then the solve
/// printed as without `--png`.
/// `--goal-at Q`: a position-only target where the end effector is at the chain angles `q`
/// (checked against the joints and their ranges).
/// `--goal-at q`: where the end effector is at `q`, with `orientation` (`--quat`) to reach
/// there when given.
fn target_at(
    arm: &Arm,
    q: &[f64],
    orientation: Option<nalgebra::UnitQuaternion<f64>>,
) -> Result<Target, Error> {
    let (qpos, _) = arm.start_pose(Some(q), "--goal-at")?;
    let mut kin = ArmKinematics::new(&arm.model, arm.ee)?;
    Ok(Target {
        position: kin.pose(&arm.chain_q(&qpos)).position,
        orientation,
    })
}

fn solve_with_figure(
    cfg: &SolveConfig,
    arm: &mut Arm,
    target: &Target,
    path: &std::path::Path,
    gl: crate::mj::GlRequest,
) -> Result<(), Error> {
    let target = *target;
    let mut kin = ArmKinematics::new(&arm.model, arm.ee)?;
    let (start_qpos, _) = arm.start_pose(cfg.init.as_deref(), "--init")?;
    let solver = cfg.solver.build();
    let solution = ik::solve(
        &mut kin,
        solver.as_ref(),
        &target,
        &arm.chain_q(&start_qpos),
        &cfg.options,
    )?;
    let mut solved_qpos = start_qpos.clone();
    for (servo, v) in arm.servos.iter().zip(&solution.qpos) {
        solved_qpos[servo.qpos_adr] = *v;
    }
    let angles = |q: &[f64]| {
        q.iter()
            .map(|v| format!("{v:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut solved_label = format!(
        "{}: position error {:.1e} m",
        solver.name(),
        solution.position_error
    );
    if let Some(r) = solution.rotation_error {
        solved_label.push_str(&format!(", rotation error {r:.1e} rad"));
    }
    solved_label.push_str(&format!(
        "\n{} iterations{}\nq = ({})",
        solution.iterations,
        if solution.converged {
            ""
        } else {
            ", not converged"
        },
        angles(&solution.qpos)
    ));
    let start_label = format!("start\nq = ({})", angles(&arm.chain_q(&start_qpos)));
    // The picture first: without GL (or with a full disk) the command fails before it has
    // printed anything.
    crate::render::pose_figure(
        &mut arm.model,
        gl,
        &[
            (&start_qpos, start_label.as_str()),
            (&solved_qpos, solved_label.as_str()),
        ],
        &target.position,
        2,
        path,
    )?;
    let mut out = std::io::stdout().lock();
    let write_err = |e: std::io::Error| Error::Output(format!("cannot write to stdout: {e}"));
    if cfg.json {
        writeln!(out, "{}", solution_json(&solution)).map_err(write_err)?;
    } else {
        write_text(&mut out, &solution, solver.name()).map_err(write_err)?;
    }
    Ok(())
}

/// What [`solve_all`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolveReport {
    /// Targets solved and written.
    pub solved: usize,
    /// Threads that solved them.
    pub threads: usize,
}

/// Every solution of `target` in closed form on the UR arm `closed`, as printed lines.
fn every_solution(
    kin: &mut ArmKinematics,
    closed: &ur::UrArm,
    target: &Target,
    json: bool,
) -> Result<String, Error> {
    let Some(orientation) = target.orientation else {
        return Err(Invalid::refused(
            "--all-solutions",
            "--all-solutions needs pose goals: give --quat (or seven values a line)",
        )
        .into());
    };
    let pose = ik::Pose {
        position: target.position,
        orientation,
    };
    let (solutions, singular) = ur::all_solutions(kin, closed, &pose);
    Ok(all_solutions_text(&solutions, singular, json))
}

/// Solves `targets` for `arm` with `cfg`'s solver and options and writes one result per
/// target to `out`, in the targets' order, using every core when there are many; flushes
/// `out` at the end.
pub fn solve_all(
    cfg: &SolveConfig,
    arm: &Arm,
    targets: &[Target],
    out: &mut impl Write,
    stop: &Stop,
) -> Result<SolveReport, Error> {
    let kin = ArmKinematics::new(&arm.model, arm.ee)?;
    let (start, _) = arm.start_pose(cfg.init.as_deref(), "--init")?;
    let start = arm.chain_q(&start);
    let solver = cfg.solver.build();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(targets.len().div_ceil(BLOCK))
        .max(1);
    let write_err = |e: std::io::Error| Error::Output(format!("cannot write to stdout: {e}"));
    // --all-solutions: the closed form, for a chain with the UR geometry only.
    let closed_form = match cfg.all_solutions {
        true => Some(ur::UrArm::recognise(&mut kin.clone()).map_err(|why| {
            Invalid::refused("--all-solutions", format!(
                "--all-solutions needs an arm with the UR geometry (six hinges, axes 2-4 parallel, axes 5 and 6 meeting): {why}"
            ))
        })?),
        false => None,
    };
    // One target's printed lines.
    let solve_one = |kin: &mut ArmKinematics, target: &Target| -> Result<String, Error> {
        if let Some(closed) = &closed_form {
            return every_solution(kin, closed, target, cfg.json);
        }
        let solution = ik::solve_until(kin, solver.as_ref(), target, &start, &cfg.options, stop)?;
        Ok(if cfg.json {
            format!("{}\n", solution_json(&solution))
        } else {
            let mut text = Vec::new();
            write_text(&mut text, &solution, solver.name()).expect("writing to memory");
            String::from_utf8(text).expect("formatted as UTF-8")
        })
    };
    // Blocks of targets start in order; each comes back as its printed lines, and is written
    // once every block before it has been.
    let blocks = targets.len().div_ceil(BLOCK);
    let (mut printed, mut failure) = (0, None);
    Pool::new(threads)?.run_ordered(
        blocks,
        || kin.clone(),
        |kin, block| -> Result<Block, Error> {
            let range = block * BLOCK..((block + 1) * BLOCK).min(targets.len());
            let mut done = Block {
                lines: String::new(),
                solved: 0,
                whole: true,
            };
            for target in &targets[range] {
                let lines = solve_one(kin, target);
                // Ctrl-C or SIGTERM: the target being solved when it came is cut short and
                // left out; every line printed is a finished solve.
                if stop.requested() {
                    done.whole = false;
                    break;
                }
                done.lines.push_str(&lines?);
                done.solved += 1;
            }
            Ok(done)
        },
        |_, result| {
            let done = match result {
                Ok(done) => done,
                Err(e) => {
                    failure = Some(e);
                    return false;
                }
            };
            if let Err(e) = out.write_all(done.lines.as_bytes()) {
                failure = Some(write_err(e));
                return false;
            }
            printed += done.solved;
            done.whole // an interrupt cut it short
        },
    );
    out.flush().map_err(write_err)?;
    if let Some(e) = failure {
        return Err(e);
    }
    if stop.requested() || printed < targets.len() {
        return Err(Error::Interrupted(format!(
            "solve interrupted: {printed} of {} targets solved and printed",
            targets.len()
        )));
    }
    Ok(SolveReport {
        solved: printed,
        threads,
    })
}

/// `--all-solutions` output for one target: with `json`, one object holding the `solutions`
/// list (`qpos`, `error`, `rotation_error`) and `singular` (`"wrist"`, `"shoulder"` or null);
/// as text, a count and one line per solution.
fn all_solutions_text(
    solutions: &[ur::CheckedSolution],
    singular: Option<ur::Singularity>,
    json: bool,
) -> String {
    if json {
        return format!(
            "{}\n",
            json!({ "solutions": solutions, "singular": singular })
        );
    }
    let mut text = format!("{} solutions (closed form)", solutions.len());
    match singular {
        Some(ur::Singularity::Wrist) => text.push_str(
            "; wrist singularity: axes 4 and 6 in line, a continuum of solutions, shown with joint 6 at 0",
        ),
        Some(ur::Singularity::Shoulder) => text.push_str("; shoulder singularity"),
        Some(ur::Singularity::Elbow) => text.push_str(
            "; elbow singularity: the elbow stretched or folded, elbow up and down are one solution",
        ),
        None => {}
    }
    text.push('\n');
    for s in solutions {
        let q: Vec<String> = s.qpos.iter().map(|v| format!("{v:.6}")).collect();
        text.push_str(&format!(
            "qpos (rad): {}   error {:.1e} m, {:.1e} rad\n",
            q.join(", "),
            s.error,
            s.rotation_error
        ));
    }
    text
}

fn solution_json(s: &Solution) -> serde_json::Value {
    json!({
        "qpos": s.qpos,
        "iterations": s.iterations,
        "error": s.position_error,
        "rotation_error": s.rotation_error,
        "converged": s.converged,
        "attempts": s.attempts,
    })
}

fn write_text(out: &mut impl Write, s: &Solution, solver: &str) -> std::io::Result<()> {
    let q: Vec<String> = s.qpos.iter().map(|v| format!("{v:.6}")).collect();
    writeln!(out, "qpos (rad): {}", q.join(", "))?;
    writeln!(
        out,
        "converged: {} ({solver}, {} iterations, {} attempts)",
        s.converged, s.iterations, s.attempts
    )?;
    writeln!(out, "position error: {:.3e} m", s.position_error)?;
    if let Some(r) = s.rotation_error {
        writeln!(out, "rotation error: {r:.3e} rad")?;
    }
    Ok(())
}
