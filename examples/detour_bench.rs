//! What `--approach detour` does against `plan` and `direct` where something stands on the
//! path: for each scene, each approach's tracking (RMS after 1 s over the whole run, over the
//! ticks whose goal is more than 10 cm from the obstacle, and the worst error nearer), the time a pair held the arm at the margin, the RMS where the path was clear,
//! the deepest overlap MuJoCo's own collision finds on the simulated arm at any tick, and the
//! planning's wall time (the fastest of the repeats).
//!
//! Scenes: the circle file (`trajectories/circle.toml`, its start pose, `wrist_3_link`) past a
//! 4 cm box on it (`tests/models/ur5e_box.xml`) and past the post of
//! `tests/models/ur5e_obstacle.xml`; and the built-in circle as written, from `home`, on the
//! attachment site, past the box (the run `examples/mink_obstacle.py` gives mink).
//!
//! `cargo run --release --example detour_bench [-- REPEATS]` (default 3).

use nalgebra::Vector3;
use simrun::kin::EndEffector;
use simrun::mj::{Data, GeomShape, Model};
use simrun::sim::{simulate, ApproachMode, LoopParams, SimResult};
use simrun::traj::Trajectory;

/// One scene: its model file, obstacle geom, trajectory, end effector and start.
struct Scene {
    name: &'static str,
    model: &'static str,
    obstacle: &'static str,
    traj: &'static str,
    site: Option<&'static str>,
    from_home: bool,
}

const SCENES: [Scene; 3] = [
    Scene {
        name: "box, circle.toml",
        model: "tests/models/ur5e_box.xml",
        obstacle: "box",
        traj: "trajectories/circle.toml",
        site: None,
        from_home: false,
    },
    Scene {
        name: "post, circle.toml",
        model: "tests/models/ur5e_obstacle.xml",
        obstacle: "obstacle",
        traj: "trajectories/circle.toml",
        site: None,
        from_home: false,
    },
    Scene {
        name: "box, circle from home, attachment site",
        model: "tests/models/ur5e_box.xml",
        obstacle: "box",
        traj: "circle",
        site: Some("attachment_site"),
        from_home: true,
    },
];

/// The deepest overlap (m) MuJoCo's collision finds between the obstacle and anything at
/// any logged configuration of `run`.
fn deepest_overlap(model: &Model, obstacle: &str, run: &SimResult) -> f64 {
    let mut data = Data::new(model);
    let mut deepest = 0.0f64;
    for tick in &run.ticks {
        data.qpos_mut().copy_from_slice(&tick.q);
        data.collide();
        for c in data.contacts() {
            if c.geoms.iter().any(|&g| model.geom_name(g) == obstacle) {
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
        "| scene | approach | RMS after 1 s | RMS where the goal is > 10 cm from the obstacle | worst nearer | held | RMS where clear | deepest overlap (MuJoCo) | planning |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for scene in &SCENES {
        let model = Model::from_xml_path(&here.join(scene.model))?;
        // The obstacle, a box standing upright: its centre and half-sizes.
        let (centre, half) = {
            let mut data = Data::new(&model);
            data.kinematics();
            let g = (0..model.ngeom())
                .map(simrun::mj::GeomId)
                .find(|&g| model.geom_name(g) == scene.obstacle)
                .ok_or("no obstacle geom")?;
            match model.geom_shape(g) {
                GeomShape::Box(half) => (data.geom_pose(g).0, half),
                _ => return Err("the obstacle is not a box".into()),
            }
        };
        let from_obstacle =
            |p: &Vector3<f64>| ((p - centre).abs() - half).sup(&Vector3::zeros()).norm();
        let traj_path = here.join(scene.traj);
        let mut traj = match scene.traj.ends_with(".toml") {
            true => Trajectory::find(traj_path.to_str().ok_or("path")?)?,
            false => Trajectory::find(scene.traj)?,
        };
        traj.builtin = false; // as written (`--place none`)
        let ee = EndEffector::find(&model, "wrist_3_link", scene.site)?;
        let start = match (scene.from_home, &traj.start) {
            (false, Some(start)) => start.clone(),
            _ => model.key_qpos(model.key("home").ok_or("no home keyframe")?),
        };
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
            for tick in run.ticks.iter().filter(|k| k.t >= 1.0) {
                match from_obstacle(&tick.goal) > 0.1 {
                    true => (far, n) = (far + tick.error * tick.error, n + 1),
                    false => near = near.max(tick.error),
                }
            }
            let mm = |v: Option<f64>| v.map_or("—".into(), |v| format!("{:.1} mm", v * 1e3));
            println!(
                "| {} | {} | {} | {} | {} | {:.2} s | {} | {:.2} mm | {} |",
                scene.name,
                approach.name(),
                mm(m.rms_error_after_1s),
                mm((n > 0).then(|| (far / n as f64).sqrt())),
                mm(Some(near)),
                m.blocked_s,
                mm(m.rms_error_clear_after_1s),
                deepest_overlap(&model, scene.obstacle, &run) * 1e3,
                match m.approach.detour {
                    Some(ref d) => format!("{plan_s:.2} s, {} rounds", d.rounds),
                    None => "—".into(),
                }
            );
        }
    }
    Ok(())
}
