//! `report.html`: one self-contained page per run, per `solve --compare` and per sweep.
//!
//! A page needs nothing but itself and the files beside it: its style and script are inline,
//! its charts are inline SVG (drawn by plotters), and the animation, frames and data files it
//! shows or links are named relatively, so it works opened from disk or from a CI artifact
//! store, offline. Pages are laid out for any width down to a phone's 390 px: text wraps,
//! pictures scale to their box, wide tables scroll inside their own box.

use maud::{html, Markup, PreEscaped, DOCTYPE};

use crate::output::summary::{StageTimes, Summary};
use crate::Error;

/// The style every page shares.
const STYLE: &str = r#"
*{box-sizing:border-box}
body{margin:0 auto;max-width:1180px;padding:0 14px 40px;font:15px/1.45 system-ui,-apple-system,"Segoe UI",sans-serif;color:#1d2228;background:#fff}
h1{font-size:1.45em;margin:18px 0 4px;overflow-wrap:anywhere}
h2{font-size:1.15em;margin:26px 0 8px;border-bottom:1px solid #d8dde3;padding-bottom:3px}
p,li,td,th,figcaption{overflow-wrap:break-word}
.lead{color:#4a5560;margin:0 0 10px}
img,video,svg{max-width:100%;height:auto;display:block}
figure{margin:0}
figcaption{font-size:.9em;color:#4a5560;margin-top:4px}
.media{max-width:720px}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(100%,460px),1fr));gap:14px}
.small{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(100%,300px),1fr));gap:10px}
.scroll{overflow-x:auto;max-width:100%}
table{border-collapse:collapse;margin:4px 0;font-size:.93em}
td,th{border-bottom:1px solid #e3e7eb;padding:3px 10px 3px 0;text-align:left;vertical-align:top}
th{font-weight:600}
td.num,th.num{text-align:right;font-variant-numeric:tabular-nums}
.kv td:first-child{color:#4a5560;padding-right:14px;min-width:8em}
.src{color:#6a7580;font-size:.88em}
pre{background:#f3f5f7;padding:8px 10px;white-space:pre-wrap;overflow-wrap:anywhere;font-size:.88em}
code{font-size:.92em}
.bad{color:#a31515}
.good{color:#1b6e2c}
a{color:#0b5cad}
.defer{content-visibility:auto;contain-intrinsic-size:auto 900px}
"#;

/// A page: the shared head and style around `body`, with `script` (inline) at its end.
pub fn page(title: &str, body: Markup, script: Option<&str>) -> Markup {
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (title) }
                style { (PreEscaped(STYLE)) }
            }
            body {
                (body)
                @if let Some(script) = script {
                    script { (PreEscaped(script)) }
                }
            }
        }
    }
}

/// Writes `page` to `path` atomically.
pub fn write(path: &std::path::Path, page: &Markup) -> Result<(), Error> {
    super::write_atomic(path, |w| w.write_all(page.0.as_bytes()))
}

/// Where a parameter's value came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// simrun's default.
    Default,
    /// A flag on the command line.
    Flag(&'static str),
    /// The trajectory file.
    Trajectory,
    /// An environment variable.
    Environment(&'static str),
    /// Worked out from the model.
    Model,
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Default => f.write_str("default"),
            Source::Flag(flag) => write!(f, "flag {flag}"),
            Source::Trajectory => f.write_str("trajectory file"),
            Source::Environment(var) => write!(f, "environment {var}"),
            Source::Model => f.write_str("the model"),
        }
    }
}

/// One row of a page's parameter table.
#[derive(Debug, Clone)]
pub struct Parameter {
    /// Its name.
    pub name: &'static str,
    /// Its value, as text.
    pub value: String,
    /// Where the value came from.
    pub source: Source,
}

/// A chain joint as a run's page lists it.
#[derive(Debug, Clone)]
pub struct JointRow {
    /// Joint name.
    pub name: String,
    /// `hinge` or `slide`.
    pub kind: &'static str,
    /// Its range, as text (`unlimited` when none).
    pub range: String,
    /// Its actuator: name and kind (position servo with kp/kv, or torque motor), gear,
    /// force range.
    pub actuator: String,
    /// Start position.
    pub start: f64,
}

/// The model part of a run's page.
#[derive(Debug, Clone)]
pub struct ModelInfo {
    /// `builtin:models/ur5e.xml` or the model file.
    pub file: String,
    /// The end effector: body, or body and site.
    pub end_effector: String,
    /// The chain, root first.
    pub joints: Vec<JointRow>,
    /// Where the start pose came from.
    pub start_from: String,
}

/// The animation a page shows.
#[derive(Debug, Clone)]
pub enum Animation {
    /// A GIF beside the page.
    Gif(String),
    /// An MP4 beside the page, and the GIF written with it.
    Mp4 {
        /// The MP4's file name.
        mp4: String,
        /// The GIF's.
        gif: String,
    },
}

/// The charts of a run's page, as SVG documents.
#[derive(Debug, Clone)]
pub struct RunCharts {
    /// Tracking error over time.
    pub error: String,
    /// Goal and end-effector paths from above.
    pub paths: String,
    /// Per joint: position and target over time, and actuator force against its limits.
    pub joints: Vec<[String; 2]>,
}

/// Everything a run's page shows.
#[derive(Debug)]
pub struct RunPage<'a> {
    /// What `summary.json` records.
    pub summary: &'a Summary,
    /// The animation, when rendered.
    pub animation: Option<Animation>,
    /// The charts.
    pub charts: RunCharts,
    /// Every parameter with its source.
    pub parameters: Vec<Parameter>,
    /// The model.
    pub model: ModelInfo,
    /// `GL_RENDERER` and `GL_VERSION`, when rendered.
    pub gl_renderer: Option<String>,
    /// The command line that reproduces the run.
    pub command_line: String,
}

fn mm(metres: f64) -> String {
    format!("{:.3} mm", metres * 1e3)
}

fn yes_no(v: bool) -> &'static str {
    if v {
        "yes"
    } else {
        "no"
    }
}

/// A run's page.
pub fn run_page(p: &RunPage<'_>) -> Markup {
    let s = p.summary;
    let m = &s.metrics;
    let par = &s.parameters;
    let title = format!("simrun: {} on {}", par.trajectory, par.model);
    let limit_ticks: Vec<String> = m
        .limit_ticks
        .iter()
        .filter(|l| l.velocity + l.acceleration > 0)
        .map(|l| {
            format!(
                "{} (speed {}, acceleration {})",
                l.joint, l.velocity, l.acceleration
            )
        })
        .collect();
    let body = html! {
        h1 { (title) }
        p.lead {
            (par.solver.name()) " steps, " (par.controller) " controller, "
            (format!("{:.2}", par.duration_s)) " s simulated at " (format!("{}", par.timestep_s * 1e3)) " ms a tick; "
            "final error " strong { (mm(m.final_error)) } "."
        }
        @match &p.animation {
            Some(Animation::Gif(gif)) => {
                figure.media {
                    img #animation src=(gif) alt="the run's animation" width=(par.width) height=(par.height);
                    figcaption { (s.frames) " frames at " (par.fps) " Hz of simulated time. " a href=(gif) { (gif) } }
                }
            }
            Some(Animation::Mp4 { mp4, gif }) => {
                figure.media {
                    video #animation src=(mp4) width=(par.width) height=(par.height) autoplay loop muted playsinline controls {}
                    figcaption {
                        (s.frames) " frames at " (par.fps) " Hz of simulated time. "
                        a href=(mp4) { (mp4) } " · " a href=(gif) { (gif) }
                    }
                }
            }
            None => p { "Not rendered (" code { "--no-render" } ")." }
        }
        p {
            "Beside this page: "
            @if p.animation.is_some() { a href="frames/" { "frames/" } " (one PNG per frame), " }
            a href="metrics.csv" { "metrics.csv" } " (one row per tick), "
            a href="summary.json" { "summary.json" } ", "
            a href="plot.png" { "plot.png" } "."
        }

        h2 { "Metrics" }
        div.scroll { table.kv {
            tr { td { "final error" } td { (mm(m.final_error)) } }
            tr { td { "RMS error after 1 s" } td { (mm(m.rms_error_after_1s)) } }
            tr { td { "max error after 1 s" } td { (mm(m.max_error_after_1s)) } }
            @if let Some(rot) = m.rms_rot_error_after_1s {
                tr { td { "RMS orientation error after 1 s" } td { (format!("{:.4} rad", rot)) } }
            }
            tr { td { "time to tol (" (mm(par.tol)) ")" } td {
                @match m.time_to_tol { Some(t) => (format!("{t:.3} s")), None => span.bad { "never" } }
            } }
            tr { td { "fraction of ticks within tol" } td { (format!("{:.1} %", m.fraction_within_tol * 100.0)) } }
            tr { td { "goal within reach" } td {
                (format!("{:?}", m.reach).to_lowercase())
                @if m.unreachable_distance > par.tol { " (the targets ended " (mm(m.unreachable_distance)) " off)" }
            } }
            tr { td { "joint range reached" } td { (yes_no(m.hit_joint_limit)) } }
            tr { td { "actuator force limit reached" } td { (yes_no(m.hit_force_limit)) } }
            tr { td { "speed/acceleration limits bound" } td {
                @if limit_ticks.is_empty() { "never" } @else { (limit_ticks.join("; ")) " ticks" }
            } }
            tr { td { "smallest manipulability" } td { (format!("{:.4}", m.min_manipulability)) } }
            tr { td { "ticks" } td { (m.ticks) } }
        } }

        h2 { "Tracking" }
        div.grid {
            figure { (PreEscaped(&p.charts.error)) figcaption { "Distance between goal and end effector, log scale." } }
            figure { (PreEscaped(&p.charts.paths)) figcaption { "Goal and end effector seen from above (equal scales); the dot is the start." } }
        }

        h2 { "Joints" }
        p.lead { "Each joint's position and servo target over time; its actuator's force against the force range (black lines)." }
        div.small {
            @for (chart, joint) in p.charts.joints.iter().zip(&p.model.joints) {
                figure { (PreEscaped(&chart[0])) figcaption { (joint.name) ": position and target" } }
                figure { (PreEscaped(&chart[1])) figcaption { (joint.name) ": actuator force" } }
            }
        }

        h2 { "Parameters" }
        div.scroll { table {
            tr { th { "parameter" } th { "value" } th { "from" } }
            @for row in &p.parameters {
                tr { td { (row.name) } td { (row.value) } td.src { (row.source.to_string()) } }
            }
        } }

        h2 { "Model" }
        div.scroll { table.kv {
            tr { td { "file" } td { (p.model.file) } }
            tr { td { "end effector" } td { (p.model.end_effector) } }
            tr { td { "start pose" } td { "from " (p.model.start_from) } }
        } }
        div.scroll { table {
            tr { th { "joint" } th { "kind" } th { "range" } th { "actuator" } th.num { "start" } }
            @for j in &p.model.joints {
                tr { td { (j.name) } td { (j.kind) } td { (j.range) } td { (j.actuator) } td.num { (format!("{:.4}", j.start)) } }
            }
        } }

        h2 { "Versions and timing" }
        div.scroll { table.kv {
            tr { td { "simrun" } td { (s.simrun_version) } }
            tr { td { "MuJoCo" } td { (s.mujoco_version) } }
            tr { td { "GL backend" } td { (par.gl.as_deref().unwrap_or("none (not rendered)")) } }
            @if let Some(r) = &p.gl_renderer { tr { td { "GL renderer" } td { (r) } } }
        } }
        (stage_table(&s.wall_time))

        h2 { "Reproduce" }
        pre { code { (p.command_line) } }
    };
    page(&title, body, None)
}

/// The wall time per stage.
fn stage_table(t: &StageTimes) -> Markup {
    let rows = [
        ("load and check the model", t.load_s),
        ("simulate", t.simulate_s),
        ("render (GL and read-back)", t.render_s),
        ("PNG frames (own thread)", t.png_s),
        ("GIF (own thread)", t.gif_s),
        ("MP4 (own thread)", t.mp4_s),
        ("the run, to this page", t.total_s),
    ];
    html! {
        div.scroll { table {
            tr { th { "stage" } th.num { "wall time" } }
            @for (name, s) in rows {
                tr { td { (name) } td.num { (format!("{s:.3} s")) } }
            }
        } }
    }
}

/// One solver's row of the comparison.
#[derive(Debug, Clone)]
pub struct CompareRow {
    /// `lm`, `gn` or `gd`.
    pub solver: &'static str,
    /// Within tolerance.
    pub converged: bool,
    /// Iterations taken.
    pub iterations: usize,
    /// Final position error (m).
    pub position_error: f64,
    /// Final orientation error (rad), for pose targets.
    pub rotation_error: Option<f64>,
    /// Mean wall time of one solve (s).
    pub time_s: f64,
    /// The solution (rad).
    pub qpos: Vec<f64>,
}

/// Everything `solve --compare`'s page shows.
#[derive(Debug)]
pub struct ComparePage<'a> {
    /// The goal position (m).
    pub goal: [f64; 3],
    /// The goal orientation (w, x, y, z), for pose targets.
    pub orientation: Option<[f64; 4]>,
    /// The common start (rad).
    pub start: Vec<f64>,
    /// One row per solver, in the figure's order.
    pub rows: &'a [CompareRow],
    /// Tolerance (m, rad).
    pub tol: f64,
    /// Iterations allowed.
    pub max_iters: usize,
    /// The model file.
    pub model: String,
    /// The end effector.
    pub end_effector: String,
    /// `GL_RENDERER`, `GL_VERSION`.
    pub gl_renderer: &'a str,
    /// Wall time per stage (s).
    pub times: [(&'static str, f64); 2],
    /// The command line that reproduces it.
    pub command_line: &'a str,
}

fn list(v: &[f64], decimals: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.decimals$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `solve --compare`'s page.
pub fn compare_page(p: &ComparePage<'_>) -> Markup {
    let title = "simrun: LM, GN and GD from one start";
    let body = html! {
        h1 { (title) }
        p.lead {
            "Goal (" (list(&p.goal, 3)) ") m"
            @if let Some(q) = p.orientation { ", orientation (" (list(&q, 4)) ")" }
            " for " (p.end_effector) ", from q = (" (list(&p.start, 3)) ") rad. "
            "One attempt each, no restarts, at most " (p.max_iters) " iterations, tol " (format!("{:e}", p.tol)) "."
        }
        figure.media {
            img #figure src="compare.png" alt="the start pose and each solver's result" width="1280" height="960";
            figcaption { "The start and each solver's result, the goal marked. " a href="compare.png" { "compare.png" } " · " a href="compare.json" { "compare.json" } }
        }
        h2 { "Results" }
        div.scroll { table #results {
            tr { th { "solver" } th { "converged" } th.num { "iterations" } th.num { "position error" }
                 @if p.orientation.is_some() { th.num { "rotation error" } }
                 th.num { "time" } }
            @for r in p.rows {
                tr {
                    td { (r.solver) }
                    td { @if r.converged { span.good { "yes" } } @else { span.bad { "no" } } }
                    td.num { (r.iterations) }
                    td.num { (format!("{:.2e} m", r.position_error)) }
                    @if p.orientation.is_some() { td.num { (r.rotation_error.map_or("-".into(), |e| format!("{e:.2e} rad"))) } }
                    td.num { (format!("{:.3} ms", r.time_s * 1e3)) }
                }
            }
        } }
        h2 { "Solutions" }
        div.scroll { table {
            tr { th { "solver" } th { "q (rad)" } }
            @for r in p.rows { tr { td { (r.solver) } td { (list(&r.qpos, 4)) } } }
        } }
        h2 { "Model, versions and timing" }
        div.scroll { table.kv {
            tr { td { "model" } td { (p.model) } }
            tr { td { "end effector" } td { (p.end_effector) } }
            tr { td { "simrun" } td { (env!("CARGO_PKG_VERSION")) } }
            tr { td { "MuJoCo" } td { (crate::mj::version_text(crate::mj::library_version())) } }
            tr { td { "GL renderer" } td { (p.gl_renderer) } }
            @for (stage, s) in p.times { tr { td { (stage) } td { (format!("{s:.3} s")) } } }
        } }
        h2 { "Reproduce" }
        pre { code { (p.command_line) } }
    };
    page(title, body, None)
}

/// A sweep cell as its page's table shows it.
#[derive(Debug, Clone)]
pub struct SweepRow {
    /// The cell's index in the grid.
    pub index: usize,
    /// Its value of each column parameter, as text.
    pub params: Vec<String>,
    /// Its figures, in [`SWEEP_FIGURES`] order: `None` where undefined (never reached,
    /// unstable).
    pub figures: [Option<f64>; 6],
    /// A joint range or force limit was reached.
    pub limits: bool,
    /// The cell's own report, relative to the sweep's page, when it was rendered.
    pub report: Option<String>,
    /// Why it failed, when it did.
    pub error: Option<String>,
}

/// The figures of a sweep's table: header and decimals.
pub const SWEEP_FIGURES: [(&str, usize); 6] = [
    ("final error (mm)", 3),
    ("RMS after 1 s (mm)", 3),
    ("max after 1 s (mm)", 3),
    ("time to tol (s)", 3),
    ("within tol (%)", 1),
    ("wall (s)", 3),
];

/// A sweep's heatmap of one metric.
#[derive(Debug, Clone)]
pub struct SweepHeatmap {
    /// The metric's title.
    pub title: &'static str,
    /// The SVG document.
    pub svg: String,
    /// The best cell over the whole grid, as text.
    pub best: String,
}

/// Everything a sweep's page shows.
#[derive(Debug)]
pub struct SweepPage<'a> {
    /// The arm: model and end effector.
    pub arm: String,
    /// Each swept parameter with more than one value: its flag and values.
    pub swept: Vec<(String, String)>,
    /// The parameters that have a column in the table.
    pub columns: Vec<String>,
    /// The cells, in grid order.
    pub rows: &'a [SweepRow],
    /// One per metric.
    pub heatmaps: Vec<SweepHeatmap>,
    /// `contact-sheet.gif`, when it was made.
    pub contact_sheet: Option<String>,
}

/// Sorts a `table.sortable` by the column whose header is clicked (or activated with the
/// keyboard): by each cell's `data-v` when it has one, else its text; numbers before text;
/// a second click reverses.
const SORT_SCRIPT: &str = r#"
document.querySelectorAll("table.sortable").forEach(function (table) {
  var body = table.tBodies[0];
  var heads = table.tHead.rows[0].cells;
  Array.prototype.forEach.call(heads, function (th, col) {
    th.tabIndex = 0;
    function key(row) {
      var cell = row.cells[col];
      var text = cell.hasAttribute("data-v") ? cell.getAttribute("data-v") : cell.textContent;
      var n = parseFloat(text);
      return isNaN(n) ? text : n;
    }
    function sort() {
      var dir = th.getAttribute("aria-sort") === "ascending" ? -1 : 1;
      Array.prototype.forEach.call(heads, function (h) { h.removeAttribute("aria-sort"); });
      th.setAttribute("aria-sort", dir > 0 ? "ascending" : "descending");
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = key(a), y = key(b);
        var xn = typeof x === "number", yn = typeof y === "number";
        if (xn && yn) return (x - y) * dir;
        if (xn !== yn) return xn ? -1 : 1;
        return String(x).localeCompare(String(y)) * dir;
      });
      var fragment = document.createDocumentFragment();
      rows.forEach(function (r) { fragment.appendChild(r); });
      body.appendChild(fragment);
    }
    th.addEventListener("click", sort);
    th.addEventListener("keydown", function (e) {
      if (e.key === "Enter" || e.key === " ") { e.preventDefault(); sort(); }
    });
  });
});
"#;

/// A sweep's page.
pub fn sweep_page(p: &SweepPage<'_>) -> Markup {
    let failed: Vec<&SweepRow> = p.rows.iter().filter(|r| r.error.is_some()).collect();
    let title = format!("simrun sweep: {} cells", p.rows.len());
    let body = html! {
        h1 { (title) }
        p.lead {
            (p.arm) ". "
            @for (i, (flag, values)) in p.swept.iter().enumerate() {
                @if i > 0 { "; " }
                code { (flag) } " " (values)
            }
            "."
        }
        p {
            "Beside this page: " a href="sweep.csv" { "sweep.csv" } ", " a href="sweep.json" { "sweep.json" } ", "
            a href="grid.json" { "grid.json" } ", and each heatmap as a PNG (" code { "heatmap-*.png" } ")."
        }
        @if let Some(sheet) = &p.contact_sheet {
            h2 { "Contact sheet" }
            figure.media {
                img #animation src=(sheet) alt="every cell's animation, tiled";
                figcaption { "Every cell, labelled with its parameters. " a href=(sheet) { (sheet) } }
            }
        }
        h2 { "Heatmaps" }
        p.lead { "Damping across, step size up; one panel per combination of the other parameters. The outlined cell is the best of its panel; grey cells have no value." }
        div.grid.defer {
            @for h in &p.heatmaps {
                figure { (PreEscaped(&h.svg)) figcaption { (h.title) ": best " (h.best) } }
            }
        }
        @if !failed.is_empty() {
            h2 { "Failed cells" }
            ul #failed {
                @for r in &failed {
                    li { "cell " (r.index) " (" (r.params.join(", ")) "): " (r.error.as_deref().unwrap_or("")) }
                }
            }
        }
        h2 { "Cells" }
        p.lead { "Click a column's header to sort by it; click again to reverse." }
        div.scroll.defer { table.sortable #cells {
            thead { tr {
                th.num { "cell" }
                @for c in &p.columns { th { (c) } }
                @for (name, _) in SWEEP_FIGURES { th.num { (name) } }
                th { "limit hit" }
                th { "report" }
            } }
            tbody {
                @for r in p.rows {
                    tr {
                        td.num { (r.index) }
                        @for v in &r.params { td { (v) } }
                        @for (v, (_, decimals)) in r.figures.iter().zip(SWEEP_FIGURES) {
                            @match v {
                                Some(v) => td.num data-v=(v) { (format!("{v:.decimals$}")) },
                                None => td.num data-v="" { @if r.error.is_some() { "failed" } @else { "never" } },
                            }
                        }
                        td { (yes_no(r.limits)) }
                        td { @if let Some(link) = &r.report { a href=(link) { "report" } } }
                    }
                }
            }
        } }
    };
    page(&title, body, Some(SORT_SCRIPT))
}

/// `text` quoted for a POSIX shell when it needs quoting.
pub fn shell_quote(text: &str) -> String {
    let plain = !text.is_empty()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./,:=+@%".contains(c));
    if plain {
        text.to_string()
    } else {
        format!("'{}'", text.replace('\'', r"'\''"))
    }
}

/// The command line `args` as one shell line, with `MUJOCO_GL` set in front when it was set.
pub fn command_line(args: &[String], mujoco_gl: Option<&str>) -> String {
    let mut words: Vec<String> = Vec::new();
    if let Some(gl) = mujoco_gl {
        words.push(format!("MUJOCO_GL={}", shell_quote(gl)));
    }
    words.extend(args.iter().map(|a| shell_quote(a)));
    words.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting_keeps_plain_words_and_quotes_the_rest() {
        assert_eq!(shell_quote("--goal"), "--goal");
        assert_eq!(shell_quote("0.4,-0.1,0.5"), "0.4,-0.1,0.5");
        assert_eq!(shell_quote("my model.xml"), "'my model.xml'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(
            command_line(
                &["simrun".into(), "--traj".into(), "a b".into()],
                Some("osmesa")
            ),
            "MUJOCO_GL=osmesa simrun --traj 'a b'"
        );
    }
}
