//! `simrun sweep`'s flags: the swept parameters' lists (one flag per row of the sweep's
//! table), the shard, the folder and what to do afterwards.

use std::path::PathBuf;

use clap::ValueEnum;

use super::{whole, ArmArgs, GlArgs};
use crate::limits;
use crate::sweep::PARAMS;

pub(super) const SWEEP_EXAMPLES: &str = "\
Values are lists (0.01,0.05,0.15) or ranges: START:STOP:N for N linearly spaced values,
START:STOP:logN for N log-spaced ones (0.01:1:log10). The grid is the product of all lists.
Re-running into the same --out skips cells already done.

Examples:
  simrun sweep --damping 0.01,0.05,0.15,0.5,1 --step-size 0.1,0.25,0.5,1 --traj fixed,circle
  simrun sweep --damping 0.01:1:log10 --step-size 0.5 --solver lm,gn,gd --out out/solvers
  simrun sweep --damping 0.01,0.1 --step-size 0.5,1 --out out/big --shard 0/4   # one slice
  simrun sweep merge out/big                                                    # join the slices";

/// `simrun sweep`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// `merge DIR` joins the shards of a sweep run as a job array.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,

    /// The swept parameters' lists, one flag per row of the sweep's table.
    #[command(flatten)]
    pub lists: SweepLists,

    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N", value_parser = whole::<usize>(limits::JOBS))]
    pub jobs: Option<usize>,

    /// Run only slice K of N (0-based) [default: from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set].
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,

    /// Sweep folder; re-running into it resumes.
    #[arg(long, default_value = "out/sweep", value_name = "DIR")]
    pub out: PathBuf,

    /// Afterwards, render the best cell of each trajectory (best) or every cell (all) as a GIF run; with --shard, give it to `simrun sweep merge` instead.
    #[arg(long, value_enum, value_name = "WHICH")]
    pub render: Option<RenderWhich>,

    /// Afterwards, tile small animations of all cells (at most 64) into DIR/contact-sheet.gif, labelled with their parameters; with --shard, give it to `simrun sweep merge` instead.
    #[arg(long)]
    pub contact_sheet: bool,

    /// Write no DIR/report.html.
    #[arg(long)]
    pub no_report: bool,

    /// Model and end effector.
    #[command(flatten)]
    pub arm: ArmArgs,

    /// The GL backend of `--render` and `--contact-sheet`.
    #[command(flatten)]
    pub gl: GlArgs,

    /// The Slurm array variables that were set ([`crate::sweep::SLURM_VARIABLES`]), which
    /// give the shard when `--shard` is not; filled by [`super::Cli::from_matches`].
    #[arg(skip)]
    pub slurm: Vec<(&'static str, String)>,
}

/// The list given for each swept parameter, by its name in [`PARAMS`]; parameters
/// without a flag are absent. The flags are made from the table, so a new swept parameter
/// needs no change here.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepLists {
    /// `(parameter name, list text)` for each flag given.
    pub given: Vec<(&'static str, String)>,
}

impl clap::FromArgMatches for SweepLists {
    fn from_arg_matches(m: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let given = PARAMS
            .iter()
            .filter_map(|p| m.get_one::<String>(p.name).map(|v| (p.name, v.clone())))
            .collect();
        Ok(SweepLists { given })
    }

    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> Result<(), clap::Error> {
        *self = SweepLists::from_arg_matches(m)?;
        Ok(())
    }
}

impl clap::Args for SweepLists {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        PARAMS.iter().fold(cmd, |cmd, p| {
            cmd.arg(
                clap::Arg::new(p.name)
                    .long(p.name)
                    .value_name("LIST")
                    .allow_hyphen_values(true)
                    .help(format!("{} [default: {}]", p.help, p.default_text())),
            )
        })
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

/// `simrun sweep merge`.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum SweepCommand {
    /// Join DIR/parts/*.csv into DIR/sweep.csv, heatmaps and table; report missing or duplicate cells.
    Merge {
        /// The sweep folder the shards wrote into.
        dir: PathBuf,

        /// Afterwards, render the best cell of each trajectory (best) or every cell (all) as a GIF run.
        #[arg(long, value_enum, value_name = "WHICH")]
        render: Option<RenderWhich>,

        /// Afterwards, tile small animations of all cells (at most 64) into DIR/contact-sheet.gif.
        #[arg(long)]
        contact_sheet: bool,

        /// Write no DIR/report.html.
        #[arg(long)]
        no_report: bool,

        /// The GL backend of `--render` and `--contact-sheet`.
        #[command(flatten)]
        gl: GlArgs,
    },
}

/// `--render`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RenderWhich {
    /// The best cell of each trajectory (lowest RMS error after 1 s).
    Best,
    /// Every cell.
    All,
}
