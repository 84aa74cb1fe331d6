//! The IK solvers on the real MuJoCo model: convergence checked by MuJoCo's own forward
//! kinematics, unreachable targets, singular starts, limits, determinism, and the CLI.

use crate::common;

use std::f64::consts::FRAC_PI_2;

use nalgebra::{DMatrix, UnitQuaternion, Vector3};
use simrun::arm::BUILTIN_MODEL;
use simrun::ik::{self, Kinematics, Solution, SolveOptions, SolverKind, Target};
use simrun::kin::{ArmKinematics, EndEffector};
use simrun::mj::{Data, Model};

use common::{assert_success, simrun, workdir};

fn model() -> Model {
    Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap()
}

/// Seeded configurations inside the limits.
fn random_configurations(limits: &[(f64, f64)], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut s = seed;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            limits
                .iter()
                .map(|&(lo, hi)| lo + (hi - lo) * next())
                .collect()
        })
        .collect()
}

/// The pose at `q` from a fresh MuJoCo Data: nothing the solver computed.
fn mujoco_pose(model: &Model, q: &[f64]) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let mut d = Data::new(model);
    d.qpos_mut().copy_from_slice(q);
    d.forward();
    let b = model.body("wrist_3_link").unwrap();
    (d.body_pos(b), d.body_quat(b))
}

/// `simrun solve --json` for the pose (0.4, 0.1, 0.5), tool down (quaternion 0,1,0,0), with
/// `extra` flags: its one JSON object.
fn solve_pose_json(dir: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "solve",
        "--goal",
        "0.4,0.1,0.5",
        "--quat",
        "0,1,0,0",
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = simrun(dir, &args);
    assert_success(&out, &args.join(" "));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `simrun args` fails as bad input: exit 2 and one line on stderr that contains `says`.
fn assert_refused(dir: &std::path::Path, args: &[&str], says: &str) {
    let out = simrun(dir, args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(
        stderr.contains(says) && stderr.lines().count() == 1,
        "{args:?}: {stderr}"
    );
}

/// One JSON object per line of stdout.
fn json_lines(out: &std::process::Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The built-in UR5e's chain kinematics, to wrist_3_link.
fn ur5e_kinematics(model: &Model) -> ArmKinematics {
    ArmKinematics::new(
        model,
        EndEffector::find(model, "wrist_3_link", None).unwrap(),
    )
    .unwrap()
}

fn home(model: &Model) -> Vec<f64> {
    model.key_qpos(model.key("home").unwrap())
}

/// (solver, iterations per attempt, tolerance): gradient descent converges linearly, so it
/// gets more iterations and, for poses, a looser tolerance.
fn setups(pose: bool) -> Vec<(SolverKind, usize, f64)> {
    vec![
        (SolverKind::Lm, 100, 1e-6),
        (SolverKind::Gn, 100, 1e-6),
        (SolverKind::Gd, 20_000, if pose { 1e-4 } else { 1e-5 }),
    ]
}

fn check_convergence(pose: bool) {
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    let limits = kin.limits().to_vec();
    let configs = random_configurations(&limits, 12, 99);
    for (kind, max_iters, tol) in setups(pose) {
        let solver = simrun::ik::SolverOptions::for_static_ik(kind).build();
        for (i, q) in configs.iter().enumerate() {
            let (p, r) = mujoco_pose(&model, q);
            let target = Target {
                position: p,
                orientation: pose.then_some(r),
            };
            let opts = SolveOptions {
                max_iters,
                tol,
                seed: i as u64,
                ..SolveOptions::default()
            };
            let s = ik::solve(&mut kin, solver.as_ref(), &target, &home(&model), &opts).unwrap();
            assert!(s.converged, "{kind:?} pose={pose} target {i}: {s:?}");
            let (p2, r2) = mujoco_pose(&model, &s.qpos);
            assert!(
                (p2 - p).norm() <= tol * 1.0001,
                "{kind:?} target {i}: MuJoCo says {}",
                (p2 - p).norm()
            );
            if pose {
                assert!(ik::rotation_error(&r, &r2).norm() <= tol * 1.0001);
            }
            for (v, (lo, hi)) in s.qpos.iter().zip(&limits) {
                assert!(v >= lo && v <= hi, "{kind:?}: joint outside its range");
            }
        }
    }
}

#[test]
fn every_solver_reaches_position_targets_across_the_workspace() {
    check_convergence(false);
}

#[test]
fn every_solver_reaches_pose_targets_across_the_workspace() {
    check_convergence(true);
}

#[test]
fn a_target_beyond_reach_returns_the_closest_pose_not_an_error() {
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    let goal = Vector3::new(2.0, 0.0, 0.5);
    let start = home(&model);
    let at_start = (mujoco_pose(&model, &start).0 - goal).norm();
    let s = ik::solve(
        &mut kin,
        simrun::ik::SolverOptions::for_static_ik(SolverKind::Lm)
            .build()
            .as_ref(),
        &Target::position(goal),
        &start,
        &SolveOptions {
            restarts: 3,
            ..SolveOptions::default()
        },
    )
    .unwrap();
    assert!(!s.converged);
    let reached = (mujoco_pose(&model, &s.qpos).0 - goal).norm();
    assert!((reached - s.position_error).abs() < 1e-9);
    // The arm stretches toward the goal: about 2.06 m away from the shoulder, about 1 m of reach.
    assert!(
        reached < at_start - 0.1 && reached > 0.9 && reached < 1.15,
        "{reached} (from home {at_start})"
    );
}

#[test]
fn the_straight_arm_start_gives_finite_steps() {
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    let mut jac = DMatrix::zeros(6, 6);
    kin.evaluate(&[0.0; 6], true, &mut jac);
    let e = nalgebra::DVector::from_column_slice(&[0.1, -0.1, 0.2, 0.3, 0.0, -0.2]);
    for kind in [SolverKind::Lm, SolverKind::Gn, SolverKind::Gd] {
        let dq = simrun::ik::SolverOptions::new(kind, 0.5, None)
            .unwrap()
            .build()
            .step(&jac, &e, 0.0)
            .unwrap();
        assert!(dq.iter().all(|v| v.is_finite()), "{kind:?}");
    }
    let target = Target::position(Vector3::new(0.4, 0.2, 0.4));
    for (kind, max_iters, tol) in setups(false) {
        let s = ik::solve(
            &mut kin,
            simrun::ik::SolverOptions::for_static_ik(kind)
                .build()
                .as_ref(),
            &target,
            &[0.0; 6],
            &SolveOptions {
                max_iters,
                tol,
                ..SolveOptions::default()
            },
        )
        .unwrap();
        assert!(s.converged, "{kind:?} from q = 0: {s:?}");
    }
}

#[test]
fn the_same_seed_gives_bit_identical_results() {
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    // Unreachable, so every restart runs.
    let target = Target::new([1.5, 0.3, 0.2], Some([0.0, 1.0, 0.0, 0.0])).unwrap();
    let run = |kin: &mut ArmKinematics, seed| -> Solution {
        let opts = SolveOptions {
            restarts: 5,
            seed,
            ..SolveOptions::default()
        };
        ik::solve(
            kin,
            simrun::ik::SolverOptions::for_static_ik(SolverKind::Lm)
                .build()
                .as_ref(),
            &target,
            &home(&model),
            &opts,
        )
        .unwrap()
    };
    let a = run(&mut kin, 11);
    let b = run(&mut kin, 11);
    assert_eq!(a, b);
    assert_eq!(a.attempts, 6);
    assert_ne!(a.iterations, 0);
}

#[test]
fn solve_prints_json_and_handles_a_targets_file() {
    let dir = workdir();
    let v = solve_pose_json(dir.path(), &[]);
    assert_eq!(v["converged"], true);
    assert_eq!(v["qpos"].as_array().unwrap().len(), 6);
    assert!(v["iterations"].as_u64().unwrap() > 0);
    assert!(v["error"].as_f64().unwrap() <= 1e-5);
    // The printed angles really put the end effector there.
    let q: Vec<f64> = v["qpos"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let (p, r) = mujoco_pose(&model(), &q);
    assert!((p - Vector3::new(0.4, 0.1, 0.5)).norm() < 1e-5);
    let goal = ik::quaternion_wxyz([0.0, 1.0, 0.0, 0.0]).unwrap();
    assert!(ik::rotation_error(&goal, &r).norm() < 1e-5);

    std::fs::write(
        dir.path().join("t.csv"),
        "# x,y,z[,qw,qx,qy,qz]\n0.4,0.1,0.5\n2.5,0,0\n-0.3,0.3,0.4,0,1,0,0\n",
    )
    .unwrap();
    let out = simrun(
        dir.path(),
        &["solve", "--targets", "t.csv", "--restarts", "2"],
    );
    assert_success(&out, "solve --targets");
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["converged"], true);
    assert_eq!(
        lines[1]["converged"], false,
        "beyond reach: closest pose, not an error"
    );
    assert!(lines[1]["error"].as_f64().unwrap() > 1.0);
    assert_eq!(lines[2]["converged"], true);
    assert!(lines[2]["rotation_error"].as_f64().unwrap() <= 1e-5);

    // The plain text form says the same.
    let out = simrun(
        dir.path(),
        &[
            "solve",
            "--goal",
            "0.4,0.1,0.5",
            "--site",
            "attachment_site",
        ],
    );
    assert_success(&out, "solve --site");
    assert!(String::from_utf8_lossy(&out.stdout).contains("converged: true"));
}

#[test]
fn closed_loop_runs_with_each_solver_and_with_pose_targets() {
    let dir = workdir();
    for (solver, bound_mm) in [("lm", 2.0), ("gn", 2.0), ("gd", 5.0)] {
        let out = simrun(
            dir.path(),
            &[
                "--traj",
                "circle",
                "--solver",
                solver,
                "--no-render",
                "--out",
                solver,
            ],
        );
        assert_success(&out, solver);
        let s: serde_json::Value = common::summary(&dir.path().join(solver));
        let rms = s["metrics"]["rms_error_after_1s"].as_f64().unwrap() * 1e3;
        assert!(rms <= bound_mm, "{solver}: circle RMS {rms} mm");
        assert_eq!(s["parameters"]["solver"], solver);
    }
    // A pose goal in the loop: orientation error logged per tick and driven to zero.
    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "fixed",
            "--quat",
            "0,1,0,0",
            "--no-render",
            "--out",
            "pose",
        ],
    );
    assert_success(&out, "--quat");
    let table = common::MetricsTable::read(&dir.path().join("pose"));
    assert!(table
        .header
        .ends_with(&["error", "rot_error", "clearance"].map(String::from)));
    let last = table.last();
    let (error, rot_error) = (last["error"], last["rot_error"]);
    assert!(
        error < 1e-3 && rot_error < 1e-2,
        "final position {error} m, rotation {rot_error} rad"
    );
    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--posture",
            "--max-joint-vel",
            "2",
            "--no-render",
            "--out",
            "posture",
        ],
    );
    assert_success(&out, "--posture --max-joint-vel");
}

#[test]
fn bad_solve_input_is_one_clear_line() {
    let dir = workdir();
    std::fs::write(dir.path().join("bad.csv"), "0.4,0.1,0.5\n0.4,zero,0.5\n").unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["solve", "--goal", "nan,0,0.5"], "--goal"),
        (
            &["solve", "--goal", "0.4,0,0.5", "--quat", "0,0,0,0"],
            "zero length",
        ),
        (
            &["solve", "--goal", "0.4,0,0.5", "--quat", "1,0,0"],
            "w,x,y,z",
        ),
        (
            &["solve", "--goal", "0.4,0,0.5", "--site", "gripper"],
            "no site named \"gripper\"",
        ),
        (
            &["solve", "--goal", "0.4,0,0.5", "--init", "0,0,0"],
            "--init has 3 values; the arm has 6 joints",
        ),
        (
            &["solve", "--goal", "0.4,0,0.5", "--max-iters", "0"],
            "--max-iters",
        ),
        (&["solve", "--goal", "0.4,0,0.5", "--tol", "-1"], "--tol"),
        (
            &[
                "solve",
                "--goal",
                "0.4,0,0.5",
                "--solver",
                "gn",
                "--damping",
                "0.1",
            ],
            "lm solver only",
        ),
        (&["solve", "--targets", "bad.csv"], "bad.csv:2:"),
        (&["solve", "--targets", "none.csv"], "none.csv"),
        (&["solve"], "--goal"),
        (
            &["--traj", "fixed", "--quat", "0,0,0,0", "--no-render"],
            "zero length",
        ),
        (&["--site", "gripper", "--no-render"], "no site named"),
    ];
    for (args, expected) in cases {
        let out = simrun(dir.path(), args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let what = format!("simrun {}", args.join(" "));
        assert!(!out.status.success(), "{what} should fail");
        assert_eq!(stderr.lines().count(), 1, "{what}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{what}: expected {expected:?} in {stderr:?}"
        );
        assert!(!stderr.contains("panicked"));
        assert!(!dir.path().join("out").exists());
    }
}

/// The TRAC-IK protocol's case without its clock (speed is `ik_bench`'s business): pose
/// targets from random configurations inside the limits, each solved from the midpoint of the
/// joint ranges, which on the UR5e is the stretched, doubly singular q = 0. LM with its
/// default restarts solves every one, as MuJoCo's forward kinematics confirms.
#[test]
fn lm_solves_every_protocol_target_from_the_midpoint_of_the_ranges() {
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    let limits = kin.limits().to_vec();
    let midpoint: Vec<f64> = limits.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect();
    let solver = simrun::ik::SolverOptions::for_static_ik(SolverKind::Lm).build();
    let (mut restarted, mut iterations) = (0, 0);
    let configs = random_configurations(&limits, 1000, 17);
    for (i, q) in configs.iter().enumerate() {
        let (p, r) = mujoco_pose(&model, q);
        let target = Target {
            position: p,
            orientation: Some(r),
        };
        let opts = SolveOptions {
            seed: i as u64,
            ..SolveOptions::default()
        };
        let s = ik::solve(&mut kin, solver.as_ref(), &target, &midpoint, &opts).unwrap();
        assert!(s.converged, "target {i} (from q = {q:?}): {s:?}");
        let (p2, r2) = mujoco_pose(&model, &s.qpos);
        assert!((p2 - p).norm() <= 1e-5 && ik::rotation_error(&r, &r2).norm() <= 1e-5);
        restarted += (s.attempts > 1) as usize;
        iterations += s.iterations;
    }
    // About a third need a restart: from the singular midpoint a first attempt may head for
    // a local minimum. A solve takes 13.5 iterations on average here (13.7 on the seed the
    // solver was tuned on); before the wraps and the creep test, 28 and more.
    let mean = iterations as f64 / configs.len() as f64;
    eprintln!("{restarted} of 1000 restarted; {mean:.1} iterations a solve");
    assert!(mean < 25.0, "{mean:.1} iterations a solve");
}

/// A targets file spread over every core still prints one line per target in the file's
/// order (each line's angles reach that line's target), and the run reports its rate.
#[test]
fn solve_targets_on_every_core_keeps_the_file_order() {
    let model = model();
    let kin = ur5e_kinematics(&model);
    let limits = kin.limits().to_vec();
    let goals: Vec<(Vector3<f64>, UnitQuaternion<f64>)> = random_configurations(&limits, 700, 5)
        .iter()
        .map(|q| mujoco_pose(&model, q))
        .collect();
    let text: String = goals
        .iter()
        .map(|(p, r)| {
            format!(
                "{:.17},{:.17},{:.17},{:.17},{:.17},{:.17},{:.17}\n",
                p.x, p.y, p.z, r.w, r.i, r.j, r.k
            )
        })
        .collect();
    let dir = workdir();
    std::fs::write(dir.path().join("t.csv"), text).unwrap();
    let out = simrun(
        dir.path(),
        &["solve", "--targets", "t.csv", "--init", "0,0,0,0,0,0"],
    );
    assert_success(&out, "solve --targets");
    let lines = json_lines(&out);
    assert_eq!(lines.len(), goals.len());
    for (i, (line, (p, r))) in lines.iter().zip(&goals).enumerate() {
        assert_eq!(line["converged"], true, "line {i}: {line}");
        let q: Vec<f64> = line["qpos"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let (p2, r2) = mujoco_pose(&model, &q);
        assert!(
            (p2 - p).norm() <= 1e-5 && ik::rotation_error(r, &r2).norm() <= 1e-5,
            "line {i} does not reach target {i}"
        );
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert!(
        stderr.contains("700 targets")
            && stderr.contains("solves/s")
            && (cores == 1 || stderr.contains(&format!("on {cores} threads"))),
        "{stderr}"
    );
}

/// A position and orientation in the world frame.
type WorldPose = (Vector3<f64>, UnitQuaternion<f64>);

/// Every closed-form solution of a pose, for 1,000 random configurations of `model`: at most
/// 8, distinct, inside the ranges, exact by MuJoCo's own forward kinematics (`pose_at`), and
/// the configuration the pose came from among them (modulo whole turns).
fn check_closed_form(kin: &mut ArmKinematics, pose_at: &dyn Fn(&[f64]) -> WorldPose) {
    use simrun::ik::ur;
    let arm = ur::UrArm::recognise(kin).expect("UR geometry recognised");
    let limits = kin.limits().to_vec();
    let turns_apart = |a: f64, b: f64| {
        let d = (a - b).rem_euclid(std::f64::consts::TAU);
        d.min(std::f64::consts::TAU - d)
    };
    let mut counts = [0usize; 9];
    for (i, q) in random_configurations(&limits, 1000, 41).iter().enumerate() {
        let (p, r) = pose_at(q);
        let target = simrun::ik::Pose {
            position: p,
            orientation: r,
        };
        let (solutions, _) = ur::all_solutions(kin, &arm, &target);
        assert!(!solutions.is_empty() && solutions.len() <= 8, "target {i}");
        counts[solutions.len()] += 1;
        for (k, s) in solutions.iter().enumerate() {
            let (p2, r2) = pose_at(&s.qpos);
            assert!(
                (p2 - p).norm() < 1e-9 && ik::rotation_error(&r, &r2).norm() < 1e-9,
                "target {i}, solution {k}: MuJoCo puts it {} m, {} rad off",
                (p2 - p).norm(),
                ik::rotation_error(&r, &r2).norm()
            );
            for (v, (lo, hi)) in s.qpos.iter().zip(&limits) {
                assert!(v >= lo && v <= hi, "target {i}: outside a range");
            }
            for other in &solutions[..k] {
                assert!(other
                    .qpos
                    .iter()
                    .zip(&s.qpos)
                    .any(|(a, b)| turns_apart(*a, *b) > 1e-9));
            }
        }
        assert!(
            solutions.iter().any(|s| s
                .qpos
                .iter()
                .zip(q)
                .all(|(a, b)| turns_apart(*a, *b) < 1e-6)),
            "target {i}: the configuration it came from is missing"
        );
    }
    eprintln!("solutions per pose (0..8): {counts:?}");
    assert!(counts[8] > 500, "{counts:?}");
}

#[test]
fn closed_form_gives_every_solution_on_the_built_in_ur5e() {
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    check_closed_form(&mut kin, &|q| mujoco_pose(&model, q));
}

#[test]
#[ignore = "needs the public Menagerie UR5e and UR10e in ../shared/reference (.ci/run runs it there)"]
fn closed_form_gives_every_solution_on_the_menagerie_ur5e_and_ur10e() {
    for (file, site) in [
        ("menagerie_ur5e/ur5e_blog_era_mj22.xml", None),
        ("menagerie_arms/ur10e_mj22.xml", Some("attachment_site")),
    ] {
        let model = Model::from_xml_path(&common::shared_reference(file)).unwrap();
        let ee = EndEffector::find(&model, "wrist_3_link", site).unwrap();
        let mut kin = ArmKinematics::new(&model, ee).unwrap();
        check_closed_form(&mut kin, &|q| {
            let mut d = Data::new(&model);
            d.qpos_mut().copy_from_slice(q);
            d.forward();
            let pose = ee.pose(&d);
            (pose.position, pose.orientation)
        });
    }
}

/// On 10,000 random reachable poses, LM's one solution (from the midpoint of the ranges) is
/// one of the closed form's, modulo whole turns; or, at a singular pose, where solutions form
/// a continuum, it is as exact.
#[test]
fn every_lm_solution_is_one_of_the_closed_form_solutions() {
    use simrun::ik::ur;
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    let arm = ur::UrArm::recognise(&mut kin).unwrap();
    let limits = kin.limits().to_vec();
    let solver = simrun::ik::SolverOptions::for_static_ik(SolverKind::Lm).build();
    let (mut matched, mut singular) = (0, 0);
    for (i, q) in random_configurations(&limits, 10_000, 43)
        .iter()
        .enumerate()
    {
        let pose = kin.pose(q);
        let target = Target {
            position: pose.position,
            orientation: Some(pose.orientation),
        };
        // Converged far past the usual 1e-5, so that joint angles compare to 1e-4 rad
        // even where the Jacobian is poorly conditioned.
        let opts = SolveOptions {
            seed: i as u64,
            tol: 1e-10,
            ..SolveOptions::default()
        };
        let lm = ik::solve(&mut kin, solver.as_ref(), &target, &[0.0; 6], &opts).unwrap();
        // Next to a singularity 1e-10 may be out of reach; the usual 1e-5 never is.
        assert!(
            lm.position_error <= 1e-5 && lm.rotation_error.unwrap() <= 1e-5,
            "target {i}: {lm:?}"
        );
        let (solutions, flagged) = ur::all_solutions(&mut kin, &arm, &pose);
        let same = solutions.iter().any(|s| {
            s.qpos.iter().zip(&lm.qpos).all(|(a, b)| {
                let d = (a - b).rem_euclid(std::f64::consts::TAU);
                d.min(std::f64::consts::TAU - d) < 1e-4
            })
        });
        if same {
            matched += 1;
            continue;
        }
        // Not one of them: only a pose at or next to a singularity may allow that.
        let mut jac = DMatrix::zeros(6, 6);
        kin.evaluate(&lm.qpos, true, &mut jac);
        let sigma = jac.singular_values().min();
        assert!(
            flagged.is_some() || sigma < 1e-3,
            "target {i}: LM found {:?}, not among {} closed-form solutions (smallest singular value {sigma})",
            lm.qpos,
            solutions.len()
        );
        singular += 1;
    }
    eprintln!("{matched} matched, {singular} at singular poses");
    assert!(matched >= 9_900, "{matched} matched");
}

#[test]
fn closed_form_names_the_wrist_singularity_and_solve_all_solutions_prints_them() {
    use simrun::ik::ur;
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    let arm = ur::UrArm::recognise(&mut kin).unwrap();
    // Wrist 2 at 0: axes 4 and 6 in line.
    let q = [0.3, -1.2, 1.4, -0.7, 0.0, 0.9];
    let pose = kin.pose(&q);
    let (solutions, singular) = ur::all_solutions(&mut kin, &arm, &pose);
    assert_eq!(singular, Some(ur::Singularity::Wrist));
    assert!(!solutions.is_empty());
    for s in &solutions {
        assert!(s.error < 1e-9 && s.rotation_error < 1e-9, "{s:?}");
    }

    let dir = workdir();
    let v = solve_pose_json(dir.path(), &["--all-solutions"]);
    let list = v["solutions"].as_array().unwrap();
    assert_eq!(list.len(), 8, "{v}");
    assert!(v["singular"].is_null());
    for s in list {
        let q: Vec<f64> = s["qpos"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let (p, _) = mujoco_pose(&model, &q);
        assert!((p - Vector3::new(0.4, 0.1, 0.5)).norm() < 1e-9);
        assert!(s["error"].as_f64().unwrap() < 1e-9);
    }
    // Not a UR-type arm, or no orientation: one clear line, exit 2.
    let arm7 = common::repo().join("tests/models/arm7.xml");
    for (args, says) in [
        (
            vec![
                "solve",
                "--model",
                arm7.to_str().unwrap(),
                "--site",
                "flange",
                "--goal",
                "0.4,0.1,0.5",
                "--quat",
                "0,1,0,0",
                "--all-solutions",
            ],
            "UR geometry",
        ),
        (
            vec!["solve", "--goal", "0.4,0.1,0.5", "--all-solutions"],
            "--quat",
        ),
    ] {
        assert_refused(dir.path(), &args, says);
    }
}

/// `solve --png`: the start pose and the solved pose side by side (two 640×480 panels), the
/// goal marked in both (the built-in model's orange goal sphere) and a caption on each; an
/// existing file is refused and left as it was, and a targets file cannot be drawn.
#[test]
fn solve_png_draws_the_start_and_the_solved_pose_side_by_side() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "solve",
            "--goal",
            "0.4,0.1,0.5",
            "--quat",
            "0,1,0,0",
            "--png",
            "fig.png",
        ],
    );
    assert_success(&out, "solve --png");
    assert!(String::from_utf8_lossy(&out.stdout).contains("converged: true"));
    let fig = image::open(dir.path().join("fig.png")).unwrap().to_rgb8();
    assert_eq!(fig.dimensions(), (1280, 480));
    let half = |x0: u32| {
        let mut orange = 0;
        let mut caption = 0;
        let mut pixels = Vec::new();
        for y in 0..480 {
            for x in x0..x0 + 640 {
                let p = fig.get_pixel(x, y);
                if p[0] as i32 > p[1] as i32 + 60 && p[0] as i32 > p[2] as i32 + 60 {
                    orange += 1;
                }
                // MuJoCo's overlay text is white on a dark box in the top-left corner.
                if y < 80 && x < x0 + 320 && p.0.iter().all(|c| *c > 200) {
                    caption += 1;
                }
                pixels.push(p.0);
            }
        }
        (orange, caption, pixels)
    };
    let (left_goal, left_text, left) = half(0);
    let (right_goal, right_text, right) = half(640);
    assert!(
        left_goal > 200 && right_goal > 100,
        "goal marker: {left_goal}, {right_goal} pixels"
    );
    assert!(
        left_text > 50 && right_text > 50,
        "captions: {left_text}, {right_text} pixels"
    );
    let differing = left.iter().zip(&right).filter(|(a, b)| a != b).count();
    assert!(
        differing > 10_000,
        "the two poses look alike: {differing} pixels differ"
    );

    let before = std::fs::read(dir.path().join("fig.png")).unwrap();
    for (args, says) in [
        (
            vec!["solve", "--goal", "0.3,0.1,0.5", "--png", "fig.png"],
            "exists",
        ),
        (
            vec!["solve", "--targets", "t.csv", "--png", "other.png"],
            "--png",
        ),
    ] {
        assert_refused(dir.path(), &args, says);
    }
    assert_eq!(std::fs::read(dir.path().join("fig.png")).unwrap(), before);
    assert!(!dir.path().join("other.png").exists());
}

#[test]
fn solve_compare_runs_every_solver_from_the_blog_start_into_its_folder() {
    let dir = workdir();
    let out = simrun(dir.path(), &["solve", "--compare", "--out", "cmp"]);
    assert_success(&out, "solve --compare");
    let stdout = String::from_utf8_lossy(&out.stdout);
    for solver in ["lm ", "gn ", "gd "] {
        assert!(stdout.lines().any(|l| l.starts_with(solver)), "{stdout}");
    }
    let table: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("cmp/compare.json")).unwrap())
            .unwrap();
    assert_eq!(table["goal"], serde_json::json!([0.49, 0.13, 0.59]));
    assert_eq!(
        table["start"],
        serde_json::json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    );
    let solvers = table["solvers"].as_array().unwrap();
    let names: Vec<&str> = solvers
        .iter()
        .map(|s| s["solver"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["lm", "gn", "gd"]);
    // Each row is what that solver reaches from q = 0: checked against MuJoCo's own forward
    // kinematics, and LM and GN converge on the blog's case in a few iterations.
    let model = model();
    for s in solvers {
        let q: Vec<f64> = serde_json::from_value(s["qpos"].clone()).unwrap();
        let (at, _) = mujoco_pose(&model, &q);
        let error = (at - Vector3::new(0.49, 0.13, 0.59)).norm();
        assert!((error - s["error"].as_f64().unwrap()).abs() < 1e-9, "{s}");
        assert!(s["time_s"].as_f64().unwrap() > 0.0);
    }
    for s in &solvers[..2] {
        assert_eq!(s["converged"], true, "{s}");
        assert!(s["iterations"].as_u64().unwrap() < 30, "{s}");
    }
    // Gradient descent takes more iterations than either.
    assert!(solvers[2]["iterations"].as_u64() > solvers[0]["iterations"].as_u64());
    let fig = image::open(dir.path().join("cmp/compare.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(
        fig.dimensions(),
        (1280, 960),
        "start and three solvers, two to a row"
    );
    let html = std::fs::read_to_string(dir.path().join("cmp/report.html")).unwrap();
    assert!(html.contains(r#"src="compare.png""#) && html.contains("solve --compare --out cmp"));

    // The folder is not overwritten unasked; flags that would change a solver are refused.
    let again = simrun(dir.path(), &["solve", "--compare", "--out", "cmp"]);
    assert_eq!(
        again.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(String::from_utf8_lossy(&again.stderr).contains("--overwrite"));
    assert_refused(
        dir.path(),
        &["solve", "--compare", "--solver", "gd"],
        "cannot be used with",
    );
    assert_refused(
        dir.path(),
        &["solve", "--goal", "0.4,0.1,0.5", "--out", "x"],
        "--compare",
    );
}

#[test]
fn goal_at_puts_the_goal_where_the_blog_test_coordinate_puts_the_end_effector() {
    let test_coordinate = [
        3.0 * FRAC_PI_2,
        -FRAC_PI_2,
        FRAC_PI_2,
        3.0 * FRAC_PI_2,
        3.0 * FRAC_PI_2,
        0.0,
    ];
    let text: Vec<String> = test_coordinate.iter().map(|v| v.to_string()).collect();
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "solve",
            "--compare",
            "--goal-at",
            &text.join(","),
            "--out",
            "tc",
            "--no-report",
        ],
    );
    assert_success(&out, "solve --compare --goal-at");
    let table: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("tc/compare.json")).unwrap())
            .unwrap();
    let goal: Vec<f64> = serde_json::from_value(table["goal"].clone()).unwrap();
    let (expected, _) = mujoco_pose(&model(), &test_coordinate);
    assert!(
        (Vector3::from_column_slice(&goal) - expected).norm() < 1e-12,
        "{goal:?} vs {expected}"
    );
    assert!(!dir.path().join("tc/report.html").exists(), "--no-report");
    assert_refused(
        dir.path(),
        &["solve", "--goal-at", "0,0,0"],
        "--goal-at has 3 values; the arm has 6 joints",
    );
}

/// At an exact elbow singularity (the elbow at 0, stretched) elbow up and
/// elbow down are one configuration: listed once, and the singularity named.
#[test]
fn closed_form_lists_a_stretched_elbow_once_and_names_it() {
    use simrun::ik::ur;
    let model = model();
    let mut kin = ur5e_kinematics(&model);
    let arm = ur::UrArm::recognise(&mut kin).unwrap();
    let q = [0.5, -1.0, 0.0, 0.0, 0.5, 0.0];
    let pose = kin.pose(&q);
    let (solutions, singular) = ur::all_solutions(&mut kin, &arm, &pose);
    assert_eq!(singular, Some(ur::Singularity::Elbow), "{solutions:?}");
    for (i, a) in solutions.iter().enumerate() {
        assert!(a.error < 1e-9 && a.rotation_error < 1e-9, "{a:?}");
        for b in &solutions[i + 1..] {
            let apart = a
                .qpos
                .iter()
                .zip(&b.qpos)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(apart > 1e-3, "listed twice: {:?} and {:?}", a.qpos, b.qpos);
        }
    }
    assert!(
        (1..=4).contains(&solutions.len()),
        "two shoulders × two wrists at most, one elbow each: {solutions:?}"
    );
}
