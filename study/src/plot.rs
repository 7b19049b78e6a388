//! `curves.svg`, like the paper's rollout plots: success % against RL iterations per policy, the
//! mean over seeds as a line with a ±1 std band. Panels: more extras than originals (the paper's
//! left plot), fewer (its right plot), each with 30-O for reference, and H1 when it ran. At the
//! paper's scale its Table III figures are drawn as hollow markers. Pure text, no I/O.

use train::svg::{Panel, Svg};

use crate::plan::{Group, NOISY_POLICY, PAPER_CHECKPOINTS, PAPER_TABLE_III, Plan};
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
    let mut s = Svg::new(w, h);
    let title = format!(
        "Rollout success on the full-space evaluation set ({} states, {} seed(s), scale {})",
        plan.eval_states,
        plan.seeds.len(),
        plan.scale.name()
    );
    s.title(w / 2.0, 20.0, 15, &title);
    let paper_scale = plan.iterations >= 800;
    for (k, (title, policies)) in panels.iter().enumerate() {
        let panel = Panel { x0: left + k as f64 * (pw + gap), top, w: pw, h: ph, max_x };
        s.title(panel.x0 + pw / 2.0, top - 10.0, 13, title);
        let mut ticks: Vec<f64> = (0..=4).map(|t| (max_x * f64::from(t) / 4.0).round()).collect();
        ticks.dedup();
        panel.axes(&mut s, &ticks, "#e5e5e5", 34.0);
        for (li, policy) in policies.iter().enumerate() {
            let mine: Vec<&Cell> = cells.iter().filter(|c| c.policy == *policy).collect();
            let c = colour(policy);
            let at = |f: &dyn Fn(&Cell) -> f64| -> Vec<(f64, f64)> {
                mine.iter().map(|p| (p.iteration as f64, f(p) / 100.0)).collect()
            };
            if !mine.is_empty() {
                panel.band(&mut s, &at(&|p| p.mean_pct + p.std_pct), &at(&|p| p.mean_pct - p.std_pct), c);
                panel.line(&mut s, &at(&|p| p.mean_pct), c, &format!(r#" class="mean" data-policy="{policy}""#));
            }
            if paper_scale && let Some((_, row)) = PAPER_TABLE_III.iter().find(|(n, _)| n == policy) {
                let paper: Vec<(f64, f64)> =
                    PAPER_CHECKPOINTS.iter().zip(row).map(|(it, pct)| (*it as f64, pct / 100.0)).collect();
                panel.hollow_markers(&mut s, &paper, c, "paper");
            }
            s.legend(panel.x0, top + ph + 52.0 + 16.0 * li as f64, c, policy);
        }
        if paper_scale {
            s.text(panel.x0 + pw - 150.0, top + ph + 52.0, r##" fill="#666""##, "hollow: paper's Table III");
        }
    }
    s.finish()
}
