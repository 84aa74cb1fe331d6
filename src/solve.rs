//! `simrun solve`: static inverse kinematics for one goal or a file of targets.

use std::io::Write;
use std::path::Path;
use std::time::Duration;

use serde_json::json;

use crate::cli::SolveArgs;
use crate::config::{self, check_arm, model_source, parse_list, parse_quat, solver_kind};
use crate::ik::{self, Solution, SolveOptions, Target};
use crate::kin::{ArmKinematics, EndEffector};
use crate::run::load_model;
use crate::Error;

/// Largest targets file read.
const MAX_TARGETS_BYTES: u64 = 64 << 20;

/// Runs `simrun solve`, printing to stdout.
pub fn main(args: &SolveArgs) -> Result<(), Error> {
    check_arm(&args.arm)?;
    let step_size = config::STEP_SIZE.check(args.step_size)?;
    let damping = config::DAMPING.check(args.damping)?;
    let tol = config::TOL.check(args.tol)?;
    let rotation_weight = config::ROTATION_WEIGHT.check(args.rotation_weight)?;
    if args.max_iters == 0 || args.max_iters > 1_000_000 {
        return Err(Error::Config(format!(
            "--max-iters must be 1 to 1000000, got {}",
            args.max_iters
        )));
    }
    if args.restarts > 100_000 {
        return Err(Error::Config(format!(
            "--restarts must be at most 100000, got {}",
            args.restarts
        )));
    }
    let time_budget = match args.budget_ms {
        None => None,
        Some(ms) => Some(Duration::from_secs_f64(config::BUDGET_MS.check(ms)? / 1e3)),
    };
    let targets = match (&args.goal, &args.targets) {
        (Some(goal), _) => {
            let position = config::parse_point("--goal", goal)?;
            let orientation = args
                .quat
                .as_deref()
                .map(|q| parse_quat("--quat", q))
                .transpose()?;
            vec![Target {
                position: position.into(),
                orientation,
            }]
        }
        (None, Some(file)) => read_targets(file)?,
        (None, None) => return Err(Error::Config("give --goal x,y,z or --targets FILE".into())),
    };

    let model = load_model(&model_source(&args.arm))?;
    let ee = EndEffector::find(&model, &args.arm.body, args.arm.site.as_deref())?;
    let mut kin = ArmKinematics::new(&model, ee)?;
    let start = match &args.init {
        Some(text) => {
            let q = parse_list("--init", text, None, "")?;
            if q.len() != model.nq() {
                return Err(Error::Config(format!(
                    "--init has {} values; the model has {} joints",
                    q.len(),
                    model.nq()
                )));
            }
            q
        }
        None => model
            .key("home")
            .map_or_else(|| vec![0.0; model.nq()], |k| model.key_qpos(k)),
    };
    let solver = solver_kind(args.solver).build(step_size, damping);
    let opts = SolveOptions {
        max_iters: args.max_iters,
        tol,
        rotation_weight,
        restarts: args.restarts,
        seed: args.seed,
        time_budget,
    };

    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let write_err = |e: std::io::Error| Error::Output(format!("cannot write to stdout: {e}"));
    for target in &targets {
        let solution = ik::solve(&mut kin, solver.as_ref(), target, &start, &opts)
            .map_err(|e| Error::Config(e.to_string()))?;
        if args.json || args.targets.is_some() {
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

/// Reads `x,y,z[,qw,qx,qy,qz]` per line; blank lines and `#` comments are skipped.
pub fn read_targets(path: &Path) -> Result<Vec<Target>, Error> {
    let shown = path.display();
    let meta = std::fs::metadata(path)
        .map_err(|e| Error::Config(format!("cannot read targets {shown}: {e}")))?;
    if !meta.is_file() || meta.len() > MAX_TARGETS_BYTES {
        return Err(Error::Config(format!(
            "targets {shown} must be a file of at most {MAX_TARGETS_BYTES} bytes"
        )));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Config(format!("cannot read targets {shown}: {e}")))?;
    parse_targets(&text, &shown.to_string())
}

/// Parses target CSV text; `origin` names it in errors (`origin:line: …`).
pub fn parse_targets(text: &str, origin: &str) -> Result<Vec<Target>, Error> {
    let mut targets = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let at = |what: String| Error::Config(format!("{origin}:{}: {what}", i + 1));
        let values: Vec<f64> = line
            .split(',')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| at(format!("{:?} is not a number", v.trim())))
            })
            .collect::<Result<_, _>>()?;
        let target = match values.as_slice() {
            [x, y, z] => Target::new([*x, *y, *z], None),
            [x, y, z, w, qx, qy, qz] => Target::new([*x, *y, *z], Some([*w, *qx, *qy, *qz])),
            _ => {
                return Err(at(format!(
                    "expected x,y,z or x,y,z,qw,qx,qy,qz, got {} values",
                    values.len()
                )))
            }
        }
        .map_err(|e| at(e.to_string()))?;
        targets.push(target);
    }
    if targets.is_empty() {
        return Err(Error::Config(format!("{origin}: no targets")));
    }
    Ok(targets)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_csv() {
        let t = parse_targets(
            "# x,y,z\n0.4,0.1,0.5\n\n0.3, 0.2, 0.4, 0, 1, 0, 0\n",
            "t.csv",
        )
        .unwrap();
        assert_eq!(t.len(), 2);
        assert!(t[0].orientation.is_none() && t[1].orientation.is_some());
        let e = parse_targets("0.4,0.1\n", "t.csv").unwrap_err().to_string();
        assert!(e.starts_with("t.csv:1:"), "{e}");
        let e = parse_targets("0.4,0.1,0.5\n0.4,x,0.5\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.csv:2:"), "{e}");
        let e = parse_targets("0.4,0.1,nan\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("non-finite"), "{e}");
        let e = parse_targets("0.4,0.1,0.5,0,0,0,0\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("zero length"), "{e}");
        assert!(parse_targets("# nothing\n", "t.csv").is_err());
    }
}
