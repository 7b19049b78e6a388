//! The session's stage machine, without I/O: given a session's record, the demos tagged with it
//! and its jobs as last seen, [`advance`] says the stage, the state to arm next, the job to
//! submit (at most one per call) and the view the page shows. The driver
//! ([`super::Sessions`]) runs it on every event, submits what it asks and persists the record.
//!
//! A demo answers a state of the session when it is tagged `session:<id>` and `original` (or
//! `extra`), is not excluded, and was recorded from that state: each state takes the oldest such
//! demo. A state whose demo is deleted or excluded is asked for again until its list's job is
//! queued (π0's for originals, the final job for both).

use jobs::JobState;
use protocol::{
    DemoRecord, SessionNext, SessionProgress, SessionProtocol, SessionQueueEntry, SessionRecord, SessionView, SlotKind,
    Stage, SystemTag,
};
use sim::InitState;

/// One of a session's jobs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JobSlot {
    /// π0's training.
    Pi0,
    /// π0's ranking (worst `extras` for corrective, 0 for random).
    Ranking,
    /// The final training.
    Final,
    /// The final policy's evaluation (a ranking, worst 0).
    FinalEval,
}

impl JobSlot {
    /// Every slot, in the order they run.
    pub const ALL: [JobSlot; 4] = [JobSlot::Pi0, JobSlot::Ranking, JobSlot::Final, JobSlot::FinalEval];

    /// The name in job names and the view's `jobs`.
    pub fn as_str(self) -> &'static str {
        match self {
            JobSlot::Pi0 => "pi0",
            JobSlot::Ranking => "ranking",
            JobSlot::Final => "final",
            JobSlot::FinalEval => "final_eval",
        }
    }

    /// What the job does, in an error.
    fn describe(self) -> &'static str {
        match self {
            JobSlot::Pi0 => "π0's training",
            JobSlot::Ranking => "π0's ranking",
            JobSlot::Final => "the final training",
            JobSlot::FinalEval => "the final policy's evaluation",
        }
    }

    /// The slot's job id in a record.
    pub fn job(self, r: &SessionRecord) -> Option<i64> {
        match self {
            JobSlot::Pi0 => r.jobs.pi0,
            JobSlot::Ranking => r.jobs.ranking,
            JobSlot::Final => r.jobs.final_,
            JobSlot::FinalEval => r.jobs.final_eval,
        }
    }

    /// Sets the slot's job id.
    pub fn set_job(self, r: &mut SessionRecord, id: Option<i64>) {
        match self {
            JobSlot::Pi0 => r.jobs.pi0 = id,
            JobSlot::Ranking => r.jobs.ranking = id,
            JobSlot::Final => r.jobs.final_ = id,
            JobSlot::FinalEval => r.jobs.final_eval = id,
        }
    }

    /// Submissions of the slot's job so far.
    pub fn attempts(self, r: &SessionRecord) -> u32 {
        match self {
            JobSlot::Pi0 => r.attempts.pi0,
            JobSlot::Ranking => r.attempts.ranking,
            JobSlot::Final => r.attempts.final_,
            JobSlot::FinalEval => r.attempts.final_eval,
        }
    }

    fn attempts_mut(self, r: &mut SessionRecord) -> &mut u32 {
        match self {
            JobSlot::Pi0 => &mut r.attempts.pi0,
            JobSlot::Ranking => &mut r.attempts.ranking,
            JobSlot::Final => &mut r.attempts.final_,
            JobSlot::FinalEval => &mut r.attempts.final_eval,
        }
    }

    /// The job's name for its `attempt`-th submission: `session 3 pi0`, then
    /// `session 3 pi0 (attempt 2)`. Names are how a submission is found again after a crash
    /// between submitting and persisting.
    pub fn job_name(self, session: i64, attempt: u32) -> String {
        if attempt <= 1 {
            format!("session {session} {}", self.as_str())
        } else {
            format!("session {session} {} (attempt {attempt})", self.as_str())
        }
    }
}

/// A job as the machine sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSeen {
    /// Where it is.
    pub state: JobState,
    /// Why it failed.
    pub error: Option<String>,
}

/// A done ranking job's result, as the machine needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct RankOutcome {
    /// The policy's success fraction on the evaluation states.
    pub success_rate: f64,
    /// The ranked states, in rank order: (state, return, success).
    pub entries: Vec<(InitState, f64, bool)>,
    /// Whether successes filled the list up.
    pub filled_with_successes: bool,
}

/// What [`advance`] is given.
#[derive(Debug, Clone, Default)]
pub struct Seen {
    /// The session's jobs by slot (`None`: not submitted, or unknown to the queue).
    pub jobs: [Option<JobSeen>; 4],
    /// The ranking job's result, once it is done and was read.
    pub ranking: Option<RankOutcome>,
    /// The final evaluation's, likewise.
    pub final_eval: Option<RankOutcome>,
}

impl Seen {
    fn job(&self, slot: JobSlot) -> Option<&JobSeen> {
        self.jobs[slot as usize].as_ref()
    }
}

/// A job to submit.
#[derive(Debug, Clone, PartialEq)]
pub struct Submit {
    /// Which.
    pub slot: JobSlot,
    /// Its name ([`JobSlot::job_name`]).
    pub name: String,
    /// What it does.
    pub work: Work,
}

/// What a submitted job does.
#[derive(Debug, Clone, PartialEq)]
pub enum Work {
    /// Train on these demos, in order.
    Train(Vec<i64>),
    /// Rank the policy of job `policy_job` on the evaluation states, listing `worst`.
    Rank {
        /// The done training job.
        policy_job: i64,
        /// K.
        worst: usize,
    },
}

/// What [`advance`] answers.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The record, updated (stage, results folded in, the submission's attempt counted).
    pub record: SessionRecord,
    /// The job to submit now, if any (its id goes into `record` once known).
    pub submit: Option<Submit>,
    /// The view.
    pub view: SessionView,
}

/// Whether a demo was recorded from `state` (the ball and the target; sampled states carry no
/// joints).
fn same_state(a: &InitState, b: &InitState) -> bool {
    let close = |x: &[f64; 3], y: &[f64; 3]| x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 1e-9);
    close(&a.obj_pos, &b.obj_pos) && close(&a.target_pos, &b.target_pos) && a.qpos == b.qpos && a.qvel == b.qvel
}

/// The demo answering each state of `states` (from `demos` with the tags of `kind`).
fn answers(session: i64, kind: SlotKind, states: &[InitState], demos: &[DemoRecord]) -> Vec<Option<i64>> {
    let tag = match kind {
        SlotKind::Original => SystemTag::Original,
        SlotKind::Extra => SystemTag::Extra,
    };
    let mut candidates: Vec<&DemoRecord> =
        demos.iter().filter(|d| d.has(SystemTag::Session(session)) && d.has(tag) && !d.excluded()).collect();
    candidates.sort_by_key(|d| d.id);
    let mut used = vec![false; candidates.len()];
    states
        .iter()
        .map(|s| {
            let i = candidates.iter().enumerate().position(|(i, d)| !used[i] && same_state(&d.init_state, s))?;
            used[i] = true;
            Some(candidates[i].id)
        })
        .collect()
}

fn progress(answered: &[Option<i64>]) -> SessionProgress {
    let demos: Vec<i64> = answered.iter().flatten().copied().collect();
    SessionProgress { done: demos.len(), of: answered.len(), demos }
}

fn first_missing(kind: SlotKind, states: &[InitState], answered: &[Option<i64>], ranks: bool) -> Option<SessionNext> {
    let index = answered.iter().position(Option::is_none)?;
    Some(SessionNext {
        kind,
        index,
        of: states.len(),
        label: SessionNext::label_of(kind, index, states.len()),
        rank: ranks.then_some(index + 1),
        init: states[index].clone(),
    })
}

/// The states of the session's extras, once known (corrective: after the ranking).
fn extra_states(r: &SessionRecord) -> Option<Vec<InitState>> {
    match r.request.protocol {
        SessionProtocol::Random => Some(r.request.random_extra_states()),
        SessionProtocol::Corrective if r.jobs.ranking.is_some() && !r.queue.is_empty() => {
            Some(r.queue.iter().map(|e| e.init.clone()).collect())
        }
        SessionProtocol::Corrective => None,
    }
}

/// Where a job stands: still to submit, running, failed (its message), done.
enum Standing {
    Submit,
    Running,
    Failed(String),
    Done,
}

fn standing(r: &SessionRecord, seen: &Seen, slot: JobSlot) -> Standing {
    let Some(id) = slot.job(r) else { return Standing::Submit };
    match seen.job(slot) {
        None => Standing::Failed(format!(
            "{} (job {id}) is gone from the job queue; retry queues it again",
            slot.describe()
        )),
        Some(j) => match j.state {
            JobState::Queued | JobState::Running => Standing::Running,
            JobState::Done => Standing::Done,
            JobState::Failed | JobState::Cancelled => Standing::Failed(format!(
                "{} (job {id}) {}: {}",
                slot.describe(),
                j.state.as_str(),
                j.error.as_deref().unwrap_or("no reason given")
            )),
        },
    }
}

/// The next stage of a session, the state to arm, the job to submit and the view.
pub fn advance(record: &SessionRecord, demos: &[DemoRecord], seen: &Seen) -> Plan {
    let mut r = record.clone();
    let id = r.id;
    let originals = r.request.original_states();
    let mut original_answers = answers(id, SlotKind::Original, &originals, demos);
    // Fold in the results that arrived.
    if r.jobs.ranking.is_some()
        && r.pi0_success.is_none()
        && let Some(outcome) = &seen.ranking
    {
        r.pi0_success = Some(outcome.success_rate);
        r.queue_filled_with_successes = outcome.filled_with_successes;
        if r.request.protocol == SessionProtocol::Corrective {
            r.queue = outcome
                .entries
                .iter()
                .enumerate()
                .map(|(i, (init, ret, success))| SessionQueueEntry {
                    rank: i + 1,
                    init: init.clone(),
                    pi0_return: *ret,
                    pi0_succeeded: *success,
                    answered_by: None,
                })
                .collect();
        }
    }
    if r.jobs.final_eval.is_some()
        && r.final_success.is_none()
        && let Some(outcome) = &seen.final_eval
    {
        r.final_success = Some(outcome.success_rate);
    }
    let extras = extra_states(&r);
    let extra_answers = extras.as_ref().map(|e| answers(id, SlotKind::Extra, e, demos));
    let corrective = r.request.protocol == SessionProtocol::Corrective;

    let mut submit: Option<(JobSlot, Work)> = None;
    let mut next = None;
    let mut error = None;
    let stage = 'stage: {
        if r.cancelled {
            break 'stage Stage::Cancelled;
        }
        if let Some(e) = &r.submit_error {
            error = Some(e.clone());
            break 'stage Stage::Failed;
        }
        let mut failed = |message: String| {
            error = Some(message);
            Stage::Failed
        };
        // π0.
        match standing(&r, seen, JobSlot::Pi0) {
            Standing::Submit => {
                next = first_missing(SlotKind::Original, &originals, &original_answers, false);
                if next.is_some() {
                    break 'stage Stage::Originals;
                }
                submit = Some((JobSlot::Pi0, Work::Train(original_answers.iter().flatten().copied().collect())));
                break 'stage Stage::TrainingPi0;
            }
            Standing::Running => break 'stage Stage::TrainingPi0,
            Standing::Failed(m) => break 'stage failed(m),
            Standing::Done => {}
        }
        let pi0 = r.jobs.pi0.unwrap_or_default();
        // The ranking: the queue (corrective), π0's success (both).
        match standing(&r, seen, JobSlot::Ranking) {
            Standing::Submit => {
                let worst = if corrective { r.request.extras } else { 0 };
                submit = Some((JobSlot::Ranking, Work::Rank { policy_job: pi0, worst }));
                if corrective {
                    break 'stage Stage::Ranking;
                }
            }
            Standing::Running => {
                if corrective {
                    break 'stage Stage::Ranking;
                }
            }
            Standing::Failed(m) => break 'stage failed(m),
            Standing::Done => {
                if corrective && r.queue.is_empty() {
                    // Done, its result not read yet (or it listed nothing: refused at submission,
                    // since extras ≥ 1 and eval_states ≥ extras).
                    break 'stage Stage::Ranking;
                }
            }
        }
        // The extras (and any original asked for again).
        let (Some(extras), Some(extra_answers)) = (&extras, &extra_answers) else {
            break 'stage Stage::Ranking;
        };
        match standing(&r, seen, JobSlot::Final) {
            Standing::Submit => {
                next = first_missing(SlotKind::Original, &originals, &original_answers, false)
                    .or_else(|| first_missing(SlotKind::Extra, extras, extra_answers, corrective));
                if next.is_some() {
                    break 'stage Stage::Extras;
                }
                if submit.is_none() {
                    let demos = original_answers.iter().chain(extra_answers).flatten().copied().collect();
                    submit = Some((JobSlot::Final, Work::Train(demos)));
                }
                break 'stage Stage::TrainingFinal;
            }
            Standing::Running => break 'stage Stage::TrainingFinal,
            Standing::Failed(m) => break 'stage failed(m),
            Standing::Done => {}
        }
        let final_job = r.jobs.final_.unwrap_or_default();
        match standing(&r, seen, JobSlot::FinalEval) {
            Standing::Submit => {
                if submit.is_none() {
                    submit = Some((JobSlot::FinalEval, Work::Rank { policy_job: final_job, worst: 0 }));
                }
                break 'stage Stage::TrainingFinal;
            }
            Standing::Running => break 'stage Stage::TrainingFinal,
            Standing::Failed(m) => break 'stage failed(m),
            Standing::Done => {}
        }
        if r.final_success.is_none() || r.pi0_success.is_none() {
            // A result still to read, or random's π0 ranking still running.
            if let Standing::Failed(m) = standing(&r, seen, JobSlot::Ranking) {
                break 'stage failed(m);
            }
            break 'stage Stage::TrainingFinal;
        }
        Stage::Done
    };
    r.stage = stage;
    r.error = error;
    let submit = submit.filter(|_| stage != Stage::Failed && stage != Stage::Cancelled).map(|(slot, work)| {
        let attempt = slot.attempts_mut(&mut r);
        *attempt += 1;
        let name = slot.job_name(id, *attempt);
        Submit { slot, name, work }
    });
    if stage != Stage::Originals && stage != Stage::Extras {
        next = None;
    }
    // The view: the record with who answered what.
    let mut queue = r.queue.clone();
    if let Some(answers) = &extra_answers
        && corrective
    {
        for (entry, by) in queue.iter_mut().zip(answers) {
            entry.answered_by = *by;
        }
    }
    if original_answers.len() != originals.len() {
        original_answers.resize(originals.len(), None);
    }
    let extras_progress = match &extra_answers {
        Some(a) => progress(a),
        None => SessionProgress { done: 0, of: r.request.extras, demos: vec![] },
    };
    let view = SessionView {
        id,
        protocol: r.request.protocol,
        stage,
        created_wall_us: r.created_wall_us,
        originals: progress(&original_answers),
        extras: extras_progress,
        jobs: r.jobs,
        queue,
        queue_filled_with_successes: r.queue_filled_with_successes,
        pi0_success: r.pi0_success,
        final_success: r.final_success,
        error: r.error.clone(),
        next,
        request: r.request.clone(),
    };
    Plan { record: r, submit, view }
}

/// Why a session cannot be retried.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RetryError {
    /// Only a failed session is retried.
    #[error("session {id} is {stage}, not failed: only a failed session is retried")]
    NotFailed {
        /// The session.
        id: i64,
        /// Its stage.
        stage: &'static str,
    },
}

/// A failed session with its failed job (or its refused submission) cleared, so the next
/// [`advance`] submits that job again under its next attempt's name.
pub fn retry(record: &SessionRecord, seen: &Seen) -> Result<SessionRecord, RetryError> {
    if record.stage != Stage::Failed {
        return Err(RetryError::NotFailed { id: record.id, stage: record.stage.as_str() });
    }
    let mut r = record.clone();
    r.submit_error = None;
    r.error = None;
    for slot in JobSlot::ALL {
        if let Standing::Failed(_) = standing(&r, seen, slot) {
            slot.set_job(&mut r, None);
        }
    }
    Ok(r)
}

/// The session's jobs that have not finished (to cancel with it).
pub fn unfinished(record: &SessionRecord, seen: &Seen) -> Vec<i64> {
    JobSlot::ALL
        .into_iter()
        .filter(|&slot| matches!(standing(record, seen, slot), Standing::Running))
        .filter_map(|slot| slot.job(record))
        .collect()
}

#[cfg(test)]
mod tests {
    use protocol::{DemoMode, SessionRequest};

    use super::*;

    fn record(body: &str) -> SessionRecord {
        SessionRecord::new(3, SessionRequest::parse(body.as_bytes()).unwrap(), 1)
    }

    fn demo(id: i64, init: &InitState, tags: &[&str]) -> DemoRecord {
        DemoRecord {
            id,
            created_wall_us: id,
            station: "s".into(),
            operator: "ana".into(),
            mode: DemoMode::Session,
            init_state: init.clone(),
            task: sim::Task::Relocate,
            task_init: None,
            steps: 100,
            success: true,
            tags: tags.iter().map(|t| t.to_string()).collect(),
            file: format!("demo-{id}.mcap"),
            sha256: String::new(),
            bytes: 1,
            complete: true,
        }
    }

    fn job(state: JobState) -> Option<JobSeen> {
        Some(JobSeen { state, error: (state == JobState::Failed).then(|| "out of memory".into()) })
    }

    /// Runs `advance` and gives each submission the next job id from 100 (as the driver does).
    fn step(r: &SessionRecord, demos: &[DemoRecord], seen: &Seen) -> (SessionRecord, Option<Submit>, SessionView) {
        let plan = advance(r, demos, seen);
        let mut rec = plan.record;
        if let Some(s) = &plan.submit {
            s.slot.set_job(&mut rec, Some(100 + s.slot as i64));
        }
        (rec, plan.submit, plan.view)
    }

    fn outcome(states: &[InitState], rate: f64) -> RankOutcome {
        RankOutcome {
            success_rate: rate,
            entries: states.iter().enumerate().map(|(i, s)| (s.clone(), -10.0 + i as f64, false)).collect(),
            filled_with_successes: false,
        }
    }

    #[test]
    fn a_corrective_session_goes_through_every_stage_in_order() {
        let r = record(r#"{"protocol": "corrective", "originals": 2, "extras": 2, "eval_states": 20, "seed": 5}"#);
        let originals = InitSpace::Restrictive.sample_n(2, 5);
        let mut seen = Seen::default();
        let (r, submit, view) = step(&r, &[], &seen);
        assert_eq!((view.stage, submit), (Stage::Originals, None));
        let next = view.next.unwrap();
        assert_eq!((next.label.as_str(), next.init.clone()), ("original 1 of 2", originals[0].clone()));
        // A demo of another session or without the tag answers nothing; the right one does.
        let mut demos =
            vec![demo(1, &originals[0], &["session:4", "original"]), demo(2, &originals[0], &["session:3"])];
        let (_, _, view) = step(&r, &demos, &seen);
        assert_eq!(view.next.unwrap().index, 0);
        demos.push(demo(3, &originals[0], &["session:3", "original"]));
        let (_, _, view) = step(&r, &demos, &seen);
        assert_eq!((view.originals.done, view.next.unwrap().label.as_str()), (1, "original 2 of 2"));
        demos.push(demo(4, &originals[1], &["session:3", "original"]));
        let (r, submit, view) = step(&r, &demos, &seen);
        let submit = submit.unwrap();
        assert_eq!(
            (submit.slot, submit.name.as_str(), submit.work),
            (JobSlot::Pi0, "session 3 pi0", Work::Train(vec![3, 4]))
        );
        assert_eq!((view.stage, r.jobs.pi0, view.next), (Stage::TrainingPi0, Some(100), None));
        // Running: nothing more to submit.
        seen.jobs[0] = job(JobState::Running);
        let (r, submit, view) = step(&r, &demos, &seen);
        assert_eq!((view.stage, submit), (Stage::TrainingPi0, None));
        seen.jobs[0] = job(JobState::Done);
        let (r, submit, view) = step(&r, &demos, &seen);
        assert_eq!(submit.unwrap().work, Work::Rank { policy_job: 100, worst: 2 });
        assert_eq!((view.stage, r.jobs.ranking), (Stage::Ranking, Some(101)));
        seen.jobs[1] = job(JobState::Done);
        let (r2, _, view) = step(&r, &demos, &seen);
        assert_eq!(view.stage, Stage::Ranking, "done but its result not read yet");
        assert_eq!(r2.pi0_success, None);
        let failures = InitSpace::Full.sample_n(20, 0)[3..5].to_vec();
        seen.ranking = Some(outcome(&failures, 0.25));
        let (r, submit, view) = step(&r, &demos, &seen);
        assert_eq!((view.stage, submit, view.pi0_success), (Stage::Extras, None, Some(0.25)));
        let next = view.next.unwrap();
        assert_eq!((next.label.as_str(), next.rank, next.init.clone()), ("extra 1 of 2", Some(1), failures[0].clone()));
        assert_eq!(view.queue.iter().map(|e| (e.rank, e.pi0_return)).collect::<Vec<_>>(), [(1, -10.0), (2, -9.0)]);
        demos.push(demo(5, &failures[0], &["session:3", "extra"]));
        let (r, _, view) = step(&r, &demos, &seen);
        assert_eq!((view.queue[0].answered_by, view.next.unwrap().rank), (Some(5), Some(2)));
        // An original deleted after π0 trained is asked for again before the final job.
        let without: Vec<DemoRecord> = demos.iter().filter(|d| d.id != 4).cloned().collect();
        let (_, _, view) = step(&r, &without, &seen);
        assert_eq!((view.stage, view.next.unwrap().label.as_str()), (Stage::Extras, "original 2 of 2"));
        demos.push(demo(6, &failures[1], &["session:3", "extra"]));
        let (r, submit, view) = step(&r, &demos, &seen);
        assert_eq!(submit.unwrap().work, Work::Train(vec![3, 4, 5, 6]));
        assert_eq!((view.stage, view.extras.demos.clone()), (Stage::TrainingFinal, vec![5, 6]));
        seen.jobs[2] = job(JobState::Done);
        let (r, submit, view) = step(&r, &demos, &seen);
        assert_eq!(submit.unwrap().work, Work::Rank { policy_job: 102, worst: 0 });
        assert_eq!(view.stage, Stage::TrainingFinal);
        seen.jobs[3] = job(JobState::Done);
        seen.final_eval = Some(outcome(&[], 0.75));
        let (r, submit, view) = step(&r, &demos, &seen);
        assert_eq!(
            (view.stage, submit, view.final_success, view.pi0_success),
            (Stage::Done, None, Some(0.75), Some(0.25))
        );
        assert_eq!(r.attempts, protocol::SessionAttempts { pi0: 1, ranking: 1, final_: 1, final_eval: 1 });
    }

    #[test]
    fn an_excluded_demo_is_asked_for_again() {
        let r = record(r#"{"protocol": "random", "originals": 1, "extras": 1}"#);
        let o = r.request.original_states();
        let (_, _, view) = step(&r, &[demo(1, &o[0], &["session:3", "original", "excluded"])], &Seen::default());
        assert_eq!((view.stage, view.originals.done), (Stage::Originals, 0));
    }

    #[test]
    fn a_random_session_asks_for_seeded_full_space_extras_while_pi0_is_evaluated() {
        let r = record(r#"{"protocol": "random", "originals": 1, "extras": 2, "seed": 9}"#);
        let o = r.request.original_states();
        let demos = vec![demo(1, &o[0], &["session:3", "original"])];
        let mut seen = Seen::default();
        let (r, _, _) = step(&r, &demos, &seen);
        seen.jobs[0] = job(JobState::Done);
        let (_, submit, view) = step(&r, &demos, &seen);
        assert_eq!(submit.unwrap().work, Work::Rank { policy_job: 100, worst: 0 });
        assert_eq!(view.stage, Stage::Extras);
        let next = view.next.unwrap();
        assert_eq!((next.init, next.rank), (InitSpace::Full.sample_n(2, 10)[0].clone(), None));
        assert!(view.queue.is_empty());
    }

    #[test]
    fn a_failed_job_fails_the_session_and_retry_submits_it_again_under_a_new_name() {
        let r = record(r#"{"protocol": "corrective", "originals": 1, "extras": 1, "eval_states": 5}"#);
        let o = r.request.original_states();
        let demos = vec![demo(1, &o[0], &["session:3", "original"])];
        let mut seen = Seen::default();
        let (r, _, _) = step(&r, &demos, &seen);
        seen.jobs[0] = job(JobState::Failed);
        let (r, submit, view) = step(&r, &demos, &seen);
        assert_eq!((view.stage, submit), (Stage::Failed, None));
        assert_eq!(view.error.as_deref(), Some("π0's training (job 100) failed: out of memory"));
        let again = retry(&r, &seen).unwrap();
        assert_eq!(again.jobs.pi0, None);
        seen.jobs[0] = None;
        let (r, submit, view) = step(&again, &demos, &seen);
        assert_eq!(submit.unwrap().name, "session 3 pi0 (attempt 2)");
        assert_eq!((view.stage, view.error), (Stage::TrainingPi0, None));
        assert_eq!(retry(&r, &seen), Err(RetryError::NotFailed { id: 3, stage: "training_pi0" }));
        let mut cancelled = r.clone();
        cancelled.cancelled = true;
        seen.jobs[0] = job(JobState::Running);
        assert_eq!(unfinished(&cancelled, &seen), [100]);
        let (_, submit, view) = step(&cancelled, &demos, &seen);
        assert_eq!((view.stage, submit), (Stage::Cancelled, None));
    }

    use sim::InitSpace;
}
