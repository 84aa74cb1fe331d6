//! The reports, opened in Debian's headless Chromium: they load without a console error or a
//! failed request, their animation plays, every picture has a size, nothing scrolls sideways
//! at a phone's 390 px or a desktop's 1280 px, and the sweep table sorts on a click.

use crate::common;

use std::path::Path;

use common::browser::{self, assert_animates, check_report, Browser};
use common::{assert_success, simrun, workdir};

/// Both widths the reports are checked at.
const WIDTHS: [u32; 2] = [390, 1280];

fn run(dir: &Path, args: &[&str]) {
    let out = simrun(dir, args);
    assert_success(&out, &args.join(" "));
}

#[test]
fn a_run_report_loads_offline_plays_its_gif_and_fits_a_phone() {
    let dir = workdir();
    run(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "2",
            "--out",
            "run",
            "--quiet",
        ],
    );
    let report = dir.path().join("run/report.html");
    let mut browser = Browser::launch();
    for width in WIDTHS {
        let page = check_report(&mut browser, &report, width);
        assert_animates(&mut browser, &page, "#animation");
        // The charts are inline SVG: error, paths, and two per joint of the UR5e.
        let svgs = browser.eval(&page, "document.querySelectorAll('svg').length");
        assert_eq!(svgs, 2 + 2 * 6, "SVG charts at {width} px");
    }
}

#[test]
fn a_run_report_with_an_mp4_plays_the_video() {
    let dir = workdir();
    run(
        dir.path(),
        &[
            "--traj",
            "circle",
            "--duration",
            "2",
            "--mp4",
            "--out",
            "run",
            "--quiet",
        ],
    );
    let report = dir.path().join("run/report.html");
    let mut browser = Browser::launch();
    for width in WIDTHS {
        let page = check_report(&mut browser, &report, width);
        let tag = browser.eval(&page, "document.querySelector('#animation').tagName");
        assert_eq!(tag, "VIDEO");
        assert_animates(&mut browser, &page, "#animation");
    }
}

/// The checks themselves fail on a page that breaks each rule once.
#[test]
fn the_checks_catch_a_missing_file_a_console_error_a_wide_page_and_a_still_picture() {
    let dir = workdir();
    let cases = [
        (
            "missing",
            r#"<img src="gone.png" alt="">"#,
            "request failed",
        ),
        (
            "console",
            "<script>console.error('boom')</script>",
            "console.error",
        ),
        (
            "wide",
            r#"<div style="width:900px;height:10px"></div>"#,
            "scrolls horizontally",
        ),
        (
            "still",
            r#"<img id="animation" src="still.png" alt="">"#,
            "did not move",
        ),
    ];
    // A one-pixel PNG for the still picture, made with the image crate.
    image::RgbImage::from_pixel(40, 30, image::Rgb([200, 30, 30]))
        .save(dir.path().join("still.png"))
        .unwrap();
    let mut browser = Browser::launch();
    for (name, body, expected) in cases {
        let file = dir.path().join(format!("{name}.html"));
        std::fs::write(
            &file,
            format!(r#"<!DOCTYPE html><html><head><meta charset="utf-8"><meta name="viewport" content="width=device-width"></head><body>{body}</body></html>"#),
        )
        .unwrap();
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let page = check_report(&mut browser, &file, 390);
            assert_animates(&mut browser, &page, "#animation");
        }));
        let message = match result {
            Ok(()) => panic!("{name}: the checks passed a broken page"),
            Err(e) => e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default(),
        };
        assert!(
            message.contains(expected),
            "{name}: failed for another reason: {message}"
        );
    }
}

#[test]
fn the_solve_compare_report_shows_its_figure_and_table_at_both_widths() {
    let dir = workdir();
    run(dir.path(), &["solve", "--compare", "--out", "cmp"]);
    let report = dir.path().join("cmp/report.html");
    let mut browser = Browser::launch();
    for width in WIDTHS {
        let page = check_report(&mut browser, &report, width);
        let figure = browser::element_box(&mut browser, &page, "#figure");
        // The 1280×960 figure fills the column, never more than the window.
        assert!(
            figure[2] > 300.0 && figure[2] <= width as f64,
            "{figure:?} at {width} px"
        );
        let rows = browser.eval(&page, "document.querySelectorAll('#results tr').length");
        assert_eq!(rows, 4, "a header and three solvers");
    }
}

/// The sweep table's column `col` (0-based) as numbers, top to bottom.
fn column(browser: &mut Browser, page: &browser::Page, col: usize) -> Vec<f64> {
    let v = browser.eval(
        page,
        &format!("[...document.querySelectorAll('#cells tbody tr')].map(r => parseFloat(r.cells[{col}].dataset.v ?? r.cells[{col}].textContent))"),
    );
    serde_json::from_value(v).unwrap()
}

#[test]
fn the_sweep_report_sorts_its_table_links_the_rendered_cell_and_plays_the_contact_sheet() {
    let dir = workdir();
    run(
        dir.path(),
        &[
            "sweep",
            "--damping",
            "0.5,0.05",
            "--step-size",
            "1,0.5",
            "--duration",
            "1",
            "--traj",
            "circle",
            "--render",
            "best",
            "--contact-sheet",
            "--out",
            "sw",
        ],
    );
    let report = dir.path().join("sw/report.html");
    let mut browser = Browser::launch();
    for width in WIDTHS {
        let page = check_report(&mut browser, &report, width);
        assert_animates(&mut browser, &page, "#animation");
        assert_eq!(
            browser.eval(&page, "document.querySelectorAll('svg').length"),
            4,
            "a heatmap per metric"
        );
        let heads = browser.eval(
            &page,
            "[...document.querySelectorAll('#cells thead th')].map(h => h.textContent)",
        );
        let final_error = heads
            .as_array()
            .unwrap()
            .iter()
            .position(|h| h == "final error (mm)")
            .unwrap();
        let unsorted = column(&mut browser, &page, final_error);
        assert_eq!(unsorted.len(), 4);
        let mut ascending = unsorted.clone();
        ascending.sort_by(f64::total_cmp);
        assert_ne!(
            unsorted, ascending,
            "the grid order is not already sorted, or the test proves nothing"
        );
        let selector = format!("#cells thead th:nth-child({})", final_error + 1);
        browser.click(&page, &selector);
        assert_eq!(
            column(&mut browser, &page, final_error),
            ascending,
            "after one click at {width} px"
        );
        browser.click(&page, &selector);
        let mut descending = ascending.clone();
        descending.reverse();
        assert_eq!(
            column(&mut browser, &page, final_error),
            descending,
            "after a second click"
        );
        // The rendered cell's own report is linked, and is itself a good page.
        let links = browser.eval(
            &page,
            "[...document.querySelectorAll('#cells a')].map(a => a.getAttribute('href'))",
        );
        let links: Vec<String> = serde_json::from_value(links).unwrap();
        assert_eq!(links.len(), 1, "--render best renders one cell: {links:?}");
        let cell_report = dir.path().join("sw").join(&links[0]);
        let cell = check_report(&mut browser, &cell_report, width);
        assert_animates(&mut browser, &cell, "#animation");
    }
}

#[test]
fn the_sweep_report_names_each_failed_cell_with_its_error() {
    let dir = workdir();
    // The test arm made to explode: explicit Euler at 50 ms with servo gains of 2e9; the goal
    // close to the base sets it off.
    let arm = std::fs::read_to_string(common::repo().join("tests/models/arm7.xml")).unwrap();
    let unstable = arm
        .replace(
            r#"timestep="0.002" integrator="implicit""#,
            r#"timestep="0.05" integrator="Euler""#,
        )
        .replace(
            r#"gainprm="2000" biasprm="0 -2000 -400""#,
            r#"gainprm="2e9" biasprm="0 -2e9 -400""#,
        );
    assert_ne!(unstable, arm);
    std::fs::write(dir.path().join("unstable.xml"), unstable).unwrap();
    std::fs::write(
        dir.path().join("near.toml"),
        "duration = 2.0\n[path]\nkind = \"fixed\"\nposition = [0.3, 0.1, 0.4]\n",
    )
    .unwrap();
    run(
        dir.path(),
        &[
            "sweep",
            "--model",
            "unstable.xml",
            "--site",
            "flange",
            "--damping",
            "0.05,0.5",
            "--step-size",
            "1",
            "--traj",
            "circle,near.toml",
            "--out",
            "sw",
        ],
    );
    let report = dir.path().join("sw/report.html");
    let mut browser = Browser::launch();
    let page = check_report(&mut browser, &report, 390);
    let failed = browser.eval(
        &page,
        "[...document.querySelectorAll('#failed li')].map(l => l.textContent)",
    );
    let failed: Vec<String> = serde_json::from_value(failed).unwrap();
    assert_eq!(failed.len(), 2, "{failed:?}");
    for line in &failed {
        assert!(
            line.contains("near.toml") && line.contains("became unstable at t ="),
            "{line}"
        );
    }
    let cells = browser.eval(&page, "[...document.querySelectorAll('#cells tbody tr')].filter(r => r.textContent.includes('failed')).length");
    assert_eq!(cells, 2);
}

/// With a trajectory given as a path, the heatmaps' panel titles neither
/// overlap nor run past their picture; every text of every heatmap is checked, as the browser
/// lays it out.
#[test]
fn heatmap_texts_fit_their_panels_when_the_trajectory_is_a_path() {
    let dir = workdir();
    std::fs::create_dir_all(dir.path().join("some/dir")).unwrap();
    std::fs::write(
        dir.path().join("some/dir/pose.toml"),
        "[path]\nkind = \"fixed\"\nposition = [0.4, 0.1, 0.5]\norientation = [0, 1, 0, 0]\n",
    )
    .unwrap();
    run(
        dir.path(),
        &[
            "sweep",
            "--solver",
            "gn,gd",
            "--step-size",
            "0.5,1",
            "--traj",
            "some/dir/pose.toml,fixed",
            "--duration",
            "0.3",
            "--out",
            "sw",
        ],
    );
    let report = dir.path().join("sw/report.html");
    let mut browser = Browser::launch();
    let page = check_report(&mut browser, &report, 1280);
    let problems = browser.eval(
        &page,
        r#"(() => {
            const out = [];
            for (const svg of document.querySelectorAll('svg')) {
                const s = svg.getBoundingClientRect();
                const boxes = [...svg.querySelectorAll('text')]
                    .filter(t => t.textContent.trim() !== '')
                    .map(t => [t.textContent, t.getBoundingClientRect()]);
                for (const [text, b] of boxes) {
                    if (b.left < s.left - 0.5 || b.right > s.right + 0.5 || b.top < s.top - 0.5)
                        out.push(`"${text}" runs past its picture`);
                }
                for (let i = 0; i < boxes.length; i++) for (let j = i + 1; j < boxes.length; j++) {
                    const [ta, a] = boxes[i], [tb, b] = boxes[j];
                    const w = Math.min(a.right, b.right) - Math.max(a.left, b.left);
                    const h = Math.min(a.bottom, b.bottom) - Math.max(a.top, b.top);
                    if (w > 1 && h > 1) out.push(`"${ta}" overlaps "${tb}"`);
                }
            }
            return out;
        })()"#,
    );
    assert_eq!(problems, serde_json::json!([]), "{problems}");
    let titles = browser.eval(
        &page,
        "[...document.querySelectorAll('svg text')].map(t => t.textContent).filter(t => t.includes('pose.toml'))",
    );
    assert!(
        !titles.as_array().unwrap().is_empty(),
        "the panels are titled with the trajectory: {titles}"
    );
}
