//! What the simulated arm did: the collision avoidance keeps the simulated arm itself out of
//! the world, and every distance a run reports is the simulated arm's. The judge is MuJoCo's
//! own collision (`mj_collision`, and on current MuJoCo `mj_geomDistance`) on the joint
//! positions logged in metrics.csv at every tick, never simrun's own measurement.

use crate::common;

use std::path::Path;

use common::{assert_success, repo, simrun, summary, workdir, MetricsTable};
use simrun::mj::{Data, GeomId, GeomShape, Model};

/// The collision margin the runs keep by default (m).
const MARGIN: f64 = 0.005;

/// A pair of geoms by name, and their distance (m).
type NamedPair = ([String; 2], f64);

/// What MuJoCo's collision says of a run, over every logged tick.
#[derive(Debug)]
struct Judged {
    /// The deepest overlap (m, ≥ 0) between any two geoms MuJoCo collides.
    deepest: f64,
    /// The nearest any pair came (m), its geoms and when (s): on current MuJoCo from
    /// `mj_geomDistance`, on MuJoCo 2.2 from its contacts' distances where its routine for
    /// the pair is exact.
    nearest: (f64, [String; 2], f64),
    /// Ticks judged.
    ticks: usize,
    /// Each tick's time (s, the run's clock) and the pairs MuJoCo's collision finds within
    /// the window then, by geom name, with their distance (exact where `exact`).
    per_tick: Vec<(f64, Vec<NamedPair>)>,
    /// Whether the distances are exact (current MuJoCo's `mj_geomDistance`).
    exact: bool,
}

/// Puts every logged q of the run in `dir` into `model_path`'s model (the scene's arms are
/// all of its `qpos`) and judges it with MuJoCo's collision: contacts within 5 cm (every
/// geom's margin set so), pairs already in contact at the start left out (the model's own
/// overlaps and touches, which the run leaves alone).
fn judge(model_path: &Path, dir: &Path) -> Judged {
    judge_states(model_path, &MetricsTable::read(dir).times_and_q())
}

/// Judges the states `rows` (time, the whole `qpos`) of a run on `model_path`'s model, as
/// [`judge`] does.
fn judge_states(model_path: &Path, rows: &[(f64, Vec<f64>)]) -> Judged {
    let window = 0.05;
    let mut model = Model::from_xml_path(model_path).expect("the scene loads");
    model.set_geom_margins(window);
    let mut data = Data::new(&model);
    assert_eq!(
        rows[0].1.len(),
        data.qpos().len(),
        "the scene's arms are all of qpos"
    );
    let mut at_start: Vec<[GeomId; 2]> = Vec::new();
    // The pairs measured exactly at some tick.
    let mut seen: Vec<[GeomId; 2]> = Vec::new();
    let mut judged = Judged {
        deepest: 0.0,
        nearest: (f64::INFINITY, [String::new(), String::new()], 0.0),
        ticks: 0,
        exact: false,
        per_tick: Vec::with_capacity(rows.len()),
    };
    for (i, (t, q)) in rows.iter().enumerate() {
        judged.per_tick.push((*t, Vec::new()));
        data.qpos_mut().copy_from_slice(q);
        data.collide();
        let contacts: Vec<_> = data.contacts().collect();
        if i == 0 {
            at_start = (contacts.iter())
                .filter(|c| c.distance < MARGIN)
                .map(|c| c.geoms)
                .collect();
        }
        for c in contacts.iter().filter(|c| !at_start.contains(&c.geoms)) {
            // Current MuJoCo measures the pair exactly; 2.2 has only the contact's own
            // distance.
            let exact = data.geom_distance(c.geoms, window);
            if exact.is_some() && !seen.contains(&c.geoms) {
                seen.push(c.geoms);
            }
            let tick = judged.per_tick.last_mut().expect("this tick's");
            let names = c.geoms.map(|g| model.geom_name(g));
            tick.1.push((names, exact.map_or(c.distance, |(d, _)| d)));
            judged.exact = exact.is_some();
            let d = exact.map_or(c.distance, |(d, _)| d);
            // 2.2's contact distance is exact for its dedicated pairs (planes, spheres,
            // capsules, boxes) only; cylinders and meshes go through MPR, an estimate that
            // is centimetres off (the pairs with them are judged on current MuJoCo).
            let dedicated = c.geoms.iter().all(|&g| {
                matches!(
                    model.geom_shape(g),
                    GeomShape::Plane
                        | GeomShape::Sphere(_)
                        | GeomShape::Capsule { .. }
                        | GeomShape::Box(_)
                )
            });
            if !(exact.is_some() || dedicated) {
                continue;
            }
            judged.deepest = judged.deepest.max(-d);
            if d < judged.nearest.0 {
                let names = c.geoms.map(|g| model.geom_name(g));
                judged.nearest = (d, names, *t);
            }
        }
        judged.ticks += 1;
    }
    // MuJoCo's narrow phase may leave out a pair at some ticks (a cylinder and a box a few
    // millimetres apart): where it measures exactly, every pair it reported at any tick is
    // measured at every tick.
    if judged.exact {
        for (t, q) in rows {
            data.qpos_mut().copy_from_slice(q);
            data.collide();
            for &pair in &seen {
                if let Some((d, _)) = data.geom_distance(pair, window) {
                    judged.deepest = judged.deepest.max(-d);
                    if d < judged.nearest.0 {
                        judged.nearest = (d, pair.map(|g| model.geom_name(g)), *t);
                    }
                }
            }
        }
    }
    judged
}

/// Runs simrun in `cwd` with `args` (writing into `out`), then judges it.
fn run_and_judge(
    cwd: &Path,
    model: &Path,
    out: &str,
    args: &[&str],
) -> (Judged, serde_json::Value) {
    let mut all = vec![
        "--model",
        model.to_str().unwrap(),
        "--no-render",
        "--no-report",
        "--out",
        out,
    ];
    all.extend_from_slice(args);
    let run = simrun(cwd, &all);
    assert_success(&run, out);
    let dir = cwd.join(out);
    let judged = judge(model, &dir);
    eprintln!(
        "{out}: deepest {:.3} mm, nearest {:?}, {} ticks",
        judged.deepest * 1e3,
        judged.nearest,
        judged.ticks
    );
    (judged, summary(&dir))
}

/// The checks every collision scene must pass: no overlap deeper than 0.1 mm, no pair
/// closer than half the margin, and the closest pair summary.json reports is the one MuJoCo
/// measures, to 0.1 mm where it measures exactly (current MuJoCo).
fn assert_kept_out(what: &str, judged: &Judged, summary: &serde_json::Value) {
    assert!(judged.ticks > 100, "{what}: {} ticks", judged.ticks);
    assert!(
        judged.deepest <= 1e-4,
        "{what}: the simulated arm overlaps by {:.3} mm ({:?})",
        judged.deepest * 1e3,
        judged.nearest
    );
    let (nearest, geoms, t) = &judged.nearest;
    assert!(
        *nearest >= 0.5 * MARGIN,
        "{what}: {:?} came within {:.3} mm at t = {t:.3} s",
        geoms,
        nearest * 1e3
    );
    // No pair reported: none came within the margin and the distance pairs are watched
    // from; MuJoCo, looking within 5 cm, must agree.
    let Some(reported) = summary["metrics"]["closest_pair"]["distance"].as_f64() else {
        assert!(
            *nearest > MARGIN + 0.045,
            "{what}: no pair reported, MuJoCo measures {geoms:?} {:.3} mm apart",
            nearest * 1e3
        );
        return;
    };
    if judged.exact {
        // The pair MuJoCo finds nearest is reported as near as MuJoCo measures it, and
        // nothing nearer is reported than it measures.
        let pairs = summary["metrics"]["closest_pairs"].as_array().unwrap();
        let same = pairs.iter().find(|p| {
            let g: Vec<&str> = (p["geoms"].as_array().unwrap().iter())
                .map(|g| g.as_str().unwrap())
                .collect();
            geoms.iter().all(|n| g.contains(&n.as_str()))
        });
        let Some(same) = same else {
            panic!(
                "{what}: MuJoCo's nearest pair {geoms:?} ({:.3} mm) is not among {pairs:?}",
                nearest * 1e3
            );
        };
        let theirs = same["distance"].as_f64().unwrap();
        assert!(
            (theirs - nearest).abs() <= 1e-4 && reported <= nearest + 1e-4,
            "{what}: summary.json says {:.3} mm of {geoms:?} (closest {:.3} mm), MuJoCo measures {:.3} mm at {t:.3} s",
            theirs * 1e3,
            reported * 1e3,
            nearest * 1e3
        );
    }
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_goal_inside_a_post_stops_the_simulated_arm_at_the_margin() {
    let dir = workdir();
    let traj = write(
        dir.path(),
        "post.toml",
        "start = [4.712389, -1.570796, 1.570796, 4.712389, 4.712389, 0.0]\n\
         duration = 3.0\n[path]\nkind = \"fixed\"\nposition = [0.5, -0.1, 0.5]\n",
    );
    let model = repo().join("tests/models/ur5e_obstacle.xml");
    let (judged, s) = run_and_judge(
        dir.path(),
        &model,
        "post",
        &["--traj", traj.to_str().unwrap()],
    );
    assert_kept_out("goal inside the post", &judged, &s);
    assert_eq!(s["metrics"]["status"], "blocked", "{}", s["metrics"]);
    // The measured acceleration stays within the limit the arm was given (20 rad/s² by
    // default), a little above for the integration.
    let acc = s["metrics"]["measured_max_joint_acc"]
        .as_array()
        .expect("per-joint accelerations");
    for a in acc {
        assert!(a.as_f64().unwrap() <= 20.0 * 1.05, "{acc:?}");
    }
    // Held still behind the post, no rate limit bounds the arm: the acceleration limit
    // counts only the ticks it shaped the motion (it counted 1492 of 1500, the hold
    // included).
    let ticks = s["metrics"]["ticks"].as_u64().unwrap();
    let blocked = s["metrics"]["blocked_ticks"].as_u64().unwrap();
    assert!(
        blocked > ticks / 2,
        "held most of the run: {blocked} of {ticks}"
    );
    for limit in s["metrics"]["limit_ticks"].as_array().unwrap() {
        let n = limit["acceleration"].as_u64().unwrap() + limit["velocity"].as_u64().unwrap();
        assert!(n < ticks / 5, "{limit} of {ticks} ticks");
    }
}

#[test]
fn the_two_hands_sent_to_one_point_stay_apart_as_simulated() {
    let dir = workdir();
    let model = repo().join("models/two_ur5e.xml");
    let traj = repo().join("trajectories/hands_meet.toml");
    let (judged, s) = run_and_judge(
        dir.path(),
        &model,
        "meet",
        &["--traj", traj.to_str().unwrap()],
    );
    assert_kept_out("hands_meet", &judged, &s);
}

#[test]
fn a_ball_and_a_post_beside_the_circle_file_keep_the_simulated_arm_away() {
    let dir = workdir();
    let ball = repo().join("tests/models/ur5e_ball.xml");
    let circle = repo().join("trajectories/circle.toml");
    let circle = circle.to_str().unwrap();
    let (judged, s) = run_and_judge(dir.path(), &ball, "ball", &["--traj", circle]);
    assert_kept_out("ball beside the circle", &judged, &s);
    let post = repo().join("tests/models/ur5e_obstacle.xml");
    let (judged, s) = run_and_judge(
        dir.path(),
        &post,
        "post-down",
        &["--traj", circle, "--quat", "0,1,0,0"],
    );
    assert_kept_out("post, the circle held pointing down", &judged, &s);
}

/// The time a pair held the arm back is said, and measured on the simulated arm: on the
/// circle file past the post (the arm cannot go through it and waits behind it), the run
/// names the post and how long each of the arm's links was held at it; MuJoCo's own
/// distances on the logged joint positions show the arm near the post for at least that
/// long, and near each named pair when it first held the arm. Where nothing held it, the
/// arm tracks: the RMS over those ticks is below the whole run's.
#[test]
fn the_time_a_pair_held_the_arm_back_is_said_and_is_the_simulated_arms() {
    let dir = workdir();
    let post = repo().join("tests/models/ur5e_obstacle.xml");
    let circle = repo().join("trajectories/circle.toml");
    let (judged, s) = run_and_judge(
        dir.path(),
        &post,
        "post",
        &["--traj", circle.to_str().unwrap()],
    );
    assert_kept_out("post on the circle", &judged, &s);
    let m = &s["metrics"];
    let blocked = m["blocked_s"].as_f64().unwrap();
    let each = m["blocked_time"].as_array().unwrap();
    assert!(blocked > 0.5, "held back {blocked} s");
    assert!(!each.is_empty() && each.len() <= 5, "{each:?}");
    let listed: f64 = each.iter().map(|b| b["seconds"].as_f64().unwrap()).sum();
    assert!(listed <= blocked + 1e-9, "{listed} s listed of {blocked} s");
    for b in each {
        assert_eq!(b["bodies"][1], "world", "{b}");
        assert_eq!(b["geoms"][1], "obstacle", "{b}");
    }
    let seconds: Vec<f64> = each
        .iter()
        .map(|b| b["seconds"].as_f64().unwrap())
        .collect();
    assert!(
        seconds.windows(2).all(|w| w[0] >= w[1]),
        "longest first: {seconds:?}"
    );
    // Independently, where MuJoCo measures distances exactly (current MuJoCo's
    // mj_geomDistance; 2.2's estimates for the wrist's cylinders are centimetres off): the
    // arm is held back only at the margin, so each named pair is within it (and 2 mm) when
    // it first held the arm, and the time held is at most the time some link was that near
    // the post.
    if judged.exact {
        let at_margin = MARGIN + 0.002;
        for b in each {
            let from = b["from_t"].as_f64().unwrap();
            let named = [0, 1].map(|i| b["geoms"][i].as_str().unwrap().to_string());
            let (t, pairs) = (judged.per_tick.iter())
                .min_by(|a, c| (a.0 - from).abs().total_cmp(&(c.0 - from).abs()))
                .unwrap();
            let d = (pairs.iter().find(|(p, _)| *p == named)).map_or(f64::INFINITY, |p| p.1);
            assert!(d <= at_margin, "{b}: at t = {t} MuJoCo measures {d} m");
        }
        let near = (judged.per_tick.iter())
            .filter(|(_, pairs)| (pairs.iter()).any(|(p, d)| p[1] == "obstacle" && *d <= at_margin))
            .count() as f64
            * 0.002;
        assert!(
            blocked <= near + 1e-9,
            "held back {blocked} s, at the post's margin {near} s"
        );
    }
    let (all, clear) = (
        m["rms_error_after_1s"].as_f64().unwrap(),
        m["rms_error_clear_after_1s"].as_f64().unwrap(),
    );
    assert!(clear < all, "clear {clear} m, all {all} m");
    // A run in free space is held by nothing: the clear RMS is the run's.
    let free = simrun(
        dir.path(),
        &["--traj", "circle", "--no-render", "--out", "free"],
    );
    assert_success(&free, "free");
    let m = &summary(&dir.path().join("free"))["metrics"];
    assert_eq!(m["blocked_s"], 0.0);
    assert_eq!(m["rms_error_clear_after_1s"], m["rms_error_after_1s"]);
    // The run's line says it, last.
    let stdout = String::from_utf8_lossy(
        &simrun(
            dir.path(),
            &[
                "--model",
                post.to_str().unwrap(),
                "--traj",
                circle.to_str().unwrap(),
                "--no-render",
                "--no-report",
                "--out",
                "again",
            ],
        )
        .stdout,
    )
    .to_string();
    assert!(
        stdout.contains(&format!("held back by pairs {blocked:.2} s (longest ")),
        "{stdout}"
    );
}

#[test]
fn every_collision_scene_of_the_tests_keeps_the_simulated_arm_out() {
    let dir = workdir();
    let cases: [(&str, &[&str]); 3] = [
        ("ur5e_obstacle.xml", &["--traj", "circle"]),
        ("ur5e_table.xml", &["--traj", "circle"]),
        (
            "arm7_self.xml",
            &[
                "--body",
                "link7",
                "--traj",
                "fixed",
                "--goal",
                "0.05,0.15,0.45",
            ],
        ),
    ];
    for (name, args) in cases {
        let model = repo().join("tests/models").join(name);
        let (judged, s) = run_and_judge(dir.path(), &model, name, args);
        assert_kept_out(name, &judged, &s);
    }
}

/// Every force on the arm's joints comes from its actuators, within their ranges: with a
/// shoulder too weak to hold the arm against gravity (30 N·m where 41 are needed), the run
/// is held back naming the actuator and its limit (gravity compensation from outside the
/// actuators made it `reached`), and metrics.csv's force columns stay within the range.
#[test]
fn a_shoulder_too_weak_for_gravity_holds_the_arm_back_and_names_its_actuator() {
    let dir = workdir();
    let builtin = std::fs::read_to_string(repo().join("models/ur5e.xml")).unwrap();
    let shoulder =
        r#"<general class="big_joint" name="shoulder_lift" joint="shoulder_lift_joint"/>"#;
    assert!(
        builtin.contains(shoulder),
        "the built-in model's shoulder actuator"
    );
    let weak = builtin.replace(
        shoulder,
        r#"<general class="big_joint" name="shoulder_lift" joint="shoulder_lift_joint" forcerange="-30 30"/>"#,
    );
    let model = dir.path().join("weak.xml");
    std::fs::write(&model, weak).unwrap();
    let run = simrun(
        dir.path(),
        &[
            "--model",
            model.to_str().unwrap(),
            "--traj",
            "fixed",
            "--goal",
            "0.75,0.13,0.25",
            "--no-render",
            "--no-report",
            "--out",
            "weak",
        ],
    );
    assert_success(&run, "the weak shoulder");
    let line = String::from_utf8_lossy(&run.stdout);
    let s = summary(&dir.path().join("weak"));
    assert_eq!(s["metrics"]["status"], "held_back", "{line}");
    let by = s["metrics"]["held_back_by"].as_str().unwrap();
    assert!(
        by.contains("shoulder_lift") && by.contains("force limit") && by.contains("30"),
        "{by}"
    );
    assert!(
        line.contains("held back by actuator shoulder_lift"),
        "{line}"
    );
    // The logged forces: the shoulder's reaches its range and never passes it.
    let forces = MetricsTable::read(&dir.path().join("weak")).column("force1");
    let widest = forces.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    assert!(
        (30.0 - 1e-6..=30.0 + 1e-9).contains(&widest),
        "shoulder force up to {widest}"
    );
}

/// The RMS (m) of the error after 1 s over the ticks whose goal is more than `away` from the
/// upright box at `centre` with half-sizes `half`, and the largest error over the others,
/// from the run in `dir`.
fn error_away_from(dir: &Path, (centre, half): ([f64; 3], [f64; 3]), away: f64) -> (f64, f64) {
    let table = MetricsTable::read(dir);
    // The path's clock starts after the approach's move, when one is made.
    let lead = common::summary(dir)["metrics"]["approach"]["duration_s"]
        .as_f64()
        .unwrap_or(0.0);
    let (t, error) = (table.column("t"), table.column("error"));
    let goal: Vec<Vec<f64>> = ["goal_x", "goal_y", "goal_z"]
        .iter()
        .map(|c| table.column(c))
        .collect();
    let (mut sum, mut n, mut near) = (0.0, 0, 0.0f64);
    for i in (0..t.len()).filter(|&i| t[i] - lead >= 1.0) {
        let outside = |a: usize| ((goal[a][i] - centre[a]).abs() - half[a]).max(0.0);
        let d = (0..3).map(|a| outside(a).powi(2)).sum::<f64>().sqrt();
        match d > away {
            true => (sum, n) = (sum + error[i] * error[i], n + 1),
            false => near = near.max(error[i]),
        }
    }
    assert!(n > 100, "{n} ticks away from the box");
    ((sum / n as f64).sqrt(), near)
}

/// The circle file on `scene` (a path in the repository) with `plan` and with `--approach
/// detour`, into `dir/plan` and `dir/detour`, each judged on every tick by MuJoCo's own
/// collision and kept out of the obstacle; their summaries.
fn plan_and_detour(dir: &Path, scene: &str) -> (serde_json::Value, serde_json::Value) {
    let model = repo().join(scene);
    let circle = repo().join("trajectories/circle.toml");
    let traj = ["--traj", circle.to_str().unwrap()];
    let (judged_plan, plan) = run_and_judge(dir, &model, "plan", &traj);
    assert_kept_out("plan", &judged_plan, &plan);
    let detour_args = [&traj[..], &["--approach", "detour"]].concat();
    let (judged, detour) = run_and_judge(dir, &model, "detour", &detour_args);
    assert_kept_out("detour", &judged, &detour);
    (plan, detour)
}

/// tests/models/ur5e_box.xml's box: its centre and half-sizes (m).
const BOX: ([f64; 3], [f64; 3]) = ([0.5, -0.1, 0.5], [0.02, 0.02, 0.02]);

/// A 4 cm box on the circle file's path (tests/models/ur5e_box.xml). `plan` holds the arm at
/// the margin behind it until the goal has gone past; `--approach detour` plans the path
/// around it before the run, from the branch whose way past the box leaves the path least,
/// and tracks that: the simulated arm, judged by MuJoCo's own collision on every tick, stays
/// out; it is held back at the margin for almost no time; more than 10 cm from the box it
/// tracks within 1 mm RMS, and wherever the plan keeps to the path far closer than `plan`;
/// and the plan's report says how far and how long it leaves the path.
#[test]
fn a_detour_goes_around_a_box_on_the_path_that_plan_is_held_behind() {
    let dir = workdir();
    let (plan, detour) = plan_and_detour(dir.path(), "tests/models/ur5e_box.xml");
    let (p, d) = (&plan["metrics"], &detour["metrics"]);
    assert!(p["approach"]["detour"].is_null(), "{}", p["approach"]);
    let report = &d["approach"]["detour"];
    assert_eq!(d["approach"]["mode"], "detour");
    // Held at the box for over a second with plan; hardly at all with the detour.
    let held = |m: &serde_json::Value| m["blocked_s"].as_f64().unwrap();
    assert!(held(p) > 0.5, "plan held {} s", held(p));
    assert!(held(d) < 0.1 * held(p), "detour held {} s", held(d));
    // Tracking: over the run, away from the box, and where the plan keeps to the path.
    let rms = |m: &serde_json::Value| m["rms_error_after_1s"].as_f64().unwrap();
    assert!(rms(d) < 0.6 * rms(p), "RMS {} against {}", rms(d), rms(p));
    let (far_plan, near_plan) = error_away_from(&dir.path().join("plan"), BOX, 0.1);
    let (far, near) = error_away_from(&dir.path().join("detour"), BOX, 0.1);
    eprintln!(
        "more than 10 cm from the box: RMS {:.1} mm (plan {:.1} mm); nearer, worst {:.1} mm (plan {:.1} mm)",
        far * 1e3,
        far_plan * 1e3,
        near * 1e3,
        near_plan * 1e3
    );
    assert!(far < 1e-3 && far < 0.7 * far_plan, "away from the box");
    assert!(near < 0.8 * near_plan, "near the box");
    let clear = d["rms_error_clear_after_1s"].as_f64().unwrap();
    assert!(
        clear < 1e-3,
        "on the plan's path: {:.3} mm RMS",
        clear * 1e3
    );
    // The plan's own account: it leaves the path around the box, within reason, and its
    // clearance on the kinematics is what the arm kept.
    let deviation = report["max_deviation"].as_f64().unwrap();
    assert!((0.02..0.15).contains(&deviation), "{report}");
    let (from, until) = (
        report["off_path_from"].as_f64(),
        report["off_path_until"].as_f64(),
    );
    assert!(from.unwrap() < until.unwrap(), "{report}");
    assert!(report["clearance"].as_f64().unwrap() >= MARGIN, "{report}");
    assert!(report["plan_s"].as_f64().unwrap() > 0.0, "{report}");
    // The start pose's branch brings the forearm and the wrists near the box far from it
    // too; the plan starts on another of the path's branches, moved to first, and is back on
    // the path by the end.
    let approach = &d["approach"];
    assert!(approach["branch_start"].is_array(), "{approach}");
    assert!(approach["duration_s"].as_f64().unwrap() > 0.0, "{approach}");
    assert_eq!(d["status"], "reached", "{d}");
}

/// tests/models/ur5e_bar.xml's bar: its centre and half-sizes (m).
const BAR: ([f64; 3], [f64; 3]) = ([0.5, -0.1, 0.5], [0.01, 0.08, 0.01]);

/// A bar across the circle file's path (tests/models/ur5e_bar.xml), which the arm gets past
/// only over or under: the detour leaves the path more than the bar is thick, the simulated
/// arm stays out of it on every tick (MuJoCo's own collision), and it is held back and off the
/// path for less of the run than with `plan`.
#[test]
fn a_detour_goes_past_a_bar_across_the_path_over_or_under_it() {
    let dir = workdir();
    let (plan, detour) = plan_and_detour(dir.path(), "tests/models/ur5e_bar.xml");
    let (p, d) = (&plan["metrics"], &detour["metrics"]);
    let report = &d["approach"]["detour"];
    let deviation = report["max_deviation"].as_f64().unwrap();
    assert!(deviation > 2.0 * BAR.1[2] + MARGIN, "{report}");
    let held = |m: &serde_json::Value| m["blocked_s"].as_f64().unwrap();
    assert!(
        held(p) > 1.0 && held(d) < 0.05,
        "held {} s against {} s",
        held(d),
        held(p)
    );
    let rms = |m: &serde_json::Value| m["rms_error_after_1s"].as_f64().unwrap();
    assert!(rms(d) < 0.5 * rms(p), "RMS {} against {}", rms(d), rms(p));
    let (far_plan, _) = error_away_from(&dir.path().join("plan"), BAR, 0.1);
    let (far, _) = error_away_from(&dir.path().join("detour"), BAR, 0.1);
    assert!(
        far < 3e-3 && far < 0.2 * far_plan,
        "away from the bar: {far} against {far_plan}"
    );
    let clear = d["rms_error_clear_after_1s"].as_f64().unwrap();
    assert!(
        clear < 2e-3,
        "on the plan's path: {:.3} mm RMS",
        clear * 1e3
    );
}

/// A detour is planned only where something is in the way of a moving path, before the run
/// or during it: the circle in free space and a fixed goal inside the post run with
/// `--approach detour` exactly as with `plan`, tick for tick.
#[test]
fn a_detour_is_planned_only_where_the_world_is_in_the_way_of_a_moving_path() {
    let dir = workdir();
    let post = write(
        dir.path(),
        "post.toml",
        "start = [4.712389, -1.570796, 1.570796, 4.712389, 4.712389, 0.0]\n\
         duration = 1.0\n[path]\nkind = \"fixed\"\nposition = [0.5, -0.1, 0.5]\n",
    );
    let obstacle = repo().join("tests/models/ur5e_obstacle.xml");
    let cases: [(&str, Vec<&str>); 2] = [
        ("free", vec!["--traj", "circle", "--duration", "1"]),
        (
            "post",
            vec![
                "--model",
                obstacle.to_str().unwrap(),
                "--traj",
                post.to_str().unwrap(),
            ],
        ),
    ];
    for (name, args) in cases {
        let mut tables = Vec::new();
        for approach in ["plan", "detour"] {
            let out = format!("{name}-{approach}");
            let all = [
                &args[..],
                &[
                    "--approach",
                    approach,
                    "--no-render",
                    "--no-report",
                    "--out",
                    &out,
                ],
            ]
            .concat();
            let run = simrun(dir.path(), &all);
            assert_success(&run, &out);
            let s = summary(&dir.path().join(&out));
            assert!(s["metrics"]["approach"]["detour"].is_null(), "{name}: {s}");
            // A fixed goal held at the post is not planned again during the run either.
            assert!(s["metrics"]["approach"]["replans"].is_null(), "{name}: {s}");
            tables.push(std::fs::read(dir.path().join(&out).join("metrics.csv")).unwrap());
        }
        assert!(tables[0] == tables[1], "{name}: metrics.csv differs");
    }
}

/// The built-in circle kept where it is written (`--place none`) past the box, on the
/// attachment site from the `home` keyframe, as mink's comparison runs it
/// (`examples/mink_obstacle.py`): `--approach detour` leaves the path only near the box, the
/// simulated arm judged by MuJoCo's own collision stays out, and more than 10 cm from the
/// box it tracks within 1 mm RMS, where `plan`, held behind the box, is centimetres off.
#[test]
fn from_home_a_detour_keeps_to_the_path_away_from_the_box() {
    let dir = workdir();
    let model = repo().join("tests/models/ur5e_box.xml");
    let base = [
        "--traj",
        "circle",
        "--place",
        "none",
        "--site",
        "attachment_site",
    ];
    let mut far = Vec::new();
    for approach in ["plan", "detour"] {
        let args = [&base[..], &["--approach", approach]].concat();
        let (judged, s) = run_and_judge(dir.path(), &model, approach, &args);
        assert_kept_out(approach, &judged, &s);
        let (rms, near) = error_away_from(&dir.path().join(approach), BOX, 0.1);
        eprintln!(
            "{approach}: more than 10 cm from the box {:.2} mm RMS, nearer worst {:.1} mm",
            rms * 1e3,
            near * 1e3
        );
        far.push(rms);
    }
    assert!(
        far[0] > 0.01,
        "plan, held behind the box: {:.2} mm",
        far[0] * 1e3
    );
    assert!(
        far[1] <= 1e-3,
        "detour: {:.2} mm RMS away from the box",
        far[1] * 1e3
    );
}

/// On models/two_ur5e.xml the left hand's circle passes through where the right hand
/// stands at home (tests/trajectories/left_through_right.toml). `--approach detour` plans
/// the way around the right arm; where the simulated left arm is still held at the margin
/// during the run, the rest of the path is planned again from where it is, and the arm is
/// free again within a few hundredths of a second. MuJoCo's own collision judges the whole
/// state of every tick, the right arm's (which the run does not drive) included.
#[test]
fn past_the_other_arm_a_held_detour_plans_again_and_gets_free() {
    use simrun::kin::EndEffector;
    use simrun::sim::{simulate, ApproachMode, LoopParams};
    use simrun::traj::Trajectory;
    let path = repo().join("models/two_ur5e.xml");
    let model = Model::from_xml_path(&path).expect("the scene loads");
    let file = repo().join("tests/trajectories/left_through_right.toml");
    let traj = Trajectory::find(file.to_str().unwrap()).expect("the file");
    let ee = EndEffector::find(&model, "left/wrist_3_link", Some("left/attachment_site"))
        .expect("the left hand");
    let start = model.key_qpos(model.key("home").expect("home"));
    let params = LoopParams {
        approach: ApproachMode::Detour,
        duration: 4.0,
        ..LoopParams::default()
    };
    let run = simulate(&model, &traj, ee, &start, &params).expect("the run");
    let rows: Vec<(f64, Vec<f64>)> = (run.ticks.iter()).map(|k| (k.t, k.qpos.clone())).collect();
    assert_eq!(rows[0].1.len(), model.nq(), "the whole state is logged");
    let judged = judge_states(&path, &rows);
    let m = &run.metrics;
    let reported = serde_json::json!({"metrics": {
        "closest_pair": m.closest_pair,
        "closest_pairs": m.closest_pairs,
    }});
    assert_kept_out("two arms", &judged, &reported);
    // The right arm is what the left comes near.
    assert!(
        (m.closest_pairs.iter()).any(|p| p.bodies.iter().any(|b| b.starts_with("right/"))),
        "{:?}",
        m.closest_pairs
    );
    let approach = &m.approach;
    assert!(approach.detour.is_some(), "{approach:?}");
    // Held at the margin during the run, planned again from there, and free again soon.
    let replans = &approach.replans;
    assert!(!replans.is_empty(), "{approach:?}");
    for r in replans {
        assert!(r.at_s > 0.0 && r.at_s < 4.0, "{r:?}");
        assert!(r.held_by.iter().all(|g| !g.is_empty()), "{r:?}");
    }
    assert!(
        replans.iter().any(|r| r.detour.is_some()),
        "no plan was found: {replans:?}"
    );
    assert!(
        m.blocked_s < 0.1,
        "held {} s ({:?})",
        m.blocked_s,
        m.blocked_time
    );
    for b in &m.blocked_time {
        assert!(b.seconds < 0.06, "{b:?}");
    }
    let rms = m.rms_error_clear_after_1s.expect("clear ticks");
    assert!(rms < 1e-3, "{:.2} mm RMS where clear", rms * 1e3);
    // The same run from the command line says so in summary.json and the report.
    let dir = workdir();
    let args = [
        "--model",
        path.to_str().unwrap(),
        "--traj",
        file.to_str().unwrap(),
        "--site",
        "left/attachment_site",
        "--body",
        "left/wrist_3_link",
        "--approach",
        "detour",
        "--no-render",
        "--out",
        "two",
    ];
    let cli = simrun(dir.path(), &args);
    assert_success(&cli, "two arms");
    let out = dir.path().join("two");
    let listed = summary(&out)["metrics"]["approach"]["replans"].clone();
    let listed = listed.as_array().expect("replans listed");
    assert_eq!(listed.len(), replans.len(), "{listed:?}");
    assert_eq!(listed[0]["held_by"][0], replans[0].held_by[0].as_str());
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        report.contains(&format!("planned again {} time", replans.len())),
        "the report's approach row"
    );
}
