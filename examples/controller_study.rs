//! Measures what each ingredient of the closed-loop update contributes, starting from the
//! blog's loop: fixed-goal error at 4 s (from q = 0) and circle RMS error after 1 s.
//!
//! `cargo run --release --example controller_study`

use simrun::arm::BUILTIN_MODEL;
use simrun::kin::EndEffector;
use simrun::mj::Model;
use simrun::sim::{simulate, Controller, LoopOptions, LoopParams};
use simrun::traj::Trajectory;

fn main() -> Result<(), simrun::Error> {
    let model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?;
    let ee = EndEffector::find(&model, "wrist_3_link", None)?;
    let fixed = Trajectory::find("fixed")?;
    let circle = Trajectory::find("circle")?;
    let blog = Controller::Blog.options();
    let all = Controller::Default.options();
    let variants: Vec<(&str, LoopOptions, u32)> = vec![
        ("blog", blog, 1),
        (
            "blog + Jacobian at the end effector",
            LoopOptions {
                jacobian_at_goal: false,
                ..blog
            },
            1,
        ),
        (
            "blog + keep refining below tol",
            LoopOptions {
                hold_below_tol: false,
                ..blog
            },
            1,
        ),
        (
            "blog + gravity compensation",
            LoopOptions {
                gravity_compensation: true,
                ..blog
            },
            1,
        ),
        (
            "blog + velocity feed-forward",
            LoopOptions {
                velocity_feedforward: true,
                ..blog
            },
            1,
        ),
        (
            "blog + kinematic targets",
            LoopOptions {
                kinematic_targets: true,
                ..blog
            },
            1,
        ),
        (
            "all but kinematic targets",
            LoopOptions {
                kinematic_targets: false,
                ..all
            },
            1,
        ),
        (
            "all but gravity compensation",
            LoopOptions {
                gravity_compensation: false,
                ..all
            },
            1,
        ),
        (
            "all but velocity feed-forward",
            LoopOptions {
                velocity_feedforward: false,
                ..all
            },
            1,
        ),
        ("all, 1 update per tick", all, 1),
        ("all, 2 updates per tick", all, 2),
        ("all, 4 updates per tick (default)", all, 4),
        ("all, 8 updates per tick", all, 8),
    ];
    println!(
        "{:<38} {:>18} {:>22}",
        "controller", "fixed final (mm)", "circle RMS >1 s (mm)"
    );
    for (name, options, updates) in variants {
        let params = LoopParams {
            options,
            updates_per_tick: updates,
            ..LoopParams::default()
        };
        let run = |traj: &Trajectory| -> Result<f64, simrun::Error> {
            let start = traj.start.clone().unwrap_or_else(|| vec![0.0; 6]);
            Ok(simulate(&model, traj, ee, &start, &params)?
                .metrics
                .rms_error_after_1s)
        };
        let fixed_final = {
            let start = fixed.start.clone().unwrap_or_else(|| vec![0.0; 6]);
            simulate(&model, &fixed, ee, &start, &params)?
                .metrics
                .final_error
        };
        println!(
            "{:<38} {:>18.2} {:>22.2}",
            name,
            fixed_final * 1e3,
            run(&circle)? * 1e3
        );
    }
    Ok(())
}
