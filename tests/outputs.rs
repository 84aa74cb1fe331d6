//! What people look at: the GIF's fidelity and size, the MP4, the plot, the goal marker,
//! the camera and overlay options.

use crate::common;

use std::path::Path;

use common::{assert_success, simrun, simrun_env, workdir};
use nalgebra::Vector3;
use simrun::arm::BUILTIN_MODEL;
use simrun::mj::{Camera, Data, GlRequest, Model, Renderer};

/// The GIF's frames as a viewer composites them (RGB canvases), their delays (cs) and the
/// canvas size, decoded by the `image` crate, not by simrun's own GIF code.
fn gif_canvases(path: &Path) -> (Vec<Vec<u8>>, Vec<u16>, u16, u16) {
    use image::AnimationDecoder;
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    let (w, h) = frames[0].buffer().dimensions();
    let canvases = frames
        .iter()
        .map(|f| {
            f.buffer()
                .pixels()
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect()
        })
        .collect();
    let delays = frames
        .iter()
        .map(|f| {
            let (num, den) = f.delay().numer_denom_ms();
            (num as f64 / den as f64 / 10.0).round() as u16
        })
        .collect();
    (canvases, delays, w as u16, h as u16)
}

fn psnr(a: &[u8], b: &[u8]) -> f64 {
    let mse = a
        .iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10()
}

#[test]
fn gif_is_small_real_time_and_faithful_and_mp4_and_plot_are_written() {
    let dir = workdir();
    let out = simrun(dir.path(), &["--traj", "circle", "--mp4", "--out", "run"]);
    assert_success(&out, "--mp4");
    let run = dir.path().join("run");

    // GIF: ≤ 2 MB, 120 frames showing every second 60 Hz frame, 400 cs in total.
    let gif_path = run.join("circle.gif");
    let size = std::fs::metadata(&gif_path).unwrap().len();
    assert!(size <= 2_000_000, "GIF is {size} bytes");
    let (canvases, delays, w, h) = gif_canvases(&gif_path);
    assert_eq!((w, h), (640, 480));
    assert_eq!(canvases.len(), 120);
    assert_eq!(delays.iter().map(|d| *d as u32).sum::<u32>(), 400);
    assert!(delays.iter().all(|d| *d >= 2));
    // Decoded frames match the rendered ones (the PNGs) within 35 dB PSNR.
    let mut worst = f64::INFINITY;
    for (j, canvas) in canvases.iter().enumerate().step_by(7) {
        let png = image::open(run.join(format!("frames/{:05}.png", 2 * j)))
            .unwrap()
            .to_rgb8();
        worst = worst.min(psnr(canvas, png.as_raw()));
    }
    assert!(worst >= 35.0, "worst PSNR {worst:.1} dB");

    // MP4: H.264, yuv420p, exactly 60 fps, 240 frames.
    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_frames"])
        .args([
            "-show_entries",
            "stream=codec_name,pix_fmt,r_frame_rate,nb_read_frames,width,height",
            "-of",
            "csv=p=0",
        ])
        .arg(run.join("circle.mp4"))
        .output()
        .expect("ffprobe (Debian's ffmpeg) is installed: .ci/install-deps installs it");
    assert_eq!(
        String::from_utf8_lossy(&probe.stdout).trim(),
        "h264,640,480,yuv420p,60/1,240"
    );

    // plot.png: a real, non-blank picture with both panels' red lines.
    let plot = image::open(run.join("plot.png"))
        .expect("plot.png decodes")
        .to_rgb8();
    assert_eq!(plot.dimensions(), (1200, 520));
    let red = plot
        .pixels()
        .filter(|p| p[0] > 200 && p[1] < 60 && p[2] < 60)
        .count();
    let blue = plot
        .pixels()
        .filter(|p| p[2] > 200 && p[0] < 60 && p[1] < 60)
        .count();
    assert!(red > 2000 && blue > 500, "red {red}, blue {blue} pixels");
    let summary: serde_json::Value = common::summary(&run);
    assert_eq!(summary["mp4"], "circle.mp4");
    assert!(std::fs::read_dir(&run).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains("partial")));
}

#[test]
fn fps_changes_frames_and_gif_alike() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "1",
            "--fps",
            "30",
            "--out",
            "run",
        ],
    );
    assert_success(&out, "--fps 30");
    assert_eq!(
        std::fs::read_dir(dir.path().join("run/frames"))
            .unwrap()
            .count(),
        30
    );
    let (canvases, delays, _, _) = gif_canvases(&dir.path().join("run/circle.gif"));
    assert_eq!(canvases.len(), 30);
    assert_eq!(delays.iter().map(|d| *d as u32).sum::<u32>(), 100);
}

#[test]
fn goal_marker_appears_where_the_goal_projects() {
    let mut model = Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml").unwrap();
    model.ensure_offscreen_size(640, 480);
    let mut renderer =
        Renderer::new(&model, GlRequest::Auto, 640, 480, &Camera::ModelDefault).unwrap();
    let mut data = Data::new(&model);
    data.reset_to_key(model.key("home").unwrap());
    let mocap = model.mocap_index(model.body("goal").unwrap()).unwrap();
    let goal = Vector3::new(0.35, -0.35, 0.45);
    let (mut with, mut without) = (Vec::new(), Vec::new());
    data.set_mocap_pos(mocap, &goal);
    data.kinematics_for_render();
    renderer.render(&mut data, &mut with).unwrap();
    let (px, py) = renderer
        .project(&goal)
        .expect("goal in front of the camera");
    data.set_mocap_pos(mocap, &Vector3::new(0.0, 0.0, -50.0));
    data.kinematics_for_render();
    renderer.render(&mut data, &mut without).unwrap();
    let changed: Vec<(f64, f64)> = (0..480)
        .flat_map(|y| (0..640).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let i = 3 * (y * 640 + x);
            // Changed and orange: the marker itself, not its shadow on the floor.
            with[i..i + 3]
                .iter()
                .zip(&without[i..i + 3])
                .any(|(a, b)| a.abs_diff(*b) > 20)
                && with[i] as i32 - with[i + 2] as i32 > 30
        })
        .map(|(x, y)| (x as f64, y as f64))
        .collect();
    assert!(
        changed.len() > 100,
        "the marker changed only {} pixels",
        changed.len()
    );
    let n = changed.len() as f64;
    let (cx, cy) = changed
        .iter()
        .fold((0.0, 0.0), |(sx, sy), (x, y)| (sx + x / n, sy + y / n));
    assert!(
        (cx - px).hypot(cy - py) < 6.0,
        "marker centred at ({cx:.0}, {cy:.0}), goal projects to ({px:.0}, {py:.0})"
    );
    // The marker is orange: more red than blue at its centre.
    let i = 3 * (py.round() as usize * 640 + px.round() as usize);
    assert!(
        with[i] as i32 - with[i + 2] as i32 > 30,
        "pixel at the goal {:?}",
        &with[i..i + 3]
    );
}

#[test]
fn overlay_and_camera_options_change_the_picture() {
    let dir = workdir();
    let frame = |name: &str| {
        image::open(dir.path().join(name).join("frames/00010.png"))
            .unwrap()
            .to_rgb8()
    };
    for (name, extra) in [
        ("plain", &[][..]),
        ("overlay", &["--overlay"][..]),
        ("above", &["--elevation", "-89", "--distance", "2.5"][..]),
    ] {
        let mut args = vec!["--traj", "circle", "--duration", "0.2", "--out", name];
        args.extend_from_slice(extra);
        assert_success(&simrun(dir.path(), &args), name);
    }
    let (plain, overlay, above) = (frame("plain"), frame("overlay"), frame("above"));
    let differs = |a: &image::RgbImage, b: &image::RgbImage, x0: u32, y0: u32, x1: u32, y1: u32| {
        (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| a.get_pixel(x, y) != b.get_pixel(x, y))
            .count()
    };
    assert!(
        differs(&plain, &overlay, 0, 0, 160, 60) > 200,
        "overlay text missing in the top-left corner"
    );
    assert_eq!(
        differs(&plain, &overlay, 320, 240, 640, 480),
        0,
        "overlay drew outside its corner"
    );
    assert!(
        differs(&plain, &above, 0, 0, 640, 480) > 50_000,
        "camera flags had no effect"
    );

    let out = simrun(
        dir.path(),
        &["--camera", "top", "--duration", "0.1", "--out", "cam"],
    );
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1);
    assert!(stderr.contains("no camera named \"top\""), "{stderr}");
    assert!(!dir.path().join("cam").exists());
}

#[test]
fn mp4_without_ffmpeg_fails_before_simulating() {
    let dir = workdir();
    let out = simrun_env(
        dir.path(),
        &["--mp4", "--out", "run"],
        &[("PATH", "/nonexistent")],
    );
    assert_eq!(out.status.code(), Some(3));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("ffmpeg") && stderr.lines().count() == 1,
        "{stderr}"
    );
    assert!(!dir.path().join("run").exists());
}

#[test]
fn progress_bar_shows_on_a_terminal_only() {
    let dir = workdir();
    let bin = env!("CARGO_BIN_EXE_simrun");
    // util-linux `script` runs the command on a pseudo-terminal.
    let on_tty = |args: &str| {
        let out = std::process::Command::new("script")
            .args([
                "-qec",
                &format!("{bin} --traj circle --duration 0.3 {args}"),
                "/dev/null",
            ])
            .current_dir(dir.path())
            .output()
            .expect("script (util-linux) runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let shown = on_tty("--out tty");
    assert!(
        shown.contains("18/18 frames") && shown.contains("fps"),
        "no progress bar on a terminal: {shown:?}"
    );
    let quiet = on_tty("--out tty-quiet -q");
    assert!(
        !quiet.contains("frames,"),
        "-q still drew progress: {quiet:?}"
    );
    // Not a terminal: stderr stays empty.
    let out = simrun(
        dir.path(),
        &["--traj", "circle", "--duration", "0.3", "--out", "pipe"],
    );
    assert_success(&out, "piped");
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `--duration 1.0009` simulates a whole number of ticks (1.000 s): every count agrees with
/// what is written — frames, GIF frames and delays, `summary.json`.
#[test]
fn counts_agree_with_what_was_written_when_the_duration_is_not_a_whole_tick() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "1.0009",
            "--size",
            "160x120",
            "--out",
            "run",
        ],
    );
    assert_success(&out, "--duration 1.0009");
    let frames = std::fs::read_dir(dir.path().join("run/frames"))
        .unwrap()
        .count();
    assert_eq!(frames, 60);
    let summary: serde_json::Value = common::summary(&dir.path().join("run"));
    assert_eq!(summary["frames"], 60);
    assert!((summary["parameters"]["duration_s"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    let (canvases, delays, _, _) = gif_canvases(&dir.path().join("run/circle.gif"));
    assert_eq!(canvases.len(), 30);
    assert_eq!(delays.iter().map(|d| *d as u32).sum::<u32>(), 100);
    assert!(delays.iter().all(|d| *d >= 2), "{delays:?}");
}

/// Small features keep their colour in the GIF: on a grey test arm the trail (cyan) and the
/// goal marker (orange) are the only saturated pixels, and the decoded GIF shows them within a
/// small distance of the PNG frame's colour. A whole-frame PSNR cannot see these few hundred
/// pixels; a palette trained on frame 0 alone, where there is no trail yet, loses the cyan.
#[test]
fn trail_and_marker_keep_their_colour_in_the_gif() {
    let dir = workdir();
    let model = common::repo().join("tests/models/arm7.xml");
    let out = simrun(
        dir.path(),
        &[
            "--model",
            model.to_str().unwrap(),
            "--site",
            "flange",
            "--traj",
            "circle",
            "--duration",
            "2",
            "--out",
            "run",
        ],
    );
    assert_success(&out, "arm7 circle");
    let run = dir.path().join("run");
    let (canvases, _, _, _) = gif_canvases(&run.join("circle.gif"));
    let (mut checked, mut worst, mut total) = (0usize, 0.0f64, 0.0f64);
    // Frame 0 too: its marker is lit from where the goal starts, unlike any later one.
    for j in [0, 30, 45, 59] {
        let png = image::open(run.join(format!("frames/{:05}.png", 2 * j)))
            .unwrap()
            .to_rgb8();
        for (p, g) in png
            .as_raw()
            .chunks_exact(3)
            .zip(canvases[j].chunks_exact(3))
        {
            let (max, min) = (p.iter().max().unwrap(), p.iter().min().unwrap());
            if max - min < 80 {
                continue; // grey: the arm, the floor, the sky
            }
            let distance = p
                .iter()
                .zip(g)
                .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            checked += 1;
            total += distance;
            worst = worst.max(distance);
        }
    }
    let mean = total / checked.max(1) as f64;
    eprintln!("trail and marker: mean distance {mean:.1}, worst {worst:.1} over {checked} pixels");
    assert!(
        checked > 300,
        "only {checked} trail and marker pixels found"
    );
    assert!(
        mean <= 12.0 && worst <= 48.0,
        "trail and marker colours in the GIF: mean distance {mean:.1}, worst {worst:.1} over {checked} pixels"
    );
}

/// The `src` and `href` values of a page.
fn links(html: &str) -> Vec<String> {
    let mut found = Vec::new();
    for attr in ["src=\"", "href=\""] {
        for (i, _) in html.match_indices(attr) {
            let rest = &html[i + attr.len()..];
            found.push(rest[..rest.find('"').unwrap()].to_string());
        }
    }
    found
}

#[test]
fn the_report_names_where_each_value_came_from_and_links_only_files_beside_it() {
    let dir = workdir();
    let out = simrun_env(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--damping",
            "0.2",
            "--duration",
            "0.5",
            "--out",
            "run",
            "-q",
        ],
        &[("MUJOCO_GL", "egl")],
    );
    assert_success(&out, "a run");
    let html = std::fs::read_to_string(dir.path().join("run/report.html")).unwrap();
    let row = |name: &str| {
        let start = html
            .find(&format!("<td>{name}</td>"))
            .unwrap_or_else(|| panic!("no row {name}"));
        let end = start + html[start..].find("</tr>").unwrap();
        html[start..end].to_string()
    };
    assert!(row("damping").contains("<td>0.2</td>") && row("damping").contains("flag --damping"));
    assert!(row("duration").contains("0.5 s") && row("duration").contains("flag --duration"));
    assert!(
        row("step size").contains(">default<"),
        "{}",
        row("step size")
    );
    assert!(row("goal path").contains("trajectory file"));
    assert!(row("GL backend").contains("environment MUJOCO_GL"));
    assert!(row("physics timestep").contains("the model"));
    // The command line that reproduces the run, and what rendered it.
    assert!(html.contains("MUJOCO_GL=egl "), "no command line");
    assert!(html.contains("--damping 0.2 --duration 0.5 --out run -q"));
    assert!(html.contains("llvmpipe"), "no GL renderer string");
    // Self-contained: every link is a file or folder beside the page.
    let links = links(&html);
    assert!(links.contains(&"circle.gif".to_string()), "{links:?}");
    for link in &links {
        assert!(
            !link.contains("://") && !link.starts_with('/'),
            "{link} is not relative"
        );
        assert!(
            dir.path().join("run").join(link).exists(),
            "{link} does not exist"
        );
    }
    let summary: serde_json::Value = common::summary(&dir.path().join("run"));
    assert!(summary["wall_time"]["report_s"].as_f64().unwrap() > 0.0);

    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "0.5",
            "--no-render",
            "--no-report",
            "--out",
            "bare",
            "-q",
        ],
    );
    assert_success(&out, "--no-report");
    assert!(!dir.path().join("bare/report.html").exists());
    assert!(dir.path().join("bare/summary.json").exists());
}
