//! The sweep as a Slurm job array on a real one-node cluster on localhost: four array tasks,
//! merged, equal cell by cell to a local run of the same grid. Needs root and Debian's
//! slurm-wlm and munge (.ci/install-deps installs them); fails, not skips, without them.

use crate::common;

use common::{assert_success, repo, simrun, workdir};

const GRID: &[&str] = &[
    "--damping",
    "0.05,0.15,0.5",
    "--step-size",
    "0.25,0.5,1",
    "--traj",
    "fixed,circle",
    "--duration",
    "1",
];

#[test]
fn a_sweep_run_as_a_slurm_job_array_equals_a_local_run() {
    let dir = workdir();
    let work = dir.path().join("cluster");
    let out = std::process::Command::new(repo().join("tests/slurm/cluster.sh"))
        .arg(&work)
        .arg(env!("CARGO_BIN_EXE_simrun"))
        .args(GRID)
        .output()
        .expect("tests/slurm/cluster.sh runs");
    assert_success(&out, "Slurm job array");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("merged 18 cells"), "{stdout}");
    let parts = std::fs::read_dir(work.join("sweep/parts")).unwrap().count();
    assert_eq!(parts, 4, "one part per array task");

    let mut local = vec!["sweep", "--out", "local"];
    local.extend_from_slice(GRID);
    assert_success(&simrun(dir.path(), &local), "local sweep");
    assert_eq!(
        common::sweep_results(&work.join("sweep")),
        common::sweep_results(&dir.path().join("local"))
    );
}
