//! The study from start to end: demonstrations at the plan's states, a measured estimate of the
//! wall time, π0 and its worst failures, the corrective demonstrations there, every Table I (and
//! H1) policy for every seed, and the outputs. The order is the paper's (Condition A needs π0
//! before its corrective demos); every run goes through one [`Executor`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use sim::rollout::{ActionMode, Trajectory};
use sim::{AdroitModel, EnvState, Evaluator, InitState, LeapNoise, save_init_states};
use train::Trainer;

use crate::demos::{DemoSet, DemoSetSummary, Recorder};
use crate::error::{Result, StudyError};
use crate::failures::{FailureSearch, worst_episodes};
use crate::pace::{LoggedPace, Pace};
use crate::plan::{DemoQuality, EVAL_SET_SEED, EVAL_SET_SIZE, Plan, PolicySpec};
use crate::resume::{PlannedRun, Remaining, completed, pi0_dir, planned_runs, run_dir};
use crate::run::{Executor, RunJob, RunRecord, StudyBar, train_config};
use crate::{plot, table};
use train::progress;

/// The format tag of `manifest.json`.
pub const MANIFEST_FORMAT: &str = "dexrec-experiment-paper-v1";

/// How the study is run (beyond its numbers).
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Continue runs from their checkpoints in `out`.
    pub resume: bool,
    /// Record the originals, measure one iteration, print the estimate and stop.
    pub dry_run: bool,
    /// The command line, for the manifest.
    pub command: Vec<String>,
}

/// The measured cost of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// Threads the probe ran on.
    pub threads: usize,
    /// Seconds of behaviour cloning on 30 demos.
    pub bc_s: f64,
    /// Seconds of one DAPG iteration (sampling, advantages, NPG, value fit).
    pub iteration_s: f64,
    /// Wall-clock seconds per sampled trajectory (the cost of one evaluation episode).
    pub trajectory_s: f64,
    /// Seconds per recorded demonstration (from the originals).
    pub demo_s: f64,
    /// Training runs.
    pub runs: usize,
    /// RL iterations in all.
    pub iterations: usize,
    /// Evaluation episodes in all.
    pub eval_episodes: usize,
    /// The expected wall time of the whole study.
    pub expected_s: f64,
    /// RL iterations the run directories' checkpoints already hold (0 without `--resume`).
    pub done_iterations: usize,
    /// The expected wall time of what is left of it at the probe's pace (`expected_s` without
    /// `--resume`).
    pub remaining_s: f64,
    /// Checkpointed runs on this thread count whose logged iteration times price
    /// `remaining_logged_s`.
    pub logged_runs: usize,
    /// What is left at the pace those runs logged, iteration by iteration (the probe's past
    /// their longest log); `None` without such runs. Grasping policies iterate more slowly than
    /// the probe's, so this is the closer figure once a study has run a while.
    pub remaining_logged_s: Option<f64>,
}

/// Everything `manifest.json` records.
#[derive(Debug, Clone, Serialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: &'static str,
    /// `dexrec` version.
    pub version: &'static str,
    /// The command line.
    pub command: Vec<String>,
    /// Where runs were trained.
    pub executor: String,
    /// Every number used.
    pub plan: Plan,
    /// The evaluation set.
    pub eval_set: serde_json::Value,
    /// How the study's choices fill the paper's gaps.
    pub choices: Vec<&'static str>,
    /// The measured estimate.
    pub estimate: Estimate,
    /// Every demonstration set.
    pub demo_sets: Vec<DemoSetSummary>,
    /// Where each policy's demos came from (set name → count).
    pub policy_demos: BTreeMap<String, Vec<(String, usize)>>,
    /// The initial states of O and R (C's are in `failures`).
    pub states: BTreeMap<String, Vec<InitState>>,
    /// π0's failure searches.
    pub failures: Vec<FailureSearch>,
    /// The π0 runs.
    pub pi0_runs: Vec<RunRecord>,
    /// The Table I / H1 runs.
    pub runs: Vec<RunRecord>,
    /// Mean ± std per policy and evaluated iteration.
    pub results: Vec<table::Cell>,
    /// The paper's pairwise comparisons (differences, intervals, tests, verdicts).
    pub comparisons: Vec<crate::compare::Comparison>,
    /// Wall-clock seconds by phase.
    pub timings: BTreeMap<String, f64>,
}

/// The paper's gaps and how this study fills them (also in the README).
pub const CHOICES: [&str; 8] = [
    "RL runs in the full space for every policy and for π0 (the paper trains π0 and the final policies \
     'in the full operating space').",
    "π0 is trained like the final policies (same iterations unless --pi0-iterations), with the first training \
     seed; its final policy is ranked.",
    "10-O and 20-O are the first 10 and 20 of the 30 originals; 10-R is the first 10 of the 20 random extras.",
    "Random extras are drawn from the full space with seed demo_seed + 1 (not from the evaluation set).",
    "Corrective states are π0's K worst failures (lowest return) on the same evaluation states the table uses; \
     if π0 fails on fewer than K, the lowest-return successes fill up (counted in topped_up).",
    "Demonstrations are recorded once and shared by every training seed; only the RL seed varies (mean ± sample \
     std over seeds).",
    "H1 compares 30-O from joint-level demos (glove-like) with 30-O from the same demonstrator at the same \
     states seen through synthesized Leap frames, a LeapMotion-like sensor model and the real retargeting.",
    "Success is measured with the mean action after BC (iteration 0) and every eval_every iterations, on a \
     prefix of the fixed 1000-state full-space set (seed 0).",
];

fn prepare_dir(opts: &StudyOptions) -> Result<()> {
    let runs = opts.out.join("runs");
    let used = opts.out.join("manifest.json").exists()
        || std::fs::read_dir(&runs).map(|mut d| d.next().is_some()).unwrap_or(false);
    if used && !opts.resume {
        return Err(StudyError::Inconsistent(format!(
            "{} already holds a study (manifest.json or runs/); pass --resume to continue it or choose another -o",
            opts.out.display()
        )));
    }
    for sub in ["runs", "states"] {
        let d = opts.out.join(sub);
        std::fs::create_dir_all(&d).map_err(StudyError::io(&d))?;
    }
    Ok(())
}

fn write_states(out: &Path, name: &str, states: &[InitState]) -> Result<()> {
    save_init_states(&out.join("states").join(format!("{name}.json")), states)
        .map_err(StudyError::sim(format!("the {name} states")))
}

fn write_output(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(StudyError::io(path))
}

/// What a study directory holds: the plan's runs, their checkpoints' iterations, what is left and
/// the pace the checkpoints logged.
struct Checkpointed {
    runs: Vec<PlannedRun>,
    done: Vec<Option<usize>>,
    left: Remaining,
    pace: LoggedPace,
}

impl Checkpointed {
    fn read(plan: &Plan, out: &Path, resume: bool) -> Result<Checkpointed> {
        let runs = planned_runs(plan, out);
        let done = if resume { completed(&runs)? } else { vec![None; runs.len()] };
        let left = Remaining::of(plan, &runs, &done);
        let pace = LoggedPace::read(&runs, &done, plan.threads)?;
        Ok(Checkpointed { runs, done, left, pace })
    }
}

fn probe(plan: &Plan, demos: &[Trajectory], demo_s: f64, held: &Checkpointed) -> Result<Estimate> {
    let left = &held.left;
    let mut cfg = train_config(plan, 1, plan.seeds[0]);
    cfg.eval.episodes = 0;
    cfg.checkpoint_every = 0;
    let t0 = Instant::now();
    let failed = |source| StudyError::Train { what: "the timing probe".into(), source };
    let mut trainer = Trainer::new(&cfg, demos, &()).map_err(failed)?;
    let bc_s = t0.elapsed().as_secs_f64();
    let r = trainer.step(&()).map_err(failed)?;
    let iteration_s = r.time_sampling_s + r.time_advantages_s + r.time_npg_s + r.time_vf_s;
    let trajectory_s = r.time_sampling_s / plan.traj_per_iter as f64;
    let eval_episodes = plan.total_evaluations() * plan.eval_states;
    let corrective: usize = plan.pi0.iter().map(|p| p.corrective).sum();
    let cost = |runs: usize, iterations: usize, episodes: usize| {
        runs as f64 * bc_s
            + iterations as f64 * iteration_s
            + episodes as f64 * trajectory_s
            + corrective as f64 * demo_s
    };
    let expected_s = cost(plan.run_count(), plan.total_iterations(), eval_episodes);
    let remaining_s = cost(left.fresh_runs, left.iterations, left.evaluations * plan.eval_states);
    let logged = &held.pace;
    let remaining_logged_s = (logged.runs > 0).then(|| {
        let at_probe = Pace { iteration_s, trajectory_s };
        cost(left.fresh_runs, 0, 0) + logged.price(plan, &held.runs, &held.done, at_probe)
    });
    Ok(Estimate {
        threads: plan.threads,
        bc_s,
        iteration_s,
        trajectory_s,
        demo_s,
        runs: plan.run_count(),
        iterations: plan.total_iterations(),
        eval_episodes,
        expected_s,
        done_iterations: plan.total_iterations() - left.iterations,
        remaining_s,
        logged_runs: logged.runs,
        remaining_logged_s,
    })
}

/// `" (4 h 10 min at the pace its 14 checkpointed runs logged)"`, or nothing without such runs.
pub fn logged_remainder(e: &Estimate) -> String {
    match e.remaining_logged_s {
        Some(s) => format!(" ({} at the pace its {} checkpointed runs logged)", human_duration(s), e.logged_runs),
        None => String::new(),
    }
}

/// `1 h 05 min`, `3 min 20 s`, `12 s`.
pub fn human_duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

/// A policy's demonstrations in training order, their reset states, and (set, count) sources.
struct PolicyDemos {
    demos: Vec<Trajectory>,
    resets: Vec<EnvState>,
    sources: Vec<(String, usize)>,
}

fn policy_demos(
    spec: &PolicySpec,
    originals: &DemoSet,
    leap: Option<&DemoSet>,
    random: &DemoSet,
    corrective: &BTreeMap<usize, DemoSet>,
) -> Result<PolicyDemos> {
    let o = match spec.quality {
        DemoQuality::Clean => originals,
        DemoQuality::Leap => {
            leap.ok_or_else(|| StudyError::Inconsistent("the H1 policy needs the LeapMotion-like originals".into()))?
        }
    };
    let mut demos = o.first(spec.originals).to_vec();
    let mut resets = o.first_states(spec.originals).to_vec();
    let mut sources = vec![(o.name.clone(), spec.originals)];
    if spec.random > 0 {
        demos.extend_from_slice(random.first(spec.random));
        resets.extend_from_slice(random.first_states(spec.random));
        sources.push((random.name.clone(), spec.random));
    }
    if spec.corrective > 0 {
        let c = corrective
            .get(&spec.originals)
            .ok_or_else(|| StudyError::Inconsistent(format!("{}: no corrective set for its originals", spec.name)))?;
        if c.demos.len() != spec.corrective {
            return Err(StudyError::Inconsistent(format!(
                "{}: {} corrective demos recorded, {} needed",
                spec.name,
                c.demos.len(),
                spec.corrective
            )));
        }
        demos.extend_from_slice(&c.demos);
        resets.extend_from_slice(&c.reset_states);
        sources.push((c.name.clone(), spec.corrective));
    }
    if demos.len() != spec.total() {
        return Err(StudyError::Inconsistent(format!(
            "{}: {} demos, Table I says {}",
            spec.name,
            demos.len(),
            spec.total()
        )));
    }
    Ok(PolicyDemos { demos, resets, sources })
}

/// Runs the study; writes table.md, table.csv, curves.svg and manifest.json into `opts.out`.
pub fn run(plan: &Plan, opts: &StudyOptions, exec: &dyn Executor) -> Result<Manifest> {
    let started = Instant::now();
    let mut timings = BTreeMap::new();
    let noise: Option<LeapNoise> = plan
        .h1_noise
        .as_deref()
        .map(str::parse)
        .transpose()
        .map_err(|e: String| StudyError::Inconsistent(format!("--noise: {e}")))?;
    let model = AdroitModel::load().map_err(StudyError::sim("loading the Adroit model"))?;
    let recorder = Recorder::new(&model, plan)?;
    prepare_dir(opts)?;
    let out = &opts.out;

    // Demonstrations at fixed states.
    let t = Instant::now();
    let eval_states = plan.eval_states();
    write_states(out, "eval", &eval_states)?;
    let originals = recorder.record("originals", &plan.original_states(), None)?;
    let demo_s = originals.summary.seconds / originals.demos.len().max(1) as f64;
    let random = recorder.record("random", &plan.random_states(), None)?;
    let leap = match &noise {
        Some(n) => Some(recorder.record("originals-leap", &originals.states, Some(n))?),
        None => None,
    };
    write_states(out, "originals", &originals.states)?;
    write_states(out, "random", &random.states)?;
    timings.insert("demos_s".to_string(), t.elapsed().as_secs_f64());

    // The estimate, from one measured iteration, of the whole plan and of what its checkpoints
    // lack.
    let held = Checkpointed::read(plan, out, opts.resume)?;
    let estimate = probe(plan, &originals.demos, demo_s, &held)?;
    let resumed = if estimate.done_iterations > 0 {
        format!(
            "; --resume: the checkpoints hold {} of those iterations, {} remain{}",
            estimate.done_iterations,
            human_duration(estimate.remaining_s),
            logged_remainder(&estimate)
        )
    } else {
        String::new()
    };
    eprintln!(
        "dexrec experiment paper ({}): {} runs, {} DAPG iterations × {} trajectories, {} evaluation episodes; \
         one iteration took {:.2} s on {} threads → expected wall time {}{resumed}",
        plan.scale.name(),
        estimate.runs,
        estimate.iterations,
        plan.traj_per_iter,
        estimate.eval_episodes,
        estimate.iteration_s,
        estimate.threads,
        human_duration(estimate.expected_s)
    );
    tracing::info!(
        expected_s = estimate.expected_s,
        remaining_s = estimate.remaining_s,
        done_iterations = estimate.done_iterations,
        iteration_s = estimate.iteration_s,
        "estimate"
    );
    let mut demo_sets = vec![originals.summary.clone(), random.summary.clone()];
    demo_sets.extend(leap.iter().map(|l| l.summary.clone()));
    let mut states = BTreeMap::new();
    states.insert("originals".to_string(), originals.states.clone());
    states.insert("random".to_string(), random.states.clone());
    let mut manifest = Manifest {
        format: MANIFEST_FORMAT,
        version: env!("CARGO_PKG_VERSION"),
        command: opts.command.clone(),
        executor: exec.describe(),
        plan: plan.clone(),
        eval_set: serde_json::json!({
            "space": "full", "seed": EVAL_SET_SEED, "size": EVAL_SET_SIZE, "used": plan.eval_states,
            "file": "states/eval.json",
        }),
        choices: CHOICES.to_vec(),
        estimate,
        demo_sets,
        policy_demos: BTreeMap::new(),
        states,
        failures: Vec::new(),
        pi0_runs: Vec::new(),
        runs: Vec::new(),
        results: Vec::new(),
        comparisons: Vec::new(),
        timings: BTreeMap::new(),
    };
    if opts.dry_run {
        manifest.timings = timings;
        return Ok(manifest);
    }

    let bar = StudyBar::new(held.left.iterations);
    let t = Instant::now();
    // π0 first, and every run whose demos already exist (a pool trains them side by side).
    let mut pi0_tickets = Vec::new();
    for p in &plan.pi0 {
        let seed = plan.seeds[0];
        let job = RunJob {
            name: p.name.clone(),
            seed,
            dir: pi0_dir(out, &p.name),
            config: train_config(plan, plan.pi0_iterations, seed),
            demos: originals.first(p.originals).to_vec(),
            reset_states: originals.first_states(p.originals).to_vec(),
        };
        pi0_tickets.push(exec.submit(job)?);
    }
    let mut tickets: BTreeMap<(u64, usize), usize> = BTreeMap::new();
    let corrective_specs =
        |with: bool| plan.policies.iter().enumerate().filter(move |(_, s)| (s.corrective > 0) == with);
    let mut corrective: BTreeMap<usize, DemoSet> = BTreeMap::new();
    let submit = |spec: &PolicySpec,
                  seed: u64,
                  corrective: &BTreeMap<usize, DemoSet>,
                  sources_out: &mut BTreeMap<String, Vec<(String, usize)>>|
     -> Result<usize> {
        let PolicyDemos { demos, resets: reset_states, sources } =
            policy_demos(spec, &originals, leap.as_ref(), &random, corrective)?;
        sources_out.insert(spec.name.clone(), sources);
        exec.submit(RunJob {
            name: spec.name.clone(),
            seed,
            dir: run_dir(out, &spec.name, seed),
            config: train_config(plan, plan.iterations, seed),
            demos,
            reset_states,
        })
    };
    for seed in &plan.seeds {
        for (i, spec) in corrective_specs(false) {
            tickets.insert((*seed, i), submit(spec, *seed, &corrective, &mut manifest.policy_demos)?);
        }
    }

    // π0's worst failures on the evaluation states, and the corrective demos there.
    let evaluator = Evaluator::new(model.clone(), plan.threads).with_horizon(plan.horizon);
    for (p, ticket) in plan.pi0.iter().zip(pi0_tickets) {
        bar.start(&p.name, plan.seeds[0]);
        let (record, policy) = exec.wait(ticket, &bar)?;
        let eval_bar = progress::bar(eval_states.len() as u64, "failures");
        let results = evaluator
            .evaluate(&policy, &eval_states, ActionMode::Mean, || eval_bar.inc(1))
            .map_err(StudyError::sim(format!("evaluating {}", p.name)))?;
        eval_bar.finish_and_clear();
        let (failures, topped_up, worst) = worst_episodes(&results, p.corrective);
        if topped_up > 0 {
            tracing::warn!(
                pi0 = %p.name,
                failures,
                wanted = p.corrective,
                "π0 failed on fewer states than corrective demos are needed; the lowest-return successes fill up"
            );
        }
        tracing::info!(pi0 = %p.name, failures, episodes = results.len(), "failures ranked");
        let c_states: Vec<InitState> = worst.iter().map(|c| c.init.clone()).collect();
        let set_name = format!("corrective-{}-O", p.originals);
        write_states(out, &set_name, &c_states)?;
        let set = recorder.record(&set_name, &c_states, None)?;
        manifest.demo_sets.push(set.summary.clone());
        corrective.insert(p.originals, set);
        manifest.failures.push(FailureSearch {
            pi0: p.name.clone(),
            seed: record.seed,
            policy: record.dir.join("policy.json"),
            episodes: results.len(),
            failures,
            success_pct: 100.0 * (results.len() - failures) as f64 / results.len().max(1) as f64,
            wanted: p.corrective,
            topped_up,
            corrective: worst,
        });
        manifest.pi0_runs.push(record);
    }
    timings.insert("pi0_s".to_string(), t.elapsed().as_secs_f64());

    // Condition A and B use the same number of extra demos.
    for a in plan.policies.iter().filter(|p| p.corrective > 0) {
        let b = plan.policies.iter().find(|b| b.random > 0 && b.originals == a.originals && b.quality == a.quality);
        let c = corrective.get(&a.originals).map(|c| c.demos.len());
        if c != Some(a.corrective) {
            return Err(StudyError::Inconsistent(format!(
                "{}: {c:?} corrective demos, {} needed",
                a.name, a.corrective
            )));
        }
        if let Some(b) = b
            && !(b.random == a.corrective && random.first(b.random).len() == a.corrective)
        {
            return Err(StudyError::Inconsistent(format!(
                "{} and {} must use the same number of extra demos",
                a.name, b.name
            )));
        }
    }
    for seed in &plan.seeds {
        for (i, spec) in corrective_specs(true) {
            tickets.insert((*seed, i), submit(spec, *seed, &corrective, &mut manifest.policy_demos)?);
        }
    }

    // Every policy, every seed, in plan order.
    let t = Instant::now();
    for seed in &plan.seeds {
        for (i, spec) in plan.policies.iter().enumerate() {
            bar.start(&spec.name, *seed);
            let (record, _) = exec.wait(tickets[&(*seed, i)], &bar)?;
            manifest.runs.push(record);
        }
    }
    bar.bar.finish_and_clear();
    timings.insert("policies_s".to_string(), t.elapsed().as_secs_f64());

    manifest.results = table::aggregate(&plan.policies, &manifest.runs);
    let t = Instant::now();
    manifest.comparisons = crate::compare::compare(plan, &manifest.runs);
    write_output(
        &out.join("table.md"),
        &table::markdown(plan, &manifest.results, &manifest.comparisons, &manifest.failures),
    )?;
    write_output(&out.join("table.csv"), &table::csv(plan, &manifest.runs))?;
    write_output(&out.join("curves.svg"), &plot::curves_svg(plan, &manifest.results))?;
    timings.insert("outputs_s".to_string(), t.elapsed().as_secs_f64());
    timings.insert("total_s".to_string(), started.elapsed().as_secs_f64());
    manifest.timings = timings;
    let text = serde_json::to_string_pretty(&manifest)
        .map_err(|source| StudyError::Json { what: "manifest.json".into(), source })?;
    write_output(&out.join("manifest.json"), &(text + "\n"))?;
    Ok(manifest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_well() {
        assert_eq!(human_duration(12.4), "12 s");
        assert_eq!(human_duration(200.0), "3 min 20 s");
        assert_eq!(human_duration(3900.0), "1 h 05 min");
    }
}
