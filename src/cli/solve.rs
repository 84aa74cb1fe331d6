//! `simrun solve`'s flags: the goal or targets, the solver and its options, and what to print
//! or draw.

use std::path::PathBuf;

use super::{whole, ArmArgs, GlArgs, SolverArgs};
use crate::ik::SolveOptions;
use crate::limits;

pub(super) const SOLVE_EXAMPLES: &str = "\
Quaternions are w,x,y,z (scalar first). A target beyond reach prints converged: false with the
closest pose found and still exits 0.

Examples:
  simrun solve --goal 0.4,0.1,0.5
  simrun solve --goal 0.4,0.1,0.5 --quat 0,1,0,0 --solver lm --json
  simrun solve --goal 0.4,0.1,0.5 --init 0,-1.57,1.57,0,0,0 --max-iters 500 --tol 1e-6
  simrun solve --targets targets.csv --seed 3   # CSV lines x,y,z[,qw,qx,qy,qz]
  simrun solve --goal 0.49,0.13,0.59 --png solved.png   # start and solved pose, side by side
  simrun solve --compare                        # LM, GN, GD on the blog's case: out/solve-compare/
  simrun solve --compare --goal-at 4.712389,-1.570796,1.570796,4.712389,4.712389,0
                                                # the goal at the blog's test coordinate";

/// `simrun solve`.
#[derive(Debug, Clone, clap::Args)]
pub struct SolveArgs {
    /// Goal position in metres (world frame).
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        required_unless_present_any = ["targets", "compare", "goal_at"],
        conflicts_with_all = ["targets", "goal_at"]
    )]
    pub goal: Option<String>,

    /// Goal position: where the end effector is at these joint angles (rad), e.g. the blog's test coordinate 4.712389,-1.570796,1.570796,4.712389,4.712389,0.
    #[arg(
        long,
        value_name = "Q1,Q2,...",
        allow_hyphen_values = true,
        conflicts_with = "targets"
    )]
    pub goal_at: Option<String>,

    /// Goal orientation as a quaternion w,x,y,z (scalar first), with --goal or --goal-at; omit for a position-only goal.
    #[arg(long, value_name = "W,X,Y,Z", allow_hyphen_values = true)]
    pub quat: Option<String>,

    /// Many targets: a CSV file with x,y,z[,qw,qx,qy,qz] per line; prints one JSON object per line.
    #[arg(long, value_name = "FILE")]
    pub targets: Option<PathBuf>,

    /// The solver and its options.
    #[command(flatten)]
    pub ik: SolverArgs,

    /// Start configuration, one angle per joint (rad) [default: the model's home keyframe, else zeros].
    #[arg(long, value_name = "Q1,Q2,...", allow_hyphen_values = true)]
    pub init: Option<String>,

    /// Iterations per attempt.
    #[arg(long, default_value_t = SolveOptions::default().max_iters, value_name = "N",
          value_parser = whole::<usize>(limits::MAX_ITERS))]
    pub max_iters: usize,

    /// Restarts from random configurations when an attempt stalls.
    #[arg(long, default_value_t = SolveOptions::default().restarts, value_name = "N",
          value_parser = whole::<usize>(limits::RESTARTS))]
    pub restarts: usize,

    /// Seed for the restarts: the same seed gives bit-identical results.
    #[arg(long, default_value_t = 0, value_name = "S", value_parser = whole::<u64>(limits::SEED))]
    pub seed: u64,

    /// Wall-time budget per target in milliseconds (results then depend on machine speed).
    #[arg(long, value_name = "MS")]
    pub budget_ms: Option<f64>,

    /// Print one JSON object with qpos, iterations, error, converged.
    #[arg(long)]
    pub json: bool,

    /// Every solution, in closed form, for an arm with the UR geometry (pose goals only).
    #[arg(long)]
    pub all_solutions: bool,

    /// Draw the start pose and the solved pose side by side, the goal marked and the final
    /// error written on the picture, into this PNG file (one --goal; it must not exist yet).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["targets", "all_solutions"])]
    pub png: Option<PathBuf>,

    /// Run LM, GN and GD from the same start (q = 0 unless --init) to the same goal, one attempt each with its defaults, and write a figure with a panel per solver, a table and report.html into --out [default goal: the blog's (0.49, 0.13, 0.59) on wrist_3_link].
    #[arg(long, conflicts_with_all = ["targets", "all_solutions", "png", "solver", "damping", "step_size", "restarts", "budget_ms", "json"])]
    pub compare: bool,

    /// Folder --compare writes [default: out/solve-compare, or out/solve-compare-2, … if taken].
    #[arg(long, value_name = "DIR", requires = "compare")]
    pub out: Option<PathBuf>,

    /// Allow --compare to write into a non-empty --out folder, replacing files of the same names.
    #[arg(long, requires = "compare")]
    pub overwrite: bool,

    /// Write no report.html for --compare.
    #[arg(long, requires = "compare")]
    pub no_report: bool,

    /// Model and end effector.
    #[command(flatten)]
    pub arm: ArmArgs,

    /// The GL backend of `--png` and `--compare`.
    #[command(flatten)]
    pub gl: GlArgs,
}
