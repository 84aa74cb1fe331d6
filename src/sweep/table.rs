//! The table a sweep prints: one line per cell, the best cell of each trajectory marked.

use super::grid::Cell;
use super::params::{Value, PARAMS};
use super::results::{best_per_trajectory, Row};

/// Of the parameters without a column of their own, those whose values differ between `rows`
/// (indices into [`PARAMS`]).
pub(crate) fn varying_extras(rows: &[Row]) -> Vec<usize> {
    (0..PARAMS.len())
        .filter(|&i| !PARAMS[i].column)
        .filter(|&i| {
            let mut values = rows.iter().map(|r| &r.cell.values[i]);
            let first = values.next();
            values.any(|v| Some(v) != first)
        })
        .collect()
}

/// `name=value` of each of `extras` for `cell`.
pub(crate) fn extras_of(cell: &Cell, extras: &[usize]) -> Vec<String> {
    extras.iter().map(|&i| cell.label_of(i)).collect()
}

/// The table printed at the end of a sweep, best cell of each trajectory marked with `*`.
/// Parameters without a column of their own are listed last when they vary between rows.
pub fn table(rows: &[Row]) -> String {
    let best = best_per_trajectory(rows);
    let extras = varying_extras(rows);
    let shown = |cell: &Cell, name: &str| match cell.value(name) {
        Value::Absent => "-".to_string(),
        v => v.to_string(),
    };
    let mut out = format!(
        "  {:<8} {:<8} {:<6} {:>8} {:>6} {:>12} {:>12} {:>10} {:>8} {:>7} {:<11} {}\n",
        "traj",
        "control",
        "solver",
        "damping",
        "step",
        "final (mm)",
        "RMS>1s (mm)",
        "reach (s)",
        "in tol",
        "limits",
        "status",
        if extras.is_empty() { "" } else { "other" }
    );
    for r in rows {
        let mark = if best.get(r.cell.traj()).is_some_and(|b| std::ptr::eq(*b, r)) {
            "*"
        } else {
            " "
        };
        let limits = match (r.hit_joint_limit, r.hit_force_limit) {
            (false, false) => "-",
            (true, false) => "joint",
            (false, true) => "force",
            (true, true) => "both",
        };
        out += &format!(
            "{mark} {:<8} {:<8} {:<6} {:>8} {:>6} {:>12} {:>12} {:>10} {:>7.0}% {:>7} {:<11} {}\n",
            r.cell.traj(),
            shown(&r.cell, "controller"),
            shown(&r.cell, "solver"),
            shown(&r.cell, "damping"),
            shown(&r.cell, "step-size"),
            if r.finite {
                format!("{:.2}", r.final_error * 1e3)
            } else {
                "unstable".into()
            },
            if r.finite && r.rms_error_after_1s.is_finite() {
                format!("{:.2}", r.rms_error_after_1s * 1e3)
            } else {
                "-".into()
            },
            r.time_to_tol.map_or("never".into(), |t| format!("{t:.3}")),
            r.fraction_within_tol * 100.0,
            limits,
            if r.status.is_empty() { "-" } else { &r.status },
            extras_of(&r.cell, &extras).join(" ")
        );
    }
    out
}
