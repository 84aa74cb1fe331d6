//! `simrun solve`'s flags into a validated [`SolveConfig`].

use std::path::Path;
use std::time::Duration;

use crate::arm::ArmSpec;
use crate::cli::{SolveArgs, SolverDefaults};
use nalgebra::UnitQuaternion;

use crate::ik::{SolveOptions, SolverOptions, Target};
use crate::limits::{self, Invalid};
use crate::Error;

/// Largest targets file read.
const MAX_TARGETS_BYTES: u64 = 64 << 20;

/// Everything `simrun solve` needs, validated.
#[derive(Debug, Clone)]
pub struct SolveConfig {
    /// The arm and its end effector.
    pub arm: ArmSpec,
    /// What to solve: one goal, or a file of targets read when solving starts.
    pub targets: Targets,
    /// The solver and its options.
    pub solver: SolverOptions,
    /// Iterations, tolerance, restarts.
    pub options: SolveOptions,
    /// `--init`: the start configuration, when given.
    pub init: Option<Vec<f64>>,
    /// Print JSON (always with `--targets`).
    pub json: bool,
    /// `--all-solutions`: every closed-form solution of a UR-type arm instead of one.
    pub all_solutions: bool,
    /// `--png FILE`: the start and solved poses drawn side by side, and how to render them.
    pub png: Option<(std::path::PathBuf, crate::mj::GlRequest)>,
    /// `--compare`: every solver from one start, into a folder.
    pub compare: Option<Compare>,
}

/// The blog's static IK case, `--compare`'s default goal (m), reached from q = 0.
pub const BLOG_GOAL: [f64; 3] = [0.49, 0.13, 0.59];

/// `simrun solve --compare`'s folder and page.
#[derive(Debug, Clone)]
pub struct Compare {
    /// `--out`, else `out/solve-compare` (or the first free `-N`).
    pub out: Option<std::path::PathBuf>,
    /// Replace files in a non-empty `--out`.
    pub overwrite: bool,
    /// Write report.html.
    pub report: bool,
    /// How to render the figure.
    pub gl: crate::mj::GlRequest,
    /// `MUJOCO_GL`'s value when it chose the backend, for the page's command line.
    pub mujoco_gl: Option<String>,
}

/// The goals of a solve.
#[derive(Debug, Clone, PartialEq)]
pub enum Targets {
    /// Given on the command line.
    Given(Vec<Target>),
    /// `--targets FILE`: read once the model is loaded, so that the solves-per-second figure
    /// counts from reading the file to the last line written.
    File(std::path::PathBuf),
    /// `--goal-at Q`: the end effector's position at these joint angles (and `--quat`'s
    /// orientation, if given), worked out once the model is loaded.
    At {
        /// The joint angles (rad).
        q: Vec<f64>,
        /// `--quat`: the orientation to reach there; `None` for a position goal.
        orientation: Option<UnitQuaternion<f64>>,
    },
}

impl TryFrom<&SolveArgs> for SolveConfig {
    type Error = Error;

    /// Validates `simrun solve`'s flags.
    fn try_from(args: &SolveArgs) -> Result<SolveConfig, Error> {
        let arm = super::arm_spec(&args.arm)?;
        let (ik, given) = (&args.ik, SolverDefaults::solve());
        let defaults = SolverOptions::for_static_ik(ik.solver);
        let step_size = limits::STEP_SIZE.check(ik.step_size(&given))?;
        let damping = ik
            .damping
            .map(|d| limits::DAMPING.check(d))
            .transpose()?
            .or(defaults.damping());
        let solver = match ik.damping {
            Some(_) => SolverOptions::new(ik.solver, step_size, damping),
            None => Ok(defaults.with_step_size(step_size)),
        }
        .map_err(|e| Invalid::refused("--damping", e.to_string()))?;
        let options = SolveOptions {
            max_iters: limits::MAX_ITERS.check_whole(args.max_iters as f64)? as usize,
            tol: limits::TOL.check(ik.tol(&given))?,
            rotation_weight: limits::ROTATION_WEIGHT.check(ik.rotation_weight(&given))?,
            restarts: limits::RESTARTS.check_whole(args.restarts as f64)? as usize,
            seed: args.seed,
            time_budget: args
                .budget_ms
                .map(|ms| {
                    limits::BUDGET_MS
                        .check(ms)
                        .map(|ms| Duration::from_secs_f64(ms / 1e3))
                })
                .transpose()?,
        };
        let orientation = args
            .quat
            .as_deref()
            .map(|q| super::parse_quat("--quat", q))
            .transpose()?;
        let given = |position: [f64; 3]| {
            Targets::Given(vec![Target {
                position: position.into(),
                orientation,
            }])
        };
        let targets = match (&args.goal, &args.targets, &args.goal_at) {
            (Some(goal), _, _) => given(super::parse_point("--goal", goal)?),
            (None, Some(_), _) if orientation.is_some() => {
                return Err(Invalid::refused(
                    "--quat",
                    "--quat applies to --goal or --goal-at; a --targets file gives an orientation per line",
                )
                .into())
            }
            (None, Some(file), _) => Targets::File(file.clone()),
            (None, None, Some(q)) => Targets::At {
                q: super::parse_joints("--goal-at", q)?,
                orientation,
            },
            (None, None, None) if args.compare => given(BLOG_GOAL),
            (None, None, None) => {
                return Err(Invalid::refused(
                    "--goal",
                    "give --goal x,y,z, --goal-at Q1,Q2,... or --targets FILE",
                )
                .into())
            }
        };
        let init = args
            .init
            .as_deref()
            .map(|text| super::parse_joints("--init", text))
            .transpose()?;
        Ok(SolveConfig {
            arm,
            targets,
            solver,
            options,
            init,
            json: args.json || args.targets.is_some(),
            all_solutions: args.all_solutions,
            compare: args
                .compare
                .then(|| -> Result<Compare, Error> {
                    Ok(Compare {
                        out: args.out.clone(),
                        overwrite: args.overwrite,
                        report: !args.no_report,
                        gl: super::gl_request(&args.gl)?,
                        mujoco_gl: super::mujoco_gl(&args.gl),
                    })
                })
                .transpose()?,
            png: png_output(args)?,
        })
    }
}

/// `--png`'s file, which must not exist yet, and the GL backend it is drawn with.
fn png_output(
    args: &SolveArgs,
) -> Result<Option<(std::path::PathBuf, crate::mj::GlRequest)>, Error> {
    let Some(path) = &args.png else {
        return Ok(None);
    };
    if path.exists() {
        return Err(Invalid::Exists {
            option: "--png".into(),
            path: path.clone(),
        }
        .into());
    }
    Ok(Some((path.clone(), super::gl_request(&args.gl)?)))
}

/// Reads `x,y,z[,qw,qx,qy,qz]` per line; blank lines and `#` comments are skipped.
pub fn read_targets(path: &Path) -> Result<Vec<Target>, Error> {
    let shown = path.display();
    let unreadable =
        |e: std::io::Error| Invalid::file(path, format!("cannot read targets {shown}: {e}"));
    let meta = std::fs::metadata(path).map_err(unreadable)?;
    if !meta.is_file() || meta.len() > MAX_TARGETS_BYTES {
        return Err(Invalid::file(
            path,
            format!("targets {shown} must be a file of at most {MAX_TARGETS_BYTES} bytes"),
        )
        .into());
    }
    let text = std::fs::read_to_string(path).map_err(unreadable)?;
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
        let at = |what: String| {
            Error::from(Invalid::file(origin, format!("{origin}:{}: {what}", i + 1)))
        };
        let values = crate::limits::numbers("a target", line).map_err(|e| at(e.to_string()))?;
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
        return Err(Invalid::file(origin, format!("{origin}: no targets")).into());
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
        assert!(e.contains("finite number"), "{e}");
        let e = parse_targets("0.4,0.1,0.5,0,0,0,0\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("zero length"), "{e}");
        let e = parse_targets("# nothing\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "t.csv: no targets");
    }
}
