//! The study's tables, as pure text builders: [`aggregate`] (mean ± sample std over seeds per
//! policy and evaluated iteration), [`csv`] (one row per policy × seed × evaluation) and
//! [`markdown`] (Table III, with the paper's figures beside ours, and H1).

use std::fmt::Write as _;

use serde::Serialize;

use crate::compare::{Comparison, PERMUTATIONS, Verdict};
use crate::failures::FailureSearch;
use crate::plan::{Group, PAPER_CHECKPOINTS, PAPER_H1_800, PAPER_TABLE_III, Plan, PolicySpec};
use crate::run::RunRecord;
use crate::stats::{ci95_half_width, mean_std};

/// One policy at one evaluated iteration, over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Policy name.
    pub policy: String,
    /// RL iterations (0 = after BC).
    pub iteration: usize,
    /// Seeds.
    pub n: usize,
    /// Mean success %.
    pub mean_pct: f64,
    /// Sample standard deviation of success % (0 for one seed).
    pub std_pct: f64,
    /// Half-width of the 95% interval of the mean success % (Student's t; `None` for one seed).
    pub ci95_pct: Option<f64>,
    /// Mean episode return, mean over seeds.
    pub mean_return: f64,
    /// Its sample standard deviation over seeds.
    pub std_return: f64,
}

/// Mean ± std of every policy at every iteration all its seeds evaluated, in plan order.
pub fn aggregate(policies: &[PolicySpec], runs: &[RunRecord]) -> Vec<Cell> {
    let mut out = Vec::new();
    for p in policies {
        let mine: Vec<&RunRecord> = runs.iter().filter(|r| r.name == p.name).collect();
        let Some(first) = mine.first() else { continue };
        for e in &first.evals {
            let at: Vec<_> = mine.iter().filter_map(|r| r.evals.iter().find(|x| x.iteration == e.iteration)).collect();
            if at.len() != mine.len() {
                continue;
            }
            let pcts: Vec<f64> = at.iter().map(|x| x.success_pct).collect();
            let (mean_pct, std_pct) = mean_std(&pcts);
            let ci95_pct = ci95_half_width(pcts.len(), std_pct);
            let (mean_return, std_return) = mean_std(&at.iter().map(|x| x.mean_return).collect::<Vec<_>>());
            out.push(Cell {
                policy: p.name.clone(),
                iteration: e.iteration,
                n: at.len(),
                mean_pct,
                std_pct,
                ci95_pct,
                mean_return,
                std_return,
            });
        }
    }
    out
}

/// CSV columns, in order.
pub const CSV_COLUMNS: [&str; 12] = [
    "policy",
    "group",
    "quality",
    "originals",
    "random",
    "corrective",
    "seed",
    "iteration",
    "success_pct",
    "successes",
    "episodes",
    "mean_return",
];

/// One row per policy × seed × evaluated iteration (iteration 0 is right after BC).
pub fn csv(plan: &Plan, runs: &[RunRecord]) -> String {
    let mut s = CSV_COLUMNS.join(",");
    s.push('\n');
    for p in &plan.policies {
        for r in runs.iter().filter(|r| r.name == p.name) {
            for e in &r.evals {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{},{},{},{},{}",
                    p.name,
                    group_name(p.group),
                    quality_name(p),
                    p.originals,
                    p.random,
                    p.corrective,
                    r.seed,
                    e.iteration,
                    e.success_pct,
                    e.successes,
                    e.episodes,
                    e.mean_return
                );
            }
        }
    }
    s
}

fn group_name(g: Group) -> &'static str {
    match g {
        Group::Table => "table",
        Group::H1 => "h1",
    }
}

fn quality_name(p: &PolicySpec) -> &'static str {
    match p.quality {
        super::plan::DemoQuality::Clean => "clean",
        super::plan::DemoQuality::Leap => "leap",
    }
}

/// `12.3 ± 4.5`.
pub fn format_cell(c: &Cell) -> String {
    match c.ci95_pct {
        Some(h) => format!("{:.1} ± {:.1}", c.mean_pct, h),
        None => format!("{:.1} ± –", c.mean_pct),
    }
}

fn cell<'a>(cells: &'a [Cell], policy: &str, iteration: usize) -> Option<&'a Cell> {
    cells.iter().find(|c| c.policy == policy && c.iteration == iteration)
}

fn paper_col(iteration: usize) -> Option<usize> {
    PAPER_CHECKPOINTS.iter().position(|c| *c == iteration)
}

/// The iterations the tables show: after BC (0) and the plan's checkpoints.
fn shown_iterations(plan: &Plan) -> impl Iterator<Item = usize> + '_ {
    std::iter::once(0).chain(plan.checkpoints.iter().copied())
}

/// The Table-III-style markdown: our success at the plan's checkpoints (the paper's figures in
/// their own column where a checkpoint is one of the paper's), the paper's table when the scales
/// differ, H1, and π0's failure searches.
pub fn markdown(plan: &Plan, cells: &[Cell], comparisons: &[Comparison], failures: &[FailureSearch]) -> String {
    let seeds: Vec<String> = plan.seeds.iter().map(u64::to_string).collect();
    let mut s = String::new();
    let _ = writeln!(s, "# Corrective demonstrations study — scale `{}`\n", plan.scale.name());
    let _ = writeln!(
        s,
        "Success % with the mean action on the first {} states of the fixed 1000-state full-space evaluation set \
         (seed 0), mean ± 95% confidence interval over {} seed(s) ({}; Student's t, – for one seed). DAPG, RL in the full space: {} iterations × {} trajectories \
         (π0: {}), BC {} epochs; demonstrations: {}, {} steps each. Iteration 0 is the policy right after BC.\n",
        plan.eval_states,
        plan.seeds.len(),
        seeds.join(", "),
        plan.iterations,
        plan.traj_per_iter,
        plan.pi0_iterations,
        plan.bc_epochs,
        match plan.demonstrator {
            super::plan::DemonstratorKind::Scripted => "scripted controller",
            super::plan::DemonstratorKind::Expert => "expert policy",
            super::plan::DemonstratorKind::Human => "simulated person (demonstrators::human)",
        },
        plan.demo_steps
    );
    let mut head = vec!["Policy".to_string(), "O/R/C".to_string(), "BC (0)".to_string()];
    let mut align = vec!["---", "---", "---:"];
    for c in &plan.checkpoints {
        head.push(format!("{c}-iter"));
        align.push("---:");
        if paper_col(*c).is_some() {
            head.push(format!("paper {c}-iter"));
            align.push("---:");
        }
    }
    let _ = writeln!(s, "## Table III (ours)\n");
    let _ = writeln!(s, "| {} |", head.join(" | "));
    let _ = writeln!(s, "| {} |", align.join(" | "));
    let row = |s: &mut String, p: &PolicySpec, label: &str| {
        let mut cols = vec![label.to_string(), format!("{}/{}/{}", p.originals, p.random, p.corrective)];
        cols.push(cell(cells, &p.name, 0).map(format_cell).unwrap_or_else(|| "–".into()));
        for c in &plan.checkpoints {
            cols.push(cell(cells, &p.name, *c).map(format_cell).unwrap_or_else(|| "–".into()));
            if let Some(k) = paper_col(*c) {
                cols.push(p.paper_row().map(|r| format!("{:.1}", r[k])).unwrap_or_else(|| "–".into()));
            }
        }
        let _ = writeln!(s, "| {} |", cols.join(" | "));
    };
    for p in plan.policies.iter().filter(|p| p.group == Group::Table) {
        row(&mut s, p, &p.name);
    }
    if !plan.checkpoints.iter().all(|c| paper_col(*c).is_some()) || plan.checkpoints.len() != 4 {
        let _ = writeln!(s, "\n## Table III (paper: 800 iterations × 200 trajectories, 1000 states)\n");
        let _ = writeln!(s, "| Policy | 200-iter | 400-iter | 600-iter | 800-iter |");
        let _ = writeln!(s, "| --- | ---: | ---: | ---: | ---: |");
        for (name, r) in PAPER_TABLE_III {
            let _ = writeln!(s, "| {name} | {:.1} | {:.1} | {:.1} | {:.1} |", r[0], r[1], r[2], r[3]);
        }
    }
    if let Some(noisy) = plan.policies.iter().find(|p| p.group == Group::H1) {
        let _ = writeln!(s, "\n## H1: clean vs LeapMotion-like demonstrations (ours)\n");
        let _ = writeln!(
            s,
            "Same 30 restrictive-space states and demonstrator; `{}` sees the hand through synthesized Leap \
             frames, a LeapMotion-like sensor (noise `{}`: jitter, dropouts, thumb and little-finger roll \
             blindness) and the real retargeting. Paper (Table II, 25 demos, 800 iterations): CyberGlove III \
             {:.1}%, LeapMotion {:.1}%.\n",
            noisy.name,
            plan.h1_noise.as_deref().unwrap_or("-"),
            PAPER_H1_800.0,
            PAPER_H1_800.1
        );
        let _ = writeln!(
            s,
            "| {} |",
            head.iter().filter(|h| !h.starts_with("paper")).cloned().collect::<Vec<_>>().join(" | ")
        );
        let _ = writeln!(s, "| {} |", align[..3 + plan.checkpoints.len()].join(" | "));
        for p in plan.policies.iter().filter(|p| p.name == "30-O" || p.group == Group::H1) {
            let mut cols = vec![p.name.clone(), format!("{}/{}/{}", p.originals, p.random, p.corrective)];
            cols.push(cell(cells, &p.name, 0).map(format_cell).unwrap_or_else(|| "–".into()));
            for c in &plan.checkpoints {
                cols.push(cell(cells, &p.name, *c).map(format_cell).unwrap_or_else(|| "–".into()));
            }
            let _ = writeln!(s, "| {} |", cols.join(" | "));
        }
    }
    comparisons_md(&mut s, plan, comparisons);
    let _ = writeln!(s, "\n## Mean episode return (ours)\n");
    let _ = writeln!(
        s,
        "The evaluations' mean return (DAPG's reward: reaching, lifting, holding near the target), mean ± std \
         over seeds: it shows progress before success does.\n"
    );
    let plain: Vec<String> = head.iter().filter(|h| !h.starts_with("paper")).cloned().collect();
    let _ = writeln!(s, "| {} |", plain.join(" | "));
    let _ = writeln!(s, "| {} |", align[..3 + plan.checkpoints.len()].join(" | "));
    let ret = |c: &Cell| format!("{:.1} ± {:.1}", c.mean_return, c.std_return);
    for p in &plan.policies {
        let mut cols = vec![p.name.clone(), format!("{}/{}/{}", p.originals, p.random, p.corrective)];
        for it in shown_iterations(plan) {
            cols.push(cell(cells, &p.name, it).map(ret).unwrap_or_else(|| "–".into()));
        }
        let _ = writeln!(s, "| {} |", cols.join(" | "));
    }
    let _ = writeln!(s, "\n## π0 and its failures\n");
    for f in failures {
        let idx: Vec<String> = f.corrective.iter().map(|c| c.eval_index.to_string()).collect();
        let _ = writeln!(
            s,
            "- `{}` (seed {}): {:.1}% success, {} of {} episodes failed; corrective demos at the {} worst \
             (evaluation indices, lowest return first: {}){}.",
            f.pi0,
            f.seed,
            f.success_pct,
            f.failures,
            f.episodes,
            f.wanted,
            idx.join(", "),
            if f.topped_up > 0 {
                format!("; {} topped up with the lowest-return successes", f.topped_up)
            } else {
                String::new()
            }
        );
    }
    s
}

fn comparisons_md(s: &mut String, plan: &Plan, comparisons: &[Comparison]) {
    if comparisons.is_empty() {
        return;
    }
    let _ = writeln!(s, "\n## The paper's comparisons (ours)\n");
    let _ = writeln!(
        s,
        "Δ = A − B in success points, mean over seeds with Welch's 95% interval; p: paired permutation test \
         over the {} evaluation states (each state's success averaged over a policy's seeds, {PERMUTATIONS} \
         random sign flips, two-sided). Verdict on the paper's claim where it has the figure: supported / \
         rejected when ours differs (interval excludes 0 and p < 0.05) the same / the other way, a paper \
         difference under 5 points counting as none; undecided otherwise.\n",
        plan.eval_states
    );
    // The iterations the policy tables show; every evaluated iteration's comparison stays in
    // manifest.json.
    let shown = |it: usize| shown_iterations(plan).any(|s| s == it);
    let left_out = comparisons.iter().filter(|c| !shown(c.iteration)).count();
    let _ = writeln!(s, "| A vs B | iteration | Δ ours | p | Δ paper | verdict |");
    let _ = writeln!(s, "| --- | ---: | ---: | ---: | ---: | --- |");
    for c in comparisons.iter().filter(|c| shown(c.iteration)) {
        let diff = match c.diff.half_width {
            Some(h) => format!("{:+.1} ± {:.1}", c.diff.diff, h),
            None => format!("{:+.1} ± –", c.diff.diff),
        };
        let p = c.test.map(|t| format!("{:.4}", t.p_value)).unwrap_or_else(|| "–".into());
        let paper = c.paper_diff_pts.map(|d| format!("{d:+.1}")).unwrap_or_else(|| "–".into());
        let verdict = match c.verdict {
            Some(Verdict::Supported) => "supported",
            Some(Verdict::Rejected) => "rejected",
            Some(Verdict::Undecided) => "undecided",
            None => "–",
        };
        let _ = writeln!(s, "| {} vs {} | {} | {diff} | {p} | {paper} | {verdict} |", c.a, c.b, c.iteration);
    }
    if left_out > 0 {
        let _ = writeln!(
            s,
            "\nAfter BC and at the checkpoints only; the {left_out} comparisons at the other evaluated \
             iterations are in `manifest.json` (`comparisons`)."
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{DemonstratorKind, Overrides, Scale};
    use crate::run::EvalPoint;

    fn record(name: &str, seed: u64, pcts: &[(usize, f64)]) -> RunRecord {
        RunRecord {
            name: name.into(),
            seed,
            dir: "runs/x".into(),
            iterations: 4,
            evals: pcts
                .iter()
                .map(|(it, p)| EvalPoint {
                    iteration: *it,
                    episodes: 20,
                    successes: (p / 5.0) as usize,
                    success_pct: *p,
                    mean_return: 1.0,
                    outcomes: Default::default(),
                })
                .collect(),
            seconds: 1.0,
            mean_iteration_s: 0.5,
        }
    }

    #[test]
    fn two_seeds_give_mean_and_std_in_every_output() {
        let plan =
            Plan::new(Scale::Small, &Overrides::default(), 2, 7, 1, 1, DemonstratorKind::Scripted, None, None).unwrap();
        let mut runs = Vec::new();
        for (k, p) in plan.policies.iter().enumerate() {
            let base = 10.0 * k as f64;
            runs.push(record(&p.name, 7, &[(0, base), (2, base + 5.0), (4, base + 10.0)]));
            runs.push(record(&p.name, 8, &[(0, base), (2, base + 15.0), (4, base + 20.0)]));
        }
        let cells = aggregate(&plan.policies, &runs);
        assert_eq!(cells.len(), 5 * 3);
        let c = cells.iter().find(|c| c.policy == "10-O+20-C" && c.iteration == 4).unwrap();
        assert_eq!((c.n, c.mean_pct), (2, 35.0));
        assert!((c.std_pct - 50f64.sqrt()).abs() < 1e-12, "{}", c.std_pct);
        let md = markdown(&plan, &cells, &[], &[]);
        // 95% intervals from two seeds: t(1) = 12.706 times s/√2 (s = 0 after BC, 7.07 later).
        assert_eq!(c.ci95_pct.map(|h| (h * 100.0).round() / 100.0), Some(63.53));
        assert!(md.contains("| 10-O+20-C | 10/0/20 | 20.0 ± 0.0 | 30.0 ± 63.5 | 35.0 ± 63.5 |"), "{md}");
        assert!(!md.contains("## H1"), "no H1 section without the H1 policy");
        assert!(md.contains("| 10-O+20-C | 10/0/20 | 1.0 ± 0.0 | 1.0 ± 0.0 | 1.0 ± 0.0 |"), "returns: {md}");
        let csv = csv(&plan, &runs);
        assert_eq!(csv.lines().count(), 1 + 5 * 2 * 3);
        assert!(csv.contains("\n10-O+20-C,table,clean,10,0,20,8,4,40,8,20,1\n"), "{csv}");
    }

    #[test]
    fn the_comparison_table_holds_bc_and_the_checkpoints_only() {
        let plan =
            Plan::new(Scale::Small, &Overrides::default(), 2, 7, 1, 1, DemonstratorKind::Scripted, None, None).unwrap();
        assert_eq!(plan.checkpoints, vec![2, 4]);
        let mut runs = Vec::new();
        for (k, p) in plan.policies.iter().enumerate() {
            // Evaluated at every iteration, so iterations 1 and 3 are evaluated but no checkpoint.
            let pcts: Vec<(usize, f64)> = (0..=4).map(|it| (it, 10.0 * k as f64 + 3.0 * it as f64)).collect();
            runs.push(record(&p.name, 7, &pcts));
            runs.push(record(&p.name, 8, &pcts));
        }
        let comparisons = crate::compare::compare(&plan, &runs);
        let pairs = crate::compare::pairs(&plan).len();
        assert!(pairs >= 2, "{pairs}");
        assert_eq!(comparisons.len(), pairs * 5);
        let md = markdown(&plan, &aggregate(&plan.policies, &runs), &comparisons, &[]);
        let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| 10-O+20-C vs 10-O+20-R |")).collect();
        let iterations: Vec<&str> = rows.iter().map(|l| l.split(" | ").nth(1).unwrap_or("")).collect();
        assert_eq!(iterations, ["0", "2", "4"], "{md}");
        // Policy k has 10·k + 3·it: 10-O+20-C (k = 2) minus 10-O+20-R (k = 1) is +10 everywhere.
        assert!(rows.iter().all(|r| r.contains("| +10.0 ± 0.0 |")), "{rows:?}");
        let note = format!("the {} comparisons at the other evaluated iterations", pairs * 2);
        assert!(md.contains(&note), "{md}");
    }
}
