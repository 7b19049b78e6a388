//! Training logs as files: JSON Lines and CSV of [`IterationRecord`]s, and a hand-written SVG
//! plot of success rate against iteration (sampled batch, mean-action evaluation, BC start).
//! The text builders are pure; `write_*` wrap them with file I/O.

use crate::svg::{Panel, Svg};
use std::path::Path;

use crate::TrainError;
use crate::trainer::{BcSummary, IterationRecord};

/// CSV columns, in order.
pub const CSV_COLUMNS: [&str; 24] = [
    "iteration",
    "sampled_success_rate",
    "sampled_mean_return",
    "sampled_std_return",
    "sampled_min_return",
    "sampled_max_return",
    "running_score",
    "eval_success_rate",
    "eval_mean_return",
    "kl",
    "alpha",
    "delta",
    "surr_improvement",
    "cg_iterations",
    "demo_advantage",
    "vf_error_before",
    "vf_error_after",
    "samples",
    "time_sampling_s",
    "time_advantages_s",
    "time_npg_s",
    "time_vf_s",
    "time_eval_s",
    "time_total_s",
];

/// One JSON object per line.
pub fn jsonl(records: &[IterationRecord]) -> String {
    let mut out = String::new();
    for r in records {
        out.push_str(&serde_json::to_string(r).unwrap_or_default());
        out.push('\n');
    }
    out
}

/// A header line and one line per record; absent values are empty.
pub fn csv(records: &[IterationRecord]) -> String {
    let mut out = CSV_COLUMNS.join(",");
    out.push('\n');
    let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    for r in records {
        let total = r.time_sampling_s + r.time_advantages_s + r.time_npg_s + r.time_vf_s + r.time_eval_s;
        let cells = [
            r.iteration.to_string(),
            r.sampled_success_rate.to_string(),
            r.sampled_mean_return.to_string(),
            r.sampled_std_return.to_string(),
            r.sampled_min_return.to_string(),
            r.sampled_max_return.to_string(),
            r.running_score.to_string(),
            opt(r.eval_success_rate),
            opt(r.eval_mean_return),
            r.kl.to_string(),
            r.alpha.to_string(),
            r.delta.to_string(),
            r.surr_improvement.to_string(),
            r.cg_iterations.to_string(),
            opt(r.demo_advantage),
            r.vf_error_before.to_string(),
            r.vf_error_after.to_string(),
            r.samples.to_string(),
            r.time_sampling_s.to_string(),
            r.time_advantages_s.to_string(),
            r.time_npg_s.to_string(),
            r.time_vf_s.to_string(),
            r.time_eval_s.to_string(),
            total.to_string(),
        ];
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// An SVG line plot of success (%) against iterations completed: the sampled batch (blue), the
/// mean-action evaluation (orange) and, at 0, the BC policy's evaluation.
pub fn success_svg(records: &[IterationRecord], bc: Option<&BcSummary>, title: &str) -> String {
    let (w, h) = (720.0, 420.0);
    let (left, right, top, bottom) = (60.0, 150.0, 40.0, 50.0);
    let max_x = records.iter().map(|r| r.iteration + 1).max().unwrap_or(1).max(1) as f64;
    let panel = Panel { x0: left, top, w: w - left - right, h: h - top - bottom, max_x };
    let mut s = Svg::new(w, h);
    s.title(left + panel.w / 2.0, 22.0, 15, title);
    let step = nice_step(max_x);
    let ticks: Vec<f64> = (0..).map(|k| f64::from(k) * step).take_while(|t| *t <= max_x + 1e-9).collect();
    panel.axes(&mut s, &ticks, "#ddd", h - 12.0 - (top + panel.h));
    let mid = top + panel.h / 2.0;
    s.text(16.0, mid, &format!(r#" text-anchor="middle" transform="rotate(-90 16 {mid})""#), "success");
    let bc_rate = bc.and_then(|b| b.eval.as_ref()).map(|e| e.success_rate);
    let sampled: Vec<(f64, f64)> = records.iter().map(|r| ((r.iteration + 1) as f64, r.sampled_success_rate)).collect();
    let mut eval: Vec<(f64, f64)> = bc_rate.map(|r| vec![(0.0, r)]).unwrap_or_default();
    eval.extend(records.iter().filter_map(|r| r.eval_success_rate.map(|e| ((r.iteration + 1) as f64, e))));
    let series = [("sampled batch", "#1f77b4", &sampled), ("mean-action eval", "#ff7f0e", &eval)];
    let lx = left + panel.w + 15.0;
    for (k, (label, colour, points)) in series.iter().enumerate() {
        panel.line(&mut s, points, colour, "");
        s.legend(lx, top + 10.0 + 20.0 * k as f64, colour, label);
    }
    if let Some(r) = bc_rate {
        s.text(lx, top + 60.0, "", &format!("BC: {:.0}%", 100.0 * r));
    }
    s.finish()
}

fn nice_step(max_x: f64) -> f64 {
    let raw = max_x / 5.0;
    let mag = 10f64.powf(raw.log10().floor()).max(1.0);
    [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag)
}

fn write(path: &Path, text: &str) -> Result<(), TrainError> {
    std::fs::write(path, text).map_err(TrainError::io(path))
}

/// Writes the JSON Lines log.
pub fn write_jsonl(path: &Path, records: &[IterationRecord]) -> Result<(), TrainError> {
    write(path, &jsonl(records))
}

/// Writes the CSV log.
pub fn write_csv(path: &Path, records: &[IterationRecord]) -> Result<(), TrainError> {
    write(path, &csv(records))
}

/// Writes the SVG plot.
pub fn write_svg(
    path: &Path,
    records: &[IterationRecord],
    bc: Option<&BcSummary>,
    title: &str,
) -> Result<(), TrainError> {
    write(path, &success_svg(records, bc, title))
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn record(i: usize, rate: f64, eval: Option<f64>) -> IterationRecord {
        IterationRecord {
            iteration: i,
            sampled_success_rate: rate,
            sampled_mean_return: 10.0 * i as f64,
            sampled_std_return: 1.0,
            sampled_min_return: 0.0,
            sampled_max_return: 20.0,
            running_score: 5.0,
            eval_success_rate: eval,
            eval_mean_return: eval.map(|e| e * 100.0),
            eval_outcomes: None,
            kl: 0.02,
            alpha: 0.5,
            delta: 0.05,
            surr_improvement: 0.01,
            cg_iterations: 10,
            demo_advantage: Some(0.01),
            vf_error_before: 0.5,
            vf_error_after: 0.4,
            samples: 400,
            time_sampling_s: 1.0,
            time_advantages_s: 0.25,
            time_npg_s: 0.5,
            time_vf_s: 0.25,
            time_eval_s: 0.0,
        }
    }

    #[test]
    fn csv_and_jsonl_have_one_line_per_record() {
        let recs = [record(0, 0.25, None), record(1, 0.5, Some(0.75))];
        let c = csv(&recs);
        let lines: Vec<&str> = c.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0].split(',').count(), CSV_COLUMNS.len());
        assert_eq!(lines[1].split(',').count(), CSV_COLUMNS.len());
        assert!(lines[1].contains(",,"), "absent eval is empty: {}", lines[1]);
        assert!(lines[2].ends_with(",2"), "total seconds: {}", lines[2]);
        let j = jsonl(&recs);
        let back: Vec<IterationRecord> = j.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(back, recs);
    }

    #[test]
    fn svg_plots_both_series() {
        let recs: Vec<_> = (0..12).map(|i| record(i, i as f64 / 12.0, (i % 2 == 1).then_some(0.5))).collect();
        let svg = success_svg(&recs, None, "a <run>");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert_eq!(svg.matches("<circle").count(), 12 + 6);
        assert!(svg.contains("a &lt;run&gt;"));
        // The last sampled point (12 iterations, 11/12 success) sits at the right edge.
        let right = 60.0 + (720.0 - 60.0 - 150.0);
        assert!(svg.contains(&format!("{right:.2},")), "{svg}");
        assert!(success_svg(&[], None, "empty").contains("</svg>"));
    }
}
