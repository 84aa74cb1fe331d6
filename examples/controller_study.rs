//! Measures what each ingredient of the closed-loop update contributes, starting from the
//! blog's loop: fixed-goal error at 4 s (from q = 0) and circle RMS error after 1 s, on the
//! built-in UR5e.
//!
//! `cargo run --release --example controller_study`

use simrun::arm::BUILTIN_MODEL;
use simrun::kin::EndEffector;
use simrun::mj::Model;
use simrun::sim::{simulate, LoopOptions, LoopParams, PerJoint, Preset};
use simrun::traj::Trajectory;

fn main() -> Result<(), simrun::Error> {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?;
    let ee = EndEffector::find(&model, "wrist_3_link", None)?;
    let fixed = Trajectory::find("fixed")?;
    let circle = Trajectory::find("circle")?;
    let blog = Preset::Blog.options();
    let all = Preset::Default.options();
    let base = LoopParams::default();
    let with = |options: LoopOptions| LoopParams {
        options,
        ..LoopParams::default()
    };
    let variants: Vec<(&str, LoopParams)> = vec![
        (
            "blog",
            LoopParams {
                updates_per_tick: 1,
                ..with(blog)
            },
        ),
        (
            "blog + velocity feed-forward",
            LoopParams {
                updates_per_tick: 1,
                ..with(LoopOptions {
                    velocity_feedforward: true,
                    ..blog
                })
            },
        ),
        (
            "blog + kinematic targets",
            LoopParams {
                updates_per_tick: 1,
                ..with(LoopOptions {
                    kinematic_targets: true,
                    ..blog
                })
            },
        ),
        (
            "velocity feed-forward only (last release)",
            with(LoopOptions {
                acceleration_feedforward: false,
                computed_torque: false,
                ..all
            }),
        ),
        (
            "+ acceleration feed-forward",
            with(LoopOptions {
                computed_torque: false,
                ..all
            }),
        ),
        (
            "default without kinematic targets",
            with(LoopOptions {
                kinematic_targets: false,
                ..all
            }),
        ),
        (
            "default without gravity compensation",
            with(LoopOptions {
                gravity_compensation: false,
                ..all
            }),
        ),
        (
            "default without velocity feed-forward",
            with(LoopOptions {
                velocity_feedforward: false,
                ..all
            }),
        ),
        (
            "default without acceleration feed-forward",
            with(LoopOptions {
                acceleration_feedforward: false,
                ..all
            }),
        ),
        (
            "default without computed torque",
            with(LoopOptions {
                computed_torque: false,
                ..all
            }),
        ),
        (
            "default without computed torque or gravity compensation",
            with(LoopOptions {
                computed_torque: false,
                gravity_compensation: false,
                ..all
            }),
        ),
        (
            "default without implicit inertia",
            with(LoopOptions {
                implicit_inertia: false,
                ..all
            }),
        ),
        (
            "default without singularity damping",
            with(LoopOptions {
                singularity_damping: false,
                ..all
            }),
        ),
        (
            "default without rate limits",
            LoopParams {
                max_joint_vel: Some(PerJoint::All(1e3)),
                max_joint_acc: Some(PerJoint::All(1e6)),
                ..base.clone()
            },
        ),
        (
            "default, bandwidth 20 rad/s",
            LoopParams {
                bandwidth: 20.0,
                ..base.clone()
            },
        ),
        (
            "default, bandwidth 80 rad/s",
            LoopParams {
                bandwidth: 80.0,
                ..base.clone()
            },
        ),
        (
            "default, 1 update per tick",
            LoopParams {
                updates_per_tick: 1,
                ..base.clone()
            },
        ),
        (
            "default, 4 updates per tick",
            LoopParams {
                updates_per_tick: 4,
                ..base.clone()
            },
        ),
        ("default (2 updates per tick)", base.clone()),
    ];
    println!(
        "{:<56} {:>17} {:>21}",
        "controller", "fixed final (mm)", "circle RMS >1 s (mm)"
    );
    for (name, params) in variants {
        let run = |traj: &Trajectory| {
            let start = traj.start.clone().unwrap_or_else(|| vec![0.0; 6]);
            simulate(&model, traj, ee, &start, &params).map(|r| r.metrics)
        };
        println!(
            "{:<56} {:>17.3} {:>21.3}",
            name,
            run(&fixed)?.final_error * 1e3,
            run(&circle)?.rms_error_after_1s.unwrap_or(f64::NAN) * 1e3
        );
    }
    friction_rows()
}

/// The same two figures on the test arms with dry friction (1 N·m on every joint): the 7-DoF
/// arm driven by servos and by torque motors, and the light 6-DoF arm with stiff servos; with
/// the friction feed-forward and without.
fn friction_rows() -> Result<(), simrun::Error> {
    println!();
    println!(
        "{:<66} {:>17} {:>21}",
        "arm with dry friction", "fixed final (mm)", "circle RMS >1 s (mm)"
    );
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/models");
    for (file, name, body, site) in [
        ("arm7_friction.xml", "arm7, servos", "link7", None),
        ("arm7_motors_friction.xml", "arm7, motors", "link7", None),
        (
            "arm6_light_friction.xml",
            "light arm6, servos",
            "flange",
            Some("tool"),
        ),
    ] {
        let arm = simrun::arm::Arm::load(&simrun::arm::ArmSpec {
            model: simrun::arm::ModelSource::File(models.join(file)),
            body: body.into(),
            site: site.map(String::from),
        })?;
        for (label, friction_feedforward) in
            [("default", true), ("without friction feed-forward", false)]
        {
            let params = LoopParams {
                options: LoopOptions {
                    friction_feedforward,
                    ..Preset::Default.options()
                },
                ..LoopParams::default()
            };
            let run = |name: &str| -> Result<simrun::sim::Metrics, simrun::Error> {
                let setup = arm.setup(&Trajectory::find(name)?)?;
                simulate(&arm.model, &setup.trajectory, arm.ee, &setup.start, &params)
                    .map(|r| r.metrics)
            };
            println!(
                "{:<66} {:>17.3} {:>21.3}",
                format!("{name}, frictionloss 1: {label}"),
                run("fixed")?.final_error * 1e3,
                run("circle")?.rms_error_after_1s.unwrap_or(f64::NAN) * 1e3
            );
        }
    }
    Ok(())
}
