//! The run's page: the animation, metrics, tracking and joint charts, parameters with their
//! sources, the model, versions, stage times and the reproducing command line.

use maud::{html, Markup, PreEscaped};

use super::{angle, mm, page, yes_no};
use crate::output::summary::{StageTimes, Summary};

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
    /// The nearest pair's distance over time, where the run measured it.
    pub clearance: Option<String>,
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

/// A run's page.
pub fn run_page(p: &RunPage<'_>) -> Markup {
    let s = p.summary;
    let m = &s.metrics;
    let par = &s.parameters;
    let title = format!("simrun: {} on {}", par.trajectory, par.model);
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
        @if !s.tasks.is_empty() { p { "Of the worst task at each tick; each task's own are below." } }
        (metrics_table(s))
        @if !s.tasks.is_empty() { (tasks_table(&s.tasks)) }

        h2 { "Tracking" }
        div.grid {
            figure { (PreEscaped(&p.charts.error)) figcaption { "Distance between goal and end effector, log scale." } }
            figure { (PreEscaped(&p.charts.paths)) figcaption { "Goal and end effector seen from above (equal scales); the dot is the start." } }
        }

        @if let Some(collision) = &par.collision {
            h2 { "Collisions" }
            @match &p.charts.clearance {
                Some(chart) => div.grid {
                    figure { (PreEscaped(chart)) figcaption { "Distance of the arm's nearest pair of geoms at the joint targets; gaps where none was within 5 cm of the margin." } }
                    (pairs_table(m))
                },
                None => p {
                    (m.collision_pairs) " pairs of geoms watched; none came within 5 cm of the "
                    (format!("{} mm", collision.margin * 1e3)) " margin."
                },
            }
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
        (model_tables(&p.model))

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

/// The pairs that came nearest, the one that held the arm at the end and the start pose's
/// overlaps.
fn pairs_table(m: &crate::sim::Metrics) -> Markup {
    let row = |what: &str, p: &crate::world::PairReport| {
        html! {
            tr {
                td { (what) }
                td { (p.geoms[0]) " (" (p.bodies[0]) ")" }
                td { (p.geoms[1]) " (" (p.bodies[1]) ")" }
                td.num { (format!("{:.2} mm", p.distance * 1e3)) }
                td.num { (format!("{:.3} s", p.t)) }
            }
        }
    };
    html! {
        div.scroll { table {
            tr { th { "" } th { "arm's geom" } th { "other geom" } th { "distance" } th { "at" } }
            @for p in &m.closest_pairs { (row("near", p)) }
            @if let Some(p) = &m.blocked_by { (row("blocked by", p)) }
            @for p in &m.start_overlaps { (row("overlap at start (left alone)", p)) }
            @for p in &m.start_inside_margin { (row("inside the margin at start (kept nearly as far apart)", p)) }
        } }
    }
}

/// Each task's own figures, in a run of several.
fn tasks_table(tasks: &[crate::sim::TaskMetrics]) -> Markup {
    html! {
        h3 { "Tasks" }
        div.scroll { table {
            tr { th { "task" } th { "end effector" } th { "status" } th { "final error" } th { "RMS after 1 s" } th { "max after 1 s" } }
            @for t in tasks {
                tr {
                    td { (t.name) }
                    td { (t.end_effector) }
                    td { (t.metrics.status.name()) }
                    td.num { (mm(t.metrics.final_error)) }
                    td.num { (after_1s(t.metrics.rms_error_after_1s)) }
                    td.num { (after_1s(t.metrics.max_error_after_1s)) }
                }
            }
        } }
    }
}

/// The metrics as a table.
fn metrics_table(s: &Summary) -> Markup {
    let (m, par) = (&s.metrics, &s.parameters);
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
    html! {
        div.scroll { table.kv {
            tr { td { "approach" } td { (approach(&m.approach)) } }
            tr { td { "final error" } td { (mm(m.final_error)) } }
            tr { td { "RMS error after 1 s" } td { (after_1s(m.rms_error_after_1s)) } }
            tr { td { "max error after 1 s" } td { (after_1s(m.max_error_after_1s)) } }
            @if m.blocked_s > 0.0 {
                tr { td { "RMS error after 1 s where no pair held the arm back" } td {
                    (after_1s(m.rms_error_clear_after_1s))
                } }
                tr { td { "time a pair held the arm back" } td {
                    (format!("{:.2} s", m.blocked_s))
                    @for b in &m.blocked_time {
                        br; (format!("{} of {} and {} of {}: {:.2} s from t = {:.2} s",
                            b.geoms[0], b.bodies[0], b.geoms[1], b.bodies[1], b.seconds, b.from_t))
                    }
                } }
            }
            @for note in &m.notes { tr { td { "note" } td { (note) } } }
            @if let Some(rot) = m.rms_rot_error_after_1s {
                tr { td { "RMS orientation error after 1 s" } td { (angle(rot)) } }
            }
            tr { td { "time to tol (" (mm(par.tol)) @if let Some(r) = par.rot_tol { ", " (angle(r)) } ")" } td {
                @match m.time_to_tol { Some(t) => (format!("{t:.3} s")), None => span.bad { "never" } }
            } }
            tr { td { "fraction of ticks within tol" } td { (format!("{:.1} %", m.fraction_within_tol * 100.0)) } }
            tr { td { "status" } td {
                (m.status.name())
                @if let Some(by) = &m.held_back_by { " by " (by) }
                @if let Some(why) = &m.unreachable_because { ": " (why) }
            } }
            tr { td { "joint range reached" } td { (yes_no(m.hit_joint_limit)) } }
            tr { td { "actuator force limit reached" } td { (yes_no(m.hit_force_limit)) } }
            tr { td { "speed/acceleration limits bound" } td {
                @if limit_ticks.is_empty() { "never" } @else { (limit_ticks.join("; ")) " ticks" }
            } }
            tr { td { "largest measured joint speed (limit on the targets)" } td {
                (measured(&m.measured_max_joint_vel, &par.max_joint_vel))
            } }
            tr { td { "largest measured joint acceleration (limit on the targets)" } td {
                (measured(&m.measured_max_joint_acc, &par.max_joint_acc))
            } }
            tr { td { "smallest manipulability" } td { (format!("{:.4}", m.min_manipulability)) } }
            tr { td { "ticks" } td { (m.ticks) } }
        } }
    }
}

/// How the run got onto its path, in a sentence, and the plans made during it.
fn approach(plan: &crate::sim::PlanReport) -> String {
    let mut text = onto_path(plan);
    if let Some(first) = plan.replans.first() {
        let found = plan.replans.iter().filter(|r| r.detour.is_some()).count();
        let times: Vec<String> = (plan.replans.iter())
            .map(|r| format!("{:.2}", r.at_s))
            .collect();
        text += &format!(
            "; held at the margin during the run, the rest of the path was planned again {} time{} from where the arm was (at t = {} s; first held by {} and {}), {} of them finding a way clear",
            plan.replans.len(),
            if plan.replans.len() == 1 { "" } else { "s" },
            times.join(", "),
            first.held_by[0],
            first.held_by[1],
            found
        );
    }
    text
}

/// How the run got onto its path, in a sentence.
fn onto_path(plan: &crate::sim::PlanReport) -> String {
    use crate::sim::ApproachMode;
    match (plan.mode, &plan.branch_start, plan.branch_found) {
        (ApproachMode::Direct, _, _) => "none (--approach direct): tracked from the start pose".into(),
        (_, Some(q), _) => format!(
            "{:.3} s joint-space move{} to the branch from ({}), then the path; the figures below count from its end",
            plan.duration_s,
            if plan.via { " through a via configuration" } else { "" },
            crate::branch::format_q(q)
        ),
        (_, None, true) => "none needed: the local step's branch stays inside the ranges and clear along the whole path".into(),
        (_, None, false) if plan.detour.is_some() => {
            let d = plan.detour.as_ref().expect("matched");
            format!(
                "no branch keeps clear along the whole path ({} start solutions): a detour around what is in the way, planned in {:.2} s, leaves the path by up to {:.1} mm for {:.2} s{}; tracked from the start pose",
                plan.solutions,
                d.plan_s,
                d.max_deviation * 1e3,
                d.off_path_s,
                match (d.off_path_from, d.off_path_until) {
                    (Some(a), Some(b)) => format!(" (between t = {a:.2} and {b:.2} s)"),
                    _ => String::new(),
                }
            )
        }
        (_, None, false) => format!(
            "no branch stays inside the ranges and clear along the whole path ({} start solutions); tracked from the start pose",
            plan.solutions
        ),
    }
}

/// The model: file, end effector, start pose, and a row per joint.
fn model_tables(model: &ModelInfo) -> Markup {
    html! {
        div.scroll { table.kv {
            tr { td { "file" } td { (model.file) } }
            tr { td { "end effector" } td { (model.end_effector) } }
            tr { td { "start pose" } td { "from " (model.start_from) } }
        } }
        div.scroll { table {
            tr { th { "joint" } th { "kind" } th { "range" } th { "actuator" } th.num { "start" } }
            @for j in &model.joints {
                tr { td { (j.name) } td { (j.kind) } td { (j.range) } td { (j.actuator) } td.num { (format!("{:.4}", j.start)) } }
            }
        } }
    }
}

/// The wall time per stage.
fn stage_table(t: &StageTimes) -> Markup {
    let mut rows = vec![
        ("load and check the model".to_string(), t.load_s),
        ("simulate".to_string(), t.simulate_s),
        ("render (GL and read-back)".to_string(), t.render_s),
    ];
    for (key, s) in &t.outputs {
        let format = key.trim_end_matches("_s").to_uppercase();
        rows.push((format!("{format} (own thread)"), *s));
    }
    rows.push(("the run, to this page".to_string(), t.total_s));
    html! {
        div.scroll { table {
            tr { th { "stage" } th.num { "wall time" } }
            @for (name, s) in rows {
                tr { td { (name) } td.num { (format!("{s:.3} s")) } }
            }
        } }
    }
}

/// Per joint, the measured maximum beside the limit on the targets: `0.226 (0.2)`.
fn measured(values: &[f64], limits: &[f64]) -> String {
    values
        .iter()
        .zip(limits)
        .map(|(v, l)| format!("{v:.3} ({l:.3})"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A figure over the ticks after 1 s, or why there is none.
fn after_1s(metres: Option<f64>) -> String {
    metres.map_or("none (the run is shorter than 1 s)".into(), mm)
}
