//! `simrun solve`: static inverse kinematics for one goal or a file of targets.

use std::io::Write;

use serde_json::json;

use crate::arm::Arm;
use crate::config::solve::SolveConfig;
use crate::ik::{self, Solution};
use crate::kin::ArmKinematics;
use crate::Error;

/// Runs `simrun solve`, printing to stdout.
pub fn main(cfg: &SolveConfig) -> Result<(), Error> {
    let arm = Arm::load(&cfg.arm)?;
    let mut kin = ArmKinematics::new(&arm.model, arm.ee)?;
    let (start, _) = arm.start_pose(cfg.init.as_deref(), "--init")?;
    let start = arm.chain_q(&start);
    let solver = cfg.solver.build();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let write_err = |e: std::io::Error| Error::Output(format!("cannot write to stdout: {e}"));
    for (done, target) in cfg.targets.iter().enumerate() {
        let solution = ik::solve(&mut kin, solver.as_ref(), target, &start, &cfg.options)
            .map_err(|e| Error::Config(e.to_string()))?;
        // Ctrl-C or SIGTERM: the target being solved when it came is cut short and left out;
        // every line printed is a finished solve.
        if crate::interrupt::requested() {
            out.flush().map_err(write_err)?;
            return Err(Error::Interrupted(format!(
                "solve interrupted: {done} of {} targets solved and printed",
                cfg.targets.len()
            )));
        }
        if cfg.json {
            writeln!(out, "{}", solution_json(&solution)).map_err(write_err)?;
        } else {
            write_text(&mut out, &solution, solver.name()).map_err(write_err)?;
        }
    }
    Ok(())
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
