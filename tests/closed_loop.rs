//! The closed loop on the real MuJoCo: the default controller converges and tracks, the blog
//! controller reproduces its sag and lag.

use simrun::arm::BUILTIN_MODEL;
use simrun::kin::EndEffector;
use simrun::mj::Model;
use simrun::sim::{simulate, Controller, LoopParams, SimResult};
use simrun::traj::Trajectory;

fn run(traj: &str, controller: Controller) -> SimResult {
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
    let r = run("fixed", Controller::Default);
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
fn default_controller_tracks_the_circle_within_two_millimetres_rms() {
    let r = run("circle", Controller::Default);
    assert!(
        r.metrics.rms_error_after_1s <= 2e-3,
        "RMS {} m",
        r.metrics.rms_error_after_1s
    );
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
fn blog_controller_sags_and_lags() {
    let fixed = run("fixed", Controller::Blog);
    // From q = 0 the blog's loop is still about 10 cm away after 4 s.
    assert!(
        fixed.metrics.final_error > 0.05,
        "final {}",
        fixed.metrics.final_error
    );
    let circle = run("circle", Controller::Blog);
    assert!(
        circle.metrics.rms_error_after_1s > 0.05,
        "RMS {}",
        circle.metrics.rms_error_after_1s
    );
}

#[test]
fn ticks_are_counted_with_integers_and_frames_are_at_60_hz() {
    let r = run("circle", Controller::Default);
    assert_eq!(r.metrics.ticks, 2000);
    assert_eq!(r.ticks.len(), 2001);
    assert!((r.ticks.last().unwrap().t - 4.0).abs() < 1e-12);
    assert_eq!(r.frames.len(), 240);
    for (k, f) in r.frames.iter().enumerate() {
        assert_eq!(f.index, k);
        assert!((f.t - k as f64 / 60.0).abs() < 1e-12);
    }
}

#[test]
fn joint_targets_stay_inside_the_ranges() {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let servos = model
        .arm_servos(model.body("wrist_3_link").unwrap())
        .unwrap();
    // A goal beyond reach drives joints toward their limits.
    let mut traj = Trajectory::find("fixed").unwrap();
    traj.set_fixed_goal([2.0, 0.0, 0.5]).unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let params = LoopParams {
        options: LoopParams::default().options,
        ..LoopParams::default()
    };
    let r = simulate(&model, &traj, ee, &[0.0; 6], &params).unwrap();
    for tick in &r.ticks {
        for s in &servos {
            let (lo, hi) = s.range.unwrap();
            let q = tick.q[s.qpos_adr];
            assert!(q.is_finite() && q >= lo - 1e-3 && q <= hi + 1e-3);
        }
    }
    // Unreachable: the run ends away from the goal, but finite.
    assert!(r.metrics.final_error > 0.5 && r.metrics.final_error.is_finite());
}

#[test]
fn same_inputs_give_identical_runs() {
    let a = run("circle", Controller::Default);
    let b = run("circle", Controller::Default);
    assert_eq!(a.ticks, b.ticks);
}

#[test]
fn the_joint_step_cap_and_the_posture_pull_hold() {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let traj = Trajectory::find("circle").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let cap = 0.002;
    let params = LoopParams {
        max_joint_step: Some(cap),
        ..LoopParams::default()
    };
    let r = simulate(&model, &traj, ee, traj.start.as_deref().unwrap(), &params).unwrap();
    let largest = r
        .ticks
        .windows(2)
        .flat_map(|w| {
            w[0].target
                .iter()
                .zip(&w[1].target)
                .map(|(a, b)| (b - a).abs())
        })
        .fold(0.0, f64::max);
    assert!(
        largest <= cap + 1e-12,
        "largest target change {largest} rad"
    );
    assert!(
        largest > cap * 0.5,
        "the cap should bind on the circle's first move"
    );

    // Pulling toward home in the nullspace moves the redundant joints toward it while the
    // circle is still tracked.
    let home = model.key_qpos(model.key("home").unwrap());
    let free = simulate(
        &model,
        &traj,
        ee,
        traj.start.as_deref().unwrap(),
        &LoopParams::default(),
    )
    .unwrap();
    let pulled = simulate(
        &model,
        &traj,
        ee,
        traj.start.as_deref().unwrap(),
        &LoopParams {
            posture: Some(home.clone()),
            posture_gain: 0.05,
            ..LoopParams::default()
        },
    )
    .unwrap();
    let distance = |q: &[f64]| {
        q.iter()
            .zip(&home)
            .map(|(a, b)| (a - b).powi(2))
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
    assert!(pulled.metrics.rms_error_after_1s < 5e-3);
}
