//! What the plan before a run costs (`--approach plan` against `direct`), on the built-in
//! UR5e: the default circle, whose local branch is kept (one branch followed), and the pose
//! circle from the blog's start, which traps the local step (every branch followed, then a
//! move). Each run is simulated whole, in process, without rendering; the figure is the
//! fastest of the repetitions, plan and direct alternating.
//!
//! `cargo run --release --example approach_bench`

use std::time::Instant;

use simrun::kin::EndEffector;
use simrun::mj::Model;
use simrun::sim::{simulate, ApproachMode, LoopParams};
use simrun::traj::Trajectory;

const REPETITIONS: usize = 7;

fn main() {
    let model = Model::from_xml_string(simrun::arm::BUILTIN_MODEL, "ur5e.xml").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let circle = Trajectory::find("circle").unwrap();
    let mut pose = circle.clone();
    pose.set_orientation(simrun::ik::quaternion_wxyz([0.0, 1.0, 0.0, 0.0]).unwrap());
    println!("| path | plan's choice | run with --approach direct | with plan | plan's cost |");
    println!("|---|---|---|---|---|");
    for (name, traj) in [("circle", &circle), ("circle --quat 0,1,0,0", &pose)] {
        let start = traj.start.clone().unwrap();
        let mut best = [f64::INFINITY; 2];
        let mut choice = String::new();
        for _ in 0..REPETITIONS {
            for (k, approach) in [ApproachMode::Direct, ApproachMode::Plan]
                .into_iter()
                .enumerate()
            {
                let params = LoopParams {
                    approach,
                    ..LoopParams::default()
                };
                let t = Instant::now();
                let run = simulate(&model, traj, ee, &start, &params).unwrap();
                best[k] = best[k].min(t.elapsed().as_secs_f64());
                if approach == ApproachMode::Plan {
                    let a = &run.metrics.approach;
                    choice = match a.local {
                        true => format!("local branch kept ({} followed)", a.followed),
                        false => format!(
                            "{} followed, {:.2} s move, then {} ticks",
                            a.followed, a.duration_s, run.metrics.ticks
                        ),
                    };
                }
            }
        }
        // The planned pose run simulates the move too: its cost is not all planning.
        println!(
            "| {name} | {choice} | {:.1} ms | {:.1} ms | {:+.1} ms |",
            best[0] * 1e3,
            best[1] * 1e3,
            (best[1] - best[0]) * 1e3
        );
    }
}
