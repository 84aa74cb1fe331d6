//! Arms as models write them: servo gears and control ranges honoured, start poses checked
//! against the joint ranges, 7-DoF arms, grippers off the chain, free objects in the scene,
//! and the built-in trajectories placed for arms other than the built-in UR5e.

use crate::common;

use simrun::arm::{Arm, ArmSpec, ModelSource, BUILTIN_MODEL};
use simrun::kin::EndEffector;
use simrun::mj::Model;
use simrun::sim::{simulate, LoopParams, Metrics};
use simrun::traj::Trajectory;

use common::{assert_success, repo, simrun, workdir};

/// A built-in trajectory on the arm of `spec`, as `simrun --model … --traj NAME` runs it
/// (with `--posture` when `posture`). Panics if a joint passes its range at any tick.
fn run_arm_with(
    spec: &ArmSpec,
    traj: &str,
    posture: bool,
    approach: simrun::sim::ApproachMode,
) -> (Metrics, simrun::sim::SimResult) {
    let arm = Arm::load(spec).unwrap_or_else(|e| panic!("{e}"));
    let setup = arm.setup(&Trajectory::find(traj).unwrap()).unwrap();
    let params = LoopParams {
        posture: posture.then(|| simrun::sim::Posture {
            target: arm.posture_target("--posture").unwrap(),
            gain: simrun::sim::Posture::DEFAULT_GAIN,
        }),
        approach,
        ..LoopParams::default()
    };
    let r = simulate(&arm.model, &setup.trajectory, arm.ee, &setup.start, &params)
        .unwrap_or_else(|e| panic!("{e}"));
    for tick in &r.ticks {
        for (s, &q) in arm.servos.iter().zip(&tick.q) {
            if let Some((lo, hi)) = s.range {
                // A servo whose input is clamped at its control range holds the arm's
                // weight by sagging kp·Δq = τ: micro-radians past the range end.
                assert!(
                    (lo - 1e-5..=hi + 1e-5).contains(&q),
                    "{traj}: joint {} at {q} passes its range [{lo}, {hi}] at t = {}",
                    s.joint,
                    tick.t
                );
            }
        }
    }
    (r.metrics.clone(), r)
}

fn run_arm(spec: &ArmSpec, traj: &str) -> (Metrics, simrun::sim::SimResult) {
    run_arm_with(spec, traj, false, simrun::sim::ApproachMode::Plan)
}

fn test_model(name: &str, body: &str, site: Option<&str>) -> ArmSpec {
    ArmSpec {
        model: ModelSource::File(repo().join("tests/models").join(name)),
        body: body.into(),
        site: site.map(String::from),
    }
}

#[test]
fn a_seven_joint_arm_runs_the_built_in_trajectories() {
    let spec = test_model("arm7.xml", "link7", None);
    let (fixed, _) = run_arm(&spec, "fixed");
    assert!(
        fixed.final_error < 1e-3,
        "fixed: {:.2} mm",
        fixed.final_error * 1e3
    );
    let (circle, r) = run_arm(&spec, "circle");
    assert!(
        circle.rms_error_after_1s.unwrap() < 2e-3,
        "circle: RMS {:.2} mm",
        circle.rms_error_after_1s.unwrap() * 1e3
    );
    assert!(!fixed.hit_joint_limit && !circle.hit_joint_limit);
    assert_eq!(r.ticks[0].q.len(), 7, "seven joints driven");
    // The circle was placed for this arm: it moves, visibly (radius above 5 cm).
    let (lo, hi) = r.ticks.iter().fold((f64::MAX, f64::MIN), |(lo, hi), t| {
        (lo.min(t.goal.x), hi.max(t.goal.x))
    });
    assert!(hi - lo > 0.1, "circle spans {:.3} m in x", hi - lo);
}

#[test]
fn a_torque_driven_arm_tracks_as_well_as_the_servo_driven_one() {
    let motors = test_model("arm7_motors.xml", "link7", None);
    let arm = Arm::load(&motors).unwrap();
    assert!(
        arm.servos.iter().all(|s| s.motor_gain.is_some()),
        "seven motors"
    );
    let (fixed, _) = run_arm(&motors, "fixed");
    assert!(
        fixed.final_error < 1e-3,
        "fixed: {:.2} mm",
        fixed.final_error * 1e3
    );
    let (circle, r) = run_arm(&motors, "circle");
    let (servo, _) = run_arm(&test_model("arm7.xml", "link7", None), "circle");
    assert!(
        circle.rms_error_after_1s.unwrap() <= servo.rms_error_after_1s.unwrap() * 1.05
            && circle.rms_error_after_1s.unwrap() <= 0.5e-3,
        "circle RMS: motors {:.3} mm, servos {:.3} mm",
        circle.rms_error_after_1s.unwrap() * 1e3,
        servo.rms_error_after_1s.unwrap() * 1e3
    );
    // Torques stay within each motor's control range.
    for tick in &r.ticks {
        for (s, c) in arm.servos.iter().zip(tick.ctrl.iter()) {
            let (lo, hi) = s.ctrl_range.unwrap();
            assert!(
                (lo..=hi).contains(c),
                "{} torque {c} outside [{lo}, {hi}]",
                s.joint
            );
        }
    }
}

#[test]
fn a_gripper_off_the_chain_holds_its_home_control() {
    let spec = test_model("gripper_arm.xml", "hand", Some("grip"));
    let arm = Arm::load(&spec).unwrap();
    assert_eq!(arm.servos.len(), 7, "the fingers are not arm joints");
    assert_eq!(arm.model.nq(), 9);
    let (circle, r) = run_arm(&spec, "circle");
    assert!(
        circle.rms_error_after_1s.unwrap() < 2.5e-3,
        "circle: RMS {:.2} mm",
        circle.rms_error_after_1s.unwrap() * 1e3
    );
    let last = r.frames.last().unwrap();
    for finger in [7, 8] {
        assert!(
            (last.qpos[finger] - 0.03).abs() < 2e-3,
            "finger {finger} at {} m, home control 0.03 m",
            last.qpos[finger]
        );
    }
}

#[test]
fn a_free_cube_beside_the_arm_falls_and_the_arm_tracks_as_without_it() {
    // The built-in UR5e with a 6 cm cube dropped from 30 cm beside it: nq = 13, nv = 12.
    let scene = BUILTIN_MODEL
        .replace(
            "</worldbody>",
            "<body name=\"cube\" pos=\"0 -0.6 0.3\"><freejoint name=\"cube\"/><geom type=\"box\" size=\"0.03 0.03 0.03\" mass=\"0.2\"/></body></worldbody>",
        )
        .replace(
            "qpos=\"-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0\"",
            "qpos=\"-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0 0 -0.6 0.3 1 0 0 0\"",
        );
    let dir = workdir();
    std::fs::write(dir.path().join("cube.xml"), &scene).unwrap();
    let spec = ArmSpec {
        model: ModelSource::File(dir.path().join("cube.xml")),
        body: "wrist_3_link".into(),
        site: None,
    };
    let arm = Arm::load(&spec).unwrap();
    assert_eq!((arm.model.nq(), arm.model.nv()), (13, 12));
    let traj = Trajectory::find("circle").unwrap();
    let start_of = |model: &Model| {
        let mut q = model.key_qpos(model.key("home").unwrap());
        q[..6].copy_from_slice(traj.start.as_deref().unwrap());
        q
    };
    let with = simulate(
        &arm.model,
        &traj,
        arm.ee,
        &start_of(&arm.model),
        &LoopParams::default(),
    )
    .unwrap();
    let plain = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let ee = EndEffector::find(&plain, "wrist_3_link", None).unwrap();
    let without = simulate(
        &plain,
        &traj,
        ee,
        traj.start.as_deref().unwrap(),
        &LoopParams::default(),
    )
    .unwrap();
    let (a, b) = (
        with.metrics.rms_error_after_1s.unwrap(),
        without.metrics.rms_error_after_1s.unwrap(),
    );
    assert!((a - b).abs() < 1e-5, "RMS with the cube {a}, without {b}");
    // The cube fell from 30 cm and rests on the floor (its centre 3 cm up).
    let z = with.frames.last().unwrap().qpos[8];
    assert!((z - 0.03).abs() < 5e-3, "cube centre at z = {z} m");
}

#[test]
fn a_model_arm_on_the_command_line_writes_a_run() {
    let dir = workdir();
    let model = repo().join("tests/models/arm7.xml");
    let out = simrun(
        dir.path(),
        &[
            "--model",
            model.to_str().unwrap(),
            "--body",
            "link7",
            "--traj",
            "circle",
            "--no-render",
            "--out",
            "r",
            "-v",
        ],
    );
    assert_success(&out, "7-DoF circle");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("starting from the keyframe \"home\""),
        "{stderr}"
    );
    let csv = std::fs::read_to_string(dir.path().join("r/metrics.csv")).unwrap();
    assert!(
        csv.starts_with("t,q0,q1,q2,q3,q4,q5,q6,ctrl0,"),
        "{}",
        &csv[..80]
    );
    // A sweep and simrun solve on the same arm.
    let out = simrun(
        dir.path(),
        &[
            "sweep",
            "--model",
            model.to_str().unwrap(),
            "--body",
            "link7",
            "--step-size",
            "0.5,1",
            "--duration",
            "1",
            "--out",
            "s",
        ],
    );
    assert_success(&out, "7-DoF sweep");
    let out = simrun(
        dir.path(),
        &[
            "solve",
            "--model",
            model.to_str().unwrap(),
            "--body",
            "link7",
            "--goal",
            "0.3,0.2,0.6",
            "--json",
        ],
    );
    assert_success(&out, "7-DoF solve");
    let solution: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(solution["qpos"].as_array().unwrap().len(), 7);
    assert_eq!(solution["converged"], true);
}

fn fixed_run(xml: &str) -> simrun::sim::SimResult {
    let model = Model::from_xml_string(xml, "arm.xml").unwrap_or_else(|e| panic!("{e}"));
    let traj = Trajectory::find("fixed").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    simulate(
        &model,
        &traj,
        ee,
        traj.start.as_deref().unwrap(),
        &LoopParams::default(),
    )
    .unwrap()
}

#[test]
fn a_geared_servo_still_reaches_the_goal() {
    // gear 2 on every servo, control ranges doubled so the joint targets keep their range.
    let geared = BUILTIN_MODEL
        .replace(
            "biastype=\"affine\" ctrlrange=\"-6.28319 6.28319\"",
            "biastype=\"affine\" gear=\"2\" ctrlrange=\"-12.56638 12.56638\"",
        )
        .replace(
            "<general ctrlrange=\"-3.14159 3.14159\"/>",
            "<general ctrlrange=\"-6.28318 6.28318\"/>",
        );
    assert!(geared.contains("gear=\"2\""));
    let plain = fixed_run(BUILTIN_MODEL).metrics.final_error;
    let r = fixed_run(&geared);
    assert!(
        r.metrics.final_error < 1e-3,
        "gear 2: final error {:.1} mm (gear 1: {:.3} mm)",
        r.metrics.final_error * 1e3,
        plain * 1e3
    );
    // The servo input is twice the joint target once the arm has settled, plus what holds
    // the arm against gravity through the same servo: τ/(g·kp) more.
    let last = r.ticks.last().unwrap();
    let model = Model::from_xml_string(&geared, "arm.xml").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let drives = simrun::drive::arm_drives(&model, ee.body(&model)).unwrap();
    let mut data = simrun::mj::Data::new(&model);
    for (d, q) in drives.iter().zip(&last.q) {
        data.qpos_mut()[d.qpos_adr] = *q;
    }
    data.forward();
    for (k, d) in drives.iter().enumerate() {
        let (ctrl, target) = (last.ctrl[k], last.target[k]);
        let holding = data.qfrc_bias()[d.dof_adr] / (d.gear * d.kp);
        assert!(
            (ctrl - 2.0 * target - holding).abs() < 1e-5,
            "{ctrl} vs 2 × {target} + {holding}"
        );
    }
}

#[test]
fn targets_stay_within_what_the_control_range_can_command() {
    // The shoulder lift's servo accepts only ±0.1 rad although its joint turns ±2π.
    let narrow = BUILTIN_MODEL.replace(
        "<general class=\"big_joint\" name=\"shoulder_lift\" joint=\"shoulder_lift_joint\"/>",
        "<general class=\"big_joint\" name=\"shoulder_lift\" joint=\"shoulder_lift_joint\" ctrlrange=\"-0.1 0.1\"/>",
    );
    let traj = Trajectory::find("circle").unwrap();
    let widest = |xml: &str| {
        let model = Model::from_xml_string(xml, "arm.xml").unwrap();
        let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
        let r = simulate(&model, &traj, ee, &[0.0; 6], &LoopParams::default()).unwrap();
        assert!(
            r.metrics.rms_error_after_1s.unwrap() < 2e-3,
            "{:?}",
            r.metrics
        );
        r.ticks
            .iter()
            .map(|t| t.target[1].abs())
            .fold(0.0, f64::max)
    };
    let (free, narrowed) = (widest(BUILTIN_MODEL), widest(&narrow));
    assert!(
        free > 0.15,
        "unrestricted, the circle takes the shoulder to {free} rad"
    );
    assert!(
        narrowed <= 0.1 + 1e-12,
        "shoulder lift target reached {narrowed} rad"
    );
}

#[test]
fn a_start_pose_outside_the_joint_ranges_is_an_error_naming_the_joint() {
    let dir = workdir();
    std::fs::write(
        dir.path().join("far.toml"),
        "start = [0.0, 0.0, 4.0, 0.0, 0.0, 0.0]\n[path]\nkind = \"fixed\"\nposition = [0.4, 0.1, 0.5]\n",
    )
    .unwrap();
    let out = simrun(dir.path(), &["--traj", "far.toml", "--no-render"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("elbow_joint") && stderr.contains("outside its range"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(!dir.path().join("out").exists(), "nothing written");
    // The same pose as --init of simrun solve.
    let out = simrun(
        dir.path(),
        &["solve", "--goal", "0.4,0.1,0.5", "--init", "0,0,4,0,0,0"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--init") && stderr.contains("elbow_joint"),
        "{stderr}"
    );
}

/// The public Menagerie arms edited for MuJoCo 2.2 (../shared/reference/menagerie_arms), each
/// with its end effector: the built-in fixed goal is reached within 0.1 mm, the circle tracked
/// within 0.1 mm RMS after 1 s (the xArm7's and the SO-ARM100's joints have dry friction, fed
/// forward), and no joint passes its range.
#[test]
#[ignore = "needs the public Menagerie arms in ../shared/reference (.ci/run runs it there)"]
fn menagerie_arms_run_the_built_in_trajectories() {
    let arms: [(&str, &str, Option<&str>); 5] = [
        ("iiwa14", "", Some("attachment_site")),
        ("panda_nohand", "", Some("attachment_site")),
        ("ur10e", "", Some("attachment_site")),
        ("xarm7", "", Some("link_tcp")),
        ("so_arm100", "Fixed_Jaw", None),
    ];
    let current = simrun::mj::HEADER_VERSION >= 300;
    let mut report = Vec::new();
    for (name, body, site) in arms {
        // Current MuJoCo runs each arm as published; 2.2 runs the smallest 2.2 edit, and
        // refuses the published file naming what is newer (the Panda loads as published).
        let published = format!("menagerie_arms/{name}.xml");
        if !current && name != "panda_nohand" {
            let path = common::shared_reference(&published);
            let e = match Model::from_xml_path(&path) {
                Ok(_) => panic!("{name}.xml loads on 2.2"),
                Err(e) => e.to_string(),
            };
            assert!(
                e.contains("newer than MuJoCo 2.2") && e.contains(&format!("{name}.xml:")),
                "{e}"
            );
        }
        let file = if current {
            published
        } else {
            format!("menagerie_arms/{name}_mj22.xml")
        };
        let spec = ArmSpec {
            model: ModelSource::File(common::shared_reference(&file)),
            body: if body.is_empty() {
                "world".into()
            } else {
                body.into()
            },
            site: site.map(String::from),
        };
        // run_arm checks that no joint passes its range; a target held at a range's end is
        // reported (hit_joint_limit), as on the iiwa's and the SO-ARM100's circles.
        let (fixed, _) = run_arm(&spec, "fixed");
        let (circle, _) = run_arm(&spec, "circle");
        report.push(format!(
            "{file}: fixed {:.3} mm, circle RMS {:.3} mm, joint limit reached {}",
            fixed.final_error * 1e3,
            circle.rms_error_after_1s.unwrap() * 1e3,
            fixed.hit_joint_limit || circle.hit_joint_limit
        ));
        // The control bar: 0.1 mm on the circle and the fixed goal, the friction
        // arms too (the xArm7's frictionloss 1 N·m left 1.06 mm before its feed-forward).
        let ok = fixed.final_error <= 1e-4 && circle.rms_error_after_1s.unwrap() <= 1e-4;
        assert!(ok, "{}", report.join("\n"));
        // The other built-in paths (the fit bar): the pose circle within 2 mm and
        // 1 mrad RMS (the SO-ARM100 holds it with five joints: 211 mm before the fit turned
        // its orientation, 19 mm before the singularity rule counted only its five
        // directions), the square reached.
        let (down, _) = run_arm(&spec, "circle_down");
        let (square, _) = run_arm(&spec, "square");
        report.push(format!(
            "{file}: circle_down {:.3} mm / {:.4} mrad RMS {:?}, square final {:.3} mm {:?}",
            down.rms_error_after_1s.unwrap() * 1e3,
            down.rms_rot_error_after_1s.unwrap() * 1e3,
            down.status,
            square.final_error * 1e3,
            square.status
        ));
        let ok = down.rms_error_after_1s.unwrap() <= 2e-3
            && down.rms_rot_error_after_1s.unwrap() <= 1e-3
            && down.status == simrun::sim::Status::Reached
            && square.final_error <= 1e-3
            && square.status == simrun::sim::Status::Reached;
        assert!(ok, "{}", report.join("\n"));
        // A sweep and simrun solve on the same arm, through the binary.
        let dir = workdir();
        let model = common::shared_reference(&file);
        let mut ee: Vec<&str> = match site {
            Some(site) => vec!["--site", site],
            None => vec!["--body", body],
        };
        let mut args = vec!["--model", model.to_str().unwrap()];
        args.append(&mut ee);
        let sweep: Vec<&str> = ["sweep", "--traj", "circle", "--step-size", "0.5,1"]
            .into_iter()
            .chain(args.iter().copied())
            .chain(["--duration", "1", "--out", "s"])
            .collect();
        assert_success(&simrun(dir.path(), &sweep), &format!("{name}: sweep"));
        let solve: Vec<&str> = ["solve", "--goal", "0.3,0.1,0.4", "--json"]
            .into_iter()
            .chain(args.iter().copied())
            .collect();
        let out = simrun(dir.path(), &solve);
        assert_success(&out, &format!("{name}: solve"));
        let solution: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(solution["qpos"].is_array(), "{name}: {solution}");
    }
    eprintln!("{}", report.join("\n"));
}

/// The iiwa's posture pull toward `home` used to push its elbow into its range and lose the
/// circle (7.3 mm RMS, with hit_joint_limit false). Targets pushed past a range are now held
/// at its end while the other joints take over, and the limit is reported.
#[test]
#[ignore = "needs the public Menagerie arms in ../shared/reference (.ci/run runs it there)"]
fn a_redundant_arm_keeps_tracking_when_the_posture_pull_meets_a_limit() {
    let spec = ArmSpec {
        model: ModelSource::File(common::shared_reference("menagerie_arms/iiwa14_mj22.xml")),
        body: "world".into(),
        site: Some("attachment_site".into()),
    };
    // The local step's way from home, where the elbow meets its limit (the plan moves to a
    // branch that does not).
    let direct = simrun::sim::ApproachMode::Direct;
    let (plain, _) = run_arm_with(&spec, "circle", false, direct);
    let (posture, _) = run_arm_with(&spec, "circle", true, direct);
    assert!(
        posture.rms_error_after_1s.unwrap() < 3e-3,
        "with --posture: RMS {:.2} mm (without: {:.2} mm)",
        posture.rms_error_after_1s.unwrap() * 1e3,
        plain.rms_error_after_1s.unwrap() * 1e3
    );
    assert!(
        posture.hit_joint_limit,
        "the elbow is held at its limit: reported"
    );
}

/// Servos with tight force ranges: the loop asks for more torque than they have while the arm
/// swings onto the circle, saturates (and says so), and tracks again once it fits, with no
/// wind-up and no instability.
#[test]
fn tight_force_ranges_saturate_and_too_little_holds_the_arm_back() {
    let traj = Trajectory::find("circle").unwrap();
    let run = |limit: f64| {
        let xml = BUILTIN_MODEL.replace(
            "forcerange=\"-150 150\"",
            &format!("forcerange=\"-{limit} {limit}\""),
        );
        assert!(xml.contains(&format!("-{limit} {limit}")));
        let model = Model::from_xml_string(&xml, "ur5e.xml").unwrap();
        let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
        simulate(
            &model,
            &traj,
            ee,
            traj.start.as_deref().unwrap(),
            &LoopParams::default(),
        )
        .unwrap()
        .metrics
    };
    let full = run(150.0);
    assert!(!full.hit_force_limit);
    // 40 N·m binds during the first swing only: the circle is tracked as with 150.
    let tight = run(40.0);
    assert!(tight.hit_force_limit);
    assert!(tight.rms_error_after_1s.unwrap() <= 1e-4, "{tight:?}");
    // 15 N·m cannot hold the arm against gravity (the shoulder needs about 40 N·m): every
    // force comes from the actuators, so the arm sags, and the run says which held it.
    let starved = run(15.0);
    assert!(starved.hit_force_limit, "{starved:?}");
    assert_eq!(starved.status, simrun::sim::Status::HeldBack, "{starved:?}");
    let by = (starved.held_back_by.as_ref())
        .map(ToString::to_string)
        .unwrap_or_default();
    assert!(
        by.contains("at its force limit (forcerange -15 to 15"),
        "{by}"
    );
}

/// An arm of two joints moves its end effector in a plane; its
/// manipulability is that of its own two-dimensional task, not the 0 of a 3-row determinant.
#[test]
fn a_planar_arm_has_a_manipulability_above_zero() {
    let xml = r#"<mujoco>
      <compiler angle="radian" autolimits="true"/>
      <option timestep="0.002" gravity="0 0 0"/>
      <worldbody>
        <body name="upper" pos="0 0 0.5">
          <joint name="shoulder" type="hinge" axis="0 1 0" range="-3 3" damping="1"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
          <body name="fore" pos="0.3 0 0">
            <joint name="elbow" type="hinge" axis="0 1 0" range="-3 3" damping="1"/>
            <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.02" mass="0.5"/>
            <site name="tip" pos="0.25 0 0"/>
          </body>
        </body>
      </worldbody>
      <actuator>
        <position joint="shoulder" kp="200"/>
        <position joint="elbow" kp="100"/>
      </actuator>
    </mujoco>"#;
    let model = Model::from_xml_string(xml, "planar.xml").unwrap_or_else(|e| panic!("{e}"));
    let mut traj = Trajectory::find("fixed").unwrap();
    traj.set_fixed_goal([0.35, 0.0, 0.75]).unwrap();
    let ee = EndEffector::find(&model, "upper", Some("tip")).unwrap();
    let r = simulate(&model, &traj, ee, &[0.3, 0.6], &LoopParams::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(r.metrics.final_error < 1e-3, "{:?}", r.metrics);
    assert!(
        r.metrics.min_manipulability > 1e-3,
        "a planar arm's manipulability is its plane's: {:?}",
        r.metrics
    );
}

/// A run shorter than 1 s has no figures after 1 s: null, and a note says why.
#[test]
fn a_run_shorter_than_a_second_has_no_figures_after_one_second() {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let traj = Trajectory::find("fixed").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let params = LoopParams {
        duration: 0.5,
        ..LoopParams::default()
    };
    let r = simulate(&model, &traj, ee, traj.start.as_deref().unwrap(), &params).unwrap();
    assert_eq!(r.metrics.rms_error_after_1s, None);
    assert_eq!(r.metrics.max_error_after_1s, None);
    assert!(
        r.metrics.notes[0].contains("shorter than 1 s"),
        "{:?}",
        r.metrics.notes
    );
}

/// An arm without a `home` keyframe starts stretched (at q = 0, as robosuite
/// starts its arms), and the placement rule then puts the built-in goals beyond its reach
/// (the iiwa) or where the loop's own route from the stretched pose meets the path on a branch
/// that the rate limits cannot keep up with (the UR10e: 34.9 mm RMS when the local branch was
/// judged by one long static solve). The goals are moved into the arm's own workspace where
/// it follows the whole path, or the run moves onto a branch it can follow; either way the
/// runs reach them.
#[test]
#[ignore = "needs the public Menagerie arms in ../shared/reference (.ci/run runs it there)"]
fn built_in_paths_placed_out_of_reach_are_moved_where_the_arm_follows_them() {
    let current = simrun::mj::HEADER_VERSION >= 300;
    let dir = workdir();
    // (arm, whether the placement must move: the iiwa's goals are out of its reach)
    for (arm_name, moved) in [("iiwa14", true), ("ur10e", false)] {
        let file = if current {
            format!("menagerie_arms/{arm_name}.xml")
        } else {
            format!("menagerie_arms/{arm_name}_mj22.xml")
        };
        let text = std::fs::read_to_string(common::shared_reference(&file)).unwrap();
        let start = text.find("<keyframe>").expect("the arm has a keyframe");
        let end = text.find("</keyframe>").unwrap() + "</keyframe>".len();
        // Without meshes, the file has no relative paths to keep.
        let path = dir.path().join(format!("{arm_name}_nohome.xml"));
        std::fs::write(&path, format!("{}{}", &text[..start], &text[end..])).unwrap();
        let spec = ArmSpec {
            model: ModelSource::File(path),
            body: "world".into(),
            site: Some("attachment_site".into()),
        };
        let arm = Arm::load(&spec).unwrap();
        for (name, bar) in [("fixed", 1e-3), ("circle", 2e-3)] {
            let traj = Trajectory::find(name).unwrap();
            let setup = arm.setup(&traj).unwrap();
            assert!(
                setup.start.iter().all(|q| *q == 0.0),
                "starts at qpos0: {:?}",
                setup.start
            );
            if moved {
                let note = setup.fitted.as_deref().expect("moved to fit");
                eprintln!("{arm_name} without home, {name}: {note}");
            }
            let (m, _) = run_arm(&spec, name);
            let figure = match name {
                "fixed" => m.final_error,
                _ => m.rms_error_after_1s.unwrap(),
            };
            let approach = m.approach.duration_s;
            eprintln!(
                "  {arm_name} {name}: {:.3} mm, {:?}, joint move {approach} s",
                figure * 1e3,
                m.status
            );
            assert!(figure <= bar, "{arm_name} {name}: {m:?}");
            assert_eq!(m.status, simrun::sim::Status::Reached);
        }
    }
}

/// tests/models/arm6_small.xml from home: the loop's own step heads for the pose circle's
/// start the wrong way round and stays with its shoulder at its range end (172 mm RMS,
/// `held_back`), though static IK from home reaches the path on a branch that follows it.
/// The plan sees the rehearsed step never get there and moves onto that branch first.
#[test]
fn a_local_step_trapped_at_a_range_end_is_moved_onto_its_branch_first() {
    let spec = test_model("arm6_small.xml", "gripper_link", None);
    let (direct, _) = run_arm_with(
        &spec,
        "circle_down",
        false,
        simrun::sim::ApproachMode::Direct,
    );
    assert_eq!(direct.status, simrun::sim::Status::HeldBack, "{direct:?}");
    assert!(direct.rms_error_after_1s.unwrap() > 0.1, "{direct:?}");
    let (planned, _) = run_arm(&spec, "circle_down");
    let plan = &planned.approach;
    assert!(plan.local && plan.duration_s > 0.0, "{plan:?}");
    assert!(
        plan.breaks
            .iter()
            .any(|b| b.contains("never gets onto the path") && b.contains("shoulder")),
        "{plan:?}"
    );
    assert_eq!(planned.status, simrun::sim::Status::Reached, "{planned:?}");
    let rms = planned.rms_error_after_1s.unwrap();
    let rot = planned.rms_rot_error_after_1s.unwrap();
    assert!(
        rms < 1e-4 && rot < 1e-3,
        "{:.3} mm, {:.3} mrad",
        rms * 1e3,
        rot * 1e3
    );
}

/// Every single arm in tests/models, each with its end effector (file, body, site).
const TEST_ARMS: [(&str, &str, Option<&str>); 11] = [
    ("arm7.xml", "link7", None),
    ("arm7_collar.xml", "link7", None),
    ("arm7_friction.xml", "link7", None),
    ("arm7_motors.xml", "link7", None),
    ("arm7_motors_friction.xml", "link7", None),
    ("arm7_self.xml", "link7", None),
    ("arm6_light_friction.xml", "flange", Some("tool")),
    ("arm6_small.xml", "gripper_link", None),
    ("gripper_arm.xml", "hand", Some("grip")),
    ("ur5e_table.xml", "wrist_3_link", Some("attachment_site")),
    ("ur5e_obstacle.xml", "wrist_3_link", Some("attachment_site")),
];

/// The fit bar on the arms in tests/models: the built-in fixed goal, circle, pose
/// circle and square, placed on each, have a branch along the whole path (inside the ranges,
/// continuous, clear: the plan finds one), and the runs reach them: fixed ≤ 1 mm, circle
/// ≤ 2 mm RMS after 1 s. On the scene with a post the placed circle runs through the post,
/// so it is moved clear of it.
#[test]
fn built_in_paths_fit_every_test_arm() {
    let mut report = Vec::new();
    for (file, body, site) in TEST_ARMS {
        let spec = test_model(file, body, site);
        let arm = Arm::load(&spec).unwrap();
        for (name, bar) in [
            ("fixed", 1e-3),
            ("circle", 2e-3),
            ("circle_down", 2e-3),
            ("square", 1e-3),
        ] {
            let setup = arm.setup(&Trajectory::find(name).unwrap()).unwrap();
            let (m, _) = run_arm(&spec, name);
            // A fixed goal and the square's corners by the final error, circles by RMS.
            let figure = match name {
                "fixed" | "square" => m.final_error,
                _ => m.rms_error_after_1s.unwrap(),
            };
            report.push(format!(
                "{file} {name}: {:.3} mm, {:?}, approach {:.2} s{}",
                figure * 1e3,
                m.status,
                m.approach.duration_s,
                setup.fitted.map_or(String::new(), |f| format!(", {f}"))
            ));
            assert!(m.approach.branch_found, "{}", report.join("\n"));
            // The two UR5e scenes start from home, 142 mm and 90° from the pose circle's
            // start, on its kept local branch: the local step would get there only after
            // 1.3-1.4 s, so the run moves there first (2.3 mm RMS after 1 s before).
            if name == "circle_down" && file.starts_with("ur5e_") {
                assert!(
                    m.approach.local && m.approach.duration_s > 0.5,
                    "{}",
                    report.join("\n")
                );
            }
            assert!(figure <= bar, "{}", report.join("\n"));
        }
    }
    eprintln!("{}", report.join("\n"));
}

/// The force dry friction (`frictionloss`) takes is fed forward as MuJoCo's soft
/// constraint takes it, so an arm with friction tracks as it would without. On the test arms
/// with 1 N·m of friction on every joint (servos and torque motors alike, and the light arm
/// whose friction force is set mostly by the servos' acceleration) the circle tracks within
/// 0.1 mm RMS after 1 s, to within 0.001 mm of the same arm without friction, and the fixed
/// goal is held within 0.1 mm; without the feed-forward the circle lags by several times
/// that (the joint sticks until the servo's error breaks it loose).
#[test]
fn dry_friction_is_fed_forward_on_servos_and_motors() {
    let scratch = workdir();
    for (file, body, site) in [
        ("arm7_friction.xml", "link7", None),
        ("arm7_motors_friction.xml", "link7", None),
        ("arm6_light_friction.xml", "flange", Some("tool")),
    ] {
        let spec = test_model(file, body, site);
        // The same arm without friction: the file with its frictionloss taken out.
        let text = std::fs::read_to_string(repo().join("tests/models").join(file)).unwrap();
        assert!(text.contains(r#"frictionloss="1""#), "{file}");
        let frictionless = scratch.path().join(file);
        std::fs::write(&frictionless, text.replace(r#"frictionloss="1""#, "")).unwrap();
        let free_arm = Arm::load(&ArmSpec {
            model: ModelSource::File(frictionless),
            ..spec.clone()
        })
        .unwrap();
        let arm = Arm::load(&spec).unwrap();
        let run_on = |arm: &Arm, name: &str, friction_feedforward: bool| {
            let setup = arm.setup(&Trajectory::find(name).unwrap()).unwrap();
            let params = LoopParams {
                options: simrun::sim::LoopOptions {
                    friction_feedforward,
                    ..LoopParams::default().options
                },
                ..LoopParams::default()
            };
            simulate(&arm.model, &setup.trajectory, arm.ee, &setup.start, &params)
                .unwrap_or_else(|e| panic!("{file} {name}: {e}"))
                .metrics
        };
        let run = |name: &str, friction_feedforward: bool| run_on(&arm, name, friction_feedforward);
        let (circle, fixed) = (run("circle", true), run("fixed", true));
        let without = run("circle", false);
        let free = run_on(&free_arm, "circle", true);
        let rms = |m: &Metrics| m.rms_error_after_1s.unwrap();
        eprintln!(
            "{file}: circle {:.4} mm RMS (without friction {:.4} mm, without the feed-forward {:.3} mm), fixed {:.4} mm",
            rms(&circle) * 1e3,
            rms(&free) * 1e3,
            rms(&without) * 1e3,
            fixed.final_error * 1e3
        );
        assert!(rms(&circle) <= 1e-4, "{file} circle: {circle:?}");
        assert!(
            (rms(&circle) - rms(&free)).abs() <= 1e-6,
            "{file}: as without friction"
        );
        assert!(fixed.final_error <= 1e-4, "{file} fixed: {fixed:?}");
        assert!(
            rms(&without) > 3.0 * rms(&circle),
            "{file}: the switch acts"
        );
    }
}

/// A held orientation the placed path asks for may be one the arm holds only turned about the
/// tool's axis: the light 6-DoF arm's wrist roll (±2.8 rad) cannot give `circle_down`'s
/// orientation as the UR5e holds it (a half turn of the roll from its frame at q = 0). The
/// fit turns it about the tool's z axis, and moves it where the arm follows it: tracked
/// within 2 mm RMS and 1 mrad, reached. (It was 72 mm and unreachable.)
#[test]
fn a_held_orientation_is_turned_about_the_tool_axis_when_the_arm_holds_it_only_so() {
    let spec = test_model("arm6_light_friction.xml", "flange", Some("tool"));
    let arm = Arm::load(&spec).unwrap();
    let setup = arm
        .setup(&Trajectory::find("circle_down").unwrap())
        .unwrap();
    let placement = setup.placement.unwrap();
    let note = setup.fitted.clone().unwrap_or_default();
    assert!(placement.tool_turn != 0.0, "{note}");
    assert!(note.contains("about the tool's axis"), "{note}");
    let (m, _) = run_arm(&spec, "circle_down");
    eprintln!(
        "circle_down on the light arm: {note}; {:.3} mm, {:.4} mrad RMS, {:?}",
        m.rms_error_after_1s.unwrap() * 1e3,
        m.rms_rot_error_after_1s.unwrap() * 1e3,
        m.status
    );
    assert!(m.approach.branch_found);
    assert!(m.rms_error_after_1s.unwrap() <= 2e-3, "{m:?}");
    assert!(m.rms_rot_error_after_1s.unwrap() <= 1e-3, "{m:?}");
    assert_eq!(m.status, simrun::sim::Status::Reached, "{m:?}");
}

/// A model without a `home` keyframe whose `qpos0` puts a chain joint outside its range (as
/// robosuite's Jaco has joint 2 at 0 with a range from 0.82) starts with that joint at the
/// range's nearest end, and says so, instead of pressed into its limit (the Jaco's fixed goal
/// took 3 s and swung 640 mm; now 0.000 mm, reached).
#[test]
fn a_qpos0_outside_a_joint_range_starts_at_the_range_end() {
    let text = std::fs::read_to_string(repo().join("tests/models/arm7.xml")).unwrap();
    let start = text.find("  <keyframe>").unwrap();
    let end = text.find("</keyframe>").unwrap() + "</keyframe>\n".len();
    let mut edited = format!("{}{}", &text[..start], &text[end..]);
    edited = edited.replace(
        r#"<joint name="j4" axis="0 1 0" range="-2.0 2.0"/>"#,
        r#"<joint name="j4" axis="0 1 0" range="-2.0 -0.8"/>"#,
    );
    assert!(edited.contains(r#"range="-2.0 -0.8""#) && !edited.contains("<keyframe>"));
    let dir = workdir();
    let file = dir.path().join("arm7_j4_off_zero.xml");
    std::fs::write(&file, edited).unwrap();
    let spec = ArmSpec {
        model: ModelSource::File(file),
        body: "link7".into(),
        site: None,
    };
    let arm = Arm::load(&spec).unwrap();
    let (q, from) = arm.start_pose(None, "").unwrap();
    assert_eq!(from, simrun::arm::StartFrom::Qpos0InRange);
    assert_eq!(arm.chain_q(&q), vec![0.0, 0.0, 0.0, -0.8, 0.0, 0.0, 0.0]);
    assert!(
        from.to_string().contains("moved to the nearest end"),
        "{from}"
    );
    let (fixed, _) = run_arm(&spec, "fixed");
    assert!(fixed.final_error <= 1e-4, "{fixed:?}");
    assert_eq!(fixed.status, simrun::sim::Status::Reached);
}

/// The friction bar on every single arm in tests/models, with friction or without, servos or
/// torque motors: the built-in circle tracked within 0.1 mm RMS after 1 s and the fixed goal
/// held within 0.1 mm. (The scene with a post on the circle is left out: the arm is stopped at
/// the post by design, world.rs checks it.)
#[test]
fn every_test_arm_tracks_within_a_tenth_of_a_millimetre() {
    let mut report = Vec::new();
    for (file, body, site) in TEST_ARMS {
        let spec = test_model(file, body, site);
        let (fixed, _) = run_arm(&spec, "fixed");
        report.push(format!("{file}: fixed {:.4} mm", fixed.final_error * 1e3));
        assert!(fixed.final_error <= 1e-4, "{}", report.join("\n"));
        if file == "ur5e_obstacle.xml" {
            continue;
        }
        let (circle, _) = run_arm(&spec, "circle");
        let rms = circle.rms_error_after_1s.unwrap();
        report.push(format!("{file}: circle {:.4} mm RMS", rms * 1e3));
        assert!(rms <= 1e-4, "{}", report.join("\n"));
    }
    eprintln!("{}", report.join("\n"));
}

/// The friction model comes from the model the way MuJoCo softens friction loss: b =
/// 2/(dmax·timeconst), R = (1 − d0)/d0 · invweight0, so a saturation speed loss·R/b. On the
/// test arm (MuJoCo's default solref 0.02 s and solimp d0 0.9, dmax 0.95) that is a few
/// mrad/s, and none without friction.
#[test]
fn the_friction_model_is_the_models() {
    for (file, some) in [("arm7_friction.xml", true), ("arm7.xml", false)] {
        let model = Model::from_xml_path(&repo().join("tests/models").join(file)).unwrap();
        let ee = EndEffector::find(&model, "link7", None).unwrap();
        for d in simrun::drive::arm_drives(&model, ee.body(&model)).unwrap() {
            let (_, _, invweight) = model.dof_friction_softness(d.dof_adr);
            let f = d.friction;
            let v_sat = f.saturation();
            eprintln!("{file} {}: v_sat {v_sat:.5} rad/s", d.joint);
            assert_eq!(f.damping, 2.0 / (0.95 * 0.02), "{file} {}", d.joint);
            assert!((f.regulariser - 0.1 / 0.9 * invweight).abs() <= 1e-12 * f.regulariser);
            if some {
                assert_eq!(f.loss, 1.0);
                assert!(v_sat > 1e-4 && v_sat < 0.05);
                // The two regimes: a damper b/R below v_sat, the whole loss above.
                let slow = 0.5 * v_sat;
                assert!((f.force(slow, 0.0) - f.damping * slow / f.regulariser).abs() < 1e-12);
                assert_eq!(f.force(2.0 * v_sat, 0.0), 1.0);
                assert_eq!(f.force(-2.0 * v_sat, 0.0), -1.0);
                // At rest, what holds the joint still is the acceleration it would have.
                let a = 0.5 * f.regulariser;
                assert!((f.force(0.0, a) - 0.5).abs() < 1e-12);
            } else {
                assert_eq!(f.loss, 0.0);
                assert_eq!(f.force(1.0, 1.0), 0.0);
            }
        }
    }
}
