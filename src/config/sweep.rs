//! `simrun sweep`'s flags into a validated [`SweepJob`]: each list is parsed and checked
//! by its row of the sweep's table ([`PARAMS`]).

use std::path::PathBuf;

use crate::cli::{RenderWhich, SweepArgs, SweepCommand};
use crate::limits::Invalid;
use crate::mj::GlRequest;
use crate::sweep::params::param;
use crate::sweep::{Grid, Shard, SweepConfig, PARAMS};
use crate::Error;

/// What `simrun sweep` does: run a grid (or this process's shard of it), or join the shards'
/// results, and in either case what to make once the whole grid is in.
#[derive(Debug, Clone)]
pub enum SweepJob {
    /// `simrun sweep`: run the cells not yet in the folder's results.
    Grid {
        /// The grid, the arm, the workers, the shard and the folder.
        cfg: SweepConfig,
        /// What to make afterwards.
        after: Afterwards,
    },
    /// `simrun sweep merge DIR`.
    Merge {
        /// The sweep folder the shards wrote into.
        dir: PathBuf,
        /// What to make afterwards.
        after: Afterwards,
    },
}

/// What to make once the whole grid's rows are in: renders, the contact sheet, the report.
#[derive(Debug, Clone)]
pub struct Afterwards {
    /// `--render`: which cells to render as runs.
    pub render: Option<RenderWhich>,
    /// `--contact-sheet`.
    pub contact_sheet: bool,
    /// Write `DIR/report.html`.
    pub report: bool,
    /// The GL backend of the renders and the sheet.
    pub gl: GlRequest,
    /// `MUJOCO_GL`'s value when it chose that backend, for the renders' command lines.
    pub mujoco_gl: Option<String>,
}

impl TryFrom<&SweepArgs> for SweepJob {
    type Error = Error;

    fn try_from(args: &SweepArgs) -> Result<SweepJob, Error> {
        if let Some(SweepCommand::Merge {
            dir,
            render,
            contact_sheet,
            no_report,
            gl,
        }) = &args.command
        {
            let after = Afterwards {
                render: *render,
                contact_sheet: *contact_sheet,
                report: !no_report,
                gl: super::gl_request(gl)?,
                mujoco_gl: super::mujoco_gl(gl),
            };
            return Ok(SweepJob::Merge {
                dir: dir.clone(),
                after,
            });
        }
        let cfg = SweepConfig::try_from(args)?;
        let after = Afterwards {
            render: args.render,
            contact_sheet: args.contact_sheet,
            report: !args.no_report,
            gl: super::gl_request(&args.gl)?,
            mujoco_gl: super::mujoco_gl(&args.gl),
        };
        if let Some(s) = cfg.shard {
            let refused = match (&after.render, after.contact_sheet) {
                (Some(_), _) => Some("--render"),
                (None, true) => Some("--contact-sheet"),
                (None, false) => None,
            };
            if let Some(flag) = refused {
                return Err(Invalid::refused(flag, format!(
                    "{flag} needs the whole grid, and shard {}/{} runs a slice of it: give it to `simrun sweep merge {}` once every shard has run",
                    s.index,
                    s.count,
                    cfg.dir.display()
                ))
                .into());
            }
        }
        Ok(SweepJob::Grid { cfg, after })
    }
}

impl TryFrom<&SweepArgs> for SweepConfig {
    type Error = Error;

    /// The grid from the flags; the shard from `--shard`, else from the Slurm array task.
    fn try_from(args: &SweepArgs) -> Result<SweepConfig, Error> {
        let arm = super::arm_spec(&args.arm)?;
        let mut grid = Grid::default();
        for (name, text) in &args.lists.given {
            let i = param(name).expect("flags come from the table");
            let values = PARAMS[i].parse_list(text)?;
            if values.is_empty() {
                let flag = PARAMS[i].flag();
                return Err(Invalid::form(flag, "one or more values", text).into());
            }
            grid.lists[i] = values;
        }
        let shard = match &args.shard {
            Some(text) => Some(Shard::parse(text)?),
            None => Shard::from_slurm(|name| {
                (args.slurm.iter())
                    .find(|(n, _)| *n == name)
                    .map(|(_, v)| v.clone())
            })?,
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `simrun sweep` with `flags`, and the Slurm variables `slurm` as if set.
    fn job(flags: &[&str], slurm: &[(&'static str, &str)]) -> Result<SweepJob, Error> {
        let args = ["simrun", "sweep"].into_iter().chain(flags.iter().copied());
        let cli = crate::cli::Cli::parse_with(crate::cli::command(), args).expect("flags parse");
        let Some(crate::cli::Command::Sweep(mut args)) = cli.command else {
            panic!("not a sweep");
        };
        args.slurm = slurm.iter().map(|&(k, v)| (k, v.to_string())).collect();
        SweepJob::try_from(&args)
    }

    #[test]
    fn the_shard_comes_from_the_flag_else_from_the_slurm_array_task() {
        let shard = |j: SweepJob| match j {
            SweepJob::Grid { cfg, .. } => cfg.shard,
            SweepJob::Merge { .. } => panic!("not a grid"),
        };
        let task = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(shard(job(&[], &[]).unwrap()), None);
        assert_eq!(
            shard(job(&[], &task).unwrap()),
            Some(Shard { index: 3, count: 4 })
        );
        assert_eq!(
            shard(job(&["--shard", "1/2"], &task).unwrap()),
            Some(Shard { index: 1, count: 2 })
        );
        let e = job(&["--render", "best"], &task).unwrap_err().to_string();
        assert!(
            e.starts_with("--render needs the whole grid, and shard 3/4"),
            "{e}"
        );
    }

    #[test]
    fn merge_takes_its_own_flags() {
        let j = job(
            &["merge", "out/x", "--contact-sheet", "--gl", "osmesa"],
            &[],
        )
        .unwrap();
        let SweepJob::Merge { dir, after } = j else {
            panic!("not a merge");
        };
        assert_eq!(dir, PathBuf::from("out/x"));
        assert!(after.contact_sheet && after.report && after.render.is_none());
        assert_eq!((after.gl, after.mujoco_gl), (GlRequest::OsMesa, None));
    }
}
