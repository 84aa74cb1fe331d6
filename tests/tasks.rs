//! Several end effectors at once: the tasks of a trajectory file are terms of one
//! cost over the union of their chains, and the pairs between the chains are kept apart like
//! any other. Scenes of our own: `models/two_ur5e.xml` and `tests/models/torso_two_arms.xml`.

use crate::common;

use nalgebra::DMatrix;
use simrun::ik::{Kinematics, Pose, TaskRows};
use simrun::kin::{ArmKinematics, EndEffector};
use simrun::mj::{Data, GeomId, Model};
use simrun::sim::{simulate, LoopParams, SimResult, Status};
use simrun::traj::Trajectory;

fn two_ur5e() -> Model {
    Model::from_xml_path(&common::repo().join("models/two_ur5e.xml")).expect("the scene loads")
}

fn torso() -> Model {
    Model::from_xml_path(&common::repo().join("tests/models/torso_two_arms.xml"))
        .expect("the torso model loads")
}

fn trajectory(name: &str) -> Trajectory {
    Trajectory::from_file(&common::repo().join("trajectories").join(name)).expect("it parses")
}

/// A run of `traj`'s tasks from the model's home keyframe.
fn run(model: &Model, traj: &Trajectory) -> SimResult {
    let start = model.key_qpos(model.key("home").expect("a home keyframe"));
    let first = EndEffector::of_tasks(model, traj, None).expect("the tasks' frames")[0];
    simulate(model, traj, first, &start, &LoopParams::default()).expect("the run completes")
}

/// The deepest overlap (m, ≥ 0) between geoms other than the floor, by MuJoCo's own collision
/// detection, over every logged tick's joint positions.
fn deepest_overlap(model: &Model, result: &SimResult, joints: &[usize]) -> f64 {
    let floor = (0..model.ngeom())
        .map(GeomId)
        .find(|g| model.geom_name(*g) == "floor");
    let mut data = Data::new(model);
    data.qpos_mut()
        .copy_from_slice(&model.key_qpos(model.key("home").unwrap()));
    let mut deepest = 0.0f64;
    for tick in &result.ticks {
        for (&adr, &q) in joints.iter().zip(&tick.q) {
            data.qpos_mut()[adr] = q;
        }
        data.collide();
        for c in data
            .contacts()
            .filter(|c| floor.is_none_or(|f| !c.geoms.contains(&f)))
        {
            deepest = deepest.max(-c.distance);
        }
    }
    deepest
}

#[test]
fn two_arms_each_track_their_own_circle_in_one_solve() {
    let model = two_ur5e();
    let traj = trajectory("two_circles.toml");
    assert_eq!(traj.tasks.len(), 2);
    let result = run(&model, &traj);
    let m = &result.metrics;
    assert_eq!(m.tasks.len(), 2, "one figure set per task");
    for task in &m.tasks {
        let rms = task.metrics.rms_error_after_1s.unwrap();
        eprintln!(
            "two circles: {} RMS after 1 s {:.4} mm",
            task.name,
            rms * 1e3
        );
        assert!(rms <= 1e-4, "{}: RMS {:.4} mm", task.name, rms * 1e3);
        assert_eq!(task.metrics.status, Status::Reached, "{}", task.name);
    }
    assert_eq!(m.tasks[0].name, "left/attachment_site");
    assert!(m.tasks[1].end_effector.contains("right/wrist_3_link"));
    // The top-level figures are the worst task's at each tick: never better than any task's.
    let worst = m
        .tasks
        .iter()
        .map(|t| t.metrics.max_error_after_1s.unwrap());
    assert_eq!(m.max_error_after_1s.unwrap(), worst.fold(0.0, f64::max));
    // Both arms moved: twelve joints, each arm's own by about its circle.
    let (first, last) = (&result.ticks[0], result.ticks.last().unwrap());
    assert_eq!(first.q.len(), 12);
    assert_eq!(first.tasks.len(), 2);
    for (arm, joints) in [("left", 0..6), ("right", 6..12)] {
        let moved: f64 = joints
            .clone()
            .map(|k| (result.ticks[500].q[k] - first.q[k]).abs())
            .sum();
        assert!(moved > 0.05, "the {arm} arm moved {moved} rad");
    }
    for task in &last.tasks {
        assert!(task.error <= 1e-4, "final error {}", task.error);
    }
}

#[test]
fn two_hands_sent_to_one_point_stop_at_the_margin_and_the_status_names_the_pair() {
    let model = two_ur5e();
    let traj = trajectory("hands_meet.toml");
    let result = run(&model, &traj);
    let m = &result.metrics;
    assert_eq!(m.status, Status::Blocked, "{:?}", m.status);
    let pair = m.blocked_by.as_ref().expect("the blocking pair");
    let sides: Vec<&str> = pair
        .bodies
        .iter()
        .map(|b| &b[..b.find('/').unwrap()])
        .collect();
    assert!(
        sides.contains(&"left") && sides.contains(&"right"),
        "a pair between the arms blocked them: {:?}",
        pair.bodies
    );
    let margin = LoopParams::default().avoidance.unwrap().margin;
    assert!(
        (pair.distance - margin).abs() < 1e-3,
        "held at the margin: {}",
        pair.distance
    );
    for task in &m.tasks {
        assert_eq!(task.metrics.status, Status::Blocked, "{}", task.name);
        assert!(
            task.metrics.final_error > 0.01,
            "{} cannot be there",
            task.name
        );
    }
    let bodies: Vec<_> = EndEffector::of_tasks(&model, &traj, None)
        .unwrap()
        .iter()
        .map(|e| e.body(&model))
        .collect();
    let joints: Vec<usize> = simrun::drive::arm_tree(&model, &bodies)
        .unwrap()
        .iter()
        .flat_map(|b| b.joints.iter().map(|j| j.qpos_adr))
        .collect();
    let deepest = deepest_overlap(&model, &result, &joints);
    eprintln!(
        "hands sent to one point: blocked by {:?} at {:.2} mm, deepest overlap {:.3} mm",
        pair.bodies,
        pair.distance * 1e3,
        deepest * 1e3
    );
    assert!(
        deepest <= 1e-3,
        "the hands overlap by {:.2} mm",
        deepest * 1e3
    );
}

/// The torso's waist moves both hands: the tree lists it once, both tasks' Jacobians have its
/// column, and the stacked kinematics agree with MuJoCo's and with finite differences.
#[test]
fn a_shared_waist_is_one_joint_of_both_tasks_and_the_stacked_kinematics_are_exact() {
    let model = torso();
    let ees = [
        EndEffector::find(&model, "", Some("l_tip")).unwrap(),
        EndEffector::find(&model, "", Some("r_tip")).unwrap(),
    ];
    let mut kin = ArmKinematics::tasks(&model, &ees).unwrap();
    assert_eq!(kin.joints(), 9, "the waist once, four joints per arm");
    let q = [0.3, 0.5, 0.1, 0.8, 0.2, 0.2, -0.4, 1.1, -0.3];
    let tasks = [TaskRows::one(true), TaskRows::one(false)];
    let mut jac = DMatrix::zeros(9, 9);
    let mut poses = [Pose::default(); 2];
    kin.evaluate_tasks(&q, &tasks, &mut jac, &mut poses);
    // Against MuJoCo's forward kinematics (the model's joints are the tree's, in order).
    let mut data = Data::new(&model);
    data.qpos_mut().copy_from_slice(&q);
    data.kinematics();
    for (e, pose) in ees.iter().zip(&poses) {
        let mj = e.pose(&data);
        assert!((mj.position - pose.position).norm() < 1e-12);
        assert!(mj.orientation.angle_to(&pose.orientation) < 1e-9);
    }
    // Against central differences of the poses; a joint of one arm moves only its hand.
    let h = 1e-6;
    for k in 0..9 {
        let (mut a, mut b) = (q, q);
        a[k] += h;
        b[k] -= h;
        let mut pa = [Pose::default(); 2];
        let mut pb = [Pose::default(); 2];
        let mut scratch = DMatrix::zeros(9, 9);
        kin.evaluate_tasks(&a, &tasks, &mut scratch, &mut pa);
        kin.evaluate_tasks(&b, &tasks, &mut scratch, &mut pb);
        let left = (pa[0].position - pb[0].position) / (2.0 * h);
        let right = (pa[1].position - pb[1].position) / (2.0 * h);
        let spin = (pb[0].orientation.inverse() * pa[0].orientation).scaled_axis() / (2.0 * h);
        let spin = pb[0].orientation * spin;
        for r in 0..3 {
            assert!((jac[(r, k)] - left[r]).abs() < 1e-6, "left row {r} col {k}");
            assert!(
                (jac[(3 + r, k)] - spin[r]).abs() < 1e-6,
                "left rot {r} col {k}"
            );
            assert!(
                (jac[(6 + r, k)] - right[r]).abs() < 1e-6,
                "right row {r} col {k}"
            );
        }
        let own = match k {
            0 => "both",
            1..=4 => "left",
            _ => "right",
        };
        let moves = |rows: std::ops::Range<usize>| rows.into_iter().any(|r| jac[(r, k)] != 0.0);
        assert_eq!(moves(0..3), own != "right", "joint {k} and the left hand");
        assert_eq!(moves(6..9), own != "left", "joint {k} and the right hand");
    }
}

/// A circle for the left hand and a fixed goal for the right: the waist that turns the
/// circle's hand must not carry the other away, so both tasks hold in one solve; the same
/// with torque motors on every joint instead of position servos.
#[test]
fn on_a_torso_one_hand_circles_while_the_other_holds_still() {
    let servos =
        std::fs::read_to_string(common::repo().join("tests/models/torso_two_arms.xml")).unwrap();
    let motors = servos
        .replace(
            "<general name=",
            "<motor ctrllimited=\"true\" ctrlrange=\"-150 150\" name=",
        )
        .replace("ctrl=\"0.1  0.4 0.2 0.9 0  0.4 -0.2 0.9 0\"", "");
    assert!(motors.contains("<motor"), "the motor variant");
    for (actuators, xml) in [("servos", servos), ("motors", motors)] {
        let model = Model::from_xml_string(&xml, "torso.xml").expect("it loads");
        let hand = model.site("l_tip").map(|s| model.site_body(s)).unwrap();
        let drives = simrun::drive::arm_drives(&model, hand).unwrap();
        assert!(
            drives
                .iter()
                .all(|d| d.motor_gain.is_some() == (actuators == "motors")),
            "{actuators}"
        );
        one_hand_circles_while_the_other_holds_still(&model, actuators);
    }
}

fn one_hand_circles_while_the_other_holds_still(model: &Model, actuators: &str) {
    let text = r#"
duration = 3.0
[[task]]
site = "l_tip"
[task.path]
kind = "circle"
center = [0.22252482, 0.36226445, 0.38614079]
radius = 0.04
frequency = 0.5
[[task]]
site = "r_tip"
weight = 2.0
[task.path]
kind = "fixed"
position = [0.32926264, -0.30288765, 0.38614079]
"#;
    let traj = Trajectory::parse(text, "torso", "test").unwrap();
    assert_eq!(traj.tasks[1].weight, 2.0);
    let result = run(model, &traj);
    for task in &result.metrics.tasks {
        let rms = task.metrics.rms_error_after_1s.unwrap();
        eprintln!(
            "torso ({actuators}): {} RMS after 1 s {:.4} mm",
            task.name,
            rms * 1e3
        );
        assert!(
            rms <= 1e-4,
            "{actuators}, {}: RMS {:.4} mm",
            task.name,
            rms * 1e3
        );
    }
    let waist: Vec<f64> = result.ticks.iter().map(|t| t.q[0]).collect();
    let swing = waist.iter().cloned().fold(f64::MIN, f64::max)
        - waist.iter().cloned().fold(f64::MAX, f64::min);
    eprintln!("torso ({actuators}): the waist swings {swing:.4} rad");
    assert!(swing > 1e-3, "the shared waist takes part: {swing} rad");
}

/// A relative task: the right hand held at its offset from the left while the left circles,
/// so both move and the offset stays.
#[test]
fn a_relative_task_holds_the_offset_while_both_hands_move() {
    let model = two_ur5e();
    let traj = trajectory("hands_in_step.toml");
    assert!(traj.tasks[1].relative_to().is_some());
    let result = run(&model, &traj);
    let held = &result.metrics.tasks[1];
    assert!(held
        .end_effector
        .contains("relative to site left/attachment_site"));
    // The offset over the whole run, from the logged end effectors.
    let offset = nalgebra::Vector3::new(0.0, -0.7, 0.0);
    let worst = (result.ticks.iter())
        .map(|t| (t.tasks[1].ee - t.tasks[0].ee - offset).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "relative task: offset held to {:.4} mm at worst, {:.4} mm RMS after 1 s",
        worst * 1e3,
        held.metrics.rms_error_after_1s.unwrap() * 1e3
    );
    assert!(worst <= 5e-4, "offset off by {:.3} mm", worst * 1e3);
    assert_eq!(held.metrics.status, Status::Reached);
    // Both hands moved: the right one along the left one's circle (0.16 m across).
    let span = |k: usize| {
        let ys = result.ticks.iter().map(|t| t.tasks[k].ee.y);
        ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min)
    };
    assert!(span(0) > 0.15 && span(1) > 0.15, "{} {}", span(0), span(1));

    // With the orientation too: the right hand keeps the turn it has from the left at home,
    // while the left hand's own orientation is free.
    let start = model.key_qpos(model.key("home").unwrap());
    let mut data = Data::new(&model);
    data.qpos_mut().copy_from_slice(&start);
    data.kinematics();
    let [left, right] = [0, 1].map(|i| EndEffector::of_tasks(&model, &traj, None).unwrap()[i]);
    let turn = left.pose(&data).orientation.inverse() * right.pose(&data).orientation;
    let text = std::fs::read_to_string(common::repo().join("trajectories/hands_in_step.toml"))
        .unwrap()
        .replace(
            "offset = [0.0, -0.7, 0.0]",
            &format!(
                "offset = [0.0, -0.7, 0.0]\norientation = [{}, {}, {}, {}]",
                turn.w, turn.i, turn.j, turn.k
            ),
        );
    let posed = Trajectory::parse(&text, "posed", "test").unwrap();
    assert!(posed.tasks[1].orientation.is_some());
    let result = run(&model, &posed);
    let held = &result.metrics.tasks[1].metrics;
    let rot = held.rms_rot_error_after_1s.unwrap();
    eprintln!(
        "relative pose task: {:.4} mm, {:.4} mrad RMS after 1 s",
        held.rms_error_after_1s.unwrap() * 1e3,
        rot * 1e3
    );
    assert!(held.rms_error_after_1s.unwrap() <= 5e-4 && rot <= 1e-3);
    assert_eq!(held.status, Status::Reached);
}

#[test]
fn task_files_that_are_wrong_are_one_line_errors_at_their_line() {
    let cases = [
        (
            "[path]\nkind = \"fixed\"\nposition = [0.1, 0, 0.3]\n[[task]]\nsite = \"a\"\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\n",
            "not both",
        ),
        (
            "[[task]]\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\n",
            "site = \"…\" or body = \"…\"",
        ),
        (
            "[[task]]\nsite = \"a\"\nbody = \"b\"\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\n",
            "not both",
        ),
        (
            "[[task]]\nsite = \"a\"\nweight = 0\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\n",
            "weight",
        ),
        ("duration = 2.0\n", "missing [path]"),
        (
            "[path]\nkind = \"relative\"\nframe = \"a\"\noffset = [0, 0, 0]\n",
            "belongs to a [[task]]",
        ),
        (
            "[[task]]\nsite = \"a\"\n[task.path]\nkind = \"relative\"\nframe = \"b\"\n",
            "needs `frame`",
        ),
        (
            "[[task]]\nsite = \"a\"\n[task.path]\nkind = \"relative\"\nframe = \"b\"\noffset = [0, 0, 0]\nradius = 1\n",
            "radius does not apply",
        ),
        (
            "[[task]]\nsite = \"a\"\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\noffset = [0, 0, 0]\n",
            "offset does not apply",
        ),
    ];
    for (text, expected) in cases {
        let e = Trajectory::parse(text, "t", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(expected), "{text:?}: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
    // The frames are checked against the model: unknown, and named twice.
    let model = torso();
    let unknown =
        "[[task]]\nsite = \"nowhere\"\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\n";
    let e = EndEffector::of_tasks(&model, &Trajectory::parse(unknown, "t", "t").unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nowhere") && e.contains("l_tip"), "{e}");
    let twice = "[[task]]\nsite = \"l_tip\"\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\n[[task]]\nsite = \"l_tip\"\n[task.path]\nkind = \"fixed\"\nposition = [0, 0, 0]\n";
    let e = EndEffector::of_tasks(&model, &Trajectory::parse(twice, "t", "t").unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("two tasks for site l_tip"), "{e}");
}

/// The command line: summary.json's `tasks`, metrics.csv's column groups, every goal drawn.
#[test]
fn the_two_arm_run_writes_each_tasks_figures_and_columns() {
    let dir = common::workdir();
    let model = common::repo().join("models/two_ur5e.xml");
    let traj = common::repo().join("trajectories/two_circles.toml");
    let out = common::simrun(
        dir.path(),
        &[
            "--model",
            model.to_str().unwrap(),
            "--traj",
            traj.to_str().unwrap(),
            "--duration",
            "1.5",
            "--size",
            "160x120",
            "--out",
            "two",
        ],
    );
    common::assert_success(&out, "two-arm run");
    let summary: serde_json::Value = common::summary(&dir.path().join("two"));
    let tasks = summary["tasks"].as_array().expect("tasks in summary.json");
    assert_eq!(tasks.len(), 2);
    assert_eq!(tasks[1]["name"], "right/attachment_site");
    assert_eq!(tasks[0]["metrics"]["status"], "reached");
    let csv = std::fs::read_to_string(dir.path().join("two/metrics.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for column in ["task0_ee_x", "task0_error", "task1_goal_z", "task1_error"] {
        assert!(header.contains(&column), "{column} in {header:?}");
    }
    assert_eq!(
        std::fs::read_dir(dir.path().join("two/frames"))
            .unwrap()
            .count(),
        90
    );
    let report = std::fs::read_to_string(dir.path().join("two/report.html")).unwrap();
    assert!(report.contains("<h3>Tasks</h3>"), "the report's task table");
    assert!(report.contains("right/attachment_site"));
    // The flags that steer one end effector do not apply to a task file.
    for flag in [["--site", "x"], ["--goal", "0.4,0,0.4"]] {
        let out = common::simrun(
            dir.path(),
            &[
                "--model",
                model.to_str().unwrap(),
                "--traj",
                traj.to_str().unwrap(),
                flag[0],
                flag[1],
                "--out",
                "refused",
            ],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(flag[0]) && stderr.lines().count() == 1,
            "{stderr}"
        );
        assert!(!dir.path().join("refused").exists());
    }
}

/// A sweep of a task file ranks its cells by the worst task, and refuses to mix trajectories
/// that steer other end effectors.
#[test]
fn a_sweep_of_a_task_file_runs_and_mixing_end_effectors_is_refused() {
    let dir = common::workdir();
    let model = common::repo().join("models/two_ur5e.xml");
    let traj = common::repo().join("trajectories/two_circles.toml");
    let (model, traj) = (model.to_str().unwrap(), traj.to_str().unwrap());
    let out = common::simrun(
        dir.path(),
        &[
            "sweep",
            "--model",
            model,
            "--traj",
            traj,
            "--damping",
            "0.05,0.5",
            "--duration",
            "1.5",
            "--no-report",
            "--out",
            "sw",
        ],
    );
    common::assert_success(&out, "sweep of a task file");
    let rows = common::sweep_results(&dir.path().join("sw"));
    assert_eq!(rows.len(), 2);
    for row in &rows {
        let rms = row["rms_error_after_1s"].as_f64().expect("an RMS per cell");
        assert!(rms < 1e-4, "{row}");
    }
    let mixed = format!("{traj},circle");
    let out = common::simrun(
        dir.path(),
        &[
            "sweep", "--model", model, "--traj", &mixed, "--out", "mixed",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("steers other end effectors") && stderr.lines().count() == 1,
        "{stderr}"
    );
}

/// Two tasks on one chain, one tip an ancestor of the other (the flange and the elbow of the
/// 7-DoF test arm): the tree is the chain once, and the stacked Jacobian matches central
/// differences.
#[test]
fn nested_tasks_on_one_chain_share_it_and_their_jacobians_are_exact() {
    let model =
        Model::from_xml_path(&common::repo().join("tests/models/arm7.xml")).expect("it loads");
    let ees = [
        EndEffector::find(&model, "", Some("flange")).unwrap(),
        EndEffector::find(&model, "link4", None).unwrap(),
    ];
    let mut kin = ArmKinematics::tasks(&model, &ees).unwrap();
    assert_eq!(kin.joints(), 7);
    let q = [0.2, 0.5, -0.3, -1.2, 0.4, 0.8, 0.1];
    let tasks = [TaskRows::one(false), TaskRows::one(false)];
    let mut jac = DMatrix::zeros(6, 7);
    let mut poses = [Pose::default(); 2];
    kin.evaluate_tasks(&q, &tasks, &mut jac, &mut poses);
    let h = 1e-6;
    for k in 0..7 {
        let (mut a, mut b) = (q, q);
        a[k] += h;
        b[k] -= h;
        let (mut pa, mut pb) = ([Pose::default(); 2], [Pose::default(); 2]);
        let mut scratch = DMatrix::zeros(6, 7);
        kin.evaluate_tasks(&a, &tasks, &mut scratch, &mut pa);
        kin.evaluate_tasks(&b, &tasks, &mut scratch, &mut pb);
        for task in 0..2 {
            let d = (pa[task].position - pb[task].position) / (2.0 * h);
            for r in 0..3 {
                let j = jac[(3 * task + r, k)];
                assert!(
                    (j - d[r]).abs() < 1e-6,
                    "task {task} row {r} col {k}: {j} vs {}",
                    d[r]
                );
            }
        }
    }
}

/// A relative task with an orientation: its pose is `p − p_b` and `R_b⁻¹R`, and its rows,
/// `J − J_b` and `R_bᵀ(ω − ω_b)`, match central differences of that pose.
#[test]
fn a_relative_pose_tasks_rows_are_exact() {
    let model = torso();
    let ee = EndEffector::find(&model, "", Some("l_tip")).unwrap();
    let base = EndEffector::find(&model, "", Some("r_tip")).unwrap();
    let mut kin = ArmKinematics::relative(&model, &[ee], &[Some(base)]).unwrap();
    assert_eq!(kin.joints(), 9, "both hands' chains");
    let q = [0.3, 0.5, 0.1, 0.8, 0.2, 0.2, -0.4, 1.1, -0.3];
    let tasks = [TaskRows::one(true)];
    let mut jac = DMatrix::zeros(6, 9);
    let mut pose = [Pose::default()];
    kin.evaluate_tasks(&q, &tasks, &mut jac, &mut pose);
    let mut data = Data::new(&model);
    data.qpos_mut().copy_from_slice(&q);
    data.kinematics();
    let (a, b) = (ee.pose(&data), base.pose(&data));
    assert!((pose[0].position - (a.position - b.position)).norm() < 1e-12);
    let relative = b.orientation.inverse() * a.orientation;
    assert!(pose[0].orientation.angle_to(&relative) < 1e-9);
    let h = 1e-6;
    for k in 0..9 {
        let (mut qa, mut qb) = (q, q);
        qa[k] += h;
        qb[k] -= h;
        let (mut pa, mut pb) = ([Pose::default()], [Pose::default()]);
        let mut scratch = DMatrix::zeros(6, 9);
        kin.evaluate_tasks(&qa, &tasks, &mut scratch, &mut pa);
        kin.evaluate_tasks(&qb, &tasks, &mut scratch, &mut pb);
        let linear = (pa[0].position - pb[0].position) / (2.0 * h);
        let spin = (pa[0].orientation * pb[0].orientation.inverse()).scaled_axis() / (2.0 * h);
        for r in 0..3 {
            assert!((jac[(r, k)] - linear[r]).abs() < 1e-6, "row {r} col {k}");
            assert!(
                (jac[(3 + r, k)] - spin[r]).abs() < 1e-6,
                "rot row {r} col {k}"
            );
        }
    }
}

/// A relative task whose frame is fixed in the world, or moves rigidly with the task's own
/// end effector, is refused in one line with exit code 2 (the first panicked, the second
/// sat 200 mm off for ever), on the built-in arm and on the two-arm scene.
#[test]
fn a_relative_task_on_the_world_or_on_its_own_rigid_body_is_refused_in_one_line() {
    let dir = common::workdir();
    let relative = |site: &str, frame: &str| {
        format!(
            "duration = 1.0\n[[task]]\nsite = \"{site}\"\n[task.path]\nkind = \"relative\"\n\
             frame = \"{frame}\"\noffset = [0.0, 0.0, 0.3]\n"
        )
    };
    let scene = common::repo().join("models/two_ur5e.xml");
    let cases = [
        (
            None,
            relative("attachment_site", "world"),
            "fixed in the world",
        ),
        (
            Some(scene.to_str().unwrap()),
            relative("left/attachment_site", "world"),
            "fixed in the world",
        ),
        (
            Some(scene.to_str().unwrap()),
            relative("left/attachment_site", "left/wrist_3_link"),
            "moves rigidly with it",
        ),
    ];
    for (i, (model, text, expected)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("case{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let mut args = vec!["--traj", file.to_str().unwrap(), "--no-render", "--out"];
        let out = format!("out{i}");
        args.push(&out);
        if let Some(m) = model {
            args.extend(["--model", m]);
        }
        let run = common::simrun(dir.path(), &args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{text}: {stderr}");
        assert!(
            stderr.contains(expected) && stderr.trim().lines().count() == 1,
            "{text}: {stderr}"
        );
        assert!(!dir.path().join(&out).exists(), "nothing written: {out}");
    }
}

/// A list of tasks is judged as one task is: by one static solve of all of them at their
/// final goals. Tasks that cannot be met together are `unreachable`, named with the reason,
/// though each alone is within reach (both were `on_the_way` for ever).
#[test]
fn tasks_that_cannot_all_be_met_are_unreachable_and_named() {
    let model = two_ur5e();
    let apart = r#"
duration = 2.0
[[task]]
site = "left/attachment_site"
[task.path]
kind = "fixed"
position = [0.5, 0.6, 0.4]
[[task]]
body = "left/wrist_1_link"
[task.path]
kind = "fixed"
position = [0.2, 0.3, 0.6]
"#;
    let each_other = r#"
duration = 2.0
[[task]]
site = "right/attachment_site"
[task.path]
kind = "relative"
frame = "left/attachment_site"
offset = [0.0, 0.7, 0.0]
[[task]]
site = "left/attachment_site"
[task.path]
kind = "relative"
frame = "right/attachment_site"
offset = [0.0, -0.6, 0.0]
"#;
    for (text, names, off_mm) in [
        (
            apart,
            ["left/attachment_site", "left/wrist_1_link"],
            [135.7, 117.8],
        ),
        (
            each_other,
            ["right/attachment_site", "left/attachment_site"],
            [50.0, 50.0],
        ),
    ] {
        let traj = Trajectory::parse(text, "t", "test").unwrap();
        let result = run(&model, &traj);
        let m = &result.metrics;
        let why = (m.unreachable_because.as_ref())
            .map(ToString::to_string)
            .unwrap_or_default();
        eprintln!("{}: {why}", names.join(" + "));
        assert_eq!(m.status, Status::Unreachable, "{why}");
        assert!(
            why.contains(names[0])
                && why.contains(names[1])
                && why.contains("cannot be met together"),
            "{why}"
        );
        for (task, expected) in m.tasks.iter().zip(off_mm) {
            assert_eq!(task.metrics.status, Status::Unreachable, "{}", task.name);
            // The task's closest is the stacked solve's, near what the run itself ended at.
            assert!(
                (task.metrics.closest_distance * 1e3 - expected).abs() < 1.0,
                "{}: {} mm",
                task.name,
                task.metrics.closest_distance * 1e3
            );
        }
    }
    // Two tasks that can be met together are not: the two circles are tracked.
    let circles = run(&model, &trajectory("two_circles.toml"));
    assert_eq!(circles.metrics.status, Status::Reached);
    assert!(circles.metrics.unreachable_because.is_none());
}

/// Weights trade between tasks that share joints: a task on an arm of its own tracks exactly
/// as it would at weight 1, whatever its weight (at 1e-4 against 1 the left hand was 110 mm
/// off after 4 s); on a shared waist the ratio still counts. Weights outside [10⁻³, 10³] are
/// refused, saying what they trade.
#[test]
fn a_task_on_joints_of_its_own_tracks_as_alone_whatever_its_weight() {
    let model = two_ur5e();
    let with = |left: f64, right: f64| {
        format!(
            "duration = 1.5\n[[task]]\nsite = \"left/attachment_site\"\nweight = {left:e}\n\
             [task.path]\nkind = \"fixed\"\nposition = [0.45, 0.45, 0.35]\n\
             [[task]]\nsite = \"right/attachment_site\"\nweight = {right:e}\n\
             [task.path]\nkind = \"fixed\"\nposition = [0.45, -0.25, 0.35]\n"
        )
    };
    let traj = |text: &str| Trajectory::parse(text, "w", "test").unwrap();
    let even = run(&model, &traj(&with(1.0, 1.0)));
    let uneven = run(&model, &traj(&with(1e-3, 1e3)));
    assert_eq!(even.ticks.len(), uneven.ticks.len());
    for (a, b) in even.ticks.iter().zip(&uneven.ticks) {
        assert_eq!(a.q, b.q, "t = {}", a.t);
    }
    assert_eq!(uneven.metrics.status, Status::Reached);

    // On the torso both hands share the waist: their weights trade. Both goals sideways of
    // where the waist can hold both.
    let torso = torso();
    let shared = |left: f64| {
        format!(
            "duration = 1.0\n[[task]]\nsite = \"l_tip\"\nweight = {left:e}\n[task.path]\n\
             kind = \"fixed\"\nposition = [0.1, 0.45, 0.3]\n[[task]]\nsite = \"r_tip\"\n\
             [task.path]\nkind = \"fixed\"\nposition = [0.45, -0.1, 0.3]\n"
        )
    };
    let light = run(&torso, &traj(&shared(1e-2)));
    let heavy = run(&torso, &traj(&shared(1e2)));
    let left_error = |r: &SimResult| r.metrics.tasks[0].metrics.final_error;
    eprintln!(
        "torso, left hand's final error: {:.2} mm at weight 0.01, {:.2} mm at 100",
        left_error(&light) * 1e3,
        left_error(&heavy) * 1e3
    );
    assert!(
        left_error(&heavy) < left_error(&light),
        "the heavier task gets closer"
    );

    for (w, expected) in [("1e-300", "at least 0.001"), ("1e4", "at most 1000")] {
        let text = with(1.0, 1.0).replacen("weight = 1e0", &format!("weight = {w}"), 1);
        let e = Trajectory::parse(&text, "w", "w.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(expected) && e.contains("share joints") && !e.contains('\n'),
            "{e}"
        );
    }
}

/// A file of one relative task is described as what it is (summary.json's `tasks` with its
/// relative path, no body of the built-in arm, the report's tasks row) and is not planned as
/// a fixed goal at its offset (that printed a false "no branch …").
#[test]
fn one_relative_task_is_described_and_planned_as_relative() {
    let dir = common::workdir();
    let file = dir.path().join("held.toml");
    std::fs::write(
        &file,
        "duration = 1.5\n[[task]]\nsite = \"right/attachment_site\"\n[task.path]\n\
         kind = \"relative\"\nframe = \"left/attachment_site\"\noffset = [0.0, -0.5, 0.0]\n",
    )
    .unwrap();
    let model = common::repo().join("models/two_ur5e.xml");
    let out = common::simrun(
        dir.path(),
        &[
            "--model",
            model.to_str().unwrap(),
            "--traj",
            file.to_str().unwrap(),
            "--no-render",
            "-v",
            "--out",
            "held",
        ],
    );
    common::assert_success(&out, "one relative task");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("no branch"), "{stderr}");
    let summary: serde_json::Value = common::summary(&dir.path().join("held"));
    let p = &summary["parameters"];
    assert!(
        p["path"].is_null() && p["body"].is_null() && p["site"].is_null(),
        "{p}"
    );
    assert_eq!(p["tasks"][0]["site"], "right/attachment_site");
    assert_eq!(p["tasks"][0]["path"]["kind"], "relative");
    assert_eq!(p["tasks"][0]["path"]["frame"], "left/attachment_site");
    assert_eq!(p["tasks"][0]["path"]["offset"][1], -0.5);
    assert_eq!(summary["metrics"]["approach"]["mode"], "direct");
    assert_eq!(summary["metrics"]["status"], "reached");
    let report = std::fs::read_to_string(dir.path().join("held/report.html")).unwrap();
    assert!(
        report.contains("held at (0.0000, -0.5000, 0.0000) m from left/attachment_site"),
        "the report's tasks row"
    );
    assert!(report.contains("relative to site left/attachment_site"));
}
