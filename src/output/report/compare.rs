//! The `solve --compare` page: the figure, the table of solvers and how to repeat it.

use maud::{html, Markup};

use super::{list, page};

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
