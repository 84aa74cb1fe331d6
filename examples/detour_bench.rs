//! What `--approach detour` does against `plan` and `direct` where something stands on the
//! path: for each scene, each approach's tracking (RMS after 1 s over the whole run, over the
//! ticks whose goal is more than 10 cm from the obstacle, and the worst error nearer), the time a pair held the arm at the margin, the RMS where the path was clear,
//! the deepest overlap MuJoCo's own collision finds on the simulated arm at any tick, the
//! planning's wall time (the fastest of the repeats), and the plans made during that run
//! where the arm was held at the margin (how many, and their wall time).
//!
//! Scenes: the circle file (`trajectories/circle.toml`, its start pose, `wrist_3_link`) past a
//! 4 cm box on it (`tests/models/ur5e_box.xml`) and past the post of
//! `tests/models/ur5e_obstacle.xml`, and across a bar that only over or under gets past
//! (`tests/models/ur5e_bar.xml`); and the built-in circle as written, from `home`, on the
//! attachment site, past the box and past the bar (the runs `examples/mink_obstacle.py` gives
//! mink); and on `models/two_ur5e.xml`, the left hand's circle through where the right hand
//! stands (`tests/trajectories/left_through_right.toml`), "away" measured from the right hand's
//! attachment site.
//!
//! `cargo run --release --example detour_bench [-- REPEATS]` (default 3).

use nalgebra::Vector3;
use simrun::kin::EndEffector;
use simrun::mj::{Data, GeomId, GeomShape, Model};
use simrun::sim::{simulate, ApproachMode, LoopParams, SimResult};
use simrun::traj::Trajectory;

/// One scene: its model file, obstacle, trajectory, end effector and start.
struct Scene {
    name: &'static str,
    model: &'static str,
    obstacle: Obstacle,
    traj: &'static str,
    body: &'static str,
    site: Option<&'static str>,
    from_home: bool,
}

/// What stands on the path: a box geom (the goal's distance from it is measured from its
/// surface), or another arm, the geoms of the bodies named with a prefix (the distance from
/// its hand's site).
enum Obstacle {
    Box(&'static str),
    Arm {
        prefix: &'static str,
        hand: &'static str,
    },
}

impl Obstacle {
    /// Whether geom `g` is part of it.
    fn holds(&self, model: &Model, g: GeomId) -> bool {
        match self {
            Obstacle::Box(name) => model.geom_name(g) == *name,
            Obstacle::Arm { prefix, .. } => model.body_name(model.geom_body(g)).starts_with(prefix),
        }
    }

    /// Where it is at `start`: a centre and half-sizes (none for an arm's hand).
    fn region(
        &self,
        model: &Model,
        start: &[f64],
    ) -> Result<(Vector3<f64>, Vector3<f64>), Box<dyn std::error::Error>> {
        let mut data = Data::new(model);
        data.qpos_mut().copy_from_slice(start);
        data.kinematics();
        match self {
            Obstacle::Box(name) => {
                let g = (0..model.ngeom())
                    .map(GeomId)
                    .find(|&g| model.geom_name(g) == *name)
                    .ok_or("no obstacle geom")?;
                match model.geom_shape(g) {
                    GeomShape::Box(half) => Ok((data.geom_pose(g).0, half)),
                    _ => Err("the obstacle is not a box".into()),
                }
            }
            Obstacle::Arm { hand, .. } => {
                let site = model.site(hand).ok_or("no hand site")?;
                Ok((data.site_pos(site), Vector3::zeros()))
            }
        }
    }
}

const SCENES: [Scene; 6] = [
    Scene {
        name: "box, circle.toml",
        model: "tests/models/ur5e_box.xml",
        obstacle: Obstacle::Box("box"),
        traj: "trajectories/circle.toml",
        body: "wrist_3_link",
        site: None,
        from_home: false,
    },
    Scene {
        name: "post, circle.toml",
        model: "tests/models/ur5e_obstacle.xml",
        obstacle: Obstacle::Box("obstacle"),
        traj: "trajectories/circle.toml",
        body: "wrist_3_link",
        site: None,
        from_home: false,
    },
    Scene {
        name: "bar across it, circle.toml",
        model: "tests/models/ur5e_bar.xml",
        obstacle: Obstacle::Box("bar"),
        traj: "trajectories/circle.toml",
        body: "wrist_3_link",
        site: None,
        from_home: false,
    },
    Scene {
        name: "box, circle from home, attachment site",
        model: "tests/models/ur5e_box.xml",
        obstacle: Obstacle::Box("box"),
        traj: "circle",
        body: "wrist_3_link",
        site: Some("attachment_site"),
        from_home: true,
    },
    Scene {
        name: "bar, circle from home, attachment site",
        model: "tests/models/ur5e_bar.xml",
        obstacle: Obstacle::Box("bar"),
        traj: "circle",
        body: "wrist_3_link",
        site: Some("attachment_site"),
        from_home: true,
    },
    Scene {
        name: "two arms, the left hand's circle through the right hand",
        model: "models/two_ur5e.xml",
        obstacle: Obstacle::Arm {
            prefix: "right/",
            hand: "right/attachment_site",
        },
        traj: "tests/trajectories/left_through_right.toml",
        body: "left/wrist_3_link",
        site: Some("left/attachment_site"),
        from_home: true,
    },
];

/// The deepest overlap (m) MuJoCo's collision finds between the obstacle and anything at
/// any logged state of `run` (the whole `qpos`, the other arm's included).
fn deepest_overlap(model: &Model, obstacle: &Obstacle, run: &SimResult) -> f64 {
    let mut data = Data::new(model);
    let mut deepest = 0.0f64;
    for tick in &run.ticks {
        data.qpos_mut().copy_from_slice(&tick.qpos);
        data.collide();
        for c in data.contacts() {
            if c.geoms.iter().any(|&g| obstacle.holds(model, g)) {
                deepest = deepest.max(-c.distance);
            }
        }
    }
    deepest
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repeats: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(3);
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    simrun::mj::init()?;
    println!(
        "| scene | approach | RMS after 1 s | RMS where the goal is > 10 cm from the obstacle | worst nearer | held | RMS where clear | deepest overlap (MuJoCo) | planning | planned again during the run |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for scene in &SCENES {
        let model = Model::from_xml_path(&here.join(scene.model))?;
        let traj_path = here.join(scene.traj);
        let mut traj = match scene.traj.ends_with(".toml") {
            true => Trajectory::find(traj_path.to_str().ok_or("path")?)?,
            false => Trajectory::find(scene.traj)?,
        };
        traj.builtin = false; // as written (`--place none`)
        let ee = EndEffector::find(&model, scene.body, scene.site)?;
        let start = match (scene.from_home, &traj.start) {
            (false, Some(start)) => start.clone(),
            _ => model.key_qpos(model.key("home").ok_or("no home keyframe")?),
        };
        let (centre, half) = scene.obstacle.region(&model, &start)?;
        let from_obstacle =
            |p: &Vector3<f64>| ((p - centre).abs() - half).sup(&Vector3::zeros()).norm();
        for approach in [
            ApproachMode::Direct,
            ApproachMode::Plan,
            ApproachMode::Detour,
        ] {
            let params = LoopParams {
                approach,
                duration: traj.duration.unwrap_or(4.0),
                ..LoopParams::default()
            };
            let mut fastest: Option<(f64, SimResult)> = None;
            for _ in 0..repeats {
                let run = simulate(&model, &traj, ee, &start, &params)?;
                let plan_s = (run.metrics.approach.detour.as_ref()).map_or(0.0, |d| d.plan_s);
                if fastest.as_ref().is_none_or(|f| plan_s < f.0) {
                    fastest = Some((plan_s, run));
                }
            }
            let (plan_s, run) = fastest.ok_or("no run")?;
            let m = &run.metrics;
            let (mut far, mut n, mut near) = (0.0, 0, 0.0f64);
            // On the path's clock, which starts after the move to another branch, if any.
            let lead = m.approach.duration_s;
            for tick in run.ticks.iter().filter(|k| k.t - lead >= 1.0) {
                match from_obstacle(&tick.goal) > 0.1 {
                    true => (far, n) = (far + tick.error * tick.error, n + 1),
                    false => near = near.max(tick.error),
                }
            }
            let mm = |v: Option<f64>| v.map_or("—".into(), |v| format!("{:.1} mm", v * 1e3));
            println!(
                "| {} | {} | {} | {} | {} | {:.2} s | {} | {:.2} mm | {} | {} |",
                scene.name,
                approach.name(),
                mm(m.rms_error_after_1s),
                mm((n > 0).then(|| (far / n as f64).sqrt())),
                mm(Some(near)),
                m.blocked_s,
                mm(m.rms_error_clear_after_1s),
                deepest_overlap(&model, &scene.obstacle, &run) * 1e3,
                match m.approach.detour {
                    Some(ref d) => format!("{plan_s:.2} s, {} rounds", d.rounds),
                    None => "—".into(),
                },
                match m.approach.replans.len() {
                    0 => "—".into(),
                    n => format!(
                        "{n}× in {:.2} s",
                        (m.approach.replans.iter())
                            .filter_map(|r| r.detour.as_ref())
                            .map(|d| d.plan_s)
                            .sum::<f64>()
                    ),
                }
            );
        }
    }
    Ok(())
}
