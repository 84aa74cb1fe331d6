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
//! Then the QP on its own: the dense active-set method against clarabel on problems of the
//! tick's shape (6, 7, 12 and 30 joints, 1 to 5 pair rows, each joint's box), µs per solve
//! and how far apart their solutions are.
//!
//! `cargo run --release --example collision_bench [-- REPEATS]` (default 5; medians).

use std::time::Instant;

use simrun::arm::BUILTIN_MODEL;
use simrun::kin::EndEffector;
use simrun::mj::{Data, Model};
use simrun::sim::control::avoid::{Avoidance, Qp, StepBox};
use simrun::sim::{simulate, simulate_with, LoopParams, Observer};
use simrun::traj::Trajectory;
use simrun::world::{Clearance, Proximity, Surroundings};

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
    qp_table();
    two_arm_table(repeats)?;
    Ok(())
}

/// The cost of a tick of the two-arm scene with both hands as tasks (12 joints, two
/// tasks, the pairs between the arms as collision rows) against single-arm ticks.
fn two_arm_table(repeats: usize) -> Result<(), Box<dyn std::error::Error>> {
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let two = Model::from_xml_path(&here.join("models/two_ur5e.xml"))?;
    let builtin = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?;
    let home = two.key_qpos(two.key("home").expect("a home keyframe"));
    let left = EndEffector::find(&two, "", Some("left/attachment_site"))?;
    let circle = Trajectory::find("circle")?;
    let builtin_start = circle.start.clone().expect("the circle has a start pose");
    let builtin_ee = EndEffector::find(&builtin, "wrist_3_link", Some("attachment_site"))?;
    let file = |name: &str| Trajectory::from_file(&here.join("trajectories").join(name));
    let (circles, meet) = (file("two_circles.toml")?, file("hands_meet.toml")?);
    let params = LoopParams::default();
    let per_tick = |model: &Model, traj: &Trajectory, ee: EndEffector, start: &[f64]| {
        let mut runs = Vec::new();
        for _ in 0..repeats {
            let t = Instant::now();
            let m = simulate_with(
                model,
                traj,
                ee,
                start,
                &params,
                &mut Discard,
                &simrun::Stop::never(),
            )?;
            runs.push(t.elapsed().as_secs_f64() / m.ticks as f64 * 1e6);
        }
        Ok::<f64, simrun::Error>(median(runs))
    };
    let two_circles = per_tick(&two, &circles, left, &home)?;
    let hands_meet = per_tick(&two, &meet, left, &home)?;
    let one_in_scene = per_tick(&two, &circle, left, &home)?;
    let one_alone = per_tick(&builtin, &circle, builtin_ee, &builtin_start)?;
    // One arm blocked by the other, as hands_meet blocks both: the left hand sent to the
    // right one (tests/world.rs).
    let mut to_right = Trajectory::find("fixed")?;
    to_right.set_fixed_goal([0.492, -0.216, 0.588])?;
    let one_blocked = per_tick(&two, &to_right, left, &home)?;
    println!();
    println!("two arms (models/two_ur5e.xml), median of {repeats}; µs per tick");
    println!(
        "| run | µs per tick | / two single-arm ticks in the scene | / two built-in UR5e ticks |"
    );
    println!("|---|---|---|---|");
    println!(
        "| two_circles (12 joints, 2 tasks) | {two_circles:.1} | {:.2} (circle) | {:.2} |",
        two_circles / (2.0 * one_in_scene),
        two_circles / (2.0 * one_alone)
    );
    println!(
        "| hands_meet (both blocked, QP rows) | {hands_meet:.1} | {:.2} (blocked) | {:.2} |",
        hands_meet / (2.0 * one_blocked),
        hands_meet / (2.0 * one_alone)
    );
    println!("| one arm driven in the scene (circle) | {one_in_scene:.1} | | |");
    println!("| one arm blocked by the other | {one_blocked:.1} | | |");
    println!("| built-in UR5e alone (circle) | {one_alone:.1} | | |");
    Ok(())
}

/// The QP on its own: both solvers on random problems of the tick's shape.
fn qp_table() {
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rand = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let dt = 0.002;
    println!();
    println!("| joints | pair rows | active set µs | clarabel µs | clarabel / active set | largest difference |");
    println!("|---|---|---|---|---|---|");
    for n in [6, 7, 12, 30] {
        for pairs in [1, 5] {
            let problems: Vec<Qp> = (0..200)
                .map(|_| {
                    let j = nalgebra::DMatrix::from_fn(3, n, |_, _| rand());
                    let metric = j.tr_mul(&j) + nalgebra::DMatrix::identity(n, n) * 0.15;
                    let near: Vec<Proximity> = (0..pairs)
                        .map(|_| Proximity {
                            geoms: [simrun::mj::GeomId(0), simrun::mj::GeomId(1)],
                            distance: 0.005 + 0.01 * rand().abs(),
                            keep: 0.005,
                            witness: [nalgebra::Vector3::zeros(); 2],
                            gradient: nalgebra::DVector::from_fn(n, |_, _| rand()),
                        })
                        .collect();
                    let step = nalgebra::DVector::from_fn(n, |_, _| 0.004 * rand());
                    let bounds = StepBox {
                        lower: vec![-0.006; n],
                        upper: vec![0.006; n],
                    };
                    Qp::new(
                        &metric,
                        &(step / dt),
                        &near,
                        &Avoidance::default(),
                        dt,
                        &bounds,
                    )
                })
                .collect();
            let time = |f: &dyn Fn(&Qp) -> Option<nalgebra::DVector<f64>>| {
                let t = Instant::now();
                let x: Vec<_> = problems.iter().map(f).collect();
                (t.elapsed().as_secs_f64() / problems.len() as f64 * 1e6, x)
            };
            let (t_active, active) = time(&|qp| qp.active_set(nalgebra::DVector::zeros(n)));
            let (t_clarabel, clarabel) = time(&|qp| qp.clarabel());
            let worst = active
                .iter()
                .zip(&clarabel)
                .filter_map(|(a, b)| Some((a.as_ref()? - b.as_ref()?).amax() * dt))
                .fold(0.0, f64::max);
            println!(
                "| {n} | {pairs} | {t_active:.1} | {t_clarabel:.1} | {:.0} | {worst:.1e} rad |",
                t_clarabel / t_active
            );
        }
    }
}
