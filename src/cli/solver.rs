//! The IK solver's flags, declared once for a run and for `simrun solve`. The two use them
//! differently (a run takes a fraction of one fixed-damping step each tick; a static solve
//! takes full steps and raises λ after a rejected one), so each command gives its own
//! defaults and the words its help adds ([`SolverDefaults`]), which [`command`](super::command)
//! writes into that command's help and its configuration reads back.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};

use crate::ik::{LmOptions, SolveOptions, SolverKind, SolverOptions};
use crate::sim::LoopParams;

/// `--solver`: the names and help of [`SolverKind`], parsed by its `FromStr`.
fn solver_parser() -> impl TypedValueParser<Value = SolverKind> {
    PossibleValuesParser::new(SolverKind::ALL.map(|k| PossibleValue::new(k.name()).help(k.help())))
        .try_map(|s| s.parse::<SolverKind>())
}

/// The solver and its options.
#[derive(Debug, Clone, clap::Args)]
pub struct SolverArgs {
    /// IK solver.
    #[arg(long, value_parser = solver_parser(), default_value_t = SolverKind::Lm)]
    pub solver: SolverKind,

    /// Fraction of each IK step applied.
    #[arg(long, value_name = "S")]
    pub step_size: Option<f64>,

    /// Levenberg-Marquardt damping λ (m²); lm only: Gauss-Newton with damping is Levenberg-Marquardt, so gn and gd refuse it.
    #[arg(long, value_name = "LAMBDA")]
    pub damping: Option<f64>,

    /// Error counted as reached.
    #[arg(long, value_name = "T")]
    pub tol: Option<f64>,

    /// Metres per radian when weighing orientation error against position error.
    #[arg(long, value_name = "M")]
    pub rotation_weight: Option<f64>,
}

/// One command's defaults of the solver flags, and what each flag's help says there beyond
/// [`SolverArgs`]'s own words.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverDefaults {
    /// What the solver does in this command.
    pub solver: &'static str,
    /// `--step-size` when not given, and what a step is here.
    pub step_size: (f64, &'static str),
    /// LM's λ when `--damping` is not given, and how this command uses it.
    pub damping: (f64, &'static str),
    /// `--tol` when not given, and what it measures here.
    pub tol: (f64, &'static str),
    /// `--rotation-weight` when not given.
    pub rotation_weight: f64,
}

impl SolverDefaults {
    /// A run's: the closed loop's step every tick.
    pub fn run() -> SolverDefaults {
        let d = LoopParams::default();
        SolverDefaults {
            solver: "IK step of the closed loop",
            step_size: (d.solver.step_size(), " (0 < s ≤ 1 is sensible)"),
            damping: (
                LmOptions::default().damping,
                "; the closed loop keeps it fixed",
            ),
            tol: (d.tol, ", in metres"),
            rotation_weight: d.rotation_weight,
        }
    }

    /// `simrun solve`'s: a static solve from its start.
    pub fn solve() -> SolverDefaults {
        let d = SolveOptions::default();
        let lm = SolverOptions::for_static_ik(SolverKind::Lm);
        SolverDefaults {
            solver: "Update rule of the static solve",
            step_size: (lm.step_size(), ""),
            damping: (
                lm.damping().unwrap_or(f64::NAN),
                "; the static solve raises it after a rejected step",
            ),
            tol: (d.tol, ": position (m) and orientation (rad)"),
            rotation_weight: d.rotation_weight,
        }
    }

    /// `command` with these defaults and words in its solver flags' help.
    pub(super) fn apply(&self, command: clap::Command) -> clap::Command {
        let add = |a: clap::Arg, tail: &str| {
            let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
            let base = help.trim_end_matches('.');
            a.help(format!("{base}{tail}"))
        };
        let (damping, damping_note) = self.damping;
        command
            .mut_arg("solver", |a| a.help(self.solver))
            .mut_arg("step_size", |a| {
                add(a, self.step_size.1).default_value(self.step_size.0.to_string())
            })
            .mut_arg("damping", |a| {
                add(
                    a,
                    &format!("{damping_note} [default: {}]", crate::limits::show(damping)),
                )
            })
            .mut_arg("tol", |a| {
                add(a, self.tol.1).default_value(self.tol.0.to_string())
            })
            .mut_arg("rotation_weight", |a| {
                let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
                a.help(help.trim_end_matches('.').to_string())
                    .default_value(self.rotation_weight.to_string())
            })
    }
}

impl SolverArgs {
    /// `--step-size`, else this command's default.
    pub fn step_size(&self, d: &SolverDefaults) -> f64 {
        self.step_size.unwrap_or(d.step_size.0)
    }

    /// `--tol`, else this command's default.
    pub fn tol(&self, d: &SolverDefaults) -> f64 {
        self.tol.unwrap_or(d.tol.0)
    }

    /// `--rotation-weight`, else this command's default.
    pub fn rotation_weight(&self, d: &SolverDefaults) -> f64 {
        self.rotation_weight.unwrap_or(d.rotation_weight)
    }
}
