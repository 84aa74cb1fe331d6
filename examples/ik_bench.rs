//! Static IK benchmark: N random configurations inside the joint limits (seeded), their
//! end-effector poses as targets, each solved from the home pose.
//!
//! `cargo run --release --example ik_bench [-- N [TOL [BUDGET_MS]]]` (default 1000, 1e-5, 5).
//! Prints, per solver and target kind, success rate, median and 95th-percentile time per
//! solve, and median iterations.

use std::time::{Duration, Instant};

use simrun::arm::BUILTIN_MODEL;
use simrun::ik::{self, SolveOptions, SolverKind, Target};
use simrun::kin::{ArmKinematics, EndEffector};
use simrun::mj::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(1000);
    let tol: f64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(1e-5);
    let budget_ms: f64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(5.0);
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?;
    let ee = EndEffector::find(&model, "wrist_3_link", None)?;
    let mut kin = ArmKinematics::new(&model, ee)?;
    let home = model.key_qpos(model.key("home").expect("home keyframe"));
    let limits = ik::Kinematics::limits(&kin).to_vec();

    // Seeded random configurations (SplitMix64), uniformly inside the limits.
    let mut state = 2024u64;
    let mut uniform = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let poses: Vec<_> = (0..n)
        .map(|_| {
            let q: Vec<f64> = limits
                .iter()
                .map(|&(lo, hi)| lo + (hi - lo) * uniform())
                .collect();
            kin.pose(&q)
        })
        .collect();

    println!("UR5e (built-in model), {n} random targets, tol {tol:e} (m and rad), budget {budget_ms} ms, from home");
    println!(
        "{:<6} {:<9} {:>9} {:>12} {:>12} {:>11}",
        "solver", "target", "success", "median ms", "p95 ms", "median it"
    );
    for kind in [SolverKind::Lm, SolverKind::Gn, SolverKind::Gd] {
        let solver = simrun::ik::SolverOptions::for_static_ik(kind).build();
        for full_pose in [false, true] {
            let opts = SolveOptions {
                tol,
                max_iters: 100,
                restarts: 1000,
                time_budget: Some(Duration::from_secs_f64(budget_ms / 1e3)),
                ..SolveOptions::default()
            };
            let (mut times, mut iters, mut ok) = (Vec::with_capacity(n), Vec::with_capacity(n), 0);
            for (i, pose) in poses.iter().enumerate() {
                let target = Target {
                    position: pose.position,
                    orientation: full_pose.then_some(pose.orientation),
                };
                let t = Instant::now();
                let s = ik::solve(
                    &mut kin,
                    solver.as_ref(),
                    &target,
                    &home,
                    &SolveOptions {
                        seed: i as u64,
                        ..opts.clone()
                    },
                )?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
                iters.push(s.iterations);
                ok += s.converged as usize;
            }
            times.sort_by(f64::total_cmp);
            iters.sort();
            println!(
                "{:<6} {:<9} {:>8.1}% {:>12.3} {:>12.3} {:>11}",
                solver.name(),
                if full_pose { "pose" } else { "position" },
                100.0 * ok as f64 / n as f64,
                times[n / 2],
                times[(n * 95) / 100],
                iters[n / 2]
            );
        }
    }
    Ok(())
}
