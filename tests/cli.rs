//! End-to-end tests of the command line: help, output folders, bad input.

use crate::common;

use common::{assert_success, simrun, simrun_env, workdir};

#[test]
fn help_shows_examples() {
    let dir = workdir();
    let out = simrun(dir.path(), &["--help"]);
    assert_success(&out, "--help");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("Examples:") && text.contains("simrun --traj circle"));
}

#[test]
fn out_folder_with_files_needs_overwrite() {
    let dir = workdir();
    std::fs::create_dir(dir.path().join("mine")).unwrap();
    std::fs::write(dir.path().join("mine/metrics.csv"), "precious").unwrap();
    let out = simrun(dir.path(), &["--no-render", "--out", "mine"]);
    assert_eq!(out.status.code(), Some(4));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--overwrite"));
    assert_eq!(
        std::fs::read_to_string(dir.path().join("mine/metrics.csv")).unwrap(),
        "precious"
    );
    let out = simrun(dir.path(), &["--no-render", "--out", "mine", "--overwrite"]);
    assert_success(&out, "--overwrite");
    assert_ne!(
        std::fs::read_to_string(dir.path().join("mine/metrics.csv")).unwrap(),
        "precious"
    );
    // A shorter rendered run replaces the frames of a longer one instead of mixing with them.
    let longer = simrun(
        dir.path(),
        &["--duration", "0.2", "--out", "mine", "--overwrite"],
    );
    assert_success(&longer, "12 frames");
    let shorter = simrun(
        dir.path(),
        &["--duration", "0.1", "--out", "mine", "--overwrite"],
    );
    assert_success(&shorter, "6 frames");
    assert_eq!(
        std::fs::read_dir(dir.path().join("mine/frames"))
            .unwrap()
            .count(),
        6
    );
}

/// Runs started at the same moment without --out each get a folder of their own: the name is
/// claimed by creating it, not checked first and created after.
#[test]
fn concurrent_runs_get_folders_of_their_own() {
    let dir = workdir();
    let children: Vec<_> = (0..4)
        .map(|_| {
            common::command(dir.path())
                .args(["--no-render", "-q", "--duration", "0.1"])
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for child in children {
        let out = child.wait_with_output().unwrap();
        assert_success(&out, "concurrent run");
    }
    let mut names: Vec<String> = std::fs::read_dir(dir.path().join("out"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["fixed", "fixed-2", "fixed-3", "fixed-4"]);
    for n in &names {
        assert!(
            dir.path().join("out").join(n).join("summary.json").exists(),
            "{n}"
        );
    }
}

/// A killed run leaves hidden `.simrun-*.partial` files; the next run into that folder removes
/// them (and says so with -v) instead of refusing the folder as not empty.
#[test]
fn unfinished_files_of_a_killed_run_are_removed() {
    let dir = workdir();
    let killed = dir.path().join("killed");
    std::fs::create_dir_all(killed.join("frames")).unwrap();
    std::fs::write(killed.join(".simrun-a1b2.partial"), "half a csv").unwrap();
    std::fs::write(killed.join("frames/.simrun-c3d4.partial"), "half a png").unwrap();
    let out = simrun(
        dir.path(),
        &["--no-render", "-v", "--duration", "0.1", "--out", "killed"],
    );
    assert_success(&out, "into a killed run's folder");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("removed 2 unfinished file(s)"), "{stderr}");
    assert!(!killed.join(".simrun-a1b2.partial").exists());
    assert!(!killed.join("frames/.simrun-c3d4.partial").exists());
    assert!(killed.join("summary.json").exists());
}

/// Each case: non-zero exit, exactly one line on stderr naming the problem, no panic, and
/// nothing written.
#[test]
fn bad_input_is_one_clear_line_and_writes_nothing() {
    let dir = workdir();
    let d = dir.path();
    std::fs::write(d.join("not_xml.xml"), "this is not xml").unwrap();
    std::fs::write(
        d.join("rejected.xml"),
        "<mujoco><worldbody><geom type=\"sphere\"/></worldbody></mujoco>",
    )
    .unwrap();
    std::fs::write(
        d.join("no_actuators.xml"),
        "<mujoco><worldbody><body name=\"link\"><joint type=\"hinge\"/><geom size=\"0.1\"/></body></worldbody></mujoco>",
    )
    .unwrap();
    std::fs::write(
        d.join("motor.xml"),
        "<mujoco><worldbody><body name=\"link\"><joint name=\"j\" type=\"hinge\"/><geom size=\"0.1\"/></body></worldbody><actuator><velocity joint=\"j\" kv=\"10\"/></actuator></mujoco>",
    )
    .unwrap();
    std::fs::write(
        d.join("newer.xml"),
        "<mujoco><option integrator=\"implicitfast\"/></mujoco>",
    )
    .unwrap();
    std::fs::write(
        d.join("bad_type.toml"),
        "[path]\nkind = \"circle\"\ncenter = [0.5, 0, 0.5]\nradius = \"wide\"\nfrequency = 1\n",
    )
    .unwrap();
    std::fs::write(
        d.join("short_start.toml"),
        "start = [0, 0]\n[path]\nkind = \"fixed\"\nposition = [0.4, 0, 0.4]\n",
    )
    .unwrap();
    let newer = if simrun::mj::HEADER_VERSION >= 300 {
        "no joints to drive"
    } else {
        "newer than MuJoCo 2.2"
    };
    let cases: &[(&[&str], &str)] = &[
        (&["--bogus"], "--bogus"),
        (&["--traj", "nowhere"], "unknown trajectory"),
        (&["--traj", "missing.toml"], "missing.toml"),
        (&["--traj", "bad_type.toml"], "bad_type.toml:4:"),
        (&["--traj", "short_start.toml"], "start joint angles"),
        (&["--model", "absent.xml"], "absent.xml"),
        (&["--model", "not_xml.xml"], "not_xml.xml"),
        (&["--model", "rejected.xml"], "rejected.xml"),
        (
            &["--model", "no_actuators.xml", "--body", "link"],
            "no actuators",
        ),
        // Debian's 2.2 rejects implicitfast, naming it; current MuJoCo loads it.
        (&["--model", "newer.xml"], newer),
        (
            &["--model", "motor.xml", "--body", "link"],
            "neither a position servo",
        ),
        (&["--body", "gripper"], "no body named \"gripper\""),
        (&["--damping", "-0.1"], "--damping"),
        (&["--damping", "nan"], "--damping"),
        (&["--step-size", "0"], "--step-size"),
        (&["--max-joint-step", "0.01"], "replaced by --max-joint-vel"),
        (
            &["--max-joint-vel", "1,2"],
            "gives 2 values; the arm has 6 joints",
        ),
        (&["--max-joint-acc", "0"], "--max-joint-acc"),
        (&["--step-size", "-1"], "--step-size"),
        (&["--step-size", "inf"], "--step-size"),
        (&["--tol", "0"], "--tol"),
        (&["--duration", "0"], "--duration"),
        (&["--duration", "-4"], "--duration"),
        (&["--duration", "1e12"], "--duration"),
        (&["--size", "0x480"], "--size"),
        (&["--size", "100000x100000"], "--size"),
        (&["--size", "big"], "--size"),
        (&["--goal", "1,2"], "--goal"),
        (&["--goal", "1,nan,2"], "--goal"),
        (
            &["--traj", "circle", "--goal", "0.4,0,0.4"],
            "fixed trajectory",
        ),
        (&["--updates-per-tick", "0"], "--updates-per-tick"),
        (&["--solver", "gn", "--damping", "0.1"], "lm solver only"),
        (&["--solver", "gd", "--damping", "0.1"], "lm solver only"),
        (&["--fps", "0"], "--fps"),
        (&["--fps", "1000"], "--fps"),
        (&["--distance", "-1"], "--distance"),
        (&["--lookat", "1,2"], "--lookat"),
        (&["--camera", "nowhere"], "no camera named"),
        (&["--controller", "pid"], "pid"),
        (&["--out", "not_xml.xml"], "is a file"),
    ];
    // Every case is tried and every failure reported, so that one does not hide the rest.
    let failures: Vec<String> = cases
        .iter()
        .filter_map(|(args, expected)| {
            let out = simrun(d, args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            let what = format!("simrun {}", args.join(" "));
            let wrong = if out.status.success() {
                "should fail".to_string()
            } else if stderr.lines().count() != 1 {
                format!("stderr should be one line, got:\n{stderr}")
            } else if !stderr.contains(expected) {
                format!("expected {expected:?} in {stderr:?}")
            } else if stderr.contains("panicked") {
                format!("panicked: {stderr}")
            } else if d.join("out").exists() {
                let _ = std::fs::remove_dir_all(d.join("out"));
                "created out/".to_string()
            } else {
                return None;
            };
            Some(format!("{what}: {wrong}"))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

/// A servo far too stiff for its timestep: MuJoCo warns, simrun stops with the time (exit 5).
#[test]
fn an_unstable_simulation_stops_with_one_line_naming_the_time() {
    let dir = workdir();
    let d = dir.path();
    std::fs::write(
        d.join("unstable.xml"),
        "<mujoco><option timestep=\"0.05\" integrator=\"Euler\"/><worldbody><body name=\"link\"><joint name=\"j\" type=\"hinge\" axis=\"0 1 0\"/>\
         <geom type=\"capsule\" fromto=\"0 0 0 0.5 0 0\" size=\"0.02\" mass=\"0.01\"/><body name=\"tip\" pos=\"0.5 0 0\"/></body></worldbody>\
         <actuator><position joint=\"j\" kp=\"1e9\"/></actuator></mujoco>",
    )
    .unwrap();
    std::fs::write(
        d.join("above.toml"),
        "[path]\nkind = \"fixed\"\nposition = [0.0, 0.0, 0.5]\n",
    )
    .unwrap();
    let out = simrun(
        d,
        &[
            "--model",
            "unstable.xml",
            "--body",
            "tip",
            "--traj",
            "above.toml",
            "--controller",
            "blog",
            "--no-render",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(5), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("unstable at t = 0.050 s: MuJoCo warning"),
        "{stderr}"
    );
    assert!(!d.join("out").exists());
}

/// An unsupported MUJOCO_GL is refused in one line, before MuJoCo's own handler can run.
#[test]
fn an_unsupported_mujoco_gl_is_refused() {
    let dir = workdir();
    let d = dir.path();
    let out = simrun_env(d, &["--duration", "0.1"], &[("MUJOCO_GL", "glfw")]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("MUJOCO_GL=glfw"));
    assert!(!d.join("out").exists());
    assert!(
        !d.join("MUJOCO_LOG.TXT").exists(),
        "MuJoCo's default error handler ran"
    );
}

/// Every numeric flag takes a negative number in any notation as its value and answers
/// with its range in one line (clap alone read `-1e-9` as short flags).
#[test]
fn negative_numbers_in_any_notation_get_the_flags_range() {
    let dir = common::workdir();
    let flags = [
        "max-joint-vel",
        "max-joint-acc",
        "collision-margin",
        "collision-gain",
        "rotation-weight",
        "step-size",
        "damping",
        "tol",
        "rot-tol",
        "bandwidth",
        "duration",
        "fps",
        "distance",
        "updates-per-tick",
        "render-threads",
    ];
    for flag in flags {
        for value in ["-1e-9", "-.5", "-2E3", "-inf"] {
            let out = common::simrun(
                dir.path(),
                &[&format!("--{flag}"), value, "--no-render", "--out", "neg"],
            );
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "--{flag} {value}: {stderr}");
            assert!(
                stderr.contains(&format!("--{flag} must be")) && stderr.trim().lines().count() == 1,
                "--{flag} {value}: {stderr}"
            );
        }
    }
    // The whole-number flags of `simrun solve` and `simrun sweep`, also given a fraction.
    for (command, flag) in [
        ("solve", "seed"),
        ("solve", "max-iters"),
        ("solve", "restarts"),
        ("sweep", "jobs"),
    ] {
        for value in ["-1e-9", "-.5", "-2E3", "-inf", "2.5"] {
            let flag_value = [format!("--{flag}"), value.to_string()];
            let mut args = vec![command, &flag_value[0], &flag_value[1]];
            match command {
                "solve" => args.extend(["--goal", "0.4,0.1,0.5"]),
                _ => args.extend(["--damping", "0.1", "--out", "neg"]),
            }
            let out = common::simrun(dir.path(), &args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
            assert!(
                stderr.contains(&format!("--{flag} must be whole numbers"))
                    && stderr.trim().lines().count() == 1,
                "{args:?}: {stderr}"
            );
        }
    }
    // In a sweep's lists too.
    let out = common::simrun(
        dir.path(),
        &["sweep", "--damping", "-1e-3,0.1", "--traj", "fixed"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--damping must be at least 0"), "{stderr}");
    assert!(!dir.path().join("neg").exists());
}
