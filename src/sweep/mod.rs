//! Parameter sweeps: a grid of closed-loop runs (no rendering), run on all cores, resumable,
//! shardable across a Slurm job array, summarised as CSV, JSON, heatmaps and a table.
//!
//! A sweep folder holds `grid.json` (the sweep's definition), `sweep.csv` (one row per cell,
//! appended as cells finish) and, once complete, `sweep.json` and `heatmap-*.png`. A shard
//! writes `parts/shard-K-of-N.csv` instead; `simrun sweep merge DIR` joins the parts.
//!
//! - [`params`]: the table of swept parameters and their value lists;
//! - [`grid`]: the cells of a grid and its shards;
//! - [`runner`]: checking a sweep and running its cells on a worker pool;
//! - [`results`]: the results files, `grid.json` and merging;
//! - [`mod@table`], [`heatmap`], [`contact_sheet`]: what a finished sweep shows.

pub mod contact_sheet;
pub mod grid;
pub mod heatmap;
pub mod params;
pub mod results;
pub mod runner;
pub mod table;

pub use grid::{Cell, Grid, Shard, SLURM_VARIABLES};
pub use params::{parse_values, Param, Value, PARAMS};
pub use results::{best_per_trajectory, merge, read_rows, MergeReport, Row};
pub use runner::{run_sweep, Prepared, SweepConfig, SweepReport};
pub use table::table;
