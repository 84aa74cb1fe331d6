//! Parameter sweeps through the real binary: equality with single runs, parallel = serial,
//! resume, shards and merge, bad input.

use crate::common;

use std::path::Path;

use common::{assert_success, simrun, workdir};

fn rows(dir: &Path) -> Vec<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    v.as_array().unwrap().clone()
}

const GRID: &[&str] = &[
    "--damping",
    "0.05,0.5",
    "--step-size",
    "0.25,1",
    "--controller",
    "default,blog",
    "--traj",
    "fixed,circle",
];

fn sweep(cwd: &Path, out: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["sweep", "--out", out];
    args.extend_from_slice(GRID);
    args.extend_from_slice(extra);
    simrun(cwd, &args)
}

/// Fields of a results row: the index, one per swept parameter, twelve of outcome (the
/// error of a cell that failed, its status and what held it last).
fn columns() -> usize {
    1 + simrun::sweep::PARAMS.len() + 12
}

#[test]
fn a_cell_equals_a_single_run_with_the_same_parameters() {
    // (sweep options, the same parameters as options of a single run)
    let cases: [(&[&str], &[&str]); 2] = [
        (&["--solver", "gn"], &["--solver", "gn"]),
        (
            &[
                "--damping",
                "0.05",
                "--max-joint-vel",
                "1",
                "--posture-gain",
                "0.1",
                "--rotation-weight",
                "1",
            ],
            &[
                "--damping",
                "0.05",
                "--max-joint-vel",
                "1",
                "--posture",
                "--posture-gain",
                "0.1",
                "--rotation-weight",
                "1",
            ],
        ),
    ];
    for (k, (sweep_opts, run_opts)) in cases.iter().enumerate() {
        let dir = workdir();
        let mut args = vec![
            "sweep",
            "--step-size",
            "0.25",
            "--traj",
            "circle",
            "--out",
            "s",
        ];
        args.extend_from_slice(sweep_opts);
        assert_success(&simrun(dir.path(), &args), "sweep");
        let mut args = vec![
            "--traj",
            "circle",
            "--step-size",
            "0.25",
            "--no-render",
            "--out",
            "r",
        ];
        args.extend_from_slice(run_opts);
        assert_success(&simrun(dir.path(), &args), "single run");
        let cell = &rows(&dir.path().join("s"))[0];
        let single = common::summary(&dir.path().join("r"));
        for key in [
            "final_error",
            "rms_error_after_1s",
            "max_error_after_1s",
            "time_to_tol",
            "fraction_within_tol",
            "hit_joint_limit",
            "hit_force_limit",
        ] {
            assert_eq!(cell[key], single["metrics"][key], "case {k}: {key}");
        }
        assert_eq!(cell["finite"], true);
    }
}

#[test]
fn speed_limit_posture_and_rotation_weight_lists_expand_into_the_grid() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "sweep",
            "--traj",
            "fixed",
            "--duration",
            "2",
            "--max-joint-vel",
            "none,0.05",
            "--posture-gain",
            "0,0.05",
            "--rotation-weight",
            "0.3,1",
            "--out",
            "s",
        ],
    );
    assert_success(&out, "sweep");
    let rows = rows(&dir.path().join("s"));
    assert_eq!(rows.len(), 8);
    let mut seen = std::collections::HashSet::new();
    for r in &rows {
        seen.insert((
            r["max_joint_vel"].to_string(),
            r["posture_gain"].to_string(),
            r["rotation_weight"].to_string(),
        ));
    }
    assert_eq!(seen.len(), 8, "{seen:?}");
    // A speed limit of 0.05 rad/s keeps the arm from reaching the goal in 2 s.
    let final_error = |cap: serde_json::Value| {
        rows.iter().find(|r| r["max_joint_vel"] == cap).unwrap()["final_error"]
            .as_f64()
            .unwrap()
    };
    assert!(final_error(0.05.into()) > 10.0 * final_error(serde_json::Value::Null));
    let header = std::fs::read_to_string(dir.path().join("s/sweep.csv")).unwrap();
    assert!(header
        .lines()
        .next()
        .unwrap()
        .contains("rotation_weight,max_joint_vel,posture_gain"));
}

#[test]
fn parallel_and_serial_sweeps_agree_and_write_every_output() {
    let dir = workdir();
    assert_success(&sweep(dir.path(), "serial", &["--jobs", "1"]), "serial");
    assert_success(&sweep(dir.path(), "parallel", &["--jobs", "2"]), "parallel");
    let (a, b) = (
        common::sweep_results(&dir.path().join("serial")),
        common::sweep_results(&dir.path().join("parallel")),
    );
    assert_eq!(a.len(), 16);
    assert_eq!(a, b);
    let csv = std::fs::read_to_string(dir.path().join("parallel/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 17, "header + 16 rows");
    assert!(csv.lines().next().unwrap().starts_with(
        "index,traj,controller,solver,updates_per_tick,tol,duration,damping,step_size,rotation_weight,max_joint_vel,posture_gain,bandwidth,collision_margin,collision_gain,approach,finite,"
    ));
    for name in [
        "rms_error_after_1s",
        "final_error",
        "time_to_tol",
        "fraction_within_tol",
    ] {
        let img = image::open(dir.path().join(format!("parallel/heatmap-{name}.png")))
            .expect("heatmap decodes")
            .to_rgb8();
        assert!(img.width() > 300 && img.height() > 200);
    }
    // The table marks one best cell per trajectory.
    let out = sweep(dir.path(), "parallel", &[]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        table.lines().filter(|l| l.starts_with('*')).count(),
        2,
        "{table}"
    );
    assert!(table.contains("(0 run now, 16 already done)"), "{table}");
}

#[test]
fn resume_skips_done_cells_runs_new_ones_and_survives_a_cut_row() {
    let dir = workdir();
    let first = simrun(
        dir.path(),
        &[
            "sweep",
            "--damping",
            "0.05,0.15",
            "--step-size",
            "0.5",
            "--traj",
            "fixed",
            "--out",
            "s",
        ],
    );
    assert_success(&first, "first");
    // A kill mid-row leaves a partial last line; the next run drops it and carries on.
    let csv = dir.path().join("s/sweep.csv");
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text.push_str("2,fixed,default,lm,4,0.01,,0.5,0.5,tr");
    std::fs::write(&csv, text).unwrap();
    let second = simrun(
        dir.path(),
        &[
            "sweep",
            "--damping",
            "0.05,0.15,0.5",
            "--step-size",
            "0.5",
            "--traj",
            "fixed",
            "--out",
            "s",
        ],
    );
    assert_success(&second, "second");
    assert!(String::from_utf8_lossy(&second.stdout).contains("3 cells (1 run now, 2 already done)"));
    let r = rows(&dir.path().join("s"));
    assert_eq!(
        r.iter()
            .map(|r| r["damping"].as_f64().unwrap())
            .collect::<Vec<_>>(),
        vec![0.05, 0.15, 0.5]
    );
    let lines: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(lines.len(), 4);
    assert!(lines.iter().all(|l| l.split(',').count() == columns()));
}

#[test]
fn shards_partition_the_grid_and_merge_equals_a_local_run() {
    let dir = workdir();
    assert_success(&sweep(dir.path(), "local", &[]), "local");
    for k in 0..3 {
        let shard = format!("{k}/3");
        let out = sweep(dir.path(), "sharded", &["--shard", &shard]);
        assert_success(&out, &shard);
    }
    let parts: Vec<String> = std::fs::read_dir(dir.path().join("sharded/parts"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(parts.len(), 3);
    assert!(
        !dir.path().join("sharded/report.html").exists(),
        "a shard writes no page"
    );
    let merged = simrun(dir.path(), &["sweep", "merge", "sharded"]);
    assert_success(&merged, "merge");
    assert_eq!(
        common::sweep_results(&dir.path().join("sharded")),
        common::sweep_results(&dir.path().join("local"))
    );
    // The merge writes the page a local run writes, cell for cell (its timings aside).
    let table = |folder: &str| {
        let page = std::fs::read_to_string(dir.path().join(folder).join("report.html")).unwrap();
        let start = page.find(r#"<table class="sortable""#).unwrap();
        page[start..].matches("<tr>").count()
    };
    assert_eq!(table("sharded"), table("local"));
    assert_eq!(
        table("local"),
        1 + common::sweep_results(&dir.path().join("local")).len()
    );

    // A missing shard is reported, with the cells it held.
    std::fs::remove_file(dir.path().join("sharded/parts/shard-1-of-3.csv")).unwrap();
    let merged = simrun(dir.path(), &["sweep", "merge", "sharded"]);
    assert_eq!(
        merged.status.code(),
        Some(6),
        "missing cells have an exit code of their own"
    );
    let stderr = String::from_utf8_lossy(&merged.stderr);
    assert!(
        stderr.contains("5 of 16 cells are missing: [1, 4, 7, 10, 13]"),
        "{stderr}"
    );
}

#[test]
fn bad_sweep_input_is_refused_before_any_cell_runs() {
    let dir = workdir();
    let cases: &[(&[&str], &str)] = &[
        (&["--damping", ""], "--damping"),
        (
            &["--damping", "0.1,,0.2"],
            "needs a value between each two commas",
        ),
        (
            &["--damping", "abc"],
            "--damping needs a number, got \"abc\"",
        ),
        (
            &["--damping", "-0.1"],
            "--damping must be at least 0, got -0.1",
        ),
        (&["--damping", "0.01:1"], "needs a number or START:STOP:N"),
        (&["--damping", "0:1:log5"], "log range"),
        (&["--step-size", "0"], "--step-size must be above 0, got 0"),
        (&["--max-joint-vel", "0"], "--max-joint-vel"),
        (&["--max-joint-vel", "none,x"], "needs a number"),
        (&["--posture-gain", "200"], "--posture-gain"),
        (&["--rotation-weight", "0,1"], "--rotation-weight"),
        (&["--shard", "5/4"], "--shard"),
        (&["--solver", "newton"], "unknown solver"),
        (&["--traj", "nowhere"], "unknown trajectory"),
        (&["--jobs", "0"], "--jobs"),
        (&["--updates-per-tick", "1.5"], "whole numbers"),
        (&["--damping", "0.1,0.1"], "--damping lists 0.1 twice"),
        (&["--bandwidth", "100,200"], "at most 125 rad/s"),
        (
            &["--solver", "lm,gn", "--damping", "0.01,0.1"],
            "lm solver only",
        ),
    ];
    for (args, expected) in cases {
        let mut all = vec!["sweep", "--out", "s"];
        all.extend_from_slice(args);
        let out = simrun(dir.path(), &all);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{args:?}: expected {expected:?} in {stderr:?}"
        );
        assert!(
            !dir.path().join("s").exists(),
            "{args:?} created the sweep folder"
        );
    }
    let out = simrun(dir.path(), &["sweep", "merge", "nowhere"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("grid.json"));
}

#[test]
fn an_interrupted_sweep_keeps_finished_rows_and_resumes() {
    let dir = workdir();
    let args = [
        "sweep",
        "--damping",
        "0.01:1:log10",
        "--step-size",
        "0.1:1:10",
        "--traj",
        "circle",
        "--out",
        "s",
    ];
    let child = common::command(dir.path())
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let csv_path = dir.path().join("s/sweep.csv");
    common::wait_until("three finished cells", || {
        std::fs::read_to_string(&csv_path).is_ok_and(|c| c.lines().count() > 3)
    });
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted") && stderr.contains("run the same command again"),
        "{stderr}"
    );
    let csv = std::fs::read_to_string(dir.path().join("s/sweep.csv")).unwrap();
    let done = csv.lines().count() - 1;
    assert!(done > 0 && done < 100, "{done} rows after the interrupt");
    assert!(
        csv.ends_with('\n')
            && csv
                .lines()
                .skip(1)
                .all(|l| l.split(',').count() == columns())
    );
    let again = simrun(dir.path(), &args);
    assert_success(&again, "resume");
    assert!(String::from_utf8_lossy(&again.stdout).contains(&format!(
        "100 cells ({} run now, {done} already done)",
        100 - done
    )));
}

#[test]
fn contact_sheet_tiles_every_cell_into_one_animation() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "sweep",
            "--damping",
            "0.05,0.5",
            "--step-size",
            "0.25,1",
            "--traj",
            "circle",
            "--duration",
            "1",
            "--out",
            "s",
            "--contact-sheet",
        ],
    );
    assert_success(&out, "--contact-sheet");
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(dir.path().join("s/contact-sheet.gif")).unwrap())
        .unwrap();
    assert_eq!(
        (decoder.width(), decoder.height()),
        (480, 360),
        "2 × 2 tiles of 240 × 180"
    );
    let (mut frames, mut total) = (0, 0u32);
    while let Some(f) = decoder.read_next_frame().unwrap() {
        frames += 1;
        total += f.delay as u32;
    }
    assert_eq!((frames, total), (30, 100));
    // Too many cells for a sheet: refused before any cell runs.
    let out = simrun(
        dir.path(),
        &[
            "sweep",
            "--damping",
            "0.01:1:log10",
            "--step-size",
            "0.1:1:10",
            "--out",
            "big",
            "--contact-sheet",
        ],
    );
    assert!(
        !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("at most 64 cells")
    );
    assert!(!dir.path().join("big").exists());
}

/// Adding to a sweep folder whose results came from other inputs is refused with one line
/// naming what changed — the model file's contents, the end effector, a trajectory file's
/// contents — instead of mixing old cells with new ones. The same inputs resume.
#[test]
fn a_folder_made_with_other_inputs_is_refused() {
    let dir = workdir();
    let d = dir.path();
    std::fs::write(d.join("arm.xml"), simrun::arm::BUILTIN_MODEL).unwrap();
    std::fs::write(
        d.join("goal.toml"),
        "[path]\nkind = \"fixed\"\nposition = [0.4, 0.1, 0.5]\n",
    )
    .unwrap();
    let sweep = |extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "--model",
            "arm.xml",
            "--traj",
            "goal.toml",
            "--damping",
            "0.1,0.2",
            "--duration",
            "0.2",
            "--out",
            "s",
        ];
        args.extend_from_slice(extra);
        simrun(d, &args)
    };
    assert_success(&sweep(&[]), "first sweep");
    let again = sweep(&[]);
    assert_success(&again, "same inputs");
    assert!(String::from_utf8_lossy(&again.stdout).contains("0 run now, 2 already done"));
    let refused = |out: std::process::Output, what: &str| {
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains(what) && stderr.contains("choose another --out"),
            "{stderr}"
        );
    };
    refused(sweep(&["--body", "wrist_2_link"]), "another end effector");
    std::fs::write(
        d.join("goal.toml"),
        "[path]\nkind = \"fixed\"\nposition = [0.4, 0.1, 0.45]\n",
    )
    .unwrap();
    refused(sweep(&[]), "another trajectory goal");
    std::fs::write(
        d.join("goal.toml"),
        "[path]\nkind = \"fixed\"\nposition = [0.4, 0.1, 0.5]\n",
    )
    .unwrap();
    let heavier = simrun::arm::BUILTIN_MODEL.replacen("armature=\"0.1\"", "armature=\"0.2\"", 1);
    assert_ne!(heavier, simrun::arm::BUILTIN_MODEL);
    std::fs::write(d.join("arm.xml"), heavier).unwrap();
    refused(sweep(&[]), "another model");
}

#[test]
fn a_rendered_cells_report_gives_the_command_that_repeats_it() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "sweep",
            "--damping",
            "0.05",
            "--step-size",
            "1",
            "--posture-gain",
            "0,0.05",
            "--duration",
            "1",
            "--traj",
            "circle",
            "--render",
            "all",
            "--out",
            "s",
        ],
    );
    assert_success(&out, "sweep --render all");
    let rows = common::sweep_results(&dir.path().join("s"));
    assert_eq!(rows.len(), 2, "without a posture pull and with one");
    let sweep_page = std::fs::read_to_string(dir.path().join("s/report.html")).unwrap();
    for row in &rows {
        let index = row["index"].as_u64().unwrap();
        // The page links each row to its cell's rendering (a folder named by the cell's key).
        let tr = sweep_page
            .split("<tr>")
            .find(|tr| tr.starts_with(&format!("<td class=\"num\">{index}</td>")))
            .unwrap();
        let link = &tr[tr.find("href=\"render/").unwrap() + 6..];
        let link = &link[..link.find('"').unwrap()];
        let page = std::fs::read_to_string(dir.path().join("s").join(link)).unwrap();
        let start = page.find("<pre><code>").unwrap() + "<pre><code>".len();
        let line = &page[start..start + page[start..].find("</code>").unwrap()];
        let command = line.split("  #").next().unwrap();
        let words: Vec<&str> = command.split_whitespace().collect();
        assert_eq!(words[0], "simrun", "{line}");
        let out_dir = format!("again-{index}");
        let mut args = words[1..].to_vec();
        args.extend(["--no-render", "--out", &out_dir, "-q"]);
        let again = simrun(dir.path(), &args);
        assert_success(&again, command);
        let summary = common::summary(&dir.path().join(&out_dir));
        // The same loop, bit for bit.
        for metric in ["final_error", "rms_error_after_1s", "max_error_after_1s"] {
            assert_eq!(
                summary["metrics"][metric], row[metric],
                "cell {index}: {metric} ({command})"
            );
        }
    }
}

/// `--approach` is swept like any other parameter. On the pose circle from the
/// blog's start (the trap: a local step drives wrist 1 to its range end), the plan cell moves
/// onto a branch first and tracks; the direct cell stays held off the path.
#[test]
fn the_approach_is_a_swept_parameter() {
    let dir = workdir();
    std::fs::write(
        dir.path().join("pose_circle.toml"),
        "start = [4.712389, -1.570796, 1.570796, 4.712389, 4.712389, 0.0]\n\
         duration = 3.0\n\
         [path]\nkind = \"circle\"\ncenter = [0.5, 0.0, 0.5]\nradius = 0.1\nfrequency = 0.5\n\
         orientation = [0, 1, 0, 0]\n",
    )
    .unwrap();
    let out = simrun(
        dir.path(),
        &[
            "sweep",
            "--out",
            "approach",
            "--traj",
            "pose_circle.toml",
            "--approach",
            "plan,direct",
            "--no-report",
        ],
    );
    assert_success(&out, "approach sweep");
    let rows = rows(&dir.path().join("approach"));
    assert_eq!(rows.len(), 2);
    let by = |name: &str| {
        rows.iter()
            .find(|r| r["approach"] == name)
            .unwrap_or_else(|| panic!("no {name} row in {rows:?}"))
    };
    let (plan, direct) = (by("plan"), by("direct"));
    let rms = |r: &serde_json::Value| r["rms_error_after_1s"].as_f64().unwrap();
    assert!(rms(plan) <= 1e-4, "plan: {plan}");
    assert!(rms(direct) > 1e-3, "direct: {direct}");
}

/// sweep.csv, sweep.json, the table and the report give each cell's status and what held
/// or blocked it; the ranking says it ranks cells of any status.
#[test]
fn a_sweep_gives_each_cells_status_and_what_held_it() {
    let dir = workdir();
    let post = common::repo().join("tests/models/ur5e_obstacle.xml");
    // A fixed goal inside the post: blocked; the circle, placed off it: reached.
    let inside = dir.path().join("inside.toml");
    std::fs::write(
        &inside,
        "start = [4.712389, -1.570796, 1.570796, 4.712389, 4.712389, 0.0]\n\
         duration = 1.5\n[path]\nkind = \"fixed\"\nposition = [0.5, -0.1, 0.5]\n",
    )
    .unwrap();
    let trajectories = format!("{},circle", inside.display());
    let out = simrun(
        dir.path(),
        &[
            "sweep",
            "--model",
            post.to_str().unwrap(),
            "--traj",
            &trajectories,
            "--duration",
            "1.5",
            "--damping",
            "0.15",
            "--out",
            "s",
        ],
    );
    assert_success(&out, "a sweep of the post");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("status") && table.contains("whatever its status"),
        "{table}"
    );
    let rows = common::sweep_results(&dir.path().join("s"));
    let statuses: Vec<&str> = rows.iter().map(|r| r["status"].as_str().unwrap()).collect();
    assert!(
        statuses.contains(&"blocked") && statuses.contains(&"reached"),
        "{statuses:?}"
    );
    for r in &rows {
        if r["status"] == "blocked" {
            let by = r["held_by"].as_str().unwrap();
            assert!(by.contains("obstacle"), "{by}");
        }
    }
    let csv = std::fs::read_to_string(dir.path().join("s/sweep.csv")).unwrap();
    assert!(
        csv.lines().next().unwrap().ends_with(",status,held_by"),
        "{csv}"
    );
    assert!(csv.contains(",blocked,"), "{csv}");
    let page = std::fs::read_to_string(dir.path().join("s/report.html")).unwrap();
    assert!(
        page.contains("<th>status</th>") && page.contains("blocked by"),
        "status in the report"
    );
}
