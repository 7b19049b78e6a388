//! The paper's comparisons, measured: for each pair it compares (10-O+20-C vs 10-O+20-R,
//! 20-O+10-C vs 20-O+10-R, 30-O vs each, 30-O vs 30-O-leap) at each evaluated iteration, the
//! difference of the mean success over seeds with Welch's 95% interval, the paired permutation
//! test over evaluation states (each state's success averaged over a policy's seeds), and a
//! verdict on the paper's claim there.
//!
//! # Verdicts
//!
//! Where the paper has the figure (Table III at 200/400/600/800 iterations, H1 at 800), its claim
//! is the sign of its difference when that is at least [`PAPER_DIFFERENCE_PTS`] points, else "no
//! difference". Ours differs when the interval excludes 0 *and* p < 0.05. A claimed difference
//! is *supported* when ours differs the same way, *rejected* when ours differs the other way,
//! else *undecided*; a claimed non-difference is *rejected* when ours differs, else *undecided*
//! (a null is never shown by failing to find a difference).

use serde::Serialize;

use crate::plan::{Group, NOISY_POLICY, PAPER_CHECKPOINTS, PAPER_H1_800, PAPER_TABLE_III, Plan};
use crate::run::RunRecord;
use crate::stats::{DiffCi, PermutationTest, diff_ci95, paired_permutation};

/// A paper difference below this many points counts as "no difference".
pub const PAPER_DIFFERENCE_PTS: f64 = 5.0;
/// Sign flips of the permutation test.
pub const PERMUTATIONS: usize = 10_000;
/// Significance level of "ours differs".
pub const ALPHA: f64 = 0.05;

/// What the measurement says about the paper's claim at one checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// Ours differs in the paper's direction.
    Supported,
    /// Ours differs against the paper's claim.
    Rejected,
    /// Not enough evidence either way at this scale.
    Undecided,
}

/// One pair at one iteration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The first policy (the one the paper expects higher, or the reference `30-O`).
    pub a: String,
    /// The second.
    pub b: String,
    /// RL iterations (0 = after BC).
    pub iteration: usize,
    /// Seeds of a and b.
    pub seeds: (usize, usize),
    /// Success % of a minus b, with Welch's 95% interval over seeds.
    pub diff: DiffCi,
    /// Paired permutation test over the evaluation states (`None` when a run's log holds no
    /// per-state outcomes, or the runs were evaluated on different sets).
    pub test: Option<PermutationTest>,
    /// The paper's a − b at this iteration, in points, where it has one.
    pub paper_diff_pts: Option<f64>,
    /// The verdict on the paper's claim (`None` without a paper figure).
    pub verdict: Option<Verdict>,
}

/// The pairs the paper compares that this plan trains, in the order the paper discusses them.
pub fn pairs(plan: &Plan) -> Vec<(String, String)> {
    let has = |n: &str| plan.policies.iter().any(|p| p.name == n);
    let mut out: Vec<(String, String)> = [("10-O+20-C", "10-O+20-R"), ("20-O+10-C", "20-O+10-R")]
        .iter()
        .filter(|(a, b)| has(a) && has(b))
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    if has("30-O") {
        for p in plan.policies.iter().filter(|p| p.group == Group::Table && p.name != "30-O") {
            out.push((p.name.clone(), "30-O".to_string()));
        }
        if has(NOISY_POLICY) {
            out.push(("30-O".to_string(), NOISY_POLICY.to_string()));
        }
    }
    out
}

fn paper_pct(name: &str, iteration: usize) -> Option<f64> {
    let k = PAPER_CHECKPOINTS.iter().position(|c| *c == iteration)?;
    PAPER_TABLE_III.iter().find(|(n, _)| *n == name).map(|(_, r)| r[k])
}

fn paper_diff(a: &str, b: &str, iteration: usize) -> Option<f64> {
    if b == NOISY_POLICY {
        // H1 is Table II: glove vs LeapMotion from 25 demos each, at 800 iterations.
        return (iteration == 800).then_some(PAPER_H1_800.0 - PAPER_H1_800.1);
    }
    Some(paper_pct(a, iteration)? - paper_pct(b, iteration)?)
}

/// Applies the rule in the module docs.
pub fn verdict(paper_diff_pts: f64, diff: &DiffCi, test: Option<&PermutationTest>) -> Verdict {
    let ours = match test {
        Some(t) if t.p_value < ALPHA => diff.sign(),
        _ => 0,
    };
    let claim = if paper_diff_pts.abs() < PAPER_DIFFERENCE_PTS { 0 } else { paper_diff_pts.signum() as i8 };
    match (claim, ours) {
        (_, 0) => Verdict::Undecided,
        (0, _) => Verdict::Rejected,
        (c, o) if c == o => Verdict::Supported,
        _ => Verdict::Rejected,
    }
}

/// Per-state success of `name` at `iteration`, averaged over its seeds; `None` unless every seed
/// has outcomes of one length.
fn state_rates(runs: &[&RunRecord], iteration: usize) -> Option<Vec<f64>> {
    let outcomes: Vec<&[bool]> = runs
        .iter()
        .map(|r| r.evals.iter().find(|e| e.iteration == iteration).map(|e| e.outcomes.as_slice()))
        .collect::<Option<_>>()?;
    let n = outcomes.first()?.len();
    if n == 0 || outcomes.iter().any(|o| o.len() != n) {
        return None;
    }
    Some((0..n).map(|s| outcomes.iter().filter(|o| o[s]).count() as f64 / outcomes.len() as f64).collect())
}

/// Every pair of [`pairs`] at every iteration both policies evaluated on all their seeds.
pub fn compare(plan: &Plan, runs: &[RunRecord]) -> Vec<Comparison> {
    let mut out = Vec::new();
    for (a, b) in pairs(plan) {
        let ra: Vec<&RunRecord> = runs.iter().filter(|r| r.name == a).collect();
        let rb: Vec<&RunRecord> = runs.iter().filter(|r| r.name == b).collect();
        let Some(first) = ra.first() else { continue };
        for e in &first.evals {
            let it = e.iteration;
            let pct = |rs: &[&RunRecord]| -> Option<Vec<f64>> {
                rs.iter().map(|r| r.evals.iter().find(|x| x.iteration == it).map(|x| x.success_pct)).collect()
            };
            let (Some(pa), Some(pb)) = (pct(&ra), pct(&rb)) else { continue };
            if pb.is_empty() {
                continue;
            }
            let diff = diff_ci95(&pa, &pb);
            let seed = sim::hash::fnv1a(format!("{a}|{b}|{it}").bytes());
            let test = match (state_rates(&ra, it), state_rates(&rb, it)) {
                (Some(x), Some(y)) => paired_permutation(&x, &y, PERMUTATIONS, seed),
                _ => None,
            };
            let paper_diff_pts = paper_diff(&a, &b, it);
            out.push(Comparison {
                verdict: paper_diff_pts.map(|d| verdict(d, &diff, test.as_ref())),
                a: a.clone(),
                b: b.clone(),
                iteration: it,
                seeds: (pa.len(), pb.len()),
                diff,
                test,
                paper_diff_pts,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{DemonstratorKind, Overrides, Scale};
    use crate::run::EvalPoint;
    use train::Outcomes;

    fn run(name: &str, seed: u64, iteration: usize, wins: &[bool]) -> RunRecord {
        let successes = wins.iter().filter(|w| **w).count();
        RunRecord {
            name: name.into(),
            seed,
            dir: "runs/x".into(),
            iterations: iteration,
            evals: vec![EvalPoint {
                iteration,
                episodes: wins.len(),
                successes,
                success_pct: 100.0 * successes as f64 / wins.len() as f64,
                mean_return: 0.0,
                outcomes: Outcomes::new(wins.to_vec()),
            }],
            seconds: 1.0,
            mean_iteration_s: 1.0,
        }
    }

    #[test]
    fn pairs_follow_the_paper_and_only_what_the_plan_trains() {
        let with_h1 = Plan::new(
            Scale::Small,
            &Overrides::default(),
            1,
            1,
            1,
            1,
            DemonstratorKind::Human,
            None,
            Some("low".into()),
        )
        .unwrap();
        let names: Vec<String> = pairs(&with_h1).iter().map(|(a, b)| format!("{a} vs {b}")).collect();
        assert_eq!(
            names,
            [
                "10-O+20-C vs 10-O+20-R",
                "20-O+10-C vs 20-O+10-R",
                "10-O+20-R vs 30-O",
                "10-O+20-C vs 30-O",
                "20-O+10-R vs 30-O",
                "20-O+10-C vs 30-O",
                "30-O vs 30-O-leap"
            ]
        );
        let without =
            Plan::new(Scale::Small, &Overrides::default(), 1, 1, 1, 1, DemonstratorKind::Human, None, None).unwrap();
        assert_eq!(pairs(&without).len(), 6);
    }

    #[test]
    fn a_clear_win_at_200_supports_the_paper_and_a_tie_is_undecided() {
        let plan =
            Plan::new(Scale::Small, &Overrides::default(), 3, 1, 1, 1, DemonstratorKind::Human, None, None).unwrap();
        // 200 states; C wins on 120–124 of them on each seed, R on 10–14 (a subset).
        let wins = |k: usize| -> Vec<bool> { (0..200).map(|s| s < k).collect() };
        let mut runs = Vec::new();
        for (seed, (c, r)) in [(120, 10), (122, 12), (124, 14)].into_iter().enumerate() {
            runs.push(run("10-O+20-C", seed as u64, 200, &wins(c)));
            runs.push(run("10-O+20-R", seed as u64, 200, &wins(r)));
            // 20-O pair: the same states each way, shuffled per seed.
            let alt: Vec<bool> = (0..200).map(|s| (s + seed) % 2 == 0).collect();
            let other: Vec<bool> = alt.iter().map(|w| !w).collect();
            runs.push(run("20-O+10-C", seed as u64, 200, &alt));
            runs.push(run("20-O+10-R", seed as u64, 200, &other));
        }
        let all = compare(&plan, &runs);
        let c = all.iter().find(|c| c.a == "10-O+20-C" && c.b == "10-O+20-R").unwrap();
        assert_eq!((c.iteration, c.seeds), (200, (3, 3)));
        assert!((c.diff.diff - 55.0).abs() < 1e-9, "{:?}", c.diff);
        let t = c.test.unwrap();
        assert!(t.p_value < 0.001 && (t.mean_diff - 0.55).abs() < 1e-9, "{t:?}");
        assert_eq!(c.paper_diff_pts, Some(66.6 - 7.0));
        assert_eq!(c.verdict, Some(Verdict::Supported));
        // 50 % each, on opposite states: no difference, and the paper claims none at 200 (−0.5).
        let tie = all.iter().find(|c| c.a == "20-O+10-C").unwrap();
        assert_eq!(tie.diff.diff, 0.0);
        assert_eq!(tie.verdict, Some(Verdict::Undecided));
        // No 30-O runs: nothing compared against it.
        assert!(all.iter().all(|c| c.b != "30-O"));
    }

    #[test]
    fn the_verdict_rule() {
        let d = |diff: f64, h: f64| DiffCi { diff, half_width: Some(h), df: Some(4.0) };
        let p = |p_value: f64| PermutationTest { states: 200, mean_diff: 0.0, p_value, permutations: 100 };
        assert_eq!(verdict(59.6, &d(40.0, 10.0), Some(&p(0.001))), Verdict::Supported);
        assert_eq!(verdict(59.6, &d(-40.0, 10.0), Some(&p(0.001))), Verdict::Rejected);
        assert_eq!(verdict(59.6, &d(40.0, 50.0), Some(&p(0.001))), Verdict::Undecided, "interval holds 0");
        assert_eq!(verdict(59.6, &d(40.0, 10.0), Some(&p(0.2))), Verdict::Undecided, "p too large");
        assert_eq!(verdict(59.6, &d(40.0, 10.0), None), Verdict::Undecided, "no test");
        assert_eq!(verdict(0.9, &d(-20.0, 5.0), Some(&p(0.01))), Verdict::Rejected, "the paper saw no difference");
        assert_eq!(verdict(0.9, &d(-2.0, 5.0), Some(&p(0.5))), Verdict::Undecided);
    }
}
