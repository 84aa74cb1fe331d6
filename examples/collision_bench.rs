//! Collision benchmark: what keeping clear of the world costs a tick. For each scene, the
//! circle's 2000 ticks with avoidance on and off (off runs the loop as before: nothing is
//! measured), the ratio of the two, the pairs near the arm per tick and the ticks in which a
//! pair held the step back (the QP was solved).
//!
//! Scenes: the built-in UR5e (free space: only the floor, far below), the same arm with a
//! post in the circle's path (tests/models/ur5e_obstacle.xml), and the arm in clutter: 16
//! small spheres around the circle, about 20 pairs near the arm at every tick. Plus the
//! Menagerie UR5e (self-collision pairs) where ../shared/reference has it.
//!
//! `cargo run --release --example collision_bench [-- REPEATS]` (default 5; medians).

use std::time::Instant;

use simrun::arm::BUILTIN_MODEL;
use simrun::kin::EndEffector;
use simrun::mj::{Data, Model};
use simrun::sim::{simulate, simulate_with, LoopParams, Observer};
use simrun::traj::Trajectory;
use simrun::world::{Clearance, Surroundings};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The built-in UR5e with `n` spheres of radius 1 cm on a ring 6 cm outside the circle.
fn clutter(n: usize) -> String {
    let spheres: String = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let (x, y) = (0.5 + 0.16 * a.cos(), 0.16 * a.sin());
            format!(
                r#"<geom type="sphere" size="0.01" pos="{x:.4} {y:.4} 0.52" contype="1" conaffinity="2"/>"#
            )
        })
        .collect();
    let at = BUILTIN_MODEL.rfind("</worldbody>").expect("a worldbody");
    format!("{}{spheres}{}", &BUILTIN_MODEL[..at], &BUILTIN_MODEL[at..])
}

struct Discard;
impl Observer for Discard {}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repeats: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(5);
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut scenes = vec![
        (
            "built-in UR5e",
            Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?,
        ),
        (
            "UR5e, post on the circle",
            Model::from_xml_path(&here.join("tests/models/ur5e_obstacle.xml"))?,
        ),
        (
            "UR5e in clutter (16 spheres)",
            Model::from_xml_string(&clutter(16), "clutter.xml")?,
        ),
    ];
    let menagerie = here.join("../shared/reference/menagerie_ur5e/scene_blog_era_mj22.xml");
    if simrun::mj::HEADER_VERSION < 300 && menagerie.is_file() {
        scenes.push(("Menagerie UR5e", Model::from_xml_path(&menagerie)?));
    }
    let traj = Trajectory::find("circle")?;
    let start = traj.start.clone().expect("the circle has a start pose");
    println!(
        "circle, 2000 ticks, median of {repeats}; µs per tick with avoidance on and off, pairs near the arm per tick (mean, max), ticks the QP was solved"
    );
    println!(
        "| scene | on µs | off µs | on/off | near pairs (mean, max) | QP ticks | measure µs |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, model) in &scenes {
        let ee = EndEffector::find(model, "wrist_3_link", Some("attachment_site"))?;
        let on = LoopParams::default();
        let off = LoopParams {
            avoidance: None,
            ..LoopParams::default()
        };
        let ticks = 2000.0;
        // On and off alternate, so that the machine's drift falls on both alike.
        let (mut runs_on, mut runs_off) = (Vec::new(), Vec::new());
        for _ in 0..repeats {
            for (params, runs) in [(&on, &mut runs_on), (&off, &mut runs_off)] {
                let t = Instant::now();
                simulate_with(
                    model,
                    &traj,
                    ee,
                    &start,
                    params,
                    &mut Discard,
                    &simrun::Stop::never(),
                )?;
                runs.push(t.elapsed().as_secs_f64() / ticks * 1e6);
            }
        }
        let (t_on, t_off) = (median(runs_on), median(runs_off));
        // The pairs near the arm along the run's own targets, and measure's own cost.
        let run = simulate(model, &traj, ee, &start, &on)?;
        let chain = simrun::drive::arm_chain(model, ee.body(model))?;
        let drives = simrun::drive::arm_drives(model, ee.body(model))?;
        let world = Surroundings::new(model, &chain, on.avoidance.unwrap().margin);
        let kin = simrun::kin::ArmKinematics::new(model, ee)?;
        let mut clearance = Clearance::new(&world, &kin, &drives);
        let mut state = Data::new(model);
        state.qpos_mut().copy_from_slice(&start);
        state.kinematics();
        let (mut total, mut most) = (0usize, 0usize);
        let t = Instant::now();
        for tick in &run.ticks {
            let n = clearance.measure(&state, &tick.target).len();
            total += n;
            most = most.max(n);
        }
        let measure = t.elapsed().as_secs_f64() / run.ticks.len() as f64 * 1e6;
        println!(
            "| {name} | {t_on:.1} | {t_off:.1} | {:.2} | {:.1}, {most} | {} | {measure:.1} |",
            t_on / t_off,
            total as f64 / run.ticks.len() as f64,
            run.metrics.blocked_ticks
        );
    }
    Ok(())
}
