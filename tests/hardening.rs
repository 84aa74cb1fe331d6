//! Long-running and fault cases: resources freed, identical reruns, full disks, odd models.

use crate::common;

use common::{simrun, workdir};
use simrun::arm::BUILTIN_MODEL;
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
    renderer.render(&mut data, &mut rgb).unwrap();
    assert_eq!(rgb.len(), 320 * 240 * 3);
}

/// The child process of the test below (run with [`CYCLES_CHILD`] set): cycles, then prints
/// resident memory after each batch.
fn create_render_drop_cycles() {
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

/// Set in the child process the test below starts: it then only cycles and prints.
const CYCLES_CHILD: &str = "SIMRUN_TEST_CYCLES_CHILD";

#[test]
fn model_data_scene_and_gl_context_are_freed() {
    if std::env::var_os(CYCLES_CHILD).is_some() {
        return create_render_drop_cycles();
    }
    // glibc keeps freed memory in per-thread arenas and trims lazily, which makes raw resident
    // memory wander by tens of MB; in a child with one arena and eager trimming it is steady.
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "hardening::model_data_scene_and_gl_context_are_freed",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(CYCLES_CHILD, "1")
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
        ("empty.toml", "missing [path]"),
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
        let child = common::command(dir.path())
            .args(["--traj", "circle", "--out", "run"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let frames_dir = dir.path().join("run/frames");
        common::wait_until("five frames written", || {
            std::fs::read_dir(&frames_dir).is_ok_and(|d| {
                d.filter_map(|e| e.ok())
                    .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
                    .count()
                    >= 5
            })
        });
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

/// A terminal's Ctrl-C goes to the whole foreground process group: with `--mp4` it reached
/// ffmpeg too, and an encoder that failed before the render loop saw the interrupt made the
/// run an output error (exit 4) that deleted the finished frames; an encoder that stopped
/// reading blocked the loop so that Ctrl-C did nothing. ffmpeg now has a group of its own,
/// simrun stops it, and an interrupt wins over an encoder's failure. Checked with the real
/// ffmpeg, at three points of the run, and with a stand-in that never reads its input and
/// dies at once on SIGINT (`sleep`), which made both faults show every time.
#[test]
fn ctrl_c_to_the_process_group_during_an_mp4_run_keeps_the_frames() {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    let shim = workdir();
    let stuck = shim.path().join("ffmpeg");
    std::fs::write(&stuck, "#!/bin/sh\nexec sleep 600\n").unwrap();
    std::fs::set_permissions(&stuck, std::fs::Permissions::from_mode(0o755)).unwrap();
    let system_path = std::env::var("PATH").unwrap_or_default();
    let stuck_path = format!("{}:{system_path}", shim.path().display());
    let cases = [
        ("ffmpeg", &system_path, 5),
        ("ffmpeg", &system_path, 25),
        ("ffmpeg", &system_path, 45),
        ("an encoder that stopped reading", &stuck_path, 5),
    ];
    for (encoder, path, wanted) in cases {
        let what = format!("{encoder}, {wanted} frames");
        let dir = workdir();
        let mut child = common::command(dir.path())
            .args(["--traj", "circle", "--mp4", "--out", "run"])
            .env("PATH", path)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .process_group(0)
            .spawn()
            .unwrap();
        let frames_dir = dir.path().join("run/frames");
        common::wait_until("frames written", || {
            std::fs::read_dir(&frames_dir).is_ok_and(|d| d.count() >= wanted)
        });
        // As a terminal does: SIGINT to every process in the group.
        let group = format!("-{}", child.id());
        assert!(std::process::Command::new("kill")
            .args(["-INT", "--", &group])
            .status()
            .unwrap()
            .success());
        let sent = std::time::Instant::now();
        while child.try_wait().unwrap().is_none() {
            if sent.elapsed().as_secs() > 20 {
                let _ = std::process::Command::new("kill")
                    .args(["-KILL", "--", &group])
                    .status();
                panic!("{what}: simrun did not stop within 20 s of Ctrl-C");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{what}: {stderr}");
        assert!(
            stderr.contains("interrupted while rendering"),
            "{what}: {stderr}"
        );
        let files = common::files_under(&dir.path().join("run"));
        let frames = files
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "png"))
            .count();
        assert!(frames >= wanted, "{what}: {frames} frames kept");
        assert!(
            files.iter().all(|p| {
                let name = p.to_string_lossy();
                !name.contains(".partial") && !name.ends_with(".mp4") && !name.ends_with(".gif")
            }),
            "{what}: {files:?}"
        );
    }
}

/// Every numeric option at 0, negative, NaN, ±inf and absurdly large: either a valid run or
/// exit 2 with one line naming the option, no panic, and nothing written.
#[test]
fn every_numeric_flag_at_zero_negative_nan_inf_and_huge_is_handled() {
    const VALUES: [&str; 6] = ["0", "-1", "nan", "inf", "-inf", "1e300"];
    // (option, how a value is spelled, the values among VALUES that make a valid run)
    type Spell = fn(&str) -> String;
    let run_flags: &[(&str, Spell, &[&str])] = &[
        ("--damping", |v| v.into(), &["0"]),
        ("--step-size", |v| v.into(), &[]),
        ("--tol", |v| v.into(), &[]),
        ("--rotation-weight", |v| v.into(), &[]),
        ("--max-joint-vel", |v| v.into(), &[]),
        ("--max-joint-acc", |v| v.into(), &[]),
        ("--posture-gain", |v| v.into(), &["0"]),
        ("--duration", |v| v.into(), &[]),
        ("--fps", |v| v.into(), &[]),
        ("--azimuth", |v| v.into(), &["0", "-1"]),
        ("--elevation", |v| v.into(), &["0", "-1"]),
        ("--distance", |v| v.into(), &[]),
        ("--updates-per-tick", |v| v.into(), &[]),
        ("--bandwidth", |v| v.into(), &[]),
        ("--collision-margin", |v| v.into(), &["0"]),
        ("--collision-gain", |v| v.into(), &[]),
        ("--goal", |v| format!("{v},0,0.4"), &["0", "-1"]),
        ("--lookat", |v| format!("0,{v},0.4"), &["0", "-1"]),
        ("--quat", |v| format!("{v},0,0,0"), &["-1", "1e300"]), // a direction: any scale
        ("--size", |v| format!("{v}x480"), &[]),
    ];
    let dir = workdir();
    let d = dir.path();
    let mut tried = 0;
    for (flag, spell, valid) in run_flags {
        for v in VALUES {
            let value = spell(v);
            let mut args = vec![
                format!("{flag}={value}"),
                "--no-render".into(),
                "-q".into(),
                "--out".into(),
                "run".into(),
            ];
            if *flag == "--posture-gain" {
                args.push("--posture".into());
            }
            if *flag != "--duration" {
                args.extend(["--duration".into(), "0.05".into()]);
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            check_outcome(d, &args, flag, valid.contains(&v));
            let _ = std::fs::remove_dir_all(d.join("run"));
            tried += 1;
        }
    }
    // The same limits hold for every value of a sweep list and for `simrun solve`.
    for flag in ["--damping", "--step-size", "--tol", "--duration"] {
        for v in VALUES {
            let valid = flag == "--damping" && v == "0";
            let value = format!("{flag}=0.1,{v}");
            let mut args = vec!["sweep", &value, "--traj", "fixed", "--out", "run"];
            if flag != "--duration" {
                args.extend(["--duration", "0.05"]);
            }
            check_outcome(d, &args, flag, valid);
            let _ = std::fs::remove_dir_all(d.join("run"));
            tried += 1;
        }
    }
    for flag in [
        "--damping",
        "--step-size",
        "--tol",
        "--rotation-weight",
        "--budget-ms",
    ] {
        for v in VALUES {
            let valid = flag == "--damping" && v == "0";
            let value = format!("{flag}={v}");
            let args = ["solve", "--goal", "0.4,0.1,0.5", &value];
            check_outcome(d, &args, flag, valid);
            tried += 1;
        }
    }
    eprintln!("{tried} numeric flag values checked");
}

fn check_outcome(dir: &std::path::Path, args: &[&str], flag: &str, valid: bool) {
    let out = simrun(dir, args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let what = format!("simrun {}", args.join(" "));
    if valid {
        assert!(out.status.success(), "{what} should run: {stderr}");
        return;
    }
    assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{what}: {stderr}");
    assert!(stderr.contains(flag), "{what}: {stderr}");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    assert!(!dir.join("run").exists(), "{what} wrote run/");
}

/// Runs the simrun binary at `binary` with `args` in `dir` under `wrapper` (a command prefix
/// such as `unshare --mount …`; empty for none) and returns its output.
fn simrun_under(
    dir: &std::path::Path,
    wrapper: &[&str],
    binary: &std::path::Path,
    args: &[&str],
) -> std::process::Output {
    simrun_under_env(dir, wrapper, binary, args, &[])
}

/// As [`simrun_under`], with extra environment variables.
fn simrun_under_env(
    dir: &std::path::Path,
    wrapper: &[&str],
    binary: &std::path::Path,
    args: &[&str],
    env: &[(&str, &std::path::Path)],
) -> std::process::Output {
    let mut cmd = match wrapper.split_first() {
        Some((program, rest)) => {
            let mut cmd = std::process::Command::new(program);
            cmd.args(rest).arg(binary);
            cmd
        }
        None => std::process::Command::new(binary),
    };
    cmd.args(args).current_dir(dir).env_remove("MUJOCO_GL");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

/// A wrapper for [`simrun_under`] that runs the binary in a private mount namespace after
/// `mounts` (shell commands) changed what it sees; needs root, as CI runs.
fn in_private_mounts(mounts: &str) -> Vec<String> {
    ["unshare", "--mount", "--propagation", "private", "sh", "-c"]
        .iter()
        .map(|s| s.to_string())
        .chain([format!("{mounts} && exec \"$0\" \"$@\"")])
        .collect()
}

/// The plot font is built in: with every installed font hidden (an empty tmpfs over
/// /usr/share/fonts in a private mount namespace; needs root, as CI runs), a run still writes
/// its labelled plot.png and a sweep its heatmaps.
#[test]
fn plots_need_no_installed_font() {
    let wrapper = in_private_mounts("mount -t tmpfs none /usr/share/fonts");
    let wrapper: Vec<&str> = wrapper.iter().map(String::as_str).collect();
    let bin = std::path::Path::new(env!("CARGO_BIN_EXE_simrun"));
    let dir = workdir();
    let out = simrun_under(
        dir.path(),
        &wrapper,
        bin,
        &[
            "--traj",
            "fixed",
            "--duration",
            "0.5",
            "--no-render",
            "--out",
            "run",
            "-q",
        ],
    );
    common::assert_success(&out, "a run without installed fonts");
    let plot = image::open(dir.path().join("run/plot.png"))
        .unwrap()
        .to_rgb8();
    // Labels are black text: without a font there would be none.
    let dark = plot
        .pixels()
        .filter(|p| p[0] < 40 && p[1] < 40 && p[2] < 40)
        .count();
    assert!(dark > 500, "{dark} dark pixels: the plot has no labels");
    let out = simrun_under(
        dir.path(),
        &wrapper,
        bin,
        &[
            "sweep",
            "--damping",
            "0.05,0.1",
            "--traj",
            "fixed",
            "--duration",
            "0.2",
            "--out",
            "grid",
        ],
    );
    common::assert_success(&out, "a sweep without installed fonts");
    assert!(common::files_under(&dir.path().join("grid"))
        .iter()
        .any(|p| p.extension().is_some_and(|e| e == "png")));
}

#[test]
fn without_gl_libraries_a_render_fails_at_start_naming_the_packages() {
    // A private mount namespace where the EGL and OSMesa libraries are empty files: what a
    // machine without libegl1 and libosmesa6 looks like to dlopen (needs root, as CI runs).
    let libs = "/usr/lib/x86_64-linux-gnu";
    let wrapper = in_private_mounts(&format!(
        "mount --bind /dev/null {libs}/libEGL.so.1.1.0 && mount --bind /dev/null {libs}/libOSMesa.so.8.0.0"
    ));
    let wrapper: Vec<&str> = wrapper.iter().map(String::as_str).collect();
    let bin = std::path::Path::new(env!("CARGO_BIN_EXE_simrun"));
    let dir = workdir();
    for (gl, packages) in [
        ("auto", &["libegl1", "libosmesa6"][..]),
        ("egl", &["libegl1 libegl-mesa0 libgl1-mesa-dri"][..]),
        ("osmesa", &["libosmesa6"][..]),
    ] {
        let started = std::time::Instant::now();
        let out = simrun_under(
            dir.path(),
            &wrapper,
            bin,
            &["--traj", "circle", "--gl", gl, "--out", "run"],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "--gl {gl}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "--gl {gl}: {stderr}");
        for p in packages {
            assert!(stderr.contains(p), "--gl {gl}: {p} not named in {stderr}");
        }
        assert!(
            started.elapsed().as_secs_f64() < 2.0,
            "--gl {gl} failed only after {:?}",
            started.elapsed()
        );
        assert!(!dir.path().join("run").exists(), "--gl {gl} created run/");
    }
    // `solve --png` needs GL too: it fails before printing the solve or writing the file.
    let out = simrun_under(
        dir.path(),
        &wrapper,
        bin,
        &["solve", "--goal", "0.4,0.1,0.5", "--png", "solve.png"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "solve --png: {stderr}");
    assert!(out.stdout.is_empty() && !dir.path().join("solve.png").exists());
    // So does `solve --compare`: it fails without printing, and leaves no folder behind.
    let out = simrun_under(
        dir.path(),
        &wrapper,
        bin,
        &["solve", "--compare", "--out", "cmp"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "solve --compare: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "solve --compare: {stderr}");
    assert!(out.stdout.is_empty() && !dir.path().join("cmp").exists());
    // A run without rendering needs no GL at all.
    let out = simrun_under(
        dir.path(),
        &wrapper,
        bin,
        &[
            "--no-render",
            "--duration",
            "0.1",
            "--out",
            "metrics-only",
            "-q",
        ],
    );
    common::assert_success(&out, "--no-render without GL libraries");
    assert!(dir.path().join("metrics-only/metrics.csv").is_file());
}

#[test]
fn an_output_folder_that_is_not_writable_is_a_clear_error() {
    use std::os::unix::fs::PermissionsExt;
    let dir = workdir();
    let d = dir.path();
    std::fs::set_permissions(d, std::fs::Permissions::from_mode(0o755)).unwrap();
    std::fs::create_dir(d.join("locked")).unwrap();
    std::fs::set_permissions(d.join("locked"), std::fs::Permissions::from_mode(0o555)).unwrap();
    // A copy of the binary nobody can run wherever the checkout lives.
    let bin = d.join("simrun");
    std::fs::copy(env!("CARGO_BIN_EXE_simrun"), &bin).unwrap();
    // The current-MuJoCo build finds its library through an rpath into the checkout, which
    // nobody may be unable to read (a clone in a private temp folder): give it a copy here.
    let lib_dir = d.join("lib");
    std::fs::create_dir(&lib_dir).unwrap();
    if let Some(library) = option_env!("SIMRUN_MUJOCO_LIBRARY") {
        let library = std::path::Path::new(library);
        std::fs::copy(library, lib_dir.join(library.file_name().unwrap())).unwrap();
    }
    // Root writes anywhere, so the permission cases run as nobody.
    let nobody = [
        "setpriv",
        "--reuid=65534",
        "--regid=65534",
        "--clear-groups",
        "--",
    ];
    let cases: [(&[&str], &[&str], &str); 3] = [
        (&nobody, &["--out", "locked"], "cannot write in locked"),
        (
            &nobody,
            &["--out", "locked/run"],
            "cannot create locked/run",
        ),
        (&[], &["--out", "ro/run"], "Read-only file system"),
    ];
    // A read-only mount refuses root too.
    std::fs::create_dir(d.join("ro")).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "ro,size=1m", "tmpfs"])
        .arg(d.join("ro"))
        .status()
        .unwrap();
    assert!(mounted.success(), "mounting a tmpfs needs root");
    let mut failures = Vec::new();
    for (wrapper, args, expected) in cases {
        let mut args = args.to_vec();
        args.extend(["--duration", "0.1"]);
        let out = simrun_under_env(d, wrapper, &bin, &args, &[("LD_LIBRARY_PATH", &lib_dir)]);
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        if out.status.code() != Some(4) || stderr.lines().count() != 1 || !stderr.contains(expected)
        {
            failures.push(format!(
                "{args:?}: exit {:?}, {stderr:?}",
                out.status.code()
            ));
        }
    }
    let _ = std::process::Command::new("umount")
        .arg(d.join("ro"))
        .status();
    assert!(failures.is_empty(), "{failures:#?}");
    assert_eq!(std::fs::read_dir(d.join("locked")).unwrap().count(), 0);
}

/// Runs simrun with `args` and samples its resident memory (KiB) every 50 ms until it exits.
fn resident_samples(dir: &std::path::Path, args: &[&str]) -> Vec<u64> {
    let mut child = common::command(dir)
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let status = format!("/proc/{}/status", child.id());
    let mut samples = Vec::new();
    loop {
        if let Some(exit) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut stderr)
                .unwrap();
            assert!(exit.success(), "simrun {}: {stderr}", args.join(" "));
            return samples;
        }
        let kib = std::fs::read_to_string(&status).ok().and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        });
        samples.extend(kib);
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Growth of resident memory over a run: the median of its second half against the median of
/// its second quarter (after start-up and the first frames have settled the allocators).
/// Medians, not peaks: the encoders' queues hold up to 24 frames in flight (5 MB at 320×240),
/// and how full they happen to be at one sample is not growth; a leak moves the median.
fn growth_kib(samples: &[u64]) -> i64 {
    let n = samples.len();
    assert!(n >= 20, "only {n} samples");
    let median = |s: &[u64]| {
        let mut s = s.to_vec();
        s.sort_unstable();
        s[s.len() / 2] as i64
    };
    median(&samples[n / 2..]) - median(&samples[n / 4..n / 2])
}

#[test]
fn a_ten_minute_simulated_run_keeps_memory_flat() {
    let dir = workdir();
    let samples = resident_samples(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "600",
            "--no-render",
            "--out",
            "long",
        ],
    );
    let growth = growth_kib(&samples);
    eprintln!(
        "10-minute simulated run: {} samples, peak {} KiB, growth over the second half {growth} KiB",
        samples.len(),
        samples.iter().max().unwrap()
    );
    // Keeping every tick cost ~450 bytes per tick: 68 MB over the second half of this run.
    assert!(growth < 4096, "resident memory grew {growth} KiB");
    let rows = common::MetricsTable::read(&dir.path().join("long"))
        .rows
        .len();
    assert_eq!(rows, 300_001, "a row per tick, 300,001 ticks");
}

#[test]
fn a_thirty_second_rendered_run_keeps_memory_flat() {
    let dir = workdir();
    let samples = resident_samples(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "30",
            "--size",
            "320x240",
            "--out",
            "long",
        ],
    );
    let growth = growth_kib(&samples);
    eprintln!(
        "30-second rendered run: {} samples, peak {} KiB, growth over the second half {growth} KiB",
        samples.len(),
        samples.iter().max().unwrap()
    );
    // Not a leak but a warm-up: on two GL contexts llvmpipe's resident memory climbs by
    // steps for the first ~2,000 frames and then stays put (measured on 2 cores: +6.5 MB by
    // then, flat from there to frame 5,400 of a 90-s run; one context climbs 1.2 MB). A
    // frame buffer kept per frame would add 207 MB over the second half (900 × 230 KB); the
    // bound catches a leak of 18 KB per frame, 8% of one.
    assert!(growth < 16 * 1024, "resident memory grew {growth} KiB");
    assert_eq!(
        std::fs::read_dir(dir.path().join("long/frames"))
            .unwrap()
            .count(),
        1800
    );
    assert!(dir.path().join("long/circle.gif").is_file());
}

/// `simrun solve` over a long targets file stops on SIGINT and SIGTERM: what it finished is
/// printed, whole, and it exits 130. It waits for solutions to appear, not for a time.
#[test]
fn sigint_and_sigterm_stop_a_long_solve_with_its_finished_lines() {
    use std::io::{BufRead, BufReader, Read};
    let dir = workdir();
    let total = 200_000;
    let targets: String = (0..total)
        .map(|i| format!("{},0.1,0.4\n", 0.3 + 0.1 * (i % 3) as f64))
        .collect();
    std::fs::write(dir.path().join("targets.csv"), targets).unwrap();
    for signal in ["-INT", "-TERM"] {
        let mut child = common::command(dir.path())
            .args(["solve", "--targets", "targets.csv"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut lines = Vec::new();
        for _ in 0..10 {
            let mut line = String::new();
            assert!(
                stdout.read_line(&mut line).unwrap() > 0,
                "{signal}: output ended early"
            );
            lines.push(line);
        }
        let sent = std::time::Instant::now();
        assert!(std::process::Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap()
            .success());
        let mut rest = String::new();
        stdout.read_to_string(&mut rest).unwrap();
        let out = child.wait_with_output().unwrap();
        assert!(
            sent.elapsed().as_secs_f64() < 2.0,
            "{signal}: {:?}",
            sent.elapsed()
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{signal}: {stderr}");
        assert!(
            stderr.contains("solve interrupted") && stderr.lines().count() == 1,
            "{signal}: {stderr}"
        );
        lines.extend(rest.lines().map(|l| format!("{l}\n")));
        assert!(lines.len() < total, "{signal}: it did not stop");
        for line in &lines {
            let v: serde_json::Value = serde_json::from_str(line.trim())
                .unwrap_or_else(|e| panic!("{signal}: a cut line {line:?}: {e}"));
            assert!(v["qpos"].is_array());
        }
        let said: usize = stderr
            .split_whitespace()
            .find_map(|w| w.parse().ok())
            .unwrap();
        assert_eq!(said, lines.len(), "{signal}: {stderr}");
    }
}
