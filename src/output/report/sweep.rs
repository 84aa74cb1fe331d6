//! The sweep's page: a heatmap per metric, the contact sheet, failed cells and the sortable
//! table of cells.

use maud::{html, Markup, PreEscaped};

use super::{page, yes_no};

/// A sweep cell as its page's table shows it.
#[derive(Debug, Clone)]
pub struct SweepRow {
    /// The cell's index in the grid.
    pub index: usize,
    /// Its value of each column parameter, as text.
    pub params: Vec<String>,
    /// Its figures, in `SWEEP_FIGURES` order: `None` where undefined (never reached,
    /// unstable).
    pub figures: [Option<f64>; 6],
    /// A joint range or force limit was reached.
    pub limits: bool,
    /// Its status (`reached`, `held_back`, …; empty for a cell of an earlier results file)
    /// and what held or blocked it.
    pub status: (String, Option<String>),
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
        p.lead { "Click a column's header to sort by it; click again to reverse. The best cell of each trajectory is the one of lowest RMS error after 1 s over every finite cell, whatever its status." }
        div.scroll.defer { table.sortable #cells {
            thead { tr {
                th.num { "cell" }
                @for c in &p.columns { th { (c) } }
                @for (name, _) in SWEEP_FIGURES { th.num { (name) } }
                th { "limit hit" }
                th { "status" }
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
                        td title=(r.status.1.as_deref().unwrap_or("")) {
                            (r.status.0)
                            @if let Some(by) = &r.status.1 { " by " (by) }
                        }
                        td { @if let Some(link) = &r.report { a href=(link) { "report" } } }
                    }
                }
            }
        } }
    };
    page(&title, body, Some(SORT_SCRIPT))
}
