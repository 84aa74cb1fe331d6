//! `simrun sweep`'s flags into a validated [`SweepConfig`]: each list is parsed and checked
//! by its row of the sweep's table ([`PARAMS`]).

use crate::cli::SweepArgs;
use crate::sweep::params::param;
use crate::sweep::{Grid, Shard, SweepConfig, PARAMS};
use crate::Error;

/// Builds the sweep's configuration from flags; `env` reads Slurm's variables.
pub fn sweep_config(
    args: &SweepArgs,
    env: impl Fn(&str) -> Option<String>,
) -> Result<SweepConfig, Error> {
    let arm = super::arm_spec(&args.arm)?;
    let mut grid = Grid::default();
    for (name, text) in &args.lists.given {
        let i = param(name).expect("flags come from the table");
        let values = PARAMS[i].parse_list(text)?;
        if values.is_empty() {
            return Err(Error::Config(format!("{} has no values", PARAMS[i].flag())));
        }
        grid.lists[i] = values;
    }
    let shard = match &args.shard {
        Some(text) => Some(Shard::parse(text)?),
        None => Shard::from_slurm(env)?,
    };
    let jobs = match args.jobs {
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    if args.out.exists() && !args.out.is_dir() {
        return Err(Error::Output(format!(
            "--out {} is a file, not a folder",
            args.out.display()
        )));
    }
    Ok(SweepConfig {
        grid,
        arm,
        jobs,
        shard,
        dir: args.out.clone(),
    })
}
