//! `report.html` of a campaign: one self-contained page (no scripts, no network; the plots are
//! inline SVG) with the statistics, histograms of the touchdown figures, the success rate
//! against each input, and the failed runs with the command that replays each.
//!
//! The page is made from the runs table and the statistics alone (no times, no paths), so a
//! merged campaign's report is the same bytes as the unsharded one's.

use std::fmt::Write as _;

use anyhow::Context;
use serde_json::Value;

use deckland_sim::campaign::CampaignTable;

/// What the report says of the campaign.
pub struct ReportMeta<'a> {
    pub campaign: &'a str,
    pub description: &'a str,
    pub scenario: &'a str,
    pub seed: u64,
    pub runs_planned: usize,
    pub shard: Option<&'a str>,
    pub complete: bool,
    /// (key, distribution) of each input.
    pub inputs: Vec<(&'a str, &'a str)>,
}

/// The figures: (statistics name, label, unit, the columns to take them from).
const FIGURES: [(&str, &str, &str, [&str; 2]); 4] = [
    (
        "vertical_speed_mps",
        "Vertical speed at contact",
        "m/s",
        ["contact_vertical_speed_mps", "touchdown_vertical_speed_mps"],
    ),
    (
        "horizontal_speed_mps",
        "Horizontal speed at contact",
        "m/s",
        [
            "contact_horizontal_speed_mps",
            "touchdown_horizontal_speed_mps",
        ],
    ),
    (
        "lateral_error_m",
        "Distance from the pad centre",
        "m",
        ["contact_lateral_error_m", "touchdown_lateral_error_m"],
    ),
    (
        "time_to_land_s",
        "Time to the cut",
        "s",
        ["touchdown_time_s", "touchdown_time_s"],
    ),
];

/// Most failed runs listed (the rest are in runs.csv).
const MAX_FAILED_LISTED: usize = 200;

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number to `digits` decimals, or to 3 significant digits when it is smaller than that
/// shows.
fn fmt(v: &Value, digits: usize) -> String {
    v.as_f64().map_or_else(
        || "–".to_string(),
        |v| {
            if v != 0.0 && v.abs() < 10f64.powi(-(digits as i32 - 1)) {
                format!("{v:.2e}")
            } else {
                format!("{v:.digits$}")
            }
        },
    )
}

fn percent(v: &Value) -> String {
    v.as_f64()
        .map_or_else(|| "–".to_string(), |v| format!("{:.2} %", 100.0 * v))
}

fn interval(v: &Value) -> String {
    match v.as_array().map(|a| (a.first(), a.get(1))) {
        Some((Some(lo), Some(hi))) => format!("{} – {}", percent(lo), percent(hi)),
        _ => "–".to_string(),
    }
}

/// The page.
pub fn report_html(
    meta: ReportMeta<'_>,
    table: &CampaignTable,
    stats_text: &str,
) -> anyhow::Result<String> {
    let stats: Value = serde_json::from_str(stats_text).context("reading back the statistics")?;
    let mut page = String::new();
    let title = format!("deckland campaign: {}", meta.campaign);
    let _ = write!(
        page,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\n<style>{}</style></head><body>\n",
        escape(&title),
        STYLE
    );
    let _ = writeln!(page, "<h1>{}</h1>", escape(&title));
    let _ = writeln!(page, "<p class=\"lead\">{}</p>", escape(meta.description));
    let status = if meta.complete {
        "complete".to_string()
    } else {
        format!(
            "<b class=\"bad\">incomplete</b>: {} of {} runs",
            table.rows.len(),
            meta.runs_planned
        )
    };
    let _ = writeln!(
        page,
        "<p>Base scenario <code>{}</code> · campaign seed {} · {} runs planned{} · {}</p>",
        escape(meta.scenario),
        meta.seed,
        meta.runs_planned,
        meta.shard
            .map_or_else(String::new, |s| format!(" · shard {}", escape(s))),
        status
    );

    // The headline and the outcomes.
    let _ = writeln!(page, "<h2>Success</h2>\n<table class=\"stats\">");
    let _ = writeln!(
        page,
        "<tr><th>runs</th><td>{}</td></tr><tr><th>landed</th><td>{}</td></tr>\
         <tr><th>success rate</th><td><b>{}</b></td></tr><tr><th>95 % Wilson interval</th><td>{}</td></tr>",
        stats["runs"],
        stats["landed"],
        percent(&stats["success_rate"]),
        interval(&stats["success_interval_95"])
    );
    if let Some(outcomes) = stats["outcomes"].as_object() {
        for (name, count) in outcomes {
            let _ = writeln!(
                page,
                "<tr><th>outcome <code>{}</code></th><td>{count}</td></tr>",
                escape(name)
            );
        }
    }
    let _ = writeln!(page, "</table>");

    // The figures.
    let _ = writeln!(
        page,
        "<h2>Touchdown figures</h2>\n<p>At the landing gear's first contact (at the cut for a \
         run without contact), over the runs that have them.</p>\n<table class=\"grid\"><tr><th></th><th>runs</th><th>p50</th><th>p95</th><th>p99</th><th>max</th></tr>"
    );
    for (name, label, unit, _) in FIGURES {
        let f = &stats["figures"][name];
        let _ = writeln!(
            page,
            "<tr><th>{label} ({unit})</th><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            f["samples"],
            fmt(&f["p50"], 3),
            fmt(&f["p95"], 3),
            fmt(&f["p99"], 3),
            fmt(&f["max"], 3)
        );
    }
    let _ = writeln!(page, "</table>\n<div class=\"plots\">");
    for (_, label, unit, columns) in FIGURES {
        let values: Vec<(f64, bool)> = (0..table.rows.len())
            .filter_map(|r| {
                let v = columns
                    .iter()
                    .find_map(|c| table.cell(r, c))?
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())?;
                Some((v, table.cell(r, "landed") == Some("true")))
            })
            .collect();
        page.push_str(&histogram_svg(&format!("{label} ({unit})"), &values));
    }
    let _ = writeln!(page, "</div>");

    // Split by choice inputs.
    if let Some(by_input) = stats["by_input"].as_object()
        && !by_input.is_empty()
    {
        let _ = writeln!(page, "<h2>By input</h2>");
        for (key, groups) in by_input {
            let _ = writeln!(
                page,
                "<h3><code>{}</code></h3>\n<table class=\"grid\"><tr><th>value</th><th>runs</th><th>landed</th><th>success</th><th>95 % interval</th><th>vertical speed p95 (m/s)</th><th>lateral error p95 (m)</th></tr>",
                escape(key)
            );
            for (value, g) in groups.as_object().into_iter().flatten() {
                let _ = writeln!(
                    page,
                    "<tr><th><code>{}</code></th><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    escape(value),
                    g["runs"],
                    g["landed"],
                    percent(&g["success_rate"]),
                    interval(&g["success_interval_95"]),
                    fmt(&g["figures"]["vertical_speed_mps"]["p95"], 3),
                    fmt(&g["figures"]["lateral_error_m"]["p95"], 3)
                );
            }
            let _ = writeln!(page, "</table>");
        }
    }

    // Success against each input.
    if !meta.inputs.is_empty() {
        let _ = writeln!(
            page,
            "<h2>Success rate against each input</h2>\n<p>Binned; each bar's label is the runs in \
             it. The dashed line is the overall rate.</p>\n<div class=\"plots\">"
        );
        let overall = stats["success_rate"].as_f64();
        for (key, distribution) in &meta.inputs {
            let points: Vec<(String, bool)> = (0..table.rows.len())
                .map(|r| {
                    (
                        table.cell(r, key).unwrap_or("").to_string(),
                        table.cell(r, "landed") == Some("true"),
                    )
                })
                .collect();
            page.push_str(&success_svg(key, distribution, &points, overall));
        }
        let _ = writeln!(page, "</div>");
    }

    // The failed runs.
    let failed: Vec<usize> = (0..table.rows.len())
        .filter(|&r| table.cell(r, "landed") != Some("true"))
        .collect();
    let _ = writeln!(page, "<h2>Failed runs ({})</h2>", failed.len());
    if failed.is_empty() {
        let _ = writeln!(page, "<p>None.</p>");
    } else {
        let _ = writeln!(
            page,
            "<p>Replay one with the command beside it (for a campaign of your own, its file's \
             path in place of the name); it writes the run's summary, trajectory and plots.{}</p>",
            if failed.len() > MAX_FAILED_LISTED {
                format!(" The first {MAX_FAILED_LISTED} are listed; runs.csv has them all.")
            } else {
                String::new()
            }
        );
        let _ = write!(page, "<table class=\"grid failed\"><tr><th>run</th>");
        for (key, _) in &meta.inputs {
            let _ = write!(page, "<th><code>{}</code></th>", escape(key));
        }
        let _ = writeln!(page, "<th>outcome</th><th>replay</th></tr>");
        for &r in failed.iter().take(MAX_FAILED_LISTED) {
            let run = table.cell(r, "run").unwrap_or("?");
            let _ = write!(page, "<tr><td>{}</td>", escape(run));
            for (key, _) in &meta.inputs {
                let _ = write!(
                    page,
                    "<td>{}</td>",
                    escape(&short_value(table.cell(r, key).unwrap_or("")))
                );
            }
            let outcome = table.cell(r, "outcome").unwrap_or("?");
            let error = table.cell(r, "error").unwrap_or("");
            let _ = writeln!(
                page,
                "<td><code>{}</code>{}</td><td><code>deckland campaign replay {} --seed {} --run {}</code></td></tr>",
                escape(outcome),
                if error.is_empty() {
                    String::new()
                } else {
                    format!("<br><small>{}</small>", escape(error))
                },
                escape(meta.campaign),
                meta.seed,
                escape(run)
            );
        }
        let _ = writeln!(page, "</table>");
    }
    let _ = writeln!(
        page,
        "<p class=\"foot\">Written by deckland from runs.csv and stats.json.</p>\n</body></html>"
    );
    Ok(page)
}

/// A number with a few digits, other values as they are.
fn short_value(text: &str) -> String {
    match text.parse::<f64>() {
        Ok(v) if text.contains('.') => format!("{v:.3}"),
        _ => text.to_string(),
    }
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:1100px;color:#222;padding:0 1em}\
h1{font-size:1.6em}h2{margin-top:1.6em;border-bottom:1px solid #ddd}.lead{color:#555}\
table{border-collapse:collapse;margin:0.5em 0}th,td{padding:0.25em 0.7em;text-align:right;border-bottom:1px solid #eee}\
th{text-align:left;font-weight:600}table.stats td{text-align:left}\
.failed td{font-size:0.9em}.plots{display:flex;flex-wrap:wrap;gap:1em}.bad{color:#b00}\
code{font-size:0.92em}.foot{color:#888;font-size:0.85em;margin-top:2em}";

const W: f64 = 520.0;
const H: f64 = 240.0;
const LEFT: f64 = 48.0;
const BOTTOM: f64 = 36.0;
const TOP: f64 = 28.0;

/// A histogram of `values` (landed runs in blue, the others in red, stacked).
fn histogram_svg(title: &str, values: &[(f64, bool)]) -> String {
    let mut svg = svg_open(title);
    if values.is_empty() {
        let _ = write!(
            svg,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" fill=\"#888\">no runs</text></svg>",
            W / 2.0,
            H / 2.0
        );
        return svg;
    }
    let lo = values.iter().map(|v| v.0).fold(f64::INFINITY, f64::min);
    let hi = values.iter().map(|v| v.0).fold(f64::NEG_INFINITY, f64::max);
    let bins = 30usize;
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut landed = vec![0usize; bins];
    let mut failed = vec![0usize; bins];
    for &(v, ok) in values {
        let b = (((v - lo) / span) * bins as f64)
            .floor()
            .clamp(0.0, (bins - 1) as f64) as usize;
        if ok {
            landed[b] += 1;
        } else {
            failed[b] += 1;
        }
    }
    // The count axis to a multiple of four, so its five ticks are whole numbers.
    let peak = (0..bins)
        .map(|b| landed[b] + failed[b])
        .max()
        .unwrap_or(1)
        .max(1)
        .div_ceil(4)
        * 4;
    let (pw, ph) = (W - LEFT - 24.0, H - TOP - BOTTOM);
    let bw = pw / bins as f64;
    for b in 0..bins {
        let x = LEFT + b as f64 * bw;
        let hl = ph * landed[b] as f64 / peak as f64;
        let hf = ph * failed[b] as f64 / peak as f64;
        let base = TOP + ph;
        if landed[b] > 0 {
            let _ = write!(
                svg,
                "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hl:.1}\" fill=\"#3b7dd8\"/>",
                base - hl,
                bw - 1.0
            );
        }
        if failed[b] > 0 {
            let _ = write!(
                svg,
                "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hf:.1}\" fill=\"#d84b3b\"/>",
                base - hl - hf,
                bw - 1.0
            );
        }
    }
    axes(&mut svg, lo, lo + span, peak as f64, "runs");
    let _ = write!(
        svg,
        "<rect x=\"{}\" y=\"8\" width=\"10\" height=\"10\" fill=\"#3b7dd8\"/><text x=\"{}\" y=\"17\" font-size=\"11\">landed</text>\
         <rect x=\"{}\" y=\"8\" width=\"10\" height=\"10\" fill=\"#d84b3b\"/><text x=\"{}\" y=\"17\" font-size=\"11\">not landed</text></svg>",
        W - 170.0,
        W - 156.0,
        W - 100.0,
        W - 86.0
    );
    svg
}

/// The success rate against one input: per value for a choice, over ten bins of the drawn
/// range for a number.
fn success_svg(
    key: &str,
    distribution: &str,
    points: &[(String, bool)],
    overall: Option<f64>,
) -> String {
    let numeric: Option<Vec<(f64, bool)>> = points
        .iter()
        .map(|(v, ok)| v.parse::<f64>().ok().map(|x| (x, *ok)))
        .collect();
    let categorical = distribution.trim_start().starts_with("choice");
    // (label, runs, landed)
    let mut groups: Vec<(String, usize, usize)> = Vec::new();
    match numeric {
        Some(values) if !categorical && !values.is_empty() => {
            let lo = values.iter().map(|v| v.0).fold(f64::INFINITY, f64::min);
            let hi = values.iter().map(|v| v.0).fold(f64::NEG_INFINITY, f64::max);
            let bins = 10usize;
            let span = if hi > lo { hi - lo } else { 1.0 };
            groups = (0..bins)
                .map(|b| {
                    (
                        format!("{:.3}", lo + span * (b as f64 + 0.5) / bins as f64),
                        0,
                        0,
                    )
                })
                .collect();
            for (v, ok) in values {
                let b = (((v - lo) / span) * bins as f64)
                    .floor()
                    .clamp(0.0, (bins - 1) as f64) as usize;
                groups[b].1 += 1;
                groups[b].2 += usize::from(ok);
            }
        }
        _ => {
            for (v, ok) in points {
                match groups.iter_mut().find(|g| g.0 == *v) {
                    Some(g) => {
                        g.1 += 1;
                        g.2 += usize::from(*ok);
                    }
                    None => groups.push((v.clone(), 1, usize::from(*ok))),
                }
            }
        }
    }
    let mut svg = svg_open(&format!("{key}  ~ {distribution}"));
    let (pw, ph) = (W - LEFT - 24.0, H - TOP - BOTTOM);
    let n = groups.len().max(1);
    let bw = pw / n as f64;
    for (i, (label, runs, landed)) in groups.iter().enumerate() {
        let x = LEFT + i as f64 * bw;
        if *runs > 0 {
            let rate = *landed as f64 / *runs as f64;
            let h = ph * rate;
            let _ = write!(
                svg,
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{h:.1}\" fill=\"#3b7dd8\"/>\
                 <text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" text-anchor=\"middle\" fill=\"#444\">{runs}</text>",
                x + 1.0,
                TOP + ph - h,
                (bw - 2.0).max(1.0),
                x + bw / 2.0,
                TOP + ph - h - 3.0
            );
        }
        if n <= 12 {
            let _ = write!(
                svg,
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" text-anchor=\"middle\">{}</text>",
                x + bw / 2.0,
                TOP + ph + 12.0,
                escape(&short_value(label))
            );
        }
    }
    if let Some(rate) = overall {
        let y = TOP + ph * (1.0 - rate);
        let _ = write!(
            svg,
            "<line x1=\"{LEFT}\" x2=\"{:.1}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#222\" stroke-dasharray=\"4 3\"/>",
            LEFT + pw
        );
    }
    // The rate axis.
    for k in 0..=4 {
        let f = k as f64 / 4.0;
        y_tick(&mut svg, f, &format!("{:.0} %", 100.0 * f));
    }
    axis_lines(&mut svg);
    svg.push_str("</svg>");
    svg
}

/// A tick and its label on the y axis at `fraction` of its height.
fn y_tick(svg: &mut String, fraction: f64, label: &str) {
    let ph = H - TOP - BOTTOM;
    let y = TOP + ph * (1.0 - fraction);
    let _ = write!(
        svg,
        "<line x1=\"{:.1}\" x2=\"{LEFT}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#444\"/><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"10\" text-anchor=\"end\">{label}</text>",
        LEFT - 4.0,
        LEFT - 6.0,
        y + 3.0
    );
}

/// The two axis lines of the plot area.
fn axis_lines(svg: &mut String) {
    let (pw, ph) = (W - LEFT - 24.0, H - TOP - BOTTOM);
    let _ = write!(
        svg,
        "<line x1=\"{LEFT}\" x2=\"{LEFT}\" y1=\"{TOP}\" y2=\"{:.1}\" stroke=\"#444\"/><line x1=\"{LEFT}\" x2=\"{:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#444\"/>",
        TOP + ph,
        LEFT + pw,
        TOP + ph,
        TOP + ph
    );
}

fn svg_open(title: &str) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" font-family=\"sans-serif\">\
         <rect width=\"{W}\" height=\"{H}\" fill=\"#fff\" stroke=\"#ddd\"/>\
         <text x=\"{LEFT}\" y=\"18\" font-size=\"12\" font-weight=\"600\">{}</text>",
        escape(title)
    )
}

/// Axes with ticks: x from `x0` to `x1`, y from 0 to `y1`.
fn axes(svg: &mut String, x0: f64, x1: f64, y1: f64, y_label: &str) {
    let (pw, ph) = (W - LEFT - 24.0, H - TOP - BOTTOM);
    axis_lines(svg);
    for k in 0..=4 {
        let f = k as f64 / 4.0;
        let x = LEFT + pw * f;
        let _ = write!(
            svg,
            "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#444\"/><text x=\"{x:.1}\" y=\"{:.1}\" font-size=\"10\" text-anchor=\"middle\">{}</text>",
            TOP + ph,
            TOP + ph + 4.0,
            TOP + ph + 16.0,
            tick(x0 + (x1 - x0) * f, x1 - x0)
        );
        y_tick(svg, f, &tick(y1 * f, y1));
    }
    let _ = write!(
        svg,
        "<text x=\"12\" y=\"{:.1}\" font-size=\"10\" transform=\"rotate(-90 12 {:.1})\" text-anchor=\"middle\">{y_label}</text>",
        TOP + ph / 2.0,
        TOP + ph / 2.0
    );
}

/// A tick label with enough decimals to tell ticks a quarter of `span` apart.
fn tick(v: f64, span: f64) -> String {
    let step = (span / 4.0).abs();
    let digits = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        0
    };
    format!("{v:.digits$}")
}
