//! Long-running and fault cases: resources freed, identical reruns, full disks, odd models.

mod common;

use common::{simrun, workdir};
use simrun::config::BUILTIN_MODEL;
use simrun::mj::{Camera, Data, GlRequest, Model, Renderer};

fn resident_kib() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4
}

fn create_render_drop() {
    let mut model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    model.ensure_offscreen_size(320, 240);
    let mut renderer =
        Renderer::new(&model, GlRequest::Egl, 320, 240, &Camera::ModelDefault).unwrap();
    let mut data = Data::new(&model);
    data.reset_to_key(model.key("home").unwrap());
    data.kinematics_for_render();
    let mut rgb = Vec::new();
    renderer.render(&mut data, &mut rgb);
    assert_eq!(rgb.len(), 320 * 240 * 3);
}

/// Runs in a child process (see below): cycles, then prints resident memory after each batch.
#[test]
fn create_render_drop_cycles_child() {
    if std::env::var_os("SIMRUN_RSS_CHILD").is_none() {
        return; // only meaningful when started by the test below
    }
    for _ in 0..5 {
        create_render_drop();
    }
    let mut samples = vec![resident_kib()];
    for _ in 0..4 {
        for _ in 0..10 {
            create_render_drop();
        }
        samples.push(resident_kib());
    }
    println!(
        "RSS_SAMPLES {}",
        samples
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
}

#[test]
fn model_data_scene_and_gl_context_are_freed() {
    // glibc keeps freed memory in per-thread arenas and trims lazily, which makes raw resident
    // memory wander by tens of MB; in a child with one arena and eager trimming it is steady.
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "create_render_drop_cycles_child",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("SIMRUN_RSS_CHILD", "1")
        .env("MALLOC_ARENA_MAX", "1")
        .env("MALLOC_MMAP_THRESHOLD_", "65536")
        .env("MALLOC_TRIM_THRESHOLD_", "65536")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .find_map(|l| l.split("RSS_SAMPLES ").nth(1))
        .expect("child printed samples");
    let kib: Vec<i64> = line.split(',').map(|v| v.parse().unwrap()).collect();
    let per_cycle = (kib[4] - kib[1]) / 30;
    // A leaked model, scene or rendering context costs hundreds of KiB per cycle (the
    // multisampled offscreen buffers alone are about 2 MB); measured here: about 28 KiB,
    // inside Mesa's EGL/llvmpipe, not simrun (valgrind shows no definite leak from simrun).
    assert!(
        per_cycle < 64,
        "resident memory grows {per_cycle} KiB per create/render/drop cycle: {kib:?}"
    );
}

#[test]
fn the_same_command_twice_gives_identical_outputs() {
    let dir = workdir();
    for name in ["a", "b"] {
        let out = simrun(
            dir.path(),
            &["--traj", "circle", "--duration", "0.5", "--out", name],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let read = |p: &str| std::fs::read(dir.path().join(p)).unwrap();
    assert_eq!(read("a/metrics.csv"), read("b/metrics.csv"));
    for k in [0, 10, 29] {
        let f = format!("frames/{k:05}.png");
        assert_eq!(
            read(&format!("a/{f}")),
            read(&format!("b/{f}")),
            "{f} differs"
        );
    }
    assert_eq!(read("a/circle.gif"), read("b/circle.gif"));
}

#[test]
fn free_and_ball_joints_are_refused_with_the_joint_named() {
    let dir = workdir();
    for (kind, xml) in [
        (
            "free",
            r#"<mujoco><worldbody><body name="b"><freejoint name="float"/><geom size="0.1"/></body></worldbody></mujoco>"#,
        ),
        (
            "ball",
            r#"<mujoco><worldbody><body name="b"><joint name="shoulder" type="ball"/><geom size="0.1"/></body></worldbody><actuator><motor joint="shoulder" gear="1 0 0"/></actuator></mujoco>"#,
        ),
    ] {
        std::fs::write(dir.path().join("m.xml"), xml).unwrap();
        let out = simrun(
            dir.path(),
            &["--model", "m.xml", "--body", "b", "--no-render"],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{kind}: {stderr}");
        assert!(
            stderr.contains(&format!("is a {kind} joint")) && stderr.lines().count() == 1,
            "{kind}: {stderr}"
        );
    }
}

#[test]
fn trajectory_files_that_are_empty_truncated_or_huge_are_clear_errors() {
    let dir = workdir();
    let d = dir.path();
    std::fs::write(d.join("empty.toml"), "").unwrap();
    std::fs::write(
        d.join("cut.toml"),
        "[path]\nkind = \"circle\"\ncenter = [0.5, 0",
    )
    .unwrap();
    std::fs::write(
        d.join("keys.toml"),
        "[path]\nkind = \"fixed\"\nposition = [0.4, 0, 0.4]\nspeed = 3\n",
    )
    .unwrap();
    std::fs::write(
        d.join("inf.toml"),
        "[path]\nkind = \"fixed\"\nposition = [0.4, inf, 0.4]\n",
    )
    .unwrap();
    let huge = std::fs::File::create(d.join("huge.toml")).unwrap();
    huge.set_len(20 << 20).unwrap();
    for (file, expected) in [
        ("empty.toml", "missing field `path`"),
        ("cut.toml", "cut.toml:3:"),
        ("keys.toml", "keys.toml:4:"),
        ("inf.toml", "finite"),
        ("huge.toml", "the limit is"),
    ] {
        let out = simrun(d, &["--traj", file, "--no-render"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {stderr}");
        assert!(
            stderr.contains(expected) && stderr.lines().count() == 1,
            "{file}: expected {expected:?} in {stderr:?}"
        );
        assert!(!d.join("out").exists());
    }
}

#[test]
fn a_full_disk_is_an_error_that_leaves_no_partial_file() {
    let dir = workdir();
    let mnt = dir.path().join("tiny");
    std::fs::create_dir(&mnt).unwrap();
    // A 1 MiB tmpfs fills up a few frames into the run (needs root, as CI runs).
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&mnt)
        .status()
        .unwrap();
    assert!(mounted.success(), "mounting a tmpfs needs root");
    let out = simrun(dir.path(), &["--traj", "circle", "--out", "tiny/run"]);
    let listing: Vec<String> = common::files_under(&mnt)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let _ = std::process::Command::new("umount").arg(&mnt).status();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    assert!(
        stderr.contains("No space left") && stderr.lines().count() == 1,
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"));
    assert!(
        listing.iter().all(|p| !p.contains(".partial")),
        "temporary files left: {listing:?}"
    );
    assert!(
        !listing
            .iter()
            .any(|p| p.ends_with(".gif") || p.ends_with("metrics.csv")),
        "{listing:?}"
    );
}

#[test]
fn sigint_and_sigterm_while_rendering_stop_promptly_and_keep_finished_frames() {
    for signal in ["-INT", "-TERM"] {
        let dir = workdir();
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_simrun"))
            .args(["--traj", "circle", "--out", "run"])
            .current_dir(dir.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let sent = std::time::Instant::now();
        assert!(std::process::Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap()
            .success());
        let out = child.wait_with_output().unwrap();
        let stopped_after = sent.elapsed();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{signal}: {stderr}");
        assert!(
            stderr.contains("interrupted") && stderr.lines().count() == 1,
            "{signal}: {stderr}"
        );
        assert!(
            stopped_after.as_secs_f64() < 2.0,
            "{signal}: took {stopped_after:?} to stop"
        );
        let files = common::files_under(&dir.path().join("run"));
        assert!(
            files
                .iter()
                .all(|p| !p.to_string_lossy().contains(".partial")),
            "{signal}: {files:?}"
        );
        assert!(
            !files
                .iter()
                .any(|p| p.extension().is_some_and(|e| e == "gif")),
            "{signal}: a GIF of a cut run"
        );
        let frames: Vec<_> = files
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "png"))
            .collect();
        assert!(
            !frames.is_empty() && frames.len() < 240,
            "{signal}: {} frames",
            frames.len()
        );
        for f in frames {
            image::open(f).unwrap_or_else(|e| panic!("{signal}: {} is damaged: {e}", f.display()));
        }
    }
}
