//! Sweep benchmark: the 40-cell grid (damping 0.01,0.05,0.15,0.5,1 × step size
//! 0.1,0.25,0.5,1 × fixed, circle) on all cores and one cell at a time, and the share of a
//! tick spent outside MuJoCo's own stepping (the controller and the loop's bookkeeping).
//!
//! `cargo run --release --example sweep_bench [-- REPEATS]` (default 3; medians are printed).

use std::time::Instant;

use nalgebra::{DMatrix, DVector};
use simrun::arm::{ArmSpec, ModelSource, BUILTIN_MODEL};
use simrun::kin::{ArmKinematics, EndEffector};
use simrun::mj::{Data, Model};
use simrun::sim::{simulate_with, LoopParams};
use simrun::sweep::{run_sweep, Grid, SweepConfig};
use simrun::traj::Trajectory;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repeats: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(3);
    let mut grid = Grid::default();
    for (name, list) in [
        ("damping", "0.01,0.05,0.15,0.5,1"),
        ("step-size", "0.1,0.25,0.5,1"),
    ] {
        let i = simrun::sweep::params::param(name).expect("a swept parameter");
        grid.lists[i] = simrun::sweep::PARAMS[i].parse_list(list)?;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let scratch = tempfile::tempdir()?;
    let rate = |jobs: usize| -> Result<f64, Box<dyn std::error::Error>> {
        let mut rates = Vec::new();
        for r in 0..repeats {
            let cfg = SweepConfig {
                grid: grid.clone(),
                arm: ArmSpec {
                    model: ModelSource::Builtin,
                    body: "wrist_3_link".into(),
                    site: None,
                },
                jobs,
                shard: None,
                dir: scratch.path().join(format!("j{jobs}-{r}")),
            };
            let t = Instant::now();
            let report = run_sweep(&cfg, &simrun::Stop::never())?;
            rates.push(report.ran as f64 / t.elapsed().as_secs_f64());
        }
        Ok(median(rates))
    };
    let serial = rate(1)?;
    let parallel = rate(cores)?;
    println!("40-cell sweep (5 damping × 4 step size × fixed, circle; 2000 ticks each), median of {repeats}");
    println!("  serial (1 thread):        {serial:6.1} cells/s");
    println!(
        "  parallel ({cores} threads):     {parallel:6.1} cells/s   speed-up {:.2}×",
        parallel / serial
    );

    // Controller share: the circle loop as a sweep cell runs it (nothing kept per tick)
    // against MuJoCo stepping the same model alone (each the fastest of 15 runs), and the
    // cost of one IK update.
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?;
    let ee = EndEffector::find(&model, "wrist_3_link", None)?;
    let traj = Trajectory::find("circle")?;
    let start = traj.start.clone().expect("circle has a start");
    let params = LoopParams::default();
    let mut loop_s = Vec::new();
    let mut step_s = Vec::new();
    for _ in 0..repeats.max(15) {
        let t = Instant::now();
        simulate_with(
            &model,
            &traj,
            ee,
            &start,
            &params,
            &mut (),
            &simrun::Stop::never(),
        )?;
        loop_s.push(t.elapsed().as_secs_f64());
        let mut data = Data::new(&model);
        data.qpos_mut().copy_from_slice(&start);
        data.ctrl_mut().copy_from_slice(&start);
        let t = Instant::now();
        for _ in 0..=2000 {
            data.step();
        }
        step_s.push(t.elapsed().as_secs_f64());
    }
    // The fastest of the repeats: on a shared machine the others measure the neighbours.
    let fastest = |v: Vec<f64>| v.into_iter().fold(f64::INFINITY, f64::min);
    let (l, s) = (fastest(loop_s), fastest(step_s));
    println!(
        "  one circle cell: {:.1} µs per tick in the loop, {:.1} µs in mj_step alone: controller + bookkeeping {:.0}% of a tick",
        l / 2001.0 * 1e6,
        s / 2001.0 * 1e6,
        100.0 * (l - s) / l
    );
    // One IK update of the default controller: forward kinematics and Jacobian, then the step.
    let mut kin = ArmKinematics::new(&model, ee)?;
    let solver = params.solver.build();
    let goal = traj.target(1.0);
    let (mut jac, mut residual) = (DMatrix::zeros(3, 6), DVector::zeros(3));
    let q = DVector::from_column_slice(&start);
    let n = 200_000;
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(kin.jacobian_at(q.as_slice(), None, &mut jac));
    }
    let fk = t.elapsed().as_secs_f64() / n as f64;
    // The same through MuJoCo on a scratch mjData: mj_kinematics, mj_comPos, mj_jac.
    let mut scratch = Data::new(&model);
    let body = ee.body(&model);
    let mut mj_jac = DMatrix::zeros(6, model.nv());
    let t = Instant::now();
    for _ in 0..n {
        scratch.qpos_mut().copy_from_slice(q.as_slice());
        scratch.kinematics();
        let point = ee.pose(&scratch).position;
        scratch.jacobian(body, &point, &mut mj_jac);
        std::hint::black_box(&mj_jac);
    }
    let mj_fk = t.elapsed().as_secs_f64() / n as f64;
    let pose = kin.jacobian_at(q.as_slice(), None, &mut jac);
    let t = Instant::now();
    for _ in 0..n {
        simrun::ik::linearize(
            &goal,
            &pose.position,
            &pose.orientation,
            params.rotation_weight,
            &mut jac,
            &mut residual,
        );
        std::hint::black_box(solver.step(&jac, &residual, 0.0)?);
    }
    let step = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "  one IK update: {:.2} µs forward kinematics + Jacobian, {:.2} µs LM step; {} updates per tick",
        fk * 1e6,
        step * 1e6,
        params.updates_per_tick
    );
    println!(
        "  the same kinematics through MuJoCo on a scratch mjData (mj_kinematics, mj_comPos, mj_jac): {:.2} µs, {:.1}× simrun's chain recurrence",
        mj_fk * 1e6,
        mj_fk / fk
    );
    friction_cost(repeats.max(15))
}

/// A tick's cost on the test arm with dry friction on every joint, with the
/// friction feed-forward and without (the fastest of `repeats` runs of the circle each): the
/// feed-forward asks MuJoCo for the acceleration before the step (`mj_fwdActuation`,
/// `mj_fwdAcceleration`).
fn friction_cost(repeats: usize) -> Result<(), Box<dyn std::error::Error>> {
    let arm = simrun::arm::Arm::load(&ArmSpec {
        model: ModelSource::File(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/models/arm7_friction.xml"),
        ),
        body: "link7".into(),
        site: None,
    })?;
    let setup = arm.setup(&Trajectory::find("circle")?)?;
    let tick = |friction_feedforward: bool| -> Result<f64, Box<dyn std::error::Error>> {
        let mut params = LoopParams::default();
        params.options.friction_feedforward = friction_feedforward;
        let mut best = f64::INFINITY;
        for _ in 0..repeats {
            let t = Instant::now();
            let metrics = simulate_with(
                &arm.model,
                &setup.trajectory,
                arm.ee,
                &setup.start,
                &params,
                &mut (),
                &simrun::Stop::never(),
            )?;
            best = best.min(t.elapsed().as_secs_f64() / metrics.ticks as f64);
        }
        Ok(best * 1e6)
    };
    let (with, without) = (tick(true)?, tick(false)?);
    println!(
        "  arm with dry friction (tests/models/arm7_friction.xml), circle: {with:.1} µs per tick with the friction feed-forward, {without:.1} µs without: {:+.0}%",
        100.0 * (with / without - 1.0)
    );
    Ok(())
}
