//! The arm among the world's geometry: scenes of our own, made of primitives, in
//! which the collision avoidance must keep the arm out of an obstacle, a table and its own
//! links, with MuJoCo's own collision detection as the judge on the logged joint positions.

use crate::common;

use simrun::ik::Kinematics;
use simrun::kin::EndEffector;
use simrun::mj::{Data, GeomId, Model};
use simrun::sim::{simulate, LoopParams, SimResult, Status};
use simrun::traj::Trajectory;
use simrun::world::{Clearance, Surroundings};

fn model(name: &str) -> Model {
    Model::from_xml_path(&common::repo().join("tests/models").join(name)).expect("test model loads")
}

fn ur5e_end(model: &Model) -> EndEffector {
    EndEffector::find(model, "wrist_3_link", Some("attachment_site")).expect("the UR5e's site")
}

/// A run from the model's home keyframe, as the command line starts a model file's arm
/// (the built-in UR5e starts at the trajectory's own start).
fn run(model: &Model, traj: &Trajectory, params: &LoopParams) -> SimResult {
    let start = model.key_qpos(model.key("home").expect("a home keyframe"));
    simulate(model, traj, ur5e_end(model), &start, params).expect("the run completes")
}

/// A run of the built-in UR5e from the trajectory's start.
fn run_builtin(model: &Model, traj: &Trajectory, params: &LoopParams) -> SimResult {
    let start = traj.start.clone().expect("a start pose");
    simulate(model, traj, ur5e_end(model), &start, params).expect("the run completes")
}

/// tests/models/arm7_self.xml with its fixed goal beside the head on the shoulder, and its
/// start pose.
fn head_case() -> (Model, EndEffector, Trajectory, Vec<f64>) {
    let model = model("arm7_self.xml");
    let ee = EndEffector::find(&model, "link7", None).unwrap();
    let mut traj = Trajectory::find("fixed").unwrap();
    traj.set_fixed_goal([0.05, 0.15, 0.45]).unwrap();
    let start = model.key_qpos(model.key("home").unwrap());
    (model, ee, traj, start)
}

fn no_collision() -> LoopParams {
    LoopParams {
        avoidance: None,
        ..LoopParams::default()
    }
}

/// The deepest overlap (m, ≥ 0) MuJoCo's own collision detection finds between the geom
/// `name` and anything else, over every logged tick (the scenes' arms are all of `qpos`).
fn deepest_penetration(model: &Model, result: &SimResult, name: &str) -> f64 {
    let geom = (0..model.ngeom())
        .map(GeomId)
        .find(|g| model.geom_name(*g) == name)
        .expect("the named geom");
    let mut data = Data::new(model);
    let mut deepest = 0.0f64;
    for tick in &result.ticks {
        data.qpos_mut().copy_from_slice(&tick.q);
        data.collide();
        for c in data.contacts().filter(|c| c.geoms.contains(&geom)) {
            deepest = deepest.max(-c.distance);
        }
    }
    deepest
}

/// RMS error (m) over the ticks after 1 s that are away from the obstacle: no pair within
/// 1 cm of the margin at the targets, nor in the 0.2 s before (the arm catching up after it
/// was held).
fn rms_away(result: &SimResult, margin: f64) -> (f64, usize) {
    let window = 100; // ticks: 0.2 s at 2 ms
    let clear: Vec<bool> = result
        .ticks
        .iter()
        .map(|t| t.clearance.is_none_or(|d| d > margin + 0.01))
        .collect();
    let picked: Vec<f64> = (0..result.ticks.len())
        .filter(|&i| {
            result.ticks[i].t >= 1.0 && clear[i.saturating_sub(window)..=i].iter().all(|c| *c)
        })
        .map(|i| result.ticks[i].error)
        .collect();
    let rms = (picked.iter().map(|e| e * e).sum::<f64>() / picked.len() as f64).sqrt();
    (rms, picked.len())
}

/// The run with avoidance on and the same run with it off, and the deepest each pressed into
/// the geom `name` (m), printed: the check bites only if the run without avoidance presses in.
fn with_and_without(
    model: &Model,
    name: &str,
    go: impl Fn(&LoopParams) -> SimResult,
) -> (SimResult, f64, f64) {
    let (kept, pressed) = (go(&LoopParams::default()), go(&no_collision()));
    let depths = (
        deepest_penetration(model, &kept, name),
        deepest_penetration(model, &pressed, name),
    );
    eprintln!(
        "{name}: deepest penetration {:.2} mm with avoidance, {:.2} mm without",
        depths.0 * 1e3,
        depths.1 * 1e3
    );
    (kept, depths.0, depths.1)
}

#[test]
fn a_post_on_the_circle_holds_the_arm_at_the_margin_and_it_tracks_away_from_it() {
    let model = model("ur5e_obstacle.xml");
    let traj = Trajectory::find("circle").unwrap();
    let params = LoopParams::default();
    let margin = params.avoidance.unwrap().margin;
    let (kept, kept_depth, pressed_depth) =
        with_and_without(&model, "obstacle", |p| run(&model, &traj, p));
    assert!(
        pressed_depth > 1e-3,
        "the check bites: without avoidance the arm presses in"
    );
    assert!(
        kept_depth <= 1e-3,
        "with avoidance: {:.3} mm deep",
        kept_depth * 1e3
    );
    // The targets themselves stay at the margin, give or take the linearisation.
    let closest = kept
        .metrics
        .closest_pair
        .as_ref()
        .expect("a pair came near");
    assert!(closest.distance > 0.8 * margin, "{closest:?}");
    assert!(
        closest.geoms.contains(&"obstacle".to_string()),
        "{closest:?}"
    );
    assert!(kept.metrics.blocked_ticks > 0);
    let (rms, n) = rms_away(&kept, margin);
    eprintln!("post: RMS away from it {:.4} mm over {n} ticks", rms * 1e3);
    assert!(
        n > 400,
        "enough of the circle is away from the post: {n} ticks"
    );
    assert!(
        rms <= 1e-3,
        "tracking away from the post: {:.3} mm RMS",
        rms * 1e3
    );
    // The goal passes through the post at t = 1.5 s and 3.5 s. The full run ends with the
    // arm catching up behind the goal, on its way; a run that ends with the goal inside the
    // post ends blocked, naming the pair.
    assert!(kept.metrics.final_error > params.tol);
    assert_eq!(kept.metrics.status, Status::OnTheWay, "{:?}", kept.metrics);
    let short = LoopParams {
        duration: 3.5,
        ..params
    };
    let held = run(&model, &traj, &short);
    assert_eq!(held.metrics.status, Status::Blocked, "{:?}", held.metrics);
    let by = held.metrics.blocked_by.as_ref().expect("the blocking pair");
    assert_eq!(by.geoms[1], "obstacle");
    assert_eq!(by.bodies[1], "world");
    assert!(by.distance > 0.0 && by.distance < 2.0 * margin, "{by:?}");
    assert!(
        held.metrics.final_error > params.tol,
        "never blocked at the goal"
    );
}

#[test]
fn a_path_that_dips_into_a_table_stops_above_it_and_follows_again() {
    let model = model("ur5e_table.xml");
    let traj = Trajectory::from_file(&common::repo().join("tests/trajectories/dip.toml")).unwrap();
    let (kept, kept_depth, pressed_depth) =
        with_and_without(&model, "table", |p| run(&model, &traj, p));
    assert!(pressed_depth > 1e-3, "the check bites");
    assert!(kept_depth <= 1e-3, "{:.3} mm deep", kept_depth * 1e3);
    let closest = kept
        .metrics
        .closest_pair
        .as_ref()
        .expect("the table came near");
    assert_eq!(closest.geoms[1], "table");
    // Held above the table while the goal is below it, then back on the path: reached.
    let at = |t: f64| kept.ticks.iter().find(|k| k.t >= t).unwrap();
    assert!(
        at(2.0).error > 0.05,
        "held above the table at the bottom of the dip"
    );
    assert!(at(2.0).clearance.unwrap() < 0.01, "at the table then");
    assert_eq!(kept.metrics.status, Status::Reached, "{:?}", kept.metrics);
    assert!(kept.metrics.final_error < 1e-4);
}

#[test]
fn a_redundant_arm_sent_into_its_own_head_stops_at_the_margin() {
    // tests/models/arm7_self.xml: a head on the shoulder, a goal just beside it that the
    // wrist cannot reach without passing through it.
    let (model, ee, traj, start) = head_case();
    // The local step's way, into the head (the plan goes round it: the next test).
    let go = |params: &LoopParams| {
        let direct = LoopParams {
            approach: simrun::sim::ApproachMode::Direct,
            ..params.clone()
        };
        simulate(&model, &traj, ee, &start, &direct).unwrap()
    };
    let params = LoopParams::default();
    let margin = params.avoidance.unwrap().margin;
    let (kept, kept_depth, pressed_depth) = with_and_without(&model, "head", go);
    // Without avoidance the wrist presses into the head until the contact holds it.
    assert!(pressed_depth > 0.3e-3, "the check bites: {pressed_depth}");
    assert_eq!(
        kept_depth, 0.0,
        "with avoidance the wrist never touches its head"
    );
    assert_eq!(kept.metrics.status, Status::Blocked, "{:?}", kept.metrics);
    let by = kept.metrics.blocked_by.as_ref().unwrap();
    assert_eq!(
        by.bodies,
        ["head".to_string(), "link7".to_string()],
        "a pair of the arm's own"
    );
    assert!(
        by.distance > 0.8 * margin && by.distance < 1.2 * margin,
        "{by:?}"
    );
    assert!(kept.metrics.final_error > params.tol);
}

/// The same goal beside the head with the plan: the local branch would press the wrist into
/// the head, so the run first moves in joint space to a solution clear of it, and reaches the
/// goal without touching (a Sawyer-like case: collision-free solutions exist).
#[test]
fn a_redundant_arm_goes_round_its_own_head_to_a_solution_clear_of_it() {
    let (model, ee, traj, start) = head_case();
    for params in [LoopParams::default(), no_collision()] {
        let run = simulate(&model, &traj, ee, &start, &params).unwrap();
        let m = &run.metrics;
        let plan = &m.approach;
        eprintln!(
            "head, plan (avoidance {}): {plan:?}, final error {:.4} mm, {:?}",
            params.avoidance.is_some(),
            m.final_error * 1e3,
            m.status
        );
        assert!(plan.branch_found && !plan.local, "{plan:?}");
        assert!(plan.local_break.is_some(), "{plan:?}");
        assert_eq!(m.status, Status::Reached, "{m:?}");
        assert!(m.final_error < 1e-4, "{m:?}");
        assert_eq!(deepest_penetration(&model, &run, "head"), 0.0);
    }
}

/// tests/models/arm7_collar.xml: a hub on the first link 2.0-2.6 mm from a collar fixed to
/// the world, whichever way the first joint turns; inside the margin from the start. Such a
/// pair is kept about as far apart as it starts (`kept_apart`), not at the margin: held to
/// "no closer" at the margin, the first joint could turn only the way that widens the gap,
/// and the circle was blocked by it (82 mm RMS before). The pair must be in play, the run must track, and
/// MuJoCo must find no contact of the hub on any logged tick.
#[test]
fn a_pair_inside_the_margin_from_the_start_is_kept_half_its_gap_apart_and_pins_no_joint() {
    use simrun::arm::{Arm, ArmSpec, ModelSource};
    let spec = ArmSpec {
        model: ModelSource::File(common::repo().join("tests/models/arm7_collar.xml")),
        body: "link7".into(),
        site: None,
    };
    let arm = Arm::load(&spec).unwrap();
    let margin = LoopParams::default().avoidance.unwrap().margin;
    for name in ["circle", "square"] {
        let setup = arm.setup(&Trajectory::find(name).unwrap()).unwrap();
        let r = simulate(
            &arm.model,
            &setup.trajectory,
            arm.ee,
            &setup.start,
            &LoopParams::default(),
        )
        .unwrap();
        let m = &r.metrics;
        let closest = m.closest_pair.as_ref().expect("the collar is near");
        assert_eq!(closest.geoms, ["hub", "collar"], "{name}: {closest:?}");
        let start = r.ticks[0].clearance.unwrap();
        assert!(
            (0.0019..margin).contains(&start),
            "{name}: the pair starts inside the margin: {start}"
        );
        let [inside] = &m.start_inside_margin[..] else {
            panic!("{name}: one pair inside the margin at the start: {m:?}");
        };
        assert_eq!(inside.geoms, ["hub", "collar"]);
        assert!((inside.distance - start).abs() < 1e-9, "{inside:?}");
        let kept = simrun::world::kept_apart(start, margin);
        assert!(
            kept > 0.0 && kept < start && closest.distance >= kept - 1e-6,
            "{name}: kept {kept} apart: {closest:?}"
        );
        assert_eq!(m.status, Status::Reached, "{name}: {m:?}");
        assert!(
            m.blocked_by.is_none() && m.held_back_by.is_none(),
            "{name}: {m:?}"
        );
        if name == "circle" {
            let rms = m.rms_error_after_1s.unwrap();
            assert!(rms < 1e-4, "circle: {:.3} mm RMS", rms * 1e3);
        }
        assert_eq!(deepest_penetration(&arm.model, &r, "hub"), 0.0, "{name}");
    }
}

#[test]
fn free_space_runs_exactly_as_without_avoidance_or_a_plan() {
    // The built-in UR5e's only pair is its links against the floor, far below the circle.
    // Each path's local branch stays in range and clear, so the plan changes nothing either.
    let model = Model::from_xml_string(simrun::arm::BUILTIN_MODEL, "ur5e.xml").unwrap();
    let direct = LoopParams {
        approach: simrun::sim::ApproachMode::Direct,
        ..LoopParams::default()
    };
    for name in ["circle", "square", "fixed"] {
        let traj = Trajectory::find(name).unwrap();
        let on = run_builtin(&model, &traj, &LoopParams::default());
        assert!(on.metrics.approach.local && on.metrics.approach.branch_found);
        let unplanned = run_builtin(&model, &traj, &direct);
        assert_eq!(on.ticks, unplanned.ticks, "{name}: as --approach direct");
        let off = run_builtin(&model, &traj, &no_collision());
        assert_eq!(on.ticks.len(), off.ticks.len());
        for (a, b) in on.ticks.iter().zip(&off.ticks) {
            assert_eq!(
                (&a.q, &a.target, a.error),
                (&b.q, &b.target, b.error),
                "{name} at t = {}",
                a.t
            );
            // A fast arm looks further ahead than the margin plus DETECTION (the way it
            // covers before its joints stop); nothing is nearer than that.
            let far = simrun::world::DETECTION + 0.005;
            assert!(
                name == "fixed" || a.clearance.is_some_and(|d| d > far),
                "{name}: nothing near at t = {}: {:?}",
                a.t,
                a.clearance
            );
        }
        assert_eq!(on.metrics.blocked_ticks, 0);
        // The fixed goal's start pose has the wrist 2 cm above the floor: near, never held.
        assert!(
            name == "fixed"
                || (on.metrics.closest_pair.as_ref())
                    .is_none_or(|p| p.distance > simrun::world::DETECTION + 0.005),
            "{name}: {:?}",
            on.metrics.closest_pair
        );
        assert_eq!(on.metrics.status, off.metrics.status);
    }
}

/// The pairs simrun measures are the ones MuJoCo collides: at configurations where the arm
/// folds onto itself and the scene, every overlap MuJoCo's own `mj_collision` reports
/// between an arm geom and another is among the measured pairs with a negative distance, and
/// every measured overlap deeper than a millimetre is one MuJoCo reports.
#[test]
fn the_measured_pairs_are_the_pairs_mujoco_collides() {
    let model = model("arm7_self.xml");
    let ee = EndEffector::find(&model, "link7", None).unwrap();
    let chain = simrun::drive::arm_chain(&model, ee.body(&model)).unwrap();
    let drives = simrun::drive::arm_drives(&model, ee.body(&model)).unwrap();
    let kin = simrun::kin::ArmKinematics::new(&model, ee).unwrap();
    let world = Surroundings::new(&model, &chain, 0.005);
    let mut clearance = Clearance::new(&world, &kin, &drives);
    let mut data = Data::new(&model);
    let arm: Vec<bool> = (0..model.ngeom())
        .map(|g| {
            chain
                .iter()
                .any(|c| model.body_weld(model.geom_body(GeomId(g))) == c.id)
        })
        .collect();
    let (mut seen, mut checked) = (0, 0);
    for q in configurations(&kin, 400) {
        for (d, v) in drives.iter().zip(&q) {
            data.qpos_mut()[d.qpos_adr] = *v;
        }
        data.collide();
        let arm_first = |[a, b]: [GeomId; 2]| match (arm[a.0], arm[b.0]) {
            (true, true) => Some([a.min(b), a.max(b)]),
            (true, false) => Some([a, b]),
            (false, true) => Some([b, a]),
            _ => None,
        };
        let overlapping = |depth: f64| -> Vec<[GeomId; 2]> {
            data.contacts()
                .filter(|c| c.distance < -depth)
                .filter_map(|c| arm_first(c.geoms))
                .collect()
        };
        let (mujoco, mujoco_any) = (overlapping(1e-3), overlapping(0.0));
        let near = clearance.measure(&data, &q).to_vec();
        let ours = |depth: f64| -> Vec<[GeomId; 2]> {
            near.iter()
                .filter(|p| p.distance < -depth)
                .map(|p| {
                    let [a, b] = p.geoms;
                    if arm[b.0] {
                        [a.min(b), a.max(b)]
                    } else {
                        [a, b]
                    }
                })
                .collect()
        };
        let (ours_deep, ours_any) = (ours(2e-3), ours(0.0));
        for pair in &mujoco {
            assert!(
                ours_any.contains(pair),
                "MuJoCo collides {pair:?} at q = {q:?}; simrun measured {near:?}"
            );
        }
        for pair in &ours_deep {
            assert!(
                mujoco_any.contains(pair),
                "simrun measured an overlap MuJoCo does not collide: {pair:?} at q = {q:?}"
            );
        }
        seen += mujoco.len();
        checked += 1;
    }
    eprintln!("{checked} configurations, {seen} overlaps MuJoCo found, all measured");
    assert!(
        seen > 50,
        "the configurations fold the arm onto itself often enough: {seen}"
    );
}

/// `n` configurations spread over the joint ranges (a fixed xorshift sequence).
fn configurations(kin: &simrun::kin::ArmKinematics, n: usize) -> Vec<Vec<f64>> {
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    (0..n)
        .map(|_| {
            kin.limits()
                .iter()
                .map(|(lo, hi)| {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    lo + (hi - lo) * (rng >> 11) as f64 / (1u64 << 53) as f64
                })
                .collect()
        })
        .collect()
}

/// simrun's distances (parry's exact queries) against MuJoCo's own: on current MuJoCo,
/// `mj_geomDistance` for every measured pair that is apart (both iterative: within 50 µm),
/// and the same sign for those that overlap; on both builds, the depth of every overlap
/// MuJoCo's dedicated routines find (spheres, capsules, boxes, planes: exact in 2.2 too; its
/// cylinders go through MPR, an estimate, and are left out of that comparison).
#[test]
fn distances_agree_with_mujoco() {
    let model = model("arm7_self.xml");
    let ee = EndEffector::find(&model, "link7", None).unwrap();
    let chain = simrun::drive::arm_chain(&model, ee.body(&model)).unwrap();
    let drives = simrun::drive::arm_drives(&model, ee.body(&model)).unwrap();
    let kin = simrun::kin::ArmKinematics::new(&model, ee).unwrap();
    let world = Surroundings::new(&model, &chain, 0.005);
    let mut clearance = Clearance::new(&world, &kin, &drives);
    let mut data = Data::new(&model);
    // The pairs whose overlap MuJoCo measures as the distance between the surfaces: spheres,
    // capsules and planes among themselves, and a box against a sphere or a plane. (Against a
    // box, a capsule whose axis is inside reports its radius, and box on box half the depth;
    // cylinders go through MPR, an estimate.)
    use simrun::mj::GeomShape as S;
    let exact_in_mujoco = |[a, b]: [GeomId; 2]| {
        let round = |s: &S| matches!(s, S::Sphere(_) | S::Capsule { .. } | S::Plane);
        match (model.geom_shape(a), model.geom_shape(b)) {
            (x, y) if round(&x) && round(&y) => true,
            (S::Box(_), S::Sphere(_) | S::Plane) | (S::Sphere(_) | S::Plane, S::Box(_)) => true,
            _ => false,
        }
    };
    let (mut worst_overlap, mut overlaps) = (0.0f64, 0);
    let (mut worst_distance, mut distances) = (0.0f64, 0);
    for q in configurations(&kin, 300) {
        for (d, v) in drives.iter().zip(&q) {
            data.qpos_mut()[d.qpos_adr] = *v;
        }
        data.collide();
        let near = clearance.measure(&data, &q).to_vec();
        for c in data.contacts().filter(|c| exact_in_mujoco(c.geoms)) {
            let [a, b] = c.geoms;
            if let Some(p) = near.iter().find(|p| p.geoms == [a, b] || p.geoms == [b, a]) {
                // Box pairs give several contacts; the deepest is the pair's distance.
                let deepest = data
                    .contacts()
                    .filter(|d| d.geoms == c.geoms)
                    .map(|d| d.distance)
                    .fold(f64::INFINITY, f64::min);
                let diff = (p.distance - deepest).abs();
                worst_overlap = worst_overlap.max(diff);
                overlaps += 1;
            }
        }
        for p in &near {
            if let Some((d, _)) = data.geom_distance(p.geoms, 1.0) {
                // Separated, both are distances between surfaces; overlapping, the two
                // measure depth differently (MuJoCo's is not the least translation), so only
                // the sign is compared there.
                if d > 0.0 {
                    worst_distance = worst_distance.max((p.distance - d).abs());
                } else {
                    assert!(p.distance < 1e-6, "overlap {d} measured as {}", p.distance);
                }
                distances += 1;
            }
        }
    }
    eprintln!(
        "overlaps: {overlaps} compared with mj_collision, worst difference {:.2e} m; distances: {distances} compared with mj_geomDistance, worst difference {:.2e} m",
        worst_overlap, worst_distance
    );
    assert!(overlaps > 100, "enough overlaps to compare: {overlaps}");
    assert!(worst_overlap < 1e-6, "{worst_overlap}");
    if simrun::mj::HEADER_VERSION >= 300 {
        assert!(distances > 1000, "{distances}");
        assert!(worst_distance < 5e-5, "{worst_distance}");
    } else {
        assert_eq!(distances, 0, "2.2 has no mj_geomDistance");
    }
}

/// The blog's start and the circle with the tool pointing down (`--quat 0,1,0,0`): the local
/// step heads for wrist 1 at +2π and stays there, held at the range end. The plan finds the
/// branch that stays inside the ranges along the whole circle, moves there in joint space and
/// tracks it: the path's figures count from the end of that move.
#[test]
fn a_pose_circle_that_traps_the_local_step_is_tracked_on_a_branch_found_before_the_run() {
    let model = Model::from_xml_string(simrun::arm::BUILTIN_MODEL, "ur5e.xml").unwrap();
    let ee = EndEffector::find(&model, "wrist_3_link", None).unwrap();
    let mut traj = Trajectory::find("circle").unwrap();
    traj.set_orientation(simrun::ik::quaternion_wxyz([0.0, 1.0, 0.0, 0.0]).unwrap());
    let start = traj.start.clone().unwrap();
    let go = |approach| {
        let params = LoopParams {
            approach,
            ..LoopParams::default()
        };
        simulate(&model, &traj, ee, &start, &params).expect("the run completes")
    };
    let direct = go(simrun::sim::ApproachMode::Direct);
    assert!(direct.metrics.hit_joint_limit, "{:?}", direct.metrics);
    assert_ne!(direct.metrics.status, Status::Reached);
    assert!(
        direct.metrics.rms_rot_error_after_1s.unwrap() > 0.03,
        "trapped"
    );

    let planned = go(simrun::sim::ApproachMode::Plan);
    let m = &planned.metrics;
    let plan = &m.approach;
    assert!(plan.branch_found && !plan.local, "{plan:?}");
    assert!(plan.duration_s > 0.1 && plan.duration_s < 3.0, "{plan:?}");
    let rms = m.rms_error_after_1s.unwrap();
    let rot = m.rms_rot_error_after_1s.unwrap();
    eprintln!(
        "trap: approach {:.3} s, then RMS {:.4} mm and {:.4} mrad (direct: {:.2} mm, {:.1} mrad)",
        plan.duration_s,
        rms * 1e3,
        rot * 1e3,
        direct.metrics.rms_error_after_1s.unwrap() * 1e3,
        direct.metrics.rms_rot_error_after_1s.unwrap() * 1e3
    );
    assert!(rms <= 1e-4 && rot <= 1e-3, "{m:?}");
    assert_eq!(m.status, Status::Reached);
    // The whole run, approach included: simulated for the approach and the path's 4 s, the
    // joints inside their ranges and below their speed limits, nothing pressed into the floor.
    let dt = model.timestep();
    let last = planned.ticks.last().unwrap().t;
    assert!((last - (plan.duration_s + 4.0)).abs() < dt / 2.0, "{last}");
    assert_eq!(m.ticks, 2000, "the path's ticks");
    let kin = simrun::kin::ArmKinematics::new(&model, ee).unwrap();
    let limit = simrun::sim::DEFAULT_MAX_JOINT_VEL.0;
    for pair in planned.ticks.windows(2) {
        for (k, (a, b)) in pair[0].target.iter().zip(&pair[1].target).enumerate() {
            let (lo, hi) = kin.limits()[k];
            assert!((lo..=hi).contains(b));
            assert!(
                (b - a).abs() / dt <= limit + 1e-6,
                "joint {k} at t = {}",
                pair[1].t
            );
        }
    }
    assert!(deepest_penetration(&model, &planned, "floor") <= 1e-3);
    // The frames cover the approach too: 60 Hz of everything simulated.
    assert_eq!(
        planned.frames.len(),
        simrun::sim::frame_count(last, 60.0),
        "frames"
    );
}

/// A path with no branch clear of the world (it dips into the table) is said so before the run,
/// which then tracks as the local step does.
#[test]
fn a_path_with_no_clear_branch_is_reported_and_tracked_directly() {
    let model = model("ur5e_table.xml");
    let traj = Trajectory::from_file(&common::repo().join("tests/trajectories/dip.toml")).unwrap();
    let planned = run(&model, &traj, &LoopParams::default());
    let plan = &planned.metrics.approach;
    assert!(!plan.branch_found, "{plan:?}");
    assert!(plan.duration_s == 0.0 && plan.branch_start.is_none());
    let why = plan
        .local_break
        .as_deref()
        .expect("where the local branch breaks");
    // It breaks where the path comes within the margin of the table, before it dips in.
    assert!(
        why.contains("table") && why.contains("come within the collision margin"),
        "{why}"
    );
    let direct = run(
        &model,
        &traj,
        &LoopParams {
            approach: simrun::sim::ApproachMode::Direct,
            ..LoopParams::default()
        },
    );
    assert_eq!(planned.ticks.len(), direct.ticks.len());
    assert_eq!(planned.metrics.final_error, direct.metrics.final_error);
}

/// models/two_ur5e.xml, two arms side by side whose links can touch: either arm tracks the
/// circle with the other simulated beside it (held by its servos at home), and the left hand
/// sent to where the right hand is stops at the margin, the status naming the right arm's
/// link, without touching it: MuJoCo's own collision on every frame's whole qpos (both arms)
/// finds no overlap between the arms.
#[test]
fn in_the_two_arm_scene_each_arm_tracks_and_the_other_arm_blocks() {
    let model = Model::from_xml_path(&common::repo().join("models/two_ur5e.xml"))
        .expect("the two-arm scene loads");
    let start = model.key_qpos(model.key("home").expect("a home keyframe"));
    let end = |side: &str| {
        EndEffector::find(
            &model,
            &format!("{side}/wrist_3_link"),
            Some(&format!("{side}/attachment_site")),
        )
        .expect("each arm's site")
    };
    let params = LoopParams::default();
    for side in ["left", "right"] {
        let circle = simulate(
            &model,
            &Trajectory::find("circle").unwrap(),
            end(side),
            &start,
            &params,
        )
        .expect("the run completes");
        let rms = circle.metrics.rms_error_after_1s.unwrap();
        assert!(rms <= 1e-4, "{side} arm: circle RMS {:.4} mm", rms * 1e3);
        assert!(
            circle.metrics.collision_pairs > 0,
            "the other arm's pairs are watched"
        );
    }

    // The right arm's end effector at home, as the left arm's goal.
    let mut data = Data::new(&model);
    data.qpos_mut().copy_from_slice(&start);
    data.kinematics();
    let right_hand = end("right").pose(&data).position;
    let mut meet = Trajectory::find("fixed").unwrap();
    meet.set_fixed_goal(right_hand.into()).unwrap();
    let result = simulate(&model, &meet, end("left"), &start, &params).expect("the run completes");
    assert_eq!(
        result.metrics.status,
        Status::Blocked,
        "{:?}",
        result.metrics.status
    );
    let pair = result
        .metrics
        .blocked_by
        .as_ref()
        .expect("the blocking pair");
    assert!(
        pair.bodies[0].starts_with("left/") && pair.bodies[1].starts_with("right/"),
        "blocked by {:?}",
        pair.bodies
    );
    let floor = (0..model.ngeom())
        .map(GeomId)
        .find(|g| model.geom_name(*g) == "floor")
        .unwrap();
    let mut deepest = 0.0f64;
    for frame in &result.frames {
        data.qpos_mut().copy_from_slice(&frame.qpos);
        data.collide();
        for c in data.contacts().filter(|c| !c.geoms.contains(&floor)) {
            deepest = deepest.max(-c.distance);
        }
    }
    assert!(
        deepest <= 0.0,
        "the arms overlap by {:.2} mm",
        deepest * 1e3
    );
}
