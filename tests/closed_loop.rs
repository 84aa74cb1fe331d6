//! The closed loop on the real MuJoCo: the default controller converges and tracks, the blog
//! controller reproduces its sag and lag.

use simrun::arm::BUILTIN_MODEL;
use simrun::kin::EndEffector;
use simrun::mj::Model;
use simrun::sim::{simulate, LoopParams, Preset, SimResult};
use simrun::traj::Trajectory;

fn run(traj: &str, controller: Preset) -> SimResult {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let traj = Trajectory::find(traj).unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let params = LoopParams {
        options: controller.options(),
        ..LoopParams::default()
    };
    simulate(&model, &traj, ee, traj.start.as_deref().unwrap(), &params).unwrap()
}

#[test]
fn default_controller_reaches_the_fixed_goal_within_a_millimetre() {
    let r = run("fixed", Preset::Default);
    assert!(
        r.metrics.final_error < 1e-3,
        "final error {} m",
        r.metrics.final_error
    );
    // Error shrinks: the last second stays within tol throughout.
    assert!(r
        .ticks
        .iter()
        .filter(|t| t.t >= 3.0)
        .all(|t| t.error < 1e-3));
    assert!(r.metrics.time_to_tol.unwrap() < 2.0);
}

#[test]
fn default_controller_tracks_the_circle_within_a_tenth_of_a_millimetre_rms() {
    let r = run("circle", Preset::Default);
    assert!(
        r.metrics.rms_error_after_1s.unwrap() <= 1e-4,
        "RMS {} m",
        r.metrics.rms_error_after_1s.unwrap()
    );
    assert_eq!(r.metrics.rms_rot_error_after_1s, None, "a position goal");
    // It really moves along the circle: the end effector spans the 0.2 m diameter.
    let xs: Vec<f64> = r
        .ticks
        .iter()
        .filter(|t| t.t >= 1.0)
        .map(|t| t.ee.x)
        .collect();
    let span =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!((span - 0.2).abs() < 0.01, "x span {span}");
}

#[test]
fn the_tool_held_pointing_down_along_the_circle_stays_within_a_milliradian() {
    let r = run("circle_down", Preset::Default);
    let m = &r.metrics;
    let rot = m.rms_rot_error_after_1s.expect("a pose goal");
    assert!(rot <= 1e-3, "orientation RMS {rot} rad");
    assert!(
        m.rms_error_after_1s.unwrap() <= 1e-4,
        "position RMS {} m",
        m.rms_error_after_1s.unwrap()
    );
    // Without the feed-forward of acceleration through the implicit inertia (the last
    // release's controller), the same run is far off both.
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let traj = Trajectory::find("circle_down").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let before = LoopParams {
        options: simrun::sim::LoopOptions {
            acceleration_feedforward: false,
            computed_torque: false,
            ..LoopParams::default().options
        },
        ..LoopParams::default()
    };
    let old = simulate(&model, &traj, ee, traj.start.as_deref().unwrap(), &before).unwrap();
    assert!(old.metrics.rms_error_after_1s.unwrap() > 10.0 * m.rms_error_after_1s.unwrap());
}

#[test]
fn blog_controller_sags_and_lags() {
    let fixed = run("fixed", Preset::Blog);
    // From q = 0 the blog's loop is still about 10 cm away after 4 s.
    assert!(
        fixed.metrics.final_error > 0.05,
        "final {}",
        fixed.metrics.final_error
    );
    let circle = run("circle", Preset::Blog);
    assert!(
        circle.metrics.rms_error_after_1s.unwrap() > 0.05,
        "RMS {}",
        circle.metrics.rms_error_after_1s.unwrap()
    );
}

#[test]
fn ticks_are_counted_with_integers_and_frames_are_at_60_hz() {
    let r = run("circle", Preset::Default);
    assert_eq!(r.metrics.ticks, 2000);
    assert_eq!(r.ticks.len(), 2001);
    assert!((r.ticks.last().unwrap().t - 4.0).abs() < 1e-12);
    assert_eq!(r.frames.len(), 240);
    for (k, f) in r.frames.iter().enumerate() {
        assert_eq!(f.index, k);
        assert!((f.t - k as f64 / 60.0).abs() < 1e-12);
    }
}

/// The joint targets, not only the measured joints, stay inside the ranges, in a case that
/// needs the clamp: the elbow's range cut to ±0.4 rad, where the unrestricted arm takes it to
/// 0.82 on the fixed goal from q = 0. Without the clamp the targets follow it there.
#[test]
fn joint_targets_stay_inside_the_ranges() {
    let narrow = BUILTIN_MODEL.replace(
        "<joint name=\"elbow_joint\" class=\"elbow\"/>",
        "<joint name=\"elbow_joint\" class=\"elbow\" range=\"-0.4 0.4\"/>",
    );
    assert_ne!(narrow, BUILTIN_MODEL);
    let traj = Trajectory::find("fixed").unwrap();
    let widest_elbow = |xml: &str| {
        let model = Model::from_xml_string(xml, "ur5e.xml").unwrap();
        let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
        let r = simulate(&model, &traj, ee, &[0.0; 6], &LoopParams::default()).unwrap();
        assert!(r
            .ticks
            .iter()
            .all(|t| t.target.iter().all(|v| v.is_finite())));
        let widest = r
            .ticks
            .iter()
            .map(|t| t.target[2].abs())
            .fold(0.0, f64::max);
        let measured = r.ticks.iter().map(|t| t.q[2].abs()).fold(0.0, f64::max);
        (widest, measured, r.metrics)
    };
    let (free, _, _) = widest_elbow(BUILTIN_MODEL);
    assert!(
        free > 0.6,
        "unrestricted, the elbow target reaches {free} rad"
    );
    let (widest, measured, metrics) = widest_elbow(&narrow);
    assert!(widest <= 0.4 + 1e-12, "elbow target at {widest} rad");
    assert!(measured <= 0.4 + 1e-3, "elbow at {measured} rad");
    assert!(metrics.hit_joint_limit, "{metrics:?}");
    // With the elbow held the goal is out of reach: the arm ends at the closest point its
    // targets found, and the summary says so.
    assert_eq!(
        metrics.status,
        simrun::sim::Status::Unreachable,
        "{metrics:?}"
    );
    assert!(
        (metrics.final_error - metrics.closest_distance).abs() < 1e-3,
        "{metrics:?}"
    );
}

#[test]
fn same_inputs_give_identical_runs() {
    let a = run("circle", Preset::Default);
    let b = run("circle", Preset::Default);
    assert_eq!(a.ticks, b.ticks);
}

/// The largest joint target speed and acceleration of a run, per joint (from the targets
/// tick to tick: what was commanded, whatever the controller believed).
fn target_rates(r: &simrun::sim::SimResult, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let n = r.ticks[0].target.len();
    let (mut v_max, mut a_max) = (vec![0.0f64; n], vec![0.0f64; n]);
    // The final record repeats the last targets: leave it out.
    let ticks = &r.ticks[..r.ticks.len() - 1];
    let v: Vec<Vec<f64>> = ticks
        .windows(2)
        .map(|w| {
            (0..n)
                .map(|k| (w[1].target[k] - w[0].target[k]) / dt)
                .collect()
        })
        .collect();
    for (i, vi) in v.iter().enumerate() {
        for k in 0..n {
            v_max[k] = v_max[k].max(vi[k].abs());
            if i > 0 {
                a_max[k] = a_max[k].max(((vi[k] - v[i - 1][k]) / dt).abs());
            }
        }
    }
    (v_max, a_max)
}

#[test]
fn no_joint_target_moves_faster_or_accelerates_harder_than_its_limit() {
    use simrun::sim::PerJoint;
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let dt = model.timestep();
    let (v_lim, a_lim) = (0.5, 2.0);
    let tight = LoopParams {
        max_joint_vel: Some(PerJoint::All(v_lim)),
        max_joint_acc: Some(PerJoint::All(a_lim)),
        ..LoopParams::default()
    };
    // Trying to make them be exceeded: a big first move onto the circle, the stretched-out
    // singular start at q = 0 to a goal far away, and the defaults on the same.
    let circle = Trajectory::find("circle").unwrap();
    let fixed = Trajectory::find("fixed").unwrap();
    let cases: [(&Trajectory, &[f64], &LoopParams, f64, f64); 3] = [
        (
            &circle,
            circle.start.as_deref().unwrap(),
            &tight,
            v_lim,
            a_lim,
        ),
        (&fixed, &[0.0; 6], &tight, v_lim, a_lim),
        (
            &fixed,
            &[0.0; 6],
            &LoopParams::default(),
            simrun::sim::DEFAULT_MAX_JOINT_VEL.0,
            simrun::sim::DEFAULT_MAX_JOINT_ACC.0,
        ),
    ];
    for (traj, start, params, v_cap, a_cap) in cases {
        let r = simulate(&model, traj, ee, start, params).unwrap();
        let (v, a) = target_rates(&r, dt);
        for k in 0..6 {
            assert!(
                v[k] <= v_cap * (1.0 + 1e-9),
                "{}: joint {k} at {} rad/s",
                traj.name,
                v[k]
            );
            assert!(
                a[k] <= a_cap * (1.0 + 1e-6),
                "{}: joint {k} at {} rad/s²",
                traj.name,
                a[k]
            );
        }
        let bound: usize = r
            .metrics
            .limit_ticks
            .iter()
            .map(|l| l.velocity + l.acceleration)
            .sum();
        assert!(bound > 0, "{}: the limits should bind", traj.name);
        assert_eq!(r.metrics.limit_ticks.len(), 6);
        assert_eq!(r.metrics.limit_ticks[0].joint, "shoulder_pan_joint");
    }
    // Within the limits the fixed goal is still reached, and the circle tracked.
    let r = simulate(&model, &fixed, ee, &[0.0; 6], &LoopParams::default()).unwrap();
    assert!(r.metrics.final_error < 1e-3, "{}", r.metrics.final_error);
    let r = simulate(
        &model,
        &circle,
        ee,
        circle.start.as_deref().unwrap(),
        &tight,
    )
    .unwrap();
    let (v, _) = target_rates(&r, dt);
    assert!(
        v.iter().any(|v| *v > 0.99 * v_lim),
        "the speed limit binds: {v:?}"
    );
}

#[test]
fn the_posture_pull_holds() {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    // The fixed goal from q = 0: the posture pull toward home in the nullspace moves the
    // redundant joints toward it while the goal is still reached. (On the circle the start is
    // home turned by whole turns on three joints, the same pose: nothing to pull.)
    let traj = Trajectory::find("fixed").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let home = model.key_qpos(model.key("home").unwrap());
    let start = traj.start.as_deref().unwrap();
    let free = simulate(&model, &traj, ee, start, &LoopParams::default()).unwrap();
    let pulled = simulate(
        &model,
        &traj,
        ee,
        start,
        &LoopParams {
            posture: Some(simrun::sim::Posture {
                target: home.clone(),
                gain: 1.0,
            }),
            ..LoopParams::default()
        },
    )
    .unwrap();
    // Home and home + 2π are the same pose on a full-turn joint: the pull takes the nearest.
    let distance = |q: &[f64]| {
        use std::f64::consts::{PI, TAU};
        q.iter()
            .zip(&home)
            .map(|(a, b)| ((a - b + PI).rem_euclid(TAU) - PI).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (d_free, d_pulled) = (
        distance(&free.ticks.last().unwrap().q),
        distance(&pulled.ticks.last().unwrap().q),
    );
    assert!(
        d_pulled < d_free - 0.1,
        "posture: {d_pulled} vs {d_free} rad from home"
    );
    assert!(pulled.metrics.final_error < 1e-3, "{:?}", pulled.metrics);
}

/// The posture gain is a rate: a joint the task leaves free (wrist 2, which does not move
/// the wrist's origin) 1 rad from home closes the gap as `gain · gap` asks, at most at half
/// its speed limit, and stops at home without passing it; the goal is tracked all the while.
#[test]
fn the_posture_pull_closes_a_gap_at_the_rate_its_gain_asks() {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let home = model.key_qpos(model.key("home").unwrap());
    let mut start = home.clone();
    start[4] += 1.0;
    let traj = Trajectory::find("fixed").unwrap();
    let run = |gain: f64| {
        let mut traj = traj.clone();
        // The goal where the wrist is at the start: only the pull moves wrist 2.
        let mut data = simrun::mj::Data::new(&model);
        data.qpos_mut().copy_from_slice(&start);
        data.kinematics();
        traj.set_fixed_goal(data.body_pos(ee.body(&model)).into())
            .unwrap();
        let params = LoopParams {
            duration: 2.0,
            posture: Some(simrun::sim::Posture {
                target: home.clone(),
                gain,
            }),
            ..LoopParams::default()
        };
        simulate(&model, &traj, ee, &start, &params).unwrap()
    };
    let gap_at = |r: &SimResult, t: f64| {
        let tick = r.ticks.iter().find(|k| k.t >= t).unwrap();
        tick.target[4] - home[4]
    };
    // Gain 1/s: the gap decays as e^(−t) (0.37 rad after 1 s).
    let slow = run(1.0);
    let after_1s = gap_at(&slow, 1.0);
    assert!(
        (0.3..0.45).contains(&after_1s),
        "gain 1: {after_1s} rad after 1 s"
    );
    // Gain 20/s asks for 20 rad/s: capped at half of π rad/s, home within about 0.7 s.
    let fast = run(20.0);
    let half_speed = 0.5 * std::f64::consts::PI;
    let after = gap_at(&fast, 0.25);
    assert!(
        after > 1.0 - 0.25 * half_speed * 1.3,
        "gain 20: {after} rad after 0.25 s"
    );
    assert!(
        after < 1.0 - 0.25 * half_speed * 0.6,
        "gain 20: {after} rad after 0.25 s"
    );
    let least = (fast.ticks.iter())
        .map(|k| k.target[4] - home[4])
        .fold(f64::INFINITY, f64::min);
    assert!(
        gap_at(&fast, 1.0).abs() < 1e-3 && least > -1e-3,
        "home, not past it: {least}"
    );
    for r in [&slow, &fast] {
        assert!(
            r.metrics.max_error_after_1s.unwrap() < 1e-3,
            "{:?}",
            r.metrics
        );
    }
}

/// The largest joint target speed of a run, over all joints (rad/s).
fn peak_speed(r: &SimResult, dt: f64) -> f64 {
    target_rates(r, dt).0.into_iter().fold(0.0, f64::max)
}

/// A straight line through the UR5e's wrist singularity (wrist_2 at π: wrist_1 and wrist_3
/// aligned), the tool's orientation held: the damping that grows near the singularity keeps
/// the joint speeds well below their limit, where a fixed damping needs all of it.
#[test]
fn a_path_through_the_wrist_singularity_keeps_joint_speeds_down() {
    use simrun::ik::Kinematics;
    use simrun::kin::ArmKinematics;
    use simrun::sim::LoopOptions;
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let pi = std::f64::consts::PI;
    let singular = [1.5 * pi, -0.5 * pi, 0.5 * pi, 1.5 * pi, pi, 0.0];
    let mut kin = ArmKinematics::new(&model, ee).unwrap();
    let pose = kin.evaluate(&singular, true, &mut nalgebra::DMatrix::zeros(6, 6));
    let (a, b) = (
        pose.position - nalgebra::Vector3::new(0.0, 0.1, 0.0),
        pose.position + nalgebra::Vector3::new(0.0, 0.1, 0.0),
    );
    let o = pose.orientation;
    let text = format!(
        "start = {singular:?}\n[path]\nkind = \"waypoints\"\npoints = [[0, {}, {}, {}], [1, {}, {}, {}], [3, {}, {}, {}]]\norientation = [{}, {}, {}, {}]\n",
        a.x, a.y, a.z, a.x, a.y, a.z, b.x, b.y, b.z, o.w, o.i, o.j, o.k
    );
    let traj = Trajectory::parse(&text, "wrist", "test").unwrap();
    let dt = model.timestep();
    let limit = simrun::sim::DEFAULT_MAX_JOINT_VEL.0;
    // Through the singularity as the local step goes (a plan would look for another branch).
    let direct = LoopParams {
        approach: simrun::sim::ApproachMode::Direct,
        ..LoopParams::default()
    };
    let damped = simulate(&model, &traj, ee, &singular, &direct).unwrap();
    let fixed = LoopParams {
        options: LoopOptions {
            singularity_damping: false,
            ..LoopParams::default().options
        },
        ..direct.clone()
    };
    let plain = simulate(&model, &traj, ee, &singular, &fixed).unwrap();
    let (peak_damped, peak_plain) = (peak_speed(&damped, dt), peak_speed(&plain, dt));
    assert!(
        peak_plain <= limit * (1.0 + 1e-9) && peak_plain > 0.99 * limit,
        "{peak_plain}"
    );
    assert!(peak_damped < 0.8 * limit, "{peak_damped} rad/s");
    // It does pass through: the task Jacobian is singular on the way, and the summary says so.
    assert!(
        damped.metrics.min_manipulability < 1e-6,
        "{:?}",
        damped.metrics
    );
    assert!(damped.metrics.final_error.is_finite());
}

/// A goal 20 cm beyond the arm's reach: the arm stretches to the closest point it can reach,
/// stays there without a joint speed spike, and the summary says "unreachable" and how far.
#[test]
fn a_goal_out_of_reach_settles_at_the_closest_point_and_says_so() {
    use simrun::sim::Status;
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let run_to = |goal: nalgebra::Vector3<f64>| {
        let mut traj = Trajectory::find("fixed").unwrap();
        traj.set_fixed_goal(goal.into()).unwrap();
        simulate(&model, &traj, ee, &[0.0; 6], &LoopParams::default()).unwrap()
    };
    // The closest point toward a goal far away: the edge of the workspace in that direction.
    let far = nalgebra::Vector3::new(2.0, 0.3, 0.5);
    let edge = run_to(far).ticks.last().unwrap().ee;
    let goal = edge + (far - edge).normalize() * 0.2;
    let r = run_to(goal);
    let m = &r.metrics;
    assert_eq!(m.status, Status::Unreachable, "{m:?}");
    assert!((m.closest_distance - 0.2).abs() < 5e-3, "{m:?}");
    assert!(
        (m.final_error - m.closest_distance).abs() < 1e-3,
        "the arm settles where its targets are: {m:?}"
    );
    // Settled: the last second barely moves.
    let late: Vec<_> = r.ticks.iter().filter(|t| t.t >= 3.0).collect();
    let drift = (late[0].ee - late.last().unwrap().ee).norm();
    assert!(drift < 1e-3, "still moving {drift} m in the last second");
    assert!(
        peak_speed(&r, model.timestep()) <= simrun::sim::DEFAULT_MAX_JOINT_VEL.0 * (1.0 + 1e-9)
    );
    // A reachable goal says "reached".
    assert_eq!(
        run_to(edge - (far - edge).normalize() * 0.1).metrics.status,
        Status::Reached
    );
}
