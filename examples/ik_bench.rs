//! Static IK benchmark on the TRAC-IK protocol (Beeson & Ames, 2015): N random joint
//! configurations inside the limits, their end-effector poses as targets, full 6-D pose at
//! 1e-5 (m and rad), a 5 ms budget per solve, each solve seeded at the midpoint of the joint
//! limits; the mean time counts the failures. Also the same targets seeded from the model's
//! `home` keyframe, and position-only targets.
//!
//! ```sh
//! cargo run --release --example ik_bench [-- --n 10000 --seed 1 --model PATH --site NAME
//!                                            --solvers lm,gn,gd --budget-ms 5 --tol 1e-5]
//! ```
//!
//! The target set (joint values and pose of each) is written to
//! `out/ik_bench/<model>-seed<S>.csv`, so that other solvers can be run on the same set.
//! Success is judged by MuJoCo's own forward kinematics (`mj_kinematics` on the solution),
//! not by the solver's.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Parser;
use nalgebra::{UnitQuaternion, Vector3};
use simrun::app::solve::solve_all;
use simrun::arm::{Arm, ArmSpec, ModelSource};
use simrun::config::solve::{read_targets, SolveConfig, Targets};
use simrun::ik::{self, Kinematics, Solution, SolveOptions, SolverKind, Target};
use simrun::kin::ArmKinematics;
use simrun::mj::Data;

#[derive(Debug, Parser)]
#[command(about = "Static IK on the TRAC-IK protocol")]
struct Args {
    /// Targets.
    #[arg(long, default_value_t = 10_000)]
    n: usize,
    /// Seed of the target set (the solver was tuned on seed 2; report on another).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// An MJCF model (default: the built-in UR5e).
    #[arg(long)]
    model: Option<PathBuf>,
    /// End-effector body.
    #[arg(long, default_value = "wrist_3_link")]
    body: String,
    /// End-effector site instead of a body.
    #[arg(long)]
    site: Option<String>,
    /// Solvers to run, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "lm,gn,gd")]
    solvers: Vec<SolverKind>,
    /// Wall-time budget per solve (ms).
    #[arg(long, default_value_t = 5.0)]
    budget_ms: f64,
    /// Position (m) and rotation (rad) tolerance.
    #[arg(long, default_value_t = 1e-5)]
    tol: f64,
    /// Only the protocol's rows (pose targets, midpoint seed).
    #[arg(long)]
    protocol_only: bool,
    /// Iterations per attempt (default: SolveOptions' default).
    #[arg(long)]
    max_iters: Option<usize>,
}

/// SplitMix64: the target set depends on the seed only.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One protocol target: the configuration it came from and its pose.
struct Sample {
    q: Vec<f64>,
    position: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
}

/// Checks a solution with MuJoCo's own forward kinematics: (position error, rotation error).
struct MujocoCheck<'a> {
    arm: &'a Arm,
    data: Data<'a>,
    qpos: Vec<f64>,
}

impl<'a> MujocoCheck<'a> {
    fn new(arm: &'a Arm) -> MujocoCheck<'a> {
        let qpos = arm.home().unwrap_or_else(|| arm.model.qpos0());
        MujocoCheck {
            arm,
            data: Data::new(&arm.model),
            qpos,
        }
    }

    fn pose(&mut self, q: &[f64]) -> (Vector3<f64>, UnitQuaternion<f64>) {
        for (servo, v) in self.arm.servos.iter().zip(q) {
            self.qpos[servo.qpos_adr] = *v;
        }
        self.data.qpos_mut().copy_from_slice(&self.qpos);
        self.data.kinematics();
        let pose = self.arm.ee.pose(&self.data);
        (pose.position, pose.orientation)
    }

    fn errors(&mut self, q: &[f64], target: &Target) -> (f64, f64) {
        let (p, r) = self.pose(q);
        let position = (target.position - p).norm();
        let rotation = target
            .orientation
            .map_or(0.0, |goal| ik::rotation_error(&goal, &r).norm());
        (position, rotation)
    }
}

/// Figures of one row.
struct Row {
    success: usize,
    times_us: Vec<f64>,
    iterations: Vec<usize>,
    /// (time µs, target index, solution) of the slowest solve.
    worst: Option<(f64, usize, Solution)>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let spec = ArmSpec {
        model: ModelSource::from_flag(args.model.as_ref()),
        body: args.body.clone(),
        site: args.site.clone(),
    };
    let arm = Arm::load(&spec)?;
    let mut kin = ArmKinematics::new(&arm.model, arm.ee)?;
    let limits = kin.limits().to_vec();
    let n_joints = limits.len();
    let name = args.model.as_ref().map_or("ur5e-builtin".to_string(), |p| {
        p.file_stem()
            .map_or("model".into(), |s| s.to_string_lossy().into_owned())
    });

    // The target set, from the seed alone; poses by MuJoCo's forward kinematics.
    let mut check = MujocoCheck::new(&arm);
    let mut rng = SplitMix(args.seed);
    let samples: Vec<Sample> = (0..args.n)
        .map(|_| {
            let q: Vec<f64> = limits
                .iter()
                .map(|&(lo, hi)| {
                    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                        (lo, hi)
                    } else {
                        (-std::f64::consts::PI, std::f64::consts::PI)
                    };
                    lo + (hi - lo) * rng.next_f64()
                })
                .collect();
            let (position, orientation) = check.pose(&q);
            Sample {
                q,
                position,
                orientation,
            }
        })
        .collect();
    let csv = PathBuf::from(format!("out/ik_bench/{name}-seed{}.csv", args.seed));
    write_targets(&csv, &samples, n_joints)?;
    let targets_csv = PathBuf::from(format!("out/ik_bench/{name}-seed{}-targets.csv", args.seed));
    write_solve_targets(&targets_csv, &samples)?;

    let midpoint: Vec<f64> = limits
        .iter()
        .map(|&(lo, hi)| {
            if lo.is_finite() && hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                0.0
            }
        })
        .collect();
    let home = arm.home().map(|h| arm.chain_q(&h));
    let mut seeds = vec![("midpoint", midpoint)];
    if let Some(home) = home.filter(|_| !args.protocol_only) {
        seeds.push(("home", home));
    }

    println!(
        "{} ({} joints), {} targets (seed {}, written to {}), tol {:e} m and rad by MuJoCo's FK, budget {} ms",
        spec.model.describe(),
        n_joints,
        args.n,
        args.seed,
        csv.display(),
        args.tol,
        args.budget_ms
    );
    println!(
        "{:<9} {:<6} {:<9} {:>9} {:>10} {:>10} {:>10} {:>10} {:>8}",
        "seed", "solver", "target", "success", "mean µs", "median µs", "p95 µs", "max µs", "med it"
    );
    let mut worst_lm = None;
    for (seed_name, seed_q) in &seeds {
        for &kind in &args.solvers {
            let solver = ik::SolverOptions::for_static_ik(kind).build();
            for full_pose in [true, false] {
                if args.protocol_only && !full_pose {
                    continue;
                }
                let opts = SolveOptions {
                    tol: args.tol,
                    restarts: 100_000,
                    max_iters: args.max_iters.unwrap_or(SolveOptions::default().max_iters),
                    time_budget: Some(Duration::from_secs_f64(args.budget_ms / 1e3)),
                    ..SolveOptions::default()
                };
                let mut row = Row {
                    success: 0,
                    times_us: Vec::with_capacity(args.n),
                    iterations: Vec::with_capacity(args.n),
                    worst: None,
                };
                for (i, s) in samples.iter().enumerate() {
                    let target = Target {
                        position: s.position,
                        orientation: full_pose.then_some(s.orientation),
                    };
                    let t = Instant::now();
                    let sol = ik::solve(
                        &mut kin,
                        solver.as_ref(),
                        &target,
                        seed_q,
                        &SolveOptions {
                            seed: i as u64,
                            ..opts.clone()
                        },
                    )?;
                    let us = t.elapsed().as_secs_f64() * 1e6;
                    let (p, r) = check.errors(&sol.qpos, &target);
                    if p <= args.tol && r <= args.tol && us <= args.budget_ms * 1e3 {
                        row.success += 1;
                    }
                    row.times_us.push(us);
                    row.iterations.push(sol.iterations);
                    if row.worst.as_ref().is_none_or(|(w, _, _)| us > *w) {
                        row.worst = Some((us, i, sol));
                    }
                }
                print_row(seed_name, solver.name(), full_pose, &mut row, args.n);
                if kind == SolverKind::Lm && full_pose && *seed_name == "midpoint" {
                    worst_lm = row.worst.take();
                }
            }
        }
    }
    // Every solution in closed form, when the chain has the UR geometry: time per pose and
    // how many solutions, each checked by MuJoCo's forward kinematics.
    if let Ok(closed) = ik::ur::UrArm::recognise(&mut kin) {
        let mut counts = [0usize; 9];
        let (mut worst, mut has_origin) = (0.0f64, 0);
        let began = Instant::now();
        let found: Vec<_> = samples
            .iter()
            .map(|s| {
                let pose = ik::Pose {
                    position: s.position,
                    orientation: s.orientation,
                };
                ik::ur::all_solutions(&mut kin, &closed, &pose)
            })
            .collect();
        let per_pose = began.elapsed().as_secs_f64() * 1e6 / args.n as f64;
        for (s, (solutions, _)) in samples.iter().zip(&found) {
            counts[solutions.len()] += 1;
            let target = Target {
                position: s.position,
                orientation: Some(s.orientation),
            };
            for sol in solutions {
                let (p, r) = check.errors(&sol.qpos, &target);
                worst = worst.max(p).max(r);
            }
            let turns = |a: f64, b: f64| {
                let d = (a - b).rem_euclid(std::f64::consts::TAU);
                d.min(std::f64::consts::TAU - d)
            };
            has_origin += solutions
                .iter()
                .any(|sol| sol.qpos.iter().zip(&s.q).all(|(a, b)| turns(*a, *b) < 1e-6))
                as usize;
        }
        println!(
            "closed form (UR geometry): {per_pose:.1} µs a pose for every solution, each checked by MuJoCo's FK (worst {worst:.1e} m or rad); solutions per pose 2/4/6/8: {}/{}/{}/{}; the drawn configuration among them {has_origin} of {}",
            counts[2], counts[4], counts[6], counts[8], args.n
        );
    }

    // Throughput: `simrun solve --targets` on the protocol's pose targets from the midpoint,
    // every core, output in order (to a sink here), from reading the file to the last line.
    let cfg = SolveConfig {
        arm: spec.clone(),
        targets: Targets::File(targets_csv.clone()),
        solver: ik::SolverOptions::for_static_ik(SolverKind::Lm),
        options: SolveOptions {
            tol: args.tol,
            ..SolveOptions::default()
        },
        init: Some(seeds[0].1.clone()),
        json: true,
        all_solutions: false,
        png: None,
        compare: None,
    };
    let mut best_rate = 0.0f64;
    let mut threads = 0;
    for _ in 0..3 {
        let began = Instant::now();
        let targets = read_targets(&targets_csv)?;
        let report = solve_all(
            &cfg,
            &arm,
            &targets,
            &mut std::io::sink(),
            &simrun::Stop::never(),
        )?;
        best_rate = best_rate.max(report.solved as f64 / began.elapsed().as_secs_f64());
        threads = report.threads;
    }
    println!(
        "simrun solve --targets {} --init <midpoint>: {best_rate:.0} pose solves/s on {threads} threads (best of 3, file read to last line)",
        targets_csv.display()
    );
    if let Some((us, i, sol)) = worst_lm {
        let s = &samples[i];
        let q: Vec<String> = s.q.iter().map(|v| format!("{v:.3}")).collect();
        println!(
            "LM's slowest protocol target: #{i}, {us:.0} µs, {} attempts, {} iterations, converged {}; drawn from q = ({})",
            sol.attempts,
            sol.iterations,
            sol.converged,
            q.join(", ")
        );
        println!(
            "  its smallest singular value of the 6-D Jacobian at the drawn q: {:.4}",
            smallest_singular_value(&mut kin, &s.q)
        );
    }
    Ok(())
}

fn print_row(seed: &str, solver: &str, pose: bool, row: &mut Row, n: usize) {
    let mean = row.times_us.iter().sum::<f64>() / n as f64;
    row.times_us.sort_by(f64::total_cmp);
    row.iterations.sort();
    println!(
        "{:<9} {:<6} {:<9} {:>8.2}% {:>10.1} {:>10.1} {:>10.1} {:>10.0} {:>8}",
        seed,
        solver,
        if pose { "pose" } else { "position" },
        100.0 * row.success as f64 / n as f64,
        mean,
        row.times_us[n / 2],
        row.times_us[(n * 95) / 100],
        row.times_us[n - 1],
        row.iterations[n / 2]
    );
}

fn smallest_singular_value(kin: &mut ArmKinematics, q: &[f64]) -> f64 {
    let mut jac = nalgebra::DMatrix::zeros(6, q.len());
    kin.evaluate(q, true, &mut jac);
    jac.singular_values().min()
}

/// The targets as `simrun solve --targets` reads them: `x,y,z,qw,qx,qy,qz` per line.
fn write_solve_targets(path: &PathBuf, samples: &[Sample]) -> std::io::Result<()> {
    write_whole(path, |w| {
        writeln!(w, "# x,y,z,qw,qx,qy,qz: ik_bench's protocol targets")?;
        for s in samples {
            writeln!(w, "{}", pose_fields(s))?;
        }
        Ok(())
    })
}

/// `q0..q{n-1}, x, y, z, qw, qx, qy, qz` per target.
fn write_targets(path: &PathBuf, samples: &[Sample], n_joints: usize) -> std::io::Result<()> {
    write_whole(path, |w| {
        let header: Vec<String> = (0..n_joints).map(|j| format!("q{j}")).collect();
        writeln!(w, "{},x,y,z,qw,qx,qy,qz", header.join(","))?;
        for s in samples {
            let q: Vec<String> = s.q.iter().map(|v| format!("{v:.17}")).collect();
            writeln!(w, "{},{}", q.join(","), pose_fields(s))?;
        }
        Ok(())
    })
}

fn pose_fields(s: &Sample) -> String {
    let (p, o) = (s.position, s.orientation.quaternion());
    format!(
        "{:.17},{:.17},{:.17},{:.17},{:.17},{:.17},{:.17}",
        p.x, p.y, p.z, o.w, o.i, o.j, o.k
    )
}

/// Writes `path` whole under a temporary name, then moves it into place.
fn write_whole(
    path: &PathBuf,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = path.parent().expect("a folder");
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir)?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        body(&mut w)?;
        w.flush()?;
    }
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}
