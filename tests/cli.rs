//! End-to-end tests of the real binary: real MuJoCo, real Mesa rendering, files on disk.

mod common;

use std::fs::File;
use std::path::Path;

use common::{assert_success, files_under, simrun, simrun_env, workdir};

fn decode_png(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()))
        .to_rgb8()
}

/// (frame count, total delay in cs, width, height)
fn gif_facts(path: &Path) -> (usize, u32, u16, u16) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(File::open(path).unwrap())
        .expect("GIF header decodes");
    let (w, h) = (decoder.width(), decoder.height());
    let (mut frames, mut delay) = (0, 0u32);
    while let Some(frame) = decoder.read_next_frame().expect("GIF frame decodes") {
        frames += 1;
        delay += frame.delay as u32;
    }
    (frames, delay, w, h)
}

fn luminance_stddev(img: &image::RgbImage) -> f64 {
    let n = (img.width() * img.height()) as f64;
    let lum: Vec<f64> = img
        .pixels()
        .map(|p| 0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64)
        .collect();
    let mean = lum.iter().sum::<f64>() / n;
    (lum.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n).sqrt()
}

#[test]
fn circle_run_writes_frames_gif_metrics_and_summary() {
    let dir = workdir();
    let out = simrun(dir.path(), &["--traj", "circle", "-v"]);
    assert_success(&out, "simrun --traj circle");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("rendered with egl"),
        "auto should pick EGL here: {stderr}"
    );
    let run = dir.path().join("out/circle");

    // 240 PNG frames at 640×480, none blank, and the arm moves.
    let mut frames: Vec<_> = std::fs::read_dir(run.join("frames"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    frames.sort();
    assert_eq!(frames.len(), 240);
    assert_eq!(frames[0].file_name().unwrap(), "00000.png");
    assert_eq!(frames[239].file_name().unwrap(), "00239.png");
    let first = decode_png(&frames[0]);
    let middle = decode_png(&frames[120]);
    let last = decode_png(&frames[239]);
    assert_eq!(first.dimensions(), (640, 480));
    for img in [&first, &middle, &last] {
        assert!(luminance_stddev(img) > 10.0, "a frame is (nearly) blank");
    }
    let changed = |a: &image::RgbImage, b: &image::RgbImage| {
        a.pixels()
            .zip(b.pixels())
            .filter(|(p, q)| p.0.iter().zip(q.0).any(|(x, y)| x.abs_diff(y) > 8))
            .count()
    };
    assert!(
        changed(&first, &middle) > 2000,
        "frames do not change over time"
    );
    assert!(changed(&middle, &last) > 500);

    // The GIF: 120 frames (30 fps) whose delays add up to the 4 s run.
    let (n, total_cs, w, h) = gif_facts(&run.join("circle.gif"));
    assert_eq!((n, total_cs, w, h), (120, 400, 640, 480));

    // metrics.csv: header + one row per tick and the final state.
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 6 + 6 + 3 + 3 + 1);
    assert_eq!(header[0], "t");
    assert_eq!(*header.last().unwrap(), "error");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2001);
    let late: Vec<f64> = rows.iter().filter(|r| r[0] >= 1.0).map(|r| r[19]).collect();
    let rms = (late.iter().map(|e| e * e).sum::<f64>() / late.len() as f64).sqrt();
    assert!(rms <= 2e-3, "RMS from metrics.csv {rms}");

    // summary.json agrees with metrics.csv and reports the stages.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let reported = summary["metrics"]["rms_error_after_1s"].as_f64().unwrap();
    assert!((reported - rms).abs() < 1e-12);
    assert_eq!(summary["parameters"]["controller"], "default");
    assert_eq!(summary["parameters"]["step_size"], 0.5);
    assert_eq!(summary["parameters"]["damping"], 0.15);
    assert_eq!(summary["frames"], 240);
    for stage in ["simulate_s", "render_s", "png_s", "gif_s", "total_s"] {
        assert!(
            summary["wall_time"][stage].as_f64().unwrap() > 0.0,
            "{stage}"
        );
    }

    // No temporary files are left behind.
    assert!(files_under(&run)
        .iter()
        .all(|p| !p.to_string_lossy().contains(".partial")));

    // A second run never replaces the first.
    let before = std::fs::read(run.join("metrics.csv")).unwrap();
    let again = simrun(dir.path(), &["--traj", "circle", "--no-render", "-q"]);
    assert_success(&again, "second run");
    assert!(again.stdout.is_empty(), "-q prints nothing");
    assert!(dir.path().join("out/circle-2/metrics.csv").is_file());
    assert_eq!(std::fs::read(run.join("metrics.csv")).unwrap(), before);
}

#[test]
fn osmesa_renders_the_same_scene() {
    let dir = workdir();
    let out = simrun_env(
        dir.path(),
        &["--traj", "circle", "--duration", "0.1", "--out", "o", "-v"],
        &[("MUJOCO_GL", "osmesa")],
    );
    assert_success(&out, "MUJOCO_GL=osmesa");
    assert!(String::from_utf8_lossy(&out.stderr).contains("rendered with osmesa"));
    let frames = files_under(&dir.path().join("o/frames"));
    assert_eq!(frames.len(), 6);
    assert!(luminance_stddev(&decode_png(&dir.path().join("o/frames/00005.png"))) > 10.0);
    // The flag wins over the variable.
    let out = simrun_env(
        dir.path(),
        &["--duration", "0.05", "--gl", "egl", "--out", "e", "-v"],
        &[("MUJOCO_GL", "osmesa")],
    );
    assert_success(&out, "--gl egl");
    assert!(String::from_utf8_lossy(&out.stderr).contains("rendered with egl"));
}

#[test]
fn menagerie_model_renders_with_its_meshes_at_a_size_beyond_its_buffer() {
    let Some(scene) = common::menagerie_scene() else {
        return;
    };
    let dir = workdir();
    // The scene's offscreen buffer is MuJoCo's default 640×480; simrun grows it before the
    // rendering context is made.
    let out = simrun(
        dir.path(),
        &[
            "--model",
            scene.to_str().unwrap(),
            "--traj",
            "circle",
            "--duration",
            "0.05",
            "--size",
            "1280x720",
            "--out",
            "m",
        ],
    );
    assert_success(&out, "Menagerie UR5e");
    let img = decode_png(&dir.path().join("m/frames/00002.png"));
    assert_eq!(img.dimensions(), (1280, 720));
    assert!(luminance_stddev(&img) > 10.0);
}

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
        "<mujoco><worldbody><body><joint type=\"hinge\"/><geom size=\"0.1\"/></body></worldbody></mujoco>",
    )
    .unwrap();
    std::fs::write(
        d.join("motor.xml"),
        "<mujoco><worldbody><body><joint name=\"j\" type=\"hinge\"/><geom size=\"0.1\"/></body></worldbody><actuator><motor joint=\"j\"/></actuator></mujoco>",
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
    let cases: &[(&[&str], &str)] = &[
        (&["--bogus"], "--bogus"),
        (&["--traj", "nowhere"], "unknown trajectory"),
        (&["--traj", "missing.toml"], "missing.toml"),
        (&["--traj", "bad_type.toml"], "bad_type.toml:4:"),
        (&["--traj", "short_start.toml"], "start joint angles"),
        (&["--model", "absent.xml"], "absent.xml"),
        (&["--model", "not_xml.xml"], "not_xml.xml"),
        (&["--model", "rejected.xml"], "rejected.xml"),
        (&["--model", "no_actuators.xml"], "no actuators"),
        (&["--model", "newer.xml"], "use integrator=\"implicit\""),
        (&["--model", "motor.xml"], "not a position servo"),
        (&["--body", "gripper"], "no body named \"gripper\""),
        (&["--damping", "-0.1"], "--damping"),
        (&["--damping", "nan"], "--damping"),
        (&["--step-size", "0"], "--step-size"),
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
        (&["--fps", "0"], "--fps"),
        (&["--fps", "1000"], "--fps"),
        (&["--distance", "-1"], "--distance"),
        (&["--lookat", "1,2"], "--lookat"),
        (&["--camera", "nowhere"], "no camera named"),
        (&["--controller", "pid"], "pid"),
        (&["--out", "not_xml.xml"], "is a file"),
    ];
    for (args, expected) in cases {
        let out = simrun(d, args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let what = format!("simrun {}", args.join(" "));
        assert!(!out.status.success(), "{what} should fail");
        assert_eq!(
            stderr.lines().count(),
            1,
            "{what}: stderr should be one line, got:\n{stderr}"
        );
        assert!(
            stderr.contains(expected),
            "{what}: expected {expected:?} in {stderr:?}"
        );
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        assert!(!d.join("out").exists(), "{what} created out/");
    }
    // A servo far too stiff for its timestep: MuJoCo warns, simrun stops with the time.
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

    let out = simrun_env(d, &["--duration", "0.1"], &[("MUJOCO_GL", "glfw")]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("MUJOCO_GL=glfw"));
    assert!(!d.join("out").exists());
    assert!(
        !d.join("MUJOCO_LOG.TXT").exists(),
        "MuJoCo's default error handler ran"
    );
}
