//! The grid of a sweep: the value lists of the swept parameters ([`PARAMS`]), the cells of
//! their product, and shards of that product for job arrays.

use super::params::{name, param, CellRun, Value, PARAMS};
use crate::limits::Invalid;
use crate::Error;

/// Largest grid simrun expands.
pub(crate) const MAX_CELLS: usize = 1_000_000;

/// The swept values, one list per row of [`PARAMS`]; an empty list means the parameter is
/// not swept and keeps its default.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Values per parameter, in [`PARAMS`] order.
    pub lists: Vec<Vec<Value>>,
}

impl Default for Grid {
    /// The sweep without flags: every parameter's default list.
    fn default() -> Grid {
        let lists = PARAMS
            .iter()
            .map(|p| match p.default_list {
                Some(text) => p.parse_list(text).expect("default lists parse"),
                None => Vec::new(),
            })
            .collect();
        Grid { lists }
    }
}

/// One cell of the grid: every parameter's value, in [`PARAMS`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Position in the expanded grid.
    pub index: usize,
    /// Values in [`PARAMS`] order, as the cell's run has them.
    pub values: Vec<Value>,
}

impl Cell {
    /// The parameters as text, the identity of a cell in the results files (its index
    /// excluded, so that a changed grid still recognises cells already run).
    pub fn key(&self) -> String {
        self.values
            .iter()
            .map(Value::to_string)
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The folder under `DIR/render/` that holds this cell's rendered run: the trajectory's
    /// name and a digest of the cell's key, so that a grid changed between runs never links a
    /// row to another cell's rendering.
    pub(crate) fn render_dir_name(&self) -> String {
        let traj: String = self
            .traj()
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .take(40)
            .collect();
        format!(
            "{traj}-{:016x}",
            super::runner::fnv1a(self.key().as_bytes())
        )
    }

    /// The value of parameter `name`.
    pub fn value(&self, name: &str) -> &Value {
        param(name).map_or(&Value::Absent, |i| &self.values[i])
    }

    /// The trajectory.
    pub fn traj(&self) -> &str {
        name(&self.values[0])
    }

    /// The run these values stand for.
    pub fn run(&self) -> Result<CellRun, Error> {
        let mut run = CellRun::default();
        for (p, v) in PARAMS.iter().zip(&self.values) {
            (p.set)(&mut run, v).map_err(|why| Invalid::refused(p.flag(), why))?;
        }
        Ok(run)
    }

    /// `name=value` of parameter `i`, or the bare value for names.
    pub(crate) fn label_of(&self, i: usize) -> String {
        let p = &PARAMS[i];
        let text = match &self.values[i] {
            Value::Absent => p.absent.to_string(),
            v => v.to_string(),
        };
        if p.short.is_empty() {
            text
        } else {
            format!("{}={text}", p.short)
        }
    }

    /// A short label naming the parameters that vary in `grid`, e.g. `circle λ=0.15 α=0.5`;
    /// damping and step size are always named.
    pub fn label(&self, grid: &Grid) -> String {
        (0..PARAMS.len())
            .filter(|&i| {
                grid.lists[i].len() > 1 || ["damping", "step-size"].contains(&PARAMS[i].name)
            })
            .map(|i| self.label_of(i))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

impl Grid {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.lists.iter().map(|l| l.len().max(1)).product()
    }

    /// Whether the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every cell, in index order: the product of the lists, nested by `Param::nest` (the
    /// last varies fastest). A value that does not apply to its cell (damping for a solver
    /// without damping) is an error naming both.
    pub fn cells(&self) -> Result<Vec<Cell>, Error> {
        let mut order: Vec<usize> = (0..PARAMS.len()).collect();
        order.sort_by_key(|&i| PARAMS[i].nest);
        let sizes: Vec<usize> = order.iter().map(|&i| self.lists[i].len().max(1)).collect();
        let n = self.len();
        let mut cells = Vec::with_capacity(n);
        let mut digits = vec![0usize; order.len()];
        for index in 0..n {
            let mut run = CellRun::default();
            let mut chosen: Vec<Option<&Value>> = vec![None; PARAMS.len()];
            for (k, &i) in order.iter().enumerate() {
                chosen[i] = self.lists[i].get(digits[k]);
            }
            for (i, value) in chosen.iter().enumerate() {
                if let Some(v) = value {
                    let flag = PARAMS[i].flag();
                    (PARAMS[i].set)(&mut run, v)
                        .map_err(|e| Invalid::refused(&flag, format!("{flag} {v}: {e}")))?;
                }
            }
            cells.push(Cell {
                index,
                values: PARAMS.iter().map(|p| (p.get)(&run)).collect(),
            });
            // The next combination: the last parameter in nesting order varies fastest.
            for k in (0..digits.len()).rev() {
                digits[k] += 1;
                if digits[k] < sizes[k] {
                    break;
                }
                digits[k] = 0;
            }
        }
        Ok(cells)
    }
}

/// Which slice of the grid a process runs: cells with `index % count == shard`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This slice, 0-based (like `SLURM_ARRAY_TASK_ID` of an array 0..N−1).
    pub index: usize,
    /// Number of slices.
    pub count: usize,
}

/// The environment variables of a Slurm array task that say which shard a sweep runs.
pub const SLURM_VARIABLES: [&str; 3] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_COUNT",
];

impl Shard {
    /// Parses `K/N` (0 ≤ K < N).
    pub fn parse(text: &str) -> Result<Shard, Error> {
        let bad = || {
            Invalid::form(
                "--shard",
                "K/N with 0 ≤ K < N (0-based, like Slurm array task ids)",
                text,
            )
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad().into());
        }
        Ok(Shard { index, count })
    }

    /// The shard of a Slurm array task, from [`SLURM_VARIABLES`]: `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_MIN`
    /// and `SLURM_ARRAY_TASK_COUNT` (given as a lookup so tests need no environment).
    pub(crate) fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, Error> {
        let Some(id) = var("SLURM_ARRAY_TASK_ID") else {
            return Ok(None);
        };
        let num =
            |name: &str, v: Option<String>| -> Result<usize, Error> {
                v.as_deref().unwrap_or("").trim().parse().map_err(|_| {
                    Invalid::form(name, "a task number", &v.unwrap_or_default()).into()
                })
            };
        let id = num("SLURM_ARRAY_TASK_ID", Some(id))?;
        let min = match var("SLURM_ARRAY_TASK_MIN") {
            Some(v) => num("SLURM_ARRAY_TASK_MIN", Some(v))?,
            None => 0,
        };
        let count = num("SLURM_ARRAY_TASK_COUNT", var("SLURM_ARRAY_TASK_COUNT"))?;
        Shard::parse(&format!(
            "{}/{count}",
            id.checked_sub(min).unwrap_or(usize::MAX)
        ))
        .map(Some)
        .map_err(|_| {
            Invalid::refused(
                "SLURM_ARRAY_TASK_ID",
                format!("Slurm array task {id} (min {min}) is not one of {count} tasks"),
            )
            .into()
        })
    }

    /// Whether `cell` belongs to this shard.
    pub fn contains(&self, cell: &Cell) -> bool {
        cell.index % self.count == self.index
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::SolverKind;
    use crate::sim::PerJoint;
    use crate::sweep::params::parse_values;
    use std::collections::HashSet;

    fn grid(lists: &[(&str, &str)]) -> Grid {
        let mut g = Grid::default();
        for (name, text) in lists {
            let i = param(name).expect("a parameter");
            g.lists[i] = PARAMS[i].parse_list(text).unwrap();
        }
        g
    }

    #[test]
    fn values_lists_and_ranges() {
        assert_eq!(
            parse_values("--damping", "0.01,0.05,0.15").unwrap(),
            vec![0.01, 0.05, 0.15]
        );
        let log = parse_values("--damping", "0.01:1:log10").unwrap();
        assert_eq!(log.len(), 10);
        assert!((log[0] - 0.01).abs() < 1e-15 && (log[9] - 1.0).abs() < 1e-12);
        assert!(
            (log[1] / log[0] - log[9] / log[8]).abs() < 1e-9,
            "equal ratios"
        );
        assert_eq!(
            parse_values("--step-size", "0:1:5").unwrap(),
            vec![0.0, 0.25, 0.5, 0.75, 1.0]
        );
        assert_eq!(
            parse_values("--step-size", "0:1:3,2").unwrap(),
            vec![0.0, 0.5, 1.0, 2.0]
        );
        for bad in [
            "", "0.1,,0.2", "abc", "0:1", "0:1:1", "0:1:x", "0:1:log5", "1:nan:3", "inf",
        ] {
            assert!(
                parse_values("--damping", bad).is_err(),
                "{bad:?} should be refused"
            );
        }
    }

    #[test]
    fn every_list_is_checked_by_its_bounds() {
        let step = &PARAMS[param("step-size").unwrap()];
        let e = step.parse_list("0.5,3").unwrap_err().to_string();
        assert!(e.contains("--step-size must be at most 2, got 3"), "{e}");
        let upd = &PARAMS[param("updates-per-tick").unwrap()];
        assert!(upd
            .parse_list("1.5")
            .unwrap_err()
            .to_string()
            .contains("whole numbers"));
        let cap = &PARAMS[param("max-joint-vel").unwrap()];
        assert_eq!(
            cap.parse_list("none,0.01").unwrap(),
            vec![Value::Absent, Value::Number(0.01)]
        );
        let solver = &PARAMS[param("solver").unwrap()];
        let e = solver.parse_list("lm,xx").unwrap_err().to_string();
        assert!(e.contains("unknown solver \"xx\" (lm, gn, gd)"), "{e}");
    }

    #[test]
    fn grid_is_the_product_in_a_fixed_order() {
        let g = grid(&[
            ("damping", "0.01,0.05,0.15,0.5,1"),
            ("step-size", "0.1,0.25,0.5,1"),
        ]);
        let cells = g.cells().unwrap();
        assert_eq!(cells.len(), 40);
        assert_eq!(g.len(), 40);
        assert!(cells.iter().enumerate().all(|(i, c)| c.index == i));
        let at = |c: &Cell| {
            (
                c.traj().to_string(),
                c.value("damping").clone(),
                c.value("step_size").clone(),
            )
        };
        assert_eq!(
            at(&cells[0]),
            ("fixed".into(), Value::Number(0.01), Value::Number(0.1))
        );
        assert_eq!(at(&cells[1]).2, Value::Number(0.25));
        assert_eq!(at(&cells[4]).1, Value::Number(0.05));
        assert_eq!(cells[20].traj(), "circle");
        let keys: HashSet<String> = cells.iter().map(Cell::key).collect();
        assert_eq!(keys.len(), 40);
        assert_eq!(
            cells[0].key(),
            "fixed,default,lm,2,0.01,,0.01,0.1,0.3,,0,40,0.005,20,plan",
            "the results file's key"
        );
    }

    #[test]
    fn a_cell_runs_what_its_values_say() {
        let g = grid(&[
            ("solver", "gn"),
            ("step-size", "0.25"),
            ("max-joint-vel", "2"),
        ]);
        let cell = &g.cells().unwrap()[1];
        let run = cell.run().unwrap();
        assert_eq!(run.traj, "circle");
        assert_eq!(run.params.solver.kind(), SolverKind::Gn);
        assert_eq!(run.params.solver.step_size(), 0.25);
        assert_eq!(run.params.max_joint_vel, Some(PerJoint::All(2.0)));
        assert_eq!(*cell.value("damping"), Value::Absent, "gn has no damping");
    }

    #[test]
    fn damping_for_a_solver_without_damping_is_refused() {
        let g = grid(&[("solver", "lm,gn"), ("damping", "0.01,0.1")]);
        let e = g.cells().unwrap_err().to_string();
        assert!(e.contains("--damping") && e.contains("gn"), "{e}");
        assert!(grid(&[("solver", "lm,gn,gd")]).cells().is_ok());
    }

    #[test]
    fn shards_partition_the_grid() {
        let g = grid(&[
            ("traj", "fixed"),
            ("controller", "default,blog"),
            ("duration", "1"),
            ("damping", "0.1,0.2,0.3"),
            ("step-size", "0.5,1"),
            ("rotation-weight", "0.3,1"),
            ("max-joint-vel", "none,1"),
            ("posture-gain", "0,0.05"),
        ]);
        let cells = g.cells().unwrap();
        for n in 1..=5 {
            let mut seen = vec![0; cells.len()];
            for k in 0..n {
                let s = Shard::parse(&format!("{k}/{n}")).unwrap();
                for c in cells.iter().filter(|c| s.contains(c)) {
                    seen[c.index] += 1;
                }
            }
            assert!(seen.iter().all(|&x| x == 1), "{n} shards");
        }
        for bad in ["5/4", "4/4", "0/0", "-1/4", "1", "a/b", "1/2/3"] {
            let e = Shard::parse(bad).unwrap_err().to_string();
            assert!(e.contains("--shard needs K/N with 0 ≤ K < N"), "{bad}: {e}");
        }
    }

    #[test]
    fn slurm_variables_give_the_shard() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        assert_eq!(Shard::from_slurm(env(&[])).unwrap(), None);
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap();
        assert_eq!(s, Some(Shard { index: 2, count: 4 }));
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap();
        assert_eq!(s, Some(Shard { index: 2, count: 4 }));
        let e = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap_err()
        .to_string();
        assert_eq!(e, "Slurm array task 4 (min 0) is not one of 4 tasks");
        let e = Shard::from_slurm(env(&[("SLURM_ARRAY_TASK_ID", "1")]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("SLURM_ARRAY_TASK_COUNT needs a task number, got \"\""),
            "{e}"
        );
    }
}
