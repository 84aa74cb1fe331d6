//! Every number and status means what it says: each test here failed on a version of the
//! code that reported a figure or status the run did not earn.

use crate::common;

use std::path::Path;

use common::{assert_success, repo, simrun, summary, workdir, MetricsTable};

/// On a model other than the built-in one, `--goal` and `--quat` are world
/// coordinates; only the built-in named path is placed, and the summary says where to.
#[test]
fn a_goal_given_on_the_command_line_is_world_coordinates_on_every_model() {
    let dir = workdir();
    let model = repo().join("tests/models/arm7.xml");
    let model = model.to_str().unwrap();
    let out = simrun(
        dir.path(),
        &[
            "--model",
            model,
            "--body",
            "link7",
            "--traj",
            "fixed",
            "--goal",
            "0.3,0.2,0.6",
            "--no-render",
            "--no-report",
            "--out",
            "given",
        ],
    );
    assert_success(&out, "fixed with --goal");
    let s = summary(&dir.path().join("given"));
    assert_eq!(
        s["parameters"]["path"]["position"],
        serde_json::json!([0.3, 0.2, 0.6])
    );
    assert!(
        s["parameters"]["placement"].is_null(),
        "{}",
        s["parameters"]
    );
    let row = MetricsTable::read(&dir.path().join("given")).last();
    let reached = [row["ee_x"], row["ee_y"], row["ee_z"]];
    for (got, want) in reached.iter().zip([0.3, 0.2, 0.6]) {
        assert!(
            (got - want).abs() < 1e-3,
            "ended at {reached:?}, asked (0.3, 0.2, 0.6)"
        );
    }

    // The built-in path without --goal is placed, and both -v and the summary say so.
    let out = simrun(
        dir.path(),
        &[
            "--model",
            model,
            "--body",
            "link7",
            "--traj",
            "circle",
            "--duration",
            "0.5",
            "--no-render",
            "--no-report",
            "--out",
            "placed",
            "-v",
        ],
    );
    assert_success(&out, "circle placed");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("placed for this arm"), "{stderr}");
    let s = summary(&dir.path().join("placed"));
    let placement = &s["parameters"]["placement"];
    assert!(placement["scale"].as_f64().unwrap() > 0.0, "{placement}");
    assert_ne!(
        s["parameters"]["path"]["center"],
        serde_json::json!([0.5, 0.0, 0.5])
    );
}

/// `--place none` keeps a built-in path where it is written: on the UR5e beside a post the
/// placement rule moves the circle off the post, and with `--place none` the run follows
/// the circle as its file gives it, start pose included, tick for tick as the file's run.
#[test]
fn place_none_keeps_a_built_in_path_where_it_is() {
    let dir = workdir();
    let model = repo().join("tests/models/ur5e_obstacle.xml");
    let model = model.to_str().unwrap();
    let circle_file = repo().join("trajectories/circle.toml");
    let run = |traj: &str, extra: &[&str], out: &str| {
        let mut args = vec![
            "--model",
            model,
            "--traj",
            traj,
            "--duration",
            "1",
            "--no-render",
            "--out",
            out,
        ];
        args.extend_from_slice(extra);
        let result = simrun(dir.path(), &args);
        assert_success(&result, out);
        summary(&dir.path().join(out))
    };
    let placed = run("circle", &[], "placed");
    let fitted = &placed["parameters"]["placement"]["fitted"];
    assert!(
        fitted.as_str().is_some_and(|f| f.contains("moved")),
        "{}",
        placed["parameters"]
    );
    let kept = run("circle", &["--place", "none"], "kept");
    assert!(
        kept["parameters"]["placement"].is_null(),
        "{}",
        kept["parameters"]
    );
    let written = serde_json::json!({"kind": "circle", "center": [0.5, 0.0, 0.5], "radius": 0.1, "frequency": 0.5});
    assert_eq!(kept["parameters"]["path"], written);
    let file = run(circle_file.to_str().unwrap(), &[], "file");
    assert_eq!(
        kept["metrics"], file["metrics"],
        "--place none is the file's run"
    );
    assert_eq!(
        MetricsTable::read(&dir.path().join("kept")).rows,
        MetricsTable::read(&dir.path().join("file")).rows
    );
    // The report names how the path was placed.
    let page = std::fs::read_to_string(dir.path().join("kept/report.html")).unwrap();
    assert!(
        page.contains("as written, in world coordinates"),
        "report row"
    );
    let page = std::fs::read_to_string(dir.path().join("placed/report.html")).unwrap();
    assert!(page.contains("carried over from the UR5e"), "report row");
}

/// `parameters.body` names the body only when the body was steered.
#[test]
fn the_summary_names_the_site_that_was_steered_not_the_default_body() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "--site",
            "attachment_site",
            "--duration",
            "0.1",
            "--no-render",
            "--no-report",
            "--out",
            "r",
        ],
    );
    assert_success(&out, "site run");
    let p = &summary(&dir.path().join("r"))["parameters"];
    assert!(p["body"].is_null(), "{p}");
    assert_eq!(p["site"], "attachment_site");
}

/// `--goal-at Q --quat` solves the pose — at the position of Q, turned to `--quat` —
/// in `--json`, `--all-solutions` and `--compare` alike.
#[test]
fn goal_at_with_quat_solves_the_pose() {
    let dir = workdir();
    let goal = [
        "solve",
        "--goal-at",
        "0.5,-1,1,0,0.5,0",
        "--quat",
        "1,0,0,0",
    ];
    let out = simrun(dir.path(), &[&goal[..], &["--json"]].concat());
    assert_success(&out, "solve --goal-at --quat --json");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["converged"], true, "{v}");
    let rot = v["rotation_error"]
        .as_f64()
        .expect("a rotation error for a pose goal");
    assert!(rot < 1e-3, "{v}");

    let out = simrun(dir.path(), &[&goal[..], &["--all-solutions"]].concat());
    assert_success(&out, "solve --goal-at --quat --all-solutions");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("8 solutions"), "{text}");

    let out = simrun(
        dir.path(),
        &[&goal[..], &["--compare", "--out", "cmp"]].concat(),
    );
    assert_success(&out, "solve --goal-at --quat --compare");
    let text = std::fs::read_to_string(dir.path().join("cmp/compare.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["orientation"], serde_json::json!([1.0, 0.0, 0.0, 0.0]));
    assert!(
        v["solvers"][0]["rotation_error"].as_f64().unwrap() < 1e-3,
        "{v}"
    );

    // A targets file carries its own orientations: --quat beside it is refused in one line.
    std::fs::write(dir.path().join("t.csv"), "0.4,0.1,0.5\n").unwrap();
    let out = simrun(
        dir.path(),
        &["solve", "--targets", "t.csv", "--quat", "1,0,0,0"],
    );
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}

/// Runs simrun expecting a refusal: exit 2 and one line on stderr, which is returned.
fn refused(cwd: &Path, args: &[&str]) -> String {
    let out = simrun(cwd, args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
    stderr
}

/// A bandwidth above what the model's timestep holds is refused, not clamped.
#[test]
fn a_bandwidth_the_timestep_cannot_hold_is_refused_not_clamped() {
    let dir = workdir();
    let e = refused(
        dir.path(),
        &["--bandwidth", "200", "--no-render", "--duration", "0.1"],
    );
    assert!(e.contains("at most 125 rad/s"), "{e}");
    let out = simrun(
        dir.path(),
        &[
            "--bandwidth",
            "100",
            "--no-render",
            "--no-report",
            "--duration",
            "0.1",
            "--out",
            "r",
        ],
    );
    assert_success(&out, "--bandwidth 100");
    assert_eq!(
        summary(&dir.path().join("r"))["parameters"]["bandwidth"],
        100.0
    );
}

/// A trajectory file's numbers meet the same ranges as the flags, and the message
/// names the limit with the number written compactly.
#[test]
fn trajectory_files_meet_the_flags_ranges() {
    let dir = workdir();
    let cases = [
        (
            "duration = 4000\n[path]\nkind = \"fixed\"\nposition = [0.4, 0.1, 0.5]\n",
            "duration must be at most 3600, got 4000",
        ),
        (
            "[path]\nkind = \"fixed\"\nposition = [5000, 0, 0.5]\n",
            "position must be at most 1000, got 5000",
        ),
        (
            "[path]\nkind = \"circle\"\ncenter = [0.4, 0, 0.5]\nradius = 1e300\nfrequency = 0.5\n",
            "radius must be at most 1000, got 1e300",
        ),
        (
            "[path]\nkind = \"waypoints\"\npoints = [[0, 0.4, 0, 0.5], [5000, 0.4, 0, 0.5]]\n",
            "at most 3600, got 5000",
        ),
        (
            "start = [0, 0, 0, 0, 0, 1e9]\n[path]\nkind = \"fixed\"\nposition = [0.4, 0.1, 0.5]\n",
            "start must be at most 1000, got 1e9",
        ),
    ];
    for (text, expected) in cases {
        std::fs::write(dir.path().join("t.toml"), text).unwrap();
        let e = refused(dir.path(), &["--traj", "t.toml", "--no-render"]);
        assert!(e.contains(expected), "{text}: {e}");
        assert!(e.len() < 120, "{e}");
    }
}

/// `--max-iters` caps an attempt, its continuation included.
#[test]
fn max_iters_is_a_cap() {
    let dir = workdir();
    for goal in ["2,0,0.5", "0.05,0.02,0.1"] {
        for n in [3, 10] {
            let out = simrun(
                dir.path(),
                &[
                    "solve",
                    "--goal",
                    goal,
                    "--max-iters",
                    &n.to_string(),
                    "--restarts",
                    "0",
                    "--json",
                ],
            );
            assert_success(&out, "solve");
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let its = v["iterations"].as_u64().unwrap();
            assert!(its <= n, "--max-iters {n} on {goal}: {its} iterations");
        }
    }
    let out = simrun(
        dir.path(),
        &[
            "solve",
            "--compare",
            "--goal",
            "0.05,0.02,0.1",
            "--max-iters",
            "20",
            "--out",
            "cmp",
        ],
    );
    assert_success(&out, "compare");
    let text = std::fs::read_to_string(dir.path().join("cmp/compare.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for s in v["solvers"].as_array().unwrap() {
        assert!(s["iterations"].as_u64().unwrap() <= 20, "{s}");
    }
}

/// The status and figures of a run of the built-in arm with `args` (no frames, no report).
fn run_status(args: &[&str]) -> serde_json::Value {
    let dir = workdir();
    let all = [args, &["--no-render", "--no-report", "--out", "r"]].concat();
    let out = simrun(dir.path(), &all);
    assert_success(&out, &format!("{args:?}"));
    summary(&dir.path().join("r"))["metrics"].clone()
}

/// Reached, on the way, unreachable and held back are told apart, the holder named;
/// for a pose goal the time to tolerance counts the orientation too.
#[test]
fn the_status_tells_slow_from_unreachable_from_held_back() {
    // Only slow: a speed limit of 0.5 rad/s.
    let m = run_status(&["--traj", "fixed", "--max-joint-vel", "0.5"]);
    assert_eq!(m["status"], "on_the_way", "{m}");
    // A pose reached in 5.5 s of a 4 s run by the local step: on the way, and the tolerance
    // not yet met in orientation, although the position was within it from 1.8 s. (The plan
    // would move to a solution in joint space first and be there at once.)
    let pose = [
        "--traj",
        "fixed",
        "--goal",
        "0.4,0.1,0.5",
        "--quat",
        "0,1,0,0",
        "--approach",
        "direct",
    ];
    let m = run_status(&pose);
    assert_eq!(m["status"], "on_the_way", "{m}");
    assert!(m["time_to_tol"].is_null(), "{m}");
    assert_eq!(m["fraction_within_tol"], 0.0, "{m}");
    let m = run_status(&[&pose[..], &["--duration", "8"]].concat());
    assert_eq!(m["status"], "reached", "{m}");
    assert!(m["time_to_tol"].as_f64().unwrap() > 4.0, "{m}");
    // Out of reach.
    let m = run_status(&["--traj", "fixed", "--goal", "2,0,0.5"]);
    assert_eq!(m["status"], "unreachable", "{m}");
    assert!(
        (m["closest_distance"].as_f64().unwrap() - m["final_error"].as_f64().unwrap()).abs() < 1e-3,
        "{m}"
    );
    // Held at wrist 1's range end while a solution exists elsewhere (the trap the plan
    // avoids: tests/world.rs).
    let m = run_status(&[
        "--traj",
        "circle",
        "--quat",
        "0,1,0,0",
        "--approach",
        "direct",
    ]);
    assert_eq!(m["status"], "held_back", "{m}");
    assert_eq!(
        m["held_back_by"], "joint wrist_1_joint at its range end",
        "{m}"
    );
    assert!(m["closest_angle"].as_f64().unwrap() < 1e-3, "{m}");
}

/// The `href`s of `render/…/report.html` links in a sweep page, with the row each is in.
fn render_links(page: &str) -> Vec<(String, String)> {
    page.split("<tr>")
        .filter_map(|row| {
            let at = row.find("href=\"render/")?;
            let link = &row[at + 6..];
            let link = &link[..link.find('"')?];
            Some((row.to_string(), link.to_string()))
        })
        .collect()
}

/// A rendered cell is found by its key, so a grid changed between runs into the same
/// folder links each row to its own cell's rendering; what no longer matches is dropped.
#[test]
fn a_sweep_report_links_each_row_to_its_own_rendering_after_the_grid_changes() {
    let dir = workdir();
    let base = [
        "sweep",
        "--traj",
        "fixed",
        "--step-size",
        "0.5",
        "--duration",
        "0.2",
        "--out",
        "s",
    ];
    let out = simrun(
        dir.path(),
        &[
            &base[..],
            &["--damping", "0.1,0.3", "--render", "all", "--contact-sheet"],
        ]
        .concat(),
    );
    assert_success(&out, "first sweep");
    assert!(dir.path().join("s/contact-sheet.gif").is_file());
    // One more damping value, which comes first in the grid: every cell is renumbered.
    let out = simrun(
        dir.path(),
        &[&base[..], &["--damping", "0.05,0.1,0.3"]].concat(),
    );
    assert_success(&out, "grown sweep");
    let page = std::fs::read_to_string(dir.path().join("s/report.html")).unwrap();
    let links = render_links(&page);
    assert_eq!(
        links.len(),
        2,
        "the two cells rendered before keep their renders"
    );
    for (row, link) in &links {
        let cell_report = std::fs::read_to_string(dir.path().join("s").join(link)).unwrap();
        let damping = if row.contains(">0.1<") {
            "--damping 0.1 "
        } else {
            "--damping 0.3 "
        };
        assert!(row.contains(">0.1<") || row.contains(">0.3<"), "{row}");
        assert!(
            cell_report.contains(damping),
            "{link} is not the render of {damping}"
        );
    }
    // The sheet tiled the old grid: dropped, not shown beside the new table.
    assert!(!dir.path().join("s/contact-sheet.gif").exists());
    assert!(!page.contains("contact-sheet.gif"));
    // A smaller grid drops the renders of cells it no longer has.
    let out = simrun(dir.path(), &[&base[..], &["--damping", "0.1"]].concat());
    assert_success(&out, "smaller sweep");
    assert_eq!(
        std::fs::read_dir(dir.path().join("s/render"))
            .unwrap()
            .count(),
        1
    );
}

/// A shard refuses `--render` (and `--contact-sheet`), naming `merge`, and `sweep
/// merge` renders the best cell, tiles the sheet and writes the report.
#[test]
fn sweep_merge_renders_the_best_cell_and_the_sheet_of_a_sharded_sweep() {
    let dir = workdir();
    let base = [
        "sweep",
        "--traj",
        "fixed",
        "--damping",
        "0.1,0.3",
        "--step-size",
        "0.5",
        "--duration",
        "0.2",
        "--out",
        "s",
    ];
    for flag in [&["--render", "best"][..], &["--contact-sheet"][..]] {
        let out = simrun(dir.path(), &[&base[..], &["--shard", "0/2"], flag].concat());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains("simrun sweep merge"), "{stderr}");
    }
    let out = simrun(dir.path(), &[&base[..], &["--shard", "0/2"]].concat());
    assert_success(&out, "shard 0");
    let out = simrun(dir.path(), &["sweep", "merge", "s", "--render", "best"]);
    assert_eq!(
        out.status.code(),
        Some(6),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = simrun(dir.path(), &[&base[..], &["--shard", "1/2"]].concat());
    assert_success(&out, "shard 1");
    let out = simrun(
        dir.path(),
        &["sweep", "merge", "s", "--render", "best", "--contact-sheet"],
    );
    assert_success(&out, "merge --render best --contact-sheet");
    assert!(dir.path().join("s/contact-sheet.gif").is_file());
    let page = std::fs::read_to_string(dir.path().join("s/report.html")).unwrap();
    assert_eq!(
        render_links(&page).len(),
        1,
        "the best cell is rendered and linked"
    );
    assert!(page.contains("contact-sheet.gif"));
}

/// The measured joints keep the speed and acceleration limits within 2%; the summary
/// reports their maxima beside the limits (finite differences of `metrics.csv`'s q, which now
/// also has the targets), and `limit_ticks.acceleration` counts only ticks where the
/// acceleration limit bound.
#[test]
fn the_measured_joint_speeds_are_reported_beside_the_limits() {
    let dir = workdir();
    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "fixed",
            "--max-joint-vel",
            "0.2,3,3,3,3,3",
            "--no-render",
            "--out",
            "r",
        ],
    );
    assert_success(&out, "limited run");
    let s = summary(&dir.path().join("r"));
    let m = &s["metrics"];
    let pan = &m["limit_ticks"][0];
    assert_eq!(pan["velocity"], 2000, "{pan}");
    assert!(
        pan["acceleration"].as_u64().unwrap() < 100,
        "cruising at the speed limit is not an acceleration limit: {pan}"
    );
    // The measured maxima, recomputed from metrics.csv.
    let table = MetricsTable::read(&dir.path().join("r"));
    table.index("target0");
    table.index("target5");
    let (t, q0) = (table.column("t"), table.column("q0"));
    let mut fastest = 0.0f64;
    for k in 1..t.len() {
        let h = t[k] - t[k - 1];
        if h > 0.0 {
            fastest = fastest.max(((q0[k] - q0[k - 1]) / h).abs());
        }
    }
    let reported = m["measured_max_joint_vel"][0].as_f64().unwrap();
    assert!(
        reported <= 0.2 * 1.02,
        "shoulder pan measured at {reported} rad/s against 0.2"
    );
    assert!(
        (reported - fastest).abs() < 1e-9 * fastest.max(1.0),
        "{reported} against {fastest}"
    );
    assert_eq!(m["measured_max_joint_acc"].as_array().unwrap().len(), 6);
    // Every joint within 2% of its limits, on every built-in trajectory.
    for traj in ["fixed", "circle", "square", "circle_down"] {
        let m = run_status(&["--traj", traj]);
        for (kind, limit) in [("vel", std::f64::consts::PI), ("acc", 20.0)] {
            for v in m[format!("measured_max_joint_{kind}")].as_array().unwrap() {
                let v = v.as_f64().unwrap();
                assert!(
                    v <= limit * 1.02,
                    "{traj}: a joint's {kind} {v} against {limit}"
                );
            }
        }
    }
    let page = std::fs::read_to_string(dir.path().join("r/report.html")).unwrap();
    assert!(
        page.contains("largest measured joint speed"),
        "the report shows them too"
    );
}

/// The final joint positions of a run of the built-in arm with `args`.
fn final_q(args: &[&str]) -> Vec<f64> {
    let dir = workdir();
    let all = [args, &["--no-render", "--no-report", "--out", "r"]].concat();
    assert_success(&simrun(dir.path(), &all), &format!("{args:?}"));
    let row = MetricsTable::read(&dir.path().join("r")).last();
    (0..6).map(|k| row[&format!("q{k}")]).collect()
}

/// The posture gain acts (three gains, three postures, the stronger pull ending
/// nearer home), and a full-turn joint is pulled toward home's nearest equivalent angle.
#[test]
fn the_posture_gain_acts_and_full_turn_joints_take_the_nearest_way_home() {
    use std::f64::consts::{PI, TAU};
    let home = [-PI / 2.0, -PI / 2.0, PI / 2.0, -PI / 2.0, -PI / 2.0, 0.0];
    let from_home = |q: &[f64]| -> f64 {
        q.iter()
            .zip(home)
            .map(|(a, h)| ((a - h + PI).rem_euclid(TAU) - PI).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let d: Vec<f64> = ["0.03", "0.1", "0.3"]
        .iter()
        .map(|g| {
            from_home(&final_q(&[
                "--traj",
                "fixed",
                "--posture",
                "--posture-gain",
                g,
            ]))
        })
        .collect();
    assert!(
        d[0] > d[1] + 1e-3 && d[1] > d[2] + 1e-3,
        "distance from home by gain: {d:?}"
    );
    // On the circle the start is home turned by 2π on three joints: the pull leaves wrists 1
    // and 2 where they are (they turned by 1.3–1.4 rad before).
    let start = [
        3.0 * PI / 2.0,
        -PI / 2.0,
        PI / 2.0,
        3.0 * PI / 2.0,
        3.0 * PI / 2.0,
        0.0,
    ];
    let with = final_q(&["--traj", "circle", "--posture"]);
    let without = final_q(&["--traj", "circle"]);
    for k in [3, 4] {
        assert!(
            (with[k] - without[k]).abs() < 0.1,
            "joint {k}: {} with, {} without",
            with[k],
            without[k]
        );
        assert!(
            (with[k] - start[k]).abs() < 0.5,
            "joint {k} turned to {}",
            with[k]
        );
    }
}

/// A built-in path the placement rule moved off an obstacle says so on the run's one line,
/// not only with -v; one left where it is says nothing of it.
#[test]
fn a_built_in_path_moved_off_an_obstacle_says_so_on_the_one_line() {
    let dir = workdir();
    let ball = repo().join("tests/models/ur5e_ball.xml");
    let ball = ball.to_str().unwrap();
    let out = simrun(
        dir.path(),
        &[
            "--model",
            ball,
            "--traj",
            "circle",
            "--no-render",
            "--no-report",
            "--out",
            "moved",
        ],
    );
    assert_success(&out, "circle beside the ball");
    let line = String::from_utf8_lossy(&out.stdout);
    assert!(
        line.contains("; built-in circle moved ")
            && line.contains(" cm ")
            && line.trim().lines().count() == 1,
        "{line}"
    );
    let fitted = summary(&dir.path().join("moved"))["parameters"]["placement"]["fitted"].clone();
    assert!(
        fitted.as_str().is_some_and(|f| f.starts_with("moved ")),
        "{fitted}"
    );
    let out = simrun(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--no-render",
            "--no-report",
            "--out",
            "kept",
        ],
    );
    assert_success(&out, "circle on the built-in arm");
    let line = String::from_utf8_lossy(&out.stdout);
    assert!(!line.contains("moved"), "{line}");
}
