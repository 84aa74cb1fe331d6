//! The default model's kinematics against the facts it was built from, the Jacobian against
//! finite differences, and the default model against the public Menagerie UR5e.

use crate::common;

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{DMatrix, Isometry3, Translation3, UnitQuaternion, Vector3};
use simrun::arm::BUILTIN_MODEL;
use simrun::kin::{ArmKinematics, EndEffector};
use simrun::mj::{Data, Model};

fn builtin() -> Model {
    Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").expect("built-in model loads")
}

/// wrist_3_link's origin from the model's kinematic chain, by hand: each link is a fixed
/// offset and rotation from its parent, then a rotation about its joint axis.
fn wrist_3_by_hand(q: [f64; 6]) -> Vector3<f64> {
    let quat = |w: f64, x: f64, y: f64, z: f64| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
    };
    let link = |p: [f64; 3], r: UnitQuaternion<f64>| {
        Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), r)
    };
    let joint = |axis: Vector3<f64>, angle: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle),
        )
    };
    let (y, z): (Vector3<f64>, Vector3<f64>) = (Vector3::y(), Vector3::z());
    let id = UnitQuaternion::identity();
    let chain = link([0.0, 0.0, 0.0], quat(1.0, 0.0, 0.0, 1.0))
        * link([0.0, 0.0, 0.163], id)
        * joint(z, q[0])
        * link([0.0, 0.138, 0.0], quat(1.0, 0.0, 1.0, 0.0))
        * joint(y, q[1])
        * link([0.0, -0.131, 0.425], id)
        * joint(y, q[2])
        * link([0.0, 0.0, 0.392], quat(1.0, 0.0, 1.0, 0.0))
        * joint(y, q[3])
        * link([0.0, 0.127, 0.0], id)
        * joint(z, q[4])
        * link([0.0, 0.0, 0.1], id)
        * joint(y, q[5]);
    chain.translation.vector
}

fn wrist_3_in(model: &Model, q: &[f64]) -> Vector3<f64> {
    let mut data = Data::new(model);
    data.qpos_mut().copy_from_slice(q);
    data.kinematics();
    data.body_pos(model.body("wrist_3_link").expect("wrist_3_link"))
}

#[test]
fn model_has_six_position_servos_with_the_published_gains() {
    let model = builtin();
    assert_eq!((model.nq(), model.nv(), model.nu()), (6, 6, 6));
    assert!((model.timestep() - 0.002).abs() < 1e-15);
    let servos = simrun::drive::arm_drives(&model, model.body("wrist_3_link").unwrap()).unwrap();
    let gains: Vec<(f64, f64, f64)> = servos
        .iter()
        .map(|s| (s.kp, s.kv, s.force_range.unwrap().1))
        .collect();
    assert_eq!(&gains[..3], &[(2000.0, 400.0, 150.0); 3]);
    assert_eq!(&gains[3..], &[(500.0, 100.0, 28.0); 3]);
    for (i, s) in servos.iter().enumerate() {
        let (lo, hi) = s.range.unwrap();
        let limit = if i == 2 { PI } else { 2.0 * PI };
        assert!(
            (hi - limit).abs() < 1e-4 && (lo + limit).abs() < 1e-4,
            "{}: {lo}..{hi}",
            s.joint
        );
    }
    assert_eq!(model.offscreen_size(), (1280, 720));
}

#[test]
fn wrist_3_position_at_zero_and_home_matches_the_chain() {
    let model = builtin();
    // At q = 0, worked out on paper: (−0.134, 0.817, 0.063) m.
    let zero = wrist_3_in(&model, &[0.0; 6]);
    assert!(
        (zero - Vector3::new(-0.134, 0.817, 0.063)).norm() < 1e-9,
        "{zero}"
    );
    assert!((wrist_3_by_hand([0.0; 6]) - zero).norm() < 1e-9);
    let home = [
        -FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0,
    ];
    let got = wrist_3_in(&model, &home);
    let want = wrist_3_by_hand(home);
    assert!((got - want).norm() < 1e-9, "home: got {got}, want {want}");
    // The keyframe `home` is that pose.
    let key = model.key_qpos(model.key("home").unwrap());
    for (k, h) in key.iter().zip(home) {
        assert!((k - h).abs() < 1e-4);
    }
}

#[test]
fn wrist_3_matches_the_chain_at_many_poses() {
    let model = builtin();
    let mut seed = 12345u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 * PI - PI
    };
    for _ in 0..50 {
        let q = [next(), next(), next(), next(), next(), next()];
        assert!((wrist_3_in(&model, &q) - wrist_3_by_hand(q)).norm() < 1e-9);
    }
}

#[test]
fn jacobian_agrees_with_finite_differences() {
    let model = builtin();
    let body = model.body("wrist_3_link").unwrap();
    for q0 in [
        [0.3, -1.1, 1.4, -0.6, 0.9, 0.2],
        [0.0; 6],
        [4.71, -1.57, 1.57, 4.71, 4.71, 0.0],
    ] {
        let mut data = Data::new(&model);
        data.qpos_mut().copy_from_slice(&q0);
        data.kinematics();
        let p = data.body_pos(body);
        let mut jac = DMatrix::zeros(6, 6);
        data.jacobian(body, &p, &mut jac);
        let h = 1e-6;
        for i in 0..6 {
            let mut plus = q0;
            plus[i] += h;
            let mut minus = q0;
            minus[i] -= h;
            let column = (wrist_3_in(&model, &plus) - wrist_3_in(&model, &minus)) / (2.0 * h);
            let jp = jac.fixed_view::<3, 1>(0, i).into_owned();
            let diff = (column - jp).norm();
            assert!(
                diff < 1e-7,
                "q {q0:?}, column {i}: finite difference {column}, Jacobian {jp}"
            );
            // Rotation rows: the orientation change per unit joint motion.
            let rot = |q: &[f64; 6]| {
                let mut d = Data::new(&model);
                d.qpos_mut().copy_from_slice(q);
                d.kinematics();
                d.body_quat(body)
            };
            let omega = (rot(&plus) * rot(&minus).inverse()).scaled_axis() / (2.0 * h);
            let jr = jac.fixed_view::<3, 1>(3, i).into_owned();
            assert!(
                (omega - jr).norm() < 1e-6,
                "rotation column {i}: {omega} vs {jr}"
            );
        }
    }
}

#[test]
fn step1_then_step2_equals_step() {
    let model = builtin();
    let mut a = Data::new(&model);
    let mut b = Data::new(&model);
    for d in [&mut a, &mut b] {
        d.qpos_mut()
            .copy_from_slice(&[0.2, -1.0, 1.2, -0.4, 0.3, 0.1]);
        d.ctrl_mut()
            .copy_from_slice(&[0.0, -1.2, 1.0, -0.5, 0.0, 0.0]);
    }
    for _ in 0..200 {
        a.step();
        b.step1();
        b.step2();
    }
    assert_eq!(a.qpos(), b.qpos());
    assert_eq!(a.qvel(), b.qvel());
}

#[test]
#[ignore = "needs the public Menagerie UR5e in ../shared/reference (.ci/run runs it there)"]
fn default_model_agrees_with_the_menagerie_ur5e() {
    let scene = common::menagerie_scene();
    let menagerie = Model::from_xml_path(&scene).expect("Menagerie scene loads on MuJoCo 2.2");
    let ours = builtin();
    let poses = [
        [0.0; 6],
        [
            -FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0,
        ],
        [
            3.0 * FRAC_PI_2,
            -FRAC_PI_2,
            FRAC_PI_2,
            3.0 * FRAC_PI_2,
            3.0 * FRAC_PI_2,
            0.0,
        ],
        [0.4, -0.9, 2.1, -1.3, 0.7, 2.5],
        [-2.0, 0.5, -1.0, 3.0, -0.2, -1.0],
    ];
    for q in poses {
        let a = wrist_3_in(&ours, &q);
        let b = wrist_3_in(&menagerie, &q);
        assert!((a - b).norm() < 1e-6, "q {q:?}: ours {a}, Menagerie {b}");
    }
    let site = |m: &Model, q: &[f64]| {
        let mut d = Data::new(m);
        d.qpos_mut().copy_from_slice(q);
        d.kinematics();
        d.site_pos(m.site("attachment_site").unwrap())
    };
    for q in poses {
        assert!((site(&ours, &q) - site(&menagerie, &q)).norm() < 1e-6);
    }
}

#[test]
fn load_errors_are_rust_errors() {
    let err = Model::from_xml_string(
        "<mujoco><worldbody><body><geom type=\"box\"/></body></worldbody></mujoco>",
        "bad.xml",
    )
    .err()
    .expect("a box without size is rejected")
    .to_string();
    assert!(err.contains("MuJoCo rejected bad.xml"), "{err}");
    assert!(!err.contains('\n'));
    let err = Model::from_xml_path(std::path::Path::new("/nonexistent/arm.xml"))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("/nonexistent/arm.xml") && err.contains("no such file"),
        "{err}"
    );
    let model = builtin();
    assert!(model.body("no_such_body").is_none());
    assert!(model.site("no_such_site").is_none());
    assert!(model.body("with\0nul").is_none());
}

#[test]
#[ignore = "needs the public Menagerie UR5e in ../shared/reference (.ci/run runs it there)"]
fn arm_kinematics_equals_mujocos_on_the_menagerie_ur5e() {
    let scene = common::menagerie_scene();
    kinematics_agree(vec![(
        Model::from_xml_path(&scene).unwrap(),
        "wrist_3_link",
        None,
    )]);
}

#[test]
fn arm_kinematics_equals_mujocos_kinematics_and_jacobian() {
    // The built-in arm, and a chain with a slide joint, a joint with a reference angle, an
    // offset tilted hinge, a weld body and a rotated site.
    let slide = Model::from_xml_string(
        "<mujoco><worldbody><body name=\"cart\" pos=\"0.1 0 0\"><joint name=\"j1\" type=\"slide\" axis=\"1 0 0\"/><geom size=\"0.1\"/>\
         <body name=\"arm\" pos=\"0 0.2 0.1\" euler=\"0.3 0 0.2\"><joint name=\"j2\" type=\"hinge\" pos=\"0.05 0 0\" axis=\"0 1 1\" ref=\"0.4\"/><geom size=\"0.1\"/>\
         <body name=\"weld\" pos=\"0.1 0 0\" euler=\"0 0.5 0\"><geom size=\"0.02\"/>\
         <body name=\"tip\" pos=\"0.4 0 0\"><joint name=\"j3\" type=\"hinge\" axis=\"0 0 1\"/><geom size=\"0.05\"/>\
         <site name=\"pen\" pos=\"0.1 0.02 0\" euler=\"0.2 0.1 0\"/></body></body></body></body></worldbody>\
         <actuator><position joint=\"j1\" kp=\"10\"/><position joint=\"j2\" kp=\"10\"/><position joint=\"j3\" kp=\"10\"/></actuator></mujoco>",
        "slide.xml",
    );
    let slide = slide.unwrap_or_else(|e| panic!("{e}"));
    kinematics_agree(vec![
        (builtin(), "wrist_3_link", None),
        (slide, "tip", Some("pen")),
    ]);
}

/// simrun's chain kinematics against `mj_kinematics` and `mj_jac` at random poses.
fn kinematics_agree(models: Vec<(Model, &str, Option<&str>)>) {
    let mut seed = 7u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
    };
    for (model, body_name, site) in &models {
        let ee = EndEffector::find(model, body_name, *site).unwrap();
        let body = ee.body(model);
        let mut kin = ArmKinematics::new(model, ee).unwrap();
        let mut data = Data::new(model);
        for _ in 0..50 {
            for q in data.qpos_mut() {
                *q = uniform();
            }
            data.kinematics();
            let q = data.qpos().to_vec();
            // At the end effector and at a point away from it (the blog's Jacobian at the goal).
            for at_goal in [false, true] {
                let point = Vector3::new(uniform(), uniform(), uniform());
                let mut ours = DMatrix::zeros(6, model.nv());
                let pose = kin.jacobian_at(&q, at_goal.then_some(&point), &mut ours);
                let expected = ee.pose(&data);
                assert!(
                    (pose.position - expected.position).norm() < 1e-12,
                    "{body_name}"
                );
                assert!(
                    pose.orientation.angle_to(&expected.orientation) < 1e-7,
                    "{body_name}"
                );
                let mut theirs = DMatrix::zeros(6, model.nv());
                data.jacobian(
                    body,
                    if at_goal { &point } else { &expected.position },
                    &mut theirs,
                );
                assert!(
                    (&theirs - &ours).amax() < 1e-12,
                    "{body_name}: {theirs} vs {ours}"
                );
                let mut position_rows = DMatrix::zeros(3, model.nv());
                kin.jacobian_at(&q, at_goal.then_some(&point), &mut position_rows);
                assert_eq!(position_rows, ours.rows(0, 3));
            }
        }
    }
}

/// A warning is read from the `Data` it was raised in: another `Data` of the same model,
/// stepping on another thread at the same time, reports none.
#[test]
fn warnings_belong_to_the_data_they_came_from() {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    let std_model = &model;
    let (bad, good) = std::thread::scope(|s| {
        let bad = s.spawn(move || {
            let mut data = Data::new(std_model);
            let before = data.warning_counts();
            data.qpos_mut()[2] = f64::NAN;
            data.step();
            data.new_warning(&before)
        });
        let good = s.spawn(move || {
            let mut data = Data::new(std_model);
            let before = data.warning_counts();
            for _ in 0..500 {
                data.step();
            }
            data.new_warning(&before)
        });
        (bad.join().unwrap(), good.join().unwrap())
    });
    let bad = bad.expect("the NaN is reported");
    assert!(bad.contains("QPOS at DOF 2"), "{bad}");
    assert_eq!(good, None);
}
