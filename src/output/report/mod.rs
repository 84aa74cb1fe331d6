//! `report.html`: one self-contained page per run, per `solve --compare` and per sweep.
//!
//! A page needs nothing but itself and the files beside it: its style and script are inline,
//! its charts are inline SVG (drawn by plotters), and the animation, frames and data files it
//! shows or links are named relatively, so it works opened from disk or from a CI artifact
//! store, offline. Pages are laid out for any width down to a phone's 390 px: text wraps,
//! pictures scale to their box, wide tables scroll inside their own box.

mod compare;
mod run;
mod sweep;

use maud::{html, Markup, PreEscaped, DOCTYPE};

pub use compare::{compare_page, ComparePage, CompareRow};
pub use run::{run_page, Animation, JointRow, ModelInfo, Parameter, RunCharts, RunPage, Source};
pub use sweep::{sweep_page, SweepHeatmap, SweepPage, SweepRow};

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

fn mm(metres: f64) -> String {
    format!("{:.3} mm", metres * 1e3)
}

/// An angle in a unit that shows its value: rad, mrad or µrad.
fn angle(rad: f64) -> String {
    match rad.abs() {
        a if a >= 0.1 || a == 0.0 => format!("{rad:.4} rad"),
        a if a >= 1e-4 => format!("{:.3} mrad", rad * 1e3),
        _ => format!("{:.3} µrad", rad * 1e6),
    }
}

fn yes_no(v: bool) -> &'static str {
    if v {
        "yes"
    } else {
        "no"
    }
}

fn list(v: &[f64], decimals: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.decimals$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `text` quoted for a POSIX shell when it needs quoting.
pub(crate) fn shell_quote(text: &str) -> String {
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
pub(crate) fn command_line(args: &[String], mujoco_gl: Option<&str>) -> String {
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

    /// A small angle is shown in a unit that shows it (an orientation RMS
    /// of 1.1e-5 rad read "0.0000 rad").
    #[test]
    fn angles_are_shown_in_a_unit_that_shows_them() {
        assert_eq!(angle(1.1e-5), "11.000 µrad");
        assert_eq!(angle(2.5e-3), "2.500 mrad");
        assert_eq!(angle(0.5), "0.5000 rad");
        assert_eq!(angle(0.0), "0.0000 rad");
    }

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
