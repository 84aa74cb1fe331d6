//! Rendering end to end: the real binary on real MuJoCo and Mesa (EGL and OSMesa), frames,
//! GIF and summary on disk. These tests need GL and fail without it: `.ci/run` installs it.

use crate::common;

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
    assert_eq!(
        header.len(),
        1 + 6 + 6 + 6 + 6 + 3 + 3 + 1 + 1,
        "t, q, ctrl, target, force, ee, goal, error, clearance"
    );
    assert_eq!(header[0], "t");
    assert_eq!(*header.last().unwrap(), "clearance");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2001);
    let error = header.iter().position(|h| *h == "error").unwrap();
    let late: Vec<f64> = rows
        .iter()
        .filter(|r| r[0] >= 1.0)
        .map(|r| r[error])
        .collect();
    let rms = (late.iter().map(|e| e * e).sum::<f64>() / late.len() as f64).sqrt();
    assert!(rms <= 2e-3, "RMS from metrics.csv {rms}");

    // summary.json agrees with metrics.csv and reports the stages.
    let summary: serde_json::Value = common::summary(&run);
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

/// Every output file of a run folder (frames, GIF, MP4), by name, with its bytes.
fn rendered_files(run: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = files_under(run)
        .into_iter()
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("png" | "gif" | "mp4")
            )
        })
        .filter(|p| p.file_name().is_some_and(|n| n != "plot.png"))
        .map(|p| {
            let name = p.strip_prefix(run).unwrap().display().to_string();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn one_two_and_three_gl_contexts_write_the_same_frames_gif_and_mp4() {
    let dir = workdir();
    let mut runs = Vec::new();
    for threads in ["1", "2", "3"] {
        let out = dir.path().join(format!("n{threads}"));
        let args = [
            "--traj",
            "circle",
            "--duration",
            "1",
            "--overlay",
            "--mp4",
            "-q",
            "--render-threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ];
        assert_success(&simrun(dir.path(), &args), &format!("{threads} contexts"));
        let summary: serde_json::Value = common::summary(&out);
        assert_eq!(
            summary["parameters"]["render_threads"],
            threads.parse::<u64>().unwrap()
        );
        runs.push(rendered_files(&out));
    }
    let names = |files: &[(String, Vec<u8>)]| files.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(
        runs[0].len(),
        60 + 2,
        "60 frames, the GIF and the MP4: {:?}",
        names(&runs[0])
    );
    for (k, run) in runs.iter().enumerate().skip(1) {
        assert_eq!(names(run), names(&runs[0]));
        for ((name, a), (_, b)) in runs[0].iter().zip(run) {
            assert!(a == b, "{name} differs between 1 and {} contexts", k + 1);
        }
    }
}

/// `--aa none` draws without multisampling: other frames than the default 2×, and the summary
/// says 0 samples; an unknown mode is one line of error.
#[test]
fn aa_none_draws_without_multisampling() {
    let dir = workdir();
    let mut frames = Vec::new();
    for aa in ["msaa2", "none"] {
        let out = dir.path().join(aa);
        let args = [
            "--traj",
            "fixed",
            "--duration",
            "0.05",
            "-q",
            "--aa",
            aa,
            "--out",
            out.to_str().unwrap(),
        ];
        assert_success(&simrun(dir.path(), &args), aa);
        let summary: serde_json::Value = common::summary(&out);
        let samples = if aa == "none" { 0 } else { 2 };
        assert_eq!(summary["parameters"]["multisamples"], samples, "{aa}");
        frames.push(decode_png(&out.join("frames/00000.png")));
    }
    let differing = frames[0]
        .pixels()
        .zip(frames[1].pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differing > 1000,
        "only {differing} pixels differ without anti-aliasing"
    );
    let bad = simrun(dir.path(), &["--traj", "fixed", "--aa", "fxaa9"]);
    assert!(!bad.status.success());
    assert_eq!(String::from_utf8_lossy(&bad.stderr).lines().count(), 1);
}

/// This machine has no GPU: the run says it drew on llvmpipe in software, and
/// `--require-gpu` refuses in one line before making the run folder. (On a machine with one,
/// the run must say it drew on hardware instead.)
#[test]
fn without_a_gpu_the_run_says_software_and_require_gpu_refuses() {
    let dir = workdir();
    let out = dir.path().join("plain");
    let args = [
        "--traj",
        "fixed",
        "--duration",
        "0.1",
        "-q",
        "--out",
        out.to_str().unwrap(),
    ];
    assert_success(&simrun(dir.path(), &args), "plain run");
    let summary: serde_json::Value = common::summary(&out);
    let renderer = summary["parameters"]["gl_renderer"]
        .as_str()
        .unwrap()
        .to_string();
    let gpu = summary["parameters"]["gpu"].as_bool().unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let refused = dir.path().join("refused");
    let strict = simrun(
        dir.path(),
        &[
            "--traj",
            "fixed",
            "--duration",
            "0.1",
            "--require-gpu",
            "--out",
            refused.to_str().unwrap(),
        ],
    );
    if gpu {
        assert!(!renderer.contains("llvmpipe"), "a GPU run on {renderer}");
        assert!(html.contains("hardware: "), "the report names the hardware");
        assert_success(&strict, "--require-gpu with a GPU");
        return;
    }
    assert!(
        renderer.contains("llvmpipe"),
        "software rendering on {renderer}"
    );
    assert!(
        html.contains("software: llvmpipe"),
        "the report says software"
    );
    assert!(!strict.status.success(), "--require-gpu ran without a GPU");
    let stderr = String::from_utf8_lossy(&strict.stderr);
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    assert!(
        stderr.contains("--require-gpu") && stderr.contains("llvmpipe"),
        "{stderr}"
    );
    assert!(!refused.exists(), "the refused run made its folder");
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
#[ignore = "needs the public Menagerie UR5e in ../shared/reference (.ci/run runs it there)"]
fn menagerie_model_renders_with_its_meshes_at_a_size_beyond_its_buffer() {
    let scene = common::menagerie_scene();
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

/// The GIF's one palette holds what every frame shows, whatever the run's length: in a short
/// run the goal marker's lit side in the first frames (lit from where the goal starts, as in
/// no later frame) kept a flat grey-brown, 74 levels off on hundreds of pixels. Each GIF frame
/// is compared with the PNG it was made from (every second one at 60 fps).
#[test]
fn every_gif_frame_keeps_the_colours_of_its_png_in_a_short_run() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "1.37",
            "--no-report",
            "--out",
            "short",
        ],
    );
    assert_success(&out, "short circle");
    let run = dir.path().join("short");
    let gif = simrun::output::gif::decode(&run.join("circle.gif")).expect("the GIF decodes");
    let mut pngs = files_under(&run.join("frames"));
    pngs.sort();
    let mut worst = Vec::new();
    for (k, frame) in gif.frames.iter().enumerate() {
        let png = decode_png(&pngs[2 * k]);
        let off = (png.as_raw().chunks_exact(3).zip(frame.chunks_exact(3)))
            .map(|(a, b)| (0..3).map(|i| a[i].abs_diff(b[i])).max().unwrap())
            .fold((0u8, 0usize), |(m, n), e| {
                (m.max(e), n + usize::from(e > 32))
            });
        worst.push(off);
    }
    eprintln!("per GIF frame (largest channel error, pixels more than 32 off): {worst:?}");
    for (k, (largest, far)) in worst.iter().enumerate() {
        assert!(
            *largest <= 48 && *far <= 20,
            "GIF frame {k}: {far} pixels more than 32 levels off, up to {largest}"
        );
    }
}
