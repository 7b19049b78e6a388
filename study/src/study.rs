//! The study from start to end: demonstrations at the plan's states, a measured estimate of the
//! wall time, π0 and its worst failures, the corrective demonstrations there, every Table I (and
//! H1) policy for every seed, and the outputs. The order is the paper's (Condition A needs π0
//! before its corrective demos); every run goes through one [`Executor`]. [`run`] reads as that
//! sequence of steps, each a method of the study's context.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use demonstrators::{LeapNoise, NoiseError};
use sim::rollout::ActionMode;
use sim::{AdroitModel, Evaluator, InitState, save_init_states};
use train::progress;

use crate::demo_sets::{DemoSets, PolicyDemos};
use crate::demos::{DemoSet, Recorder};
use crate::error::{Result, StudyError};
use crate::estimate::{Checkpointed, announce, probe};
use crate::failures::FailureSearch;
use crate::manifest::Manifest;
use crate::plan::Plan;
use crate::resume::{pi0_dir, run_dir};
use crate::run::{Executor, RunJob, RunRecord, StudyBar, train_config};
use crate::{compare, plot, table};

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

/// Runs the study; writes table.md, table.csv, curves.svg and manifest.json into `opts.out`.
pub fn run(plan: &Plan, opts: &StudyOptions, exec: &dyn Executor) -> Result<Manifest> {
    let started = Instant::now();
    let mut timings = BTreeMap::new();
    let noise = leap_noise(plan)?;
    let study = Study::open(plan, opts, exec)?;

    let t = Instant::now();
    let eval_states = study.evaluation_set()?;
    let mut sets = study.originals(noise.as_ref())?;
    timings.insert("demos_s".to_string(), t.elapsed().as_secs_f64());

    // The estimate, from one measured iteration, of the whole plan and of what its checkpoints
    // lack.
    let held = Checkpointed::read(plan, &opts.out, opts.resume)?;
    let estimate = probe(plan, &sets.originals.demos, sets.demo_s(), &held)?;
    announce(plan, &estimate);
    let mut manifest = Manifest::begin(plan, &opts.command, exec.describe(), estimate, &sets);
    if opts.dry_run {
        manifest.timings = timings;
        return Ok(manifest);
    }

    let bar = StudyBar::new(held.left.iterations);
    let t = Instant::now();
    // π0 first, and every run whose demos already exist (a pool trains them side by side).
    let pi0_tickets = study.submit_pi0(&sets.originals)?;
    let mut tickets = Tickets::new();
    study.submit_policies(false, &sets, &mut tickets, &mut manifest)?;
    study.rank_failures(pi0_tickets, &eval_states, &bar, &mut sets, &mut manifest)?;
    timings.insert("pi0_s".to_string(), t.elapsed().as_secs_f64());

    sets.check_extras(plan)?;
    study.submit_policies(true, &sets, &mut tickets, &mut manifest)?;

    let t = Instant::now();
    manifest.runs = study.wait_policies(&tickets, &bar)?;
    bar.bar.finish_and_clear();
    timings.insert("policies_s".to_string(), t.elapsed().as_secs_f64());

    timings.insert("outputs_s".to_string(), study.write_tables(&mut manifest)?);
    timings.insert("total_s".to_string(), started.elapsed().as_secs_f64());
    manifest.timings = timings;
    manifest.write(&opts.out)?;
    Ok(manifest)
}

/// The H1 sensor noise (`--noise`), if H1 runs.
fn leap_noise(plan: &Plan) -> Result<Option<LeapNoise>> {
    plan.h1_noise
        .as_deref()
        .map(str::parse)
        .transpose()
        .map_err(|e: NoiseError| StudyError::Inconsistent(format!("--noise: {e}")))
}

/// The Table I (and H1) runs submitted so far: (seed, index in the plan) → executor ticket.
type Tickets = BTreeMap<(u64, usize), usize>;

/// What every step of a study uses: the plan, the output directory, the executor, the model and
/// the demonstrator.
struct Study<'a> {
    plan: &'a Plan,
    out: &'a Path,
    exec: &'a dyn Executor,
    model: AdroitModel,
    recorder: Recorder,
}

impl<'a> Study<'a> {
    /// Loads the model and the demonstrator, and prepares the output directory (refusing a used
    /// one without `--resume`).
    fn open(plan: &'a Plan, opts: &'a StudyOptions, exec: &'a dyn Executor) -> Result<Study<'a>> {
        let model = AdroitModel::load().map_err(StudyError::sim("loading the Adroit model"))?;
        let recorder = Recorder::new(&model, plan)?;
        prepare_dir(opts)?;
        Ok(Study { plan, out: &opts.out, exec, model, recorder })
    }

    /// The evaluation states (a prefix of the fixed 1000-state set), written to `states/eval.json`.
    fn evaluation_set(&self) -> Result<Vec<InitState>> {
        let eval_states = self.plan.eval_states();
        write_states(self.out, "eval", &eval_states)?;
        Ok(eval_states)
    }

    /// The demonstrations at fixed states: the originals, the random extras and the
    /// LeapMotion-like originals; O's and R's states written to `states/`.
    fn originals(&self, noise: Option<&LeapNoise>) -> Result<DemoSets> {
        let sets = DemoSets::record(&self.recorder, self.plan, noise)?;
        write_states(self.out, "originals", &sets.originals.states)?;
        write_states(self.out, "random", &sets.random.states)?;
        Ok(sets)
    }

    /// Submits every π0 run (first training seed, its prefix of the originals); their tickets in
    /// `plan.pi0` order.
    fn submit_pi0(&self, originals: &DemoSet) -> Result<Vec<usize>> {
        let plan = self.plan;
        let seed = plan.seeds[0];
        let mut tickets = Vec::new();
        for p in &plan.pi0 {
            let job = RunJob {
                name: p.name.clone(),
                seed,
                dir: pi0_dir(self.out, &p.name),
                config: train_config(plan, plan.pi0_iterations, seed),
                demos: originals.first(p.originals).to_vec(),
                reset_states: originals.first_states(p.originals).to_vec(),
            };
            tickets.push(self.exec.submit(job)?);
        }
        Ok(tickets)
    }

    /// Submits, seed by seed in plan order, every policy with corrective demos (`corrective`) or
    /// every one without; the manifest keeps where each policy's demos came from.
    fn submit_policies(
        &self,
        corrective: bool,
        sets: &DemoSets,
        tickets: &mut Tickets,
        manifest: &mut Manifest,
    ) -> Result<()> {
        let plan = self.plan;
        for seed in &plan.seeds {
            for (i, spec) in plan.policies.iter().enumerate().filter(|(_, s)| (s.corrective > 0) == corrective) {
                let PolicyDemos { demos, resets: reset_states, sources } = sets.for_policy(spec)?;
                manifest.policy_demos.insert(spec.name.clone(), sources);
                let ticket = self.exec.submit(RunJob {
                    name: spec.name.clone(),
                    seed: *seed,
                    dir: run_dir(self.out, &spec.name, *seed),
                    config: train_config(plan, plan.iterations, *seed),
                    demos,
                    reset_states,
                })?;
                tickets.insert((*seed, i), ticket);
            }
        }
        Ok(())
    }

    /// π0's worst failures on the evaluation states, and the corrective demos there: waits for
    /// each π0 run, evaluates its policy, ranks its episodes and records the corrective set
    /// (written to `states/corrective-N-O.json`, kept in `sets.corrective`). The manifest keeps
    /// the search, the run and the new set's summary.
    fn rank_failures(
        &self,
        pi0_tickets: Vec<usize>,
        eval_states: &[InitState],
        bar: &StudyBar,
        sets: &mut DemoSets,
        manifest: &mut Manifest,
    ) -> Result<()> {
        let plan = self.plan;
        let evaluator = Evaluator::new(self.model.clone(), plan.threads).with_horizon(plan.horizon);
        for (p, ticket) in plan.pi0.iter().zip(pi0_tickets) {
            bar.start(&p.name, plan.seeds[0]);
            let (record, policy) = self.exec.wait(ticket, bar)?;
            let eval_bar = progress::bar(eval_states.len() as u64, "failures");
            let results = evaluator
                .evaluate(&policy, eval_states, ActionMode::Mean, || eval_bar.inc(1))
                .map_err(StudyError::sim(format!("evaluating {}", p.name)))?;
            eval_bar.finish_and_clear();
            let search = FailureSearch::of(p, &record, &results);
            let c_states = search.states();
            let set_name = format!("corrective-{}-O", p.originals);
            write_states(self.out, &set_name, &c_states)?;
            let set = self.recorder.record(&set_name, &c_states, None)?;
            manifest.demo_sets.push(set.summary.clone());
            sets.corrective.insert(p.originals, set);
            manifest.failures.push(search);
            manifest.pi0_runs.push(record);
        }
        Ok(())
    }

    /// Waits for every policy, every seed, in plan order.
    fn wait_policies(&self, tickets: &Tickets, bar: &StudyBar) -> Result<Vec<RunRecord>> {
        let mut runs = Vec::new();
        for seed in &self.plan.seeds {
            for (i, spec) in self.plan.policies.iter().enumerate() {
                bar.start(&spec.name, *seed);
                let (record, _) = self.exec.wait(tickets[&(*seed, i)], bar)?;
                runs.push(record);
            }
        }
        Ok(runs)
    }

    /// The results and comparisons (into the manifest), and table.md, table.csv and curves.svg;
    /// returns the seconds the comparisons and files took.
    fn write_tables(&self, manifest: &mut Manifest) -> Result<f64> {
        let (plan, out) = (self.plan, self.out);
        manifest.results = table::aggregate(&plan.policies, &manifest.runs);
        let t = Instant::now();
        manifest.comparisons = compare::compare(plan, &manifest.runs);
        write_output(
            &out.join("table.md"),
            &table::markdown(plan, &manifest.results, &manifest.comparisons, &manifest.failures),
        )?;
        write_output(&out.join("table.csv"), &table::csv(plan, &manifest.runs))?;
        write_output(&out.join("curves.svg"), &plot::curves_svg(plan, &manifest.results))?;
        Ok(t.elapsed().as_secs_f64())
    }
}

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
