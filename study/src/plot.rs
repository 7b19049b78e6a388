//! `curves.svg`, like the paper's rollout plots: success % against RL iterations per policy, the
//! mean over seeds as a line with a ±1 std band. Panels: more extras than originals (the paper's
//! left plot), fewer (its right plot), each with 30-O for reference, and H1 when it ran. At the
//! paper's scale its Table III figures are drawn as hollow markers. Pure text, no I/O.

use std::fmt::Write as _;

use crate::plan::{Group, NOISY_POLICY, PAPER_CHECKPOINTS, Plan};
use crate::table::Cell;

const COLOURS: [(&str, &str); 6] = [
    ("30-O", "#444444"),
    ("10-O+20-R", "#1f77b4"),
    ("10-O+20-C", "#d62728"),
    ("20-O+10-R", "#2ca02c"),
    ("20-O+10-C", "#ff7f0e"),
    (NOISY_POLICY, "#9467bd"),
];

fn colour(policy: &str) -> &'static str {
    COLOURS.iter().find(|(p, _)| *p == policy).map(|(_, c)| *c).unwrap_or("#000000")
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The panels drawn: (title, policies).
pub fn panels(plan: &Plan) -> Vec<(&'static str, Vec<&'static str>)> {
    let mut p = vec![
        ("10 originals + 20 extras", vec!["30-O", "10-O+20-R", "10-O+20-C"]),
        ("20 originals + 10 extras", vec!["30-O", "20-O+10-R", "20-O+10-C"]),
    ];
    if plan.policies.iter().any(|s| s.group == Group::H1) {
        p.push(("H1: clean vs LeapMotion-like", vec!["30-O", NOISY_POLICY]));
    }
    p
}

/// The SVG document.
pub fn curves_svg(plan: &Plan, cells: &[Cell]) -> String {
    let panels = panels(plan);
    let (pw, ph) = (330.0, 260.0);
    let (left, top, gap, bottom) = (55.0, 50.0, 40.0, 110.0);
    let w = left + panels.len() as f64 * (pw + gap);
    let h = top + ph + bottom;
    let max_x = plan.iterations.max(1) as f64;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = write!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let title = format!(
        "Rollout success on the full-space evaluation set ({} states, {} seed(s), scale {})",
        plan.eval_states,
        plan.seeds.len(),
        plan.scale.name()
    );
    let _ = write!(s, r#"<text x="{}" y="20" font-size="15" text-anchor="middle">{title}</text>"#, w / 2.0);
    let paper_scale = plan.iterations >= 800;
    for (k, (title, policies)) in panels.iter().enumerate() {
        let x0 = left + k as f64 * (pw + gap);
        let x = |it: f64| x0 + pw * it / max_x;
        let y = |pct: f64| top + ph * (1.0 - pct.clamp(0.0, 100.0) / 100.0);
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" font-size="13" text-anchor="middle">{}</text>"#,
            x0 + pw / 2.0,
            top - 10.0,
            escape(title)
        );
        for pct in [0.0, 25.0, 50.0, 75.0, 100.0] {
            let yy = y(pct);
            let _ = write!(s, r##"<line x1="{x0}" y1="{yy}" x2="{}" y2="{yy}" stroke="#e5e5e5"/>"##, x0 + pw);
            let _ = write!(s, r#"<text x="{}" y="{}" text-anchor="end">{pct}%</text>"#, x0 - 5.0, yy + 4.0);
        }
        let mut ticks: Vec<f64> = (0..=4).map(|t| (max_x * f64::from(t) / 4.0).round()).collect();
        ticks.dedup();
        for it in ticks {
            let xx = x(it);
            let _ =
                write!(s, r##"<line x1="{xx}" y1="{}" x2="{xx}" y2="{}" stroke="#999"/>"##, top + ph, top + ph + 5.0);
            let _ = write!(s, r#"<text x="{xx}" y="{}" text-anchor="middle">{it}</text>"#, top + ph + 18.0);
        }
        let _ = write!(s, r##"<rect x="{x0}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#333"/>"##);
        let _ =
            write!(s, r#"<text x="{}" y="{}" text-anchor="middle">iteration</text>"#, x0 + pw / 2.0, top + ph + 34.0);
        for (li, policy) in policies.iter().enumerate() {
            let mine: Vec<&Cell> = cells.iter().filter(|c| c.policy == *policy).collect();
            let c = colour(policy);
            if !mine.is_empty() {
                let upper: Vec<String> = mine
                    .iter()
                    .map(|p| format!("{:.2},{:.2}", x(p.iteration as f64), y(p.mean_pct + p.std_pct)))
                    .collect();
                let lower: Vec<String> = mine
                    .iter()
                    .rev()
                    .map(|p| format!("{:.2},{:.2}", x(p.iteration as f64), y(p.mean_pct - p.std_pct)))
                    .collect();
                let _ = write!(
                    s,
                    r#"<polygon fill="{c}" fill-opacity="0.15" stroke="none" points="{} {}"/>"#,
                    upper.join(" "),
                    lower.join(" ")
                );
                let line: Vec<String> =
                    mine.iter().map(|p| format!("{:.2},{:.2}", x(p.iteration as f64), y(p.mean_pct))).collect();
                let _ = write!(
                    s,
                    r#"<polyline class="mean" data-policy="{policy}" fill="none" stroke="{c}" stroke-width="2" points="{}"/>"#,
                    line.join(" ")
                );
                for p in &mine {
                    let _ = write!(
                        s,
                        r#"<circle cx="{:.2}" cy="{:.2}" r="2.5" fill="{c}"/>"#,
                        x(p.iteration as f64),
                        y(p.mean_pct)
                    );
                }
            }
            if paper_scale
                && let Some(row) = super::plan::PAPER_TABLE_III.iter().find(|(n, _)| n == policy).map(|(_, r)| r)
            {
                for (it, pct) in PAPER_CHECKPOINTS.iter().zip(row) {
                    let _ = write!(
                        s,
                        r#"<circle class="paper" cx="{:.2}" cy="{:.2}" r="4" fill="none" stroke="{c}" stroke-width="1.5"/>"#,
                        x(*it as f64),
                        y(*pct)
                    );
                }
            }
            let ly = top + ph + 52.0 + 16.0 * li as f64;
            let _ =
                write!(s, r#"<line x1="{x0}" y1="{ly}" x2="{}" y2="{ly}" stroke="{c}" stroke-width="2"/>"#, x0 + 20.0);
            let _ = write!(s, r#"<text x="{}" y="{}">{}</text>"#, x0 + 26.0, ly + 4.0, escape(policy));
        }
        if paper_scale {
            let _ = write!(
                s,
                r##"<text x="{}" y="{}" fill="#666">hollow: paper's Table III</text>"##,
                x0 + pw - 150.0,
                top + ph + 52.0
            );
        }
    }
    s.push_str("</svg>\n");
    s
}
