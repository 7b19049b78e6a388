//! Sessions on the daemon: [`Sessions`] runs the stage machine ([`machine`]) of the station's
//! session on every event — a demo saved, deleted or re-tagged, a job changed, a REST call, and
//! at start-up — submits the jobs it asks for, keeps the record with the demos
//! ([`capture::demo_store::SessionStore`]) and tells websocket viewers (`session` messages).
//! It also remembers the state a `reset` in mode `session` armed, so `start` can refuse any
//! other while a session runs and `save` can tag the demo (see [`super::control`]).
//!
//! A job is submitted once, even across a crash between submitting it and persisting its id: it
//! is named after its session and slot (`session 3 pi0`, a retry `session 3 pi0 (attempt 2)`),
//! and before submitting, the queue is searched for a job of that name.
//!
//! Every call blocks (the stores, the queue): async code runs them with `spawn_blocking`.

pub mod machine;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::http::StatusCode;
use capture::demo_store::{DemoStore, SessionStore};
use clock::Clock;
use jobs::model::{EvalStates, POLICY_FILE, RANKING_FILE, RankConfig, Ranking};
use jobs::{JobError, JobQueue, JobRequest};
use protocol::{
    DemoRecord, ServerMessage, SessionNext, SessionRecord, SessionRequest, SessionRequestError, SessionView, SystemTag,
};
use sim::InitSpace;
use tokio::sync::broadcast;

use self::machine::{JobSeen, JobSlot, RankOutcome, Seen, Work};
use super::response::ApiError;

/// The state a `reset` in mode `session` armed.
#[derive(Debug, Clone, PartialEq)]
pub struct Armed {
    /// The session.
    pub session: i64,
    /// Which of its states.
    pub next: SessionNext,
}

impl Armed {
    /// The tags a demo recorded from it gets: `session:<id>` and `original` or `extra`.
    pub fn tags(&self) -> [String; 2] {
        let kind = match self.next.kind {
            protocol::SlotKind::Original => SystemTag::Original,
            protocol::SlotKind::Extra => SystemTag::Extra,
        };
        [SystemTag::Session(self.session).to_string(), kind.to_string()]
    }
}

/// The station's sessions.
pub struct Sessions {
    store: Arc<dyn SessionStore>,
    demos: Arc<dyn DemoStore>,
    jobs: Arc<dyn JobQueue>,
    clock: Arc<dyn Clock>,
    /// One pass of the machine at a time (the driver, REST and the commands all run it).
    pass: Mutex<()>,
    /// The view last announced, per session.
    announced: Mutex<Option<SessionView>>,
    /// The state a session reset armed, until the episode is saved, discarded or another reset.
    armed: Mutex<Option<Armed>>,
    /// `session` messages for websocket viewers (JSON text).
    changed: broadcast::Sender<Arc<str>>,
    /// Reset, start and save hold this while they check and act, so they see one another whole.
    pub commands: tokio::sync::Mutex<()>,
}

fn internal(e: impl std::fmt::Display) -> ApiError {
    ApiError::internal(e)
}

fn no_session(id: i64) -> ApiError {
    ApiError::not_found(format!("there is no session {id} (GET /api/sessions lists them)"))
}

/// What a failed fetch of the store or queue means to a session call: the cluster unreachable is
/// 503, anything else 500.
fn store_error(e: capture::store::StoreError) -> ApiError {
    match e {
        capture::store::StoreError::Bus(b) => ApiError::new(StatusCode::SERVICE_UNAVAILABLE, b.to_string()),
        e => ApiError::internal(e),
    }
}

impl Sessions {
    /// The sessions kept in `store`, gathering demos from `demos`, submitting to `jobs`.
    pub fn new(
        store: Arc<dyn SessionStore>,
        demos: Arc<dyn DemoStore>,
        jobs: Arc<dyn JobQueue>,
        clock: Arc<dyn Clock>,
    ) -> Sessions {
        let (changed, _) = broadcast::channel(16);
        Sessions {
            store,
            demos,
            jobs,
            clock,
            pass: Mutex::new(()),
            announced: Mutex::new(None),
            armed: Mutex::new(None),
            changed,
            commands: tokio::sync::Mutex::new(()),
        }
    }

    /// `session` messages, one per change of the running session's view.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.changed.subscribe()
    }

    /// `POST /api/sessions`: checks the request (422 naming the field; `train` as a job's
    /// configuration), refuses a second session while one runs (409 naming it), creates it.
    pub fn create(&self, body: &[u8]) -> Result<SessionView, ApiError> {
        let mut request = SessionRequest::parse(body).map_err(|e| match e {
            SessionRequestError::NotJson(_) => ApiError::bad(e.to_string()),
            e => ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
        })?;
        let config = check_train(&request.train)?;
        request.train = serde_json::to_value(&config).map_err(internal)?;
        let _pass = self.pass.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(running) = self.store.sessions().map_err(store_error)?.into_iter().find(|s| s.stage.is_active()) {
            return Err(ApiError::new(
                StatusCode::CONFLICT,
                format!(
                    "session {} is running (stage {}): one session at a time per station; cancel it \
                     (POST /api/sessions/{}/cancel) or let it finish",
                    running.id,
                    running.stage.as_str(),
                    running.id
                ),
            ));
        }
        let record = self.store.create_session(request, self.clock.wall_us()).map_err(store_error)?;
        tracing::info!(session = record.id, protocol = record.request.protocol.as_str(), "session created");
        self.run(record)
    }

    /// `GET /api/sessions`: every session, newest first.
    pub fn list(&self) -> Result<Vec<SessionView>, ApiError> {
        let records = self.store.sessions().map_err(store_error)?;
        let demos = self.demos.list().map_err(store_error)?;
        records
            .iter()
            .map(|r| {
                let seen = self.seen(r)?;
                Ok(machine::advance(r, &demos, &seen).view)
            })
            .collect()
    }

    /// `GET /api/sessions/{id}` (the running one is moved on first).
    pub fn get(&self, id: i64) -> Result<SessionView, ApiError> {
        let record = self.store.session(id).map_err(store_error)?.ok_or_else(|| no_session(id))?;
        if record.stage.is_active() {
            let _pass = self.pass.lock().unwrap_or_else(|p| p.into_inner());
            return self.run(record);
        }
        let demos = self.demos.list().map_err(store_error)?;
        Ok(machine::advance(&record, &demos, &self.seen(&record)?).view)
    }

    /// `POST /api/sessions/{id}/cancel`: the session and its unfinished jobs (409 once it ended).
    pub fn cancel(&self, id: i64) -> Result<SessionView, ApiError> {
        let _pass = self.pass.lock().unwrap_or_else(|p| p.into_inner());
        let mut record = self.store.session(id).map_err(store_error)?.ok_or_else(|| no_session(id))?;
        if !record.stage.is_active() {
            return Err(ApiError::new(
                StatusCode::CONFLICT,
                format!("session {id} is {}: there is nothing to cancel", record.stage.as_str()),
            ));
        }
        let seen = self.seen(&record)?;
        for job in machine::unfinished(&record, &seen) {
            match self.jobs.cancel(job) {
                Ok(_) | Err(JobError::Conflict(_)) => {}
                Err(e) => return Err(e.into()),
            }
        }
        record.cancelled = true;
        tracing::info!(session = id, "session cancelled");
        self.run(record)
    }

    /// `POST /api/sessions/{id}/retry`: a failed session's failed job is queued again.
    pub fn retry(&self, id: i64) -> Result<SessionView, ApiError> {
        let _pass = self.pass.lock().unwrap_or_else(|p| p.into_inner());
        let record = self.store.session(id).map_err(store_error)?.ok_or_else(|| no_session(id))?;
        let record = {
            let demos = self.demos.list().map_err(store_error)?;
            let seen = self.seen(&record)?;
            // The stage as of now (the record's may be older than the jobs).
            let current = machine::advance(&record, &demos, &seen).record;
            machine::retry(&current, &seen).map_err(|e| ApiError::new(StatusCode::CONFLICT, e.to_string()))?
        };
        tracing::info!(session = id, "session retried");
        self.run(record)
    }

    /// π0 and the state of corrective queue entry `rank` (1-based) of session `id`, for
    /// "Watch π0 here": 404 for no such session or entry, 409 before π0 is trained.
    pub fn pi0_at(&self, id: i64, rank: usize) -> Result<(sim::GaussianMlpPolicy, sim::InitState), ApiError> {
        let record = self.store.session(id).map_err(store_error)?.ok_or_else(|| no_session(id))?;
        let entry = record.queue.iter().find(|e| e.rank == rank).ok_or_else(|| {
            ApiError::not_found(format!(
                "session {id} has no queue entry of rank {rank} (its queue has {} entries)",
                record.queue.len()
            ))
        })?;
        let pi0 = record
            .jobs
            .pi0
            .ok_or_else(|| ApiError::new(StatusCode::CONFLICT, format!("session {id}'s π0 is not trained yet")))?;
        let bytes = self.jobs.result_file(pi0, POLICY_FILE)?;
        let text = String::from_utf8_lossy(&bytes);
        let policy = sim::GaussianMlpPolicy::from_json(&text)
            .map_err(|e| internal(format!("job {pi0}'s {POLICY_FILE}: {e}")))?;
        Ok((policy, entry.init.clone()))
    }

    /// Moves the running session on (if there is one) and returns its view.
    pub fn tick(&self) -> Result<Option<SessionView>, ApiError> {
        let _pass = self.pass.lock().unwrap_or_else(|p| p.into_inner());
        let Some(record) = self.store.sessions().map_err(store_error)?.into_iter().find(|s| s.stage.is_active()) else {
            return Ok(None);
        };
        self.run(record).map(Some)
    }

    /// The state to arm for a `reset` in mode `session`, or why there is none.
    pub fn next_to_arm(&self) -> Result<Armed, String> {
        let view = self.tick().map_err(|e| e.to_string())?.ok_or_else(|| {
            "no session is running: start one (POST /api/sessions) before a reset in mode `session`".to_string()
        })?;
        match view.next {
            Some(next) => Ok(Armed { session: view.id, next }),
            None => Err(nothing_to_record(&view)),
        }
    }

    /// Keeps (or forgets) the state a session reset armed.
    pub fn set_armed(&self, armed: Option<Armed>) {
        *self.armed.lock().unwrap_or_else(|p| p.into_inner()) = armed;
    }

    /// The state a session reset armed, if the armed episode is one.
    pub fn armed(&self) -> Option<Armed> {
        self.armed.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Whether recording from the armed state may start: always without a running session; with
    /// one, only from the state it asks for now (else what it expects).
    pub fn check_start(&self) -> Result<(), String> {
        let Some(view) = self.tick().map_err(|e| e.to_string())? else { return Ok(()) };
        let armed = self.armed();
        match (&view.next, armed) {
            (Some(next), Some(a)) if a.session == view.id && a.next == *next => Ok(()),
            (Some(next), _) => Err(format!(
                "session {} expects {} (obj_pos {:?}, target_pos {:?}): reset with {{\"cmd\": \"reset\", \"mode\": \
                 \"session\"}} first, or cancel the session to record freely",
                view.id, next.label, next.init.obj_pos, next.init.target_pos
            )),
            (None, _) => Err(nothing_to_record(&view)),
        }
    }

    /// Runs the machine over `record` until it asks for nothing more, submitting and persisting
    /// as it goes; announces the view when it changed. The caller holds `pass`.
    fn run(&self, mut record: SessionRecord) -> Result<SessionView, ApiError> {
        let stored = self.store.session(record.id).map_err(store_error)?;
        let demos = self.session_demos(record.id)?;
        let mut view = None;
        for _ in 0..JobSlot::ALL.len() + 2 {
            let seen = self.seen(&record)?;
            let plan = machine::advance(&record, &demos, &seen);
            record = plan.record;
            view = Some(plan.view);
            let Some(submit) = plan.submit else { break };
            match self.submit(&record, &submit) {
                Ok(id) => {
                    tracing::info!(session = record.id, job = id, "session job queued: {}", submit.name);
                    submit.slot.set_job(&mut record, Some(id));
                }
                Err(e) if (400..500).contains(&e.status()) => {
                    tracing::warn!(session = record.id, "queuing {}: {e}", submit.name);
                    record.submit_error = Some(format!("queuing {} ({}): {e}", submit.slot.as_str(), submit.name));
                }
                Err(e) => return Err(e.into()),
            }
            // Persisted at once: a crash from here on finds the job by its name anyway.
            self.store.put_session(&record).map_err(store_error)?;
        }
        if stored.as_ref() != Some(&record) {
            self.store.put_session(&record).map_err(store_error)?;
        }
        let view = view.ok_or_else(|| internal("the session machine did not run"))?;
        self.announce(&view);
        Ok(view)
    }

    fn announce(&self, view: &SessionView) {
        let mut last = self.announced.lock().unwrap_or_else(|p| p.into_inner());
        if last.as_ref() == Some(view) {
            return;
        }
        *last = Some(view.clone());
        let message: ServerMessage = ServerMessage::Session { session: Box::new(view.clone()) };
        if let Ok(text) = serde_json::to_string(&message) {
            let _ = self.changed.send(text.into());
        }
    }

    /// The demos tagged with session `id`.
    fn session_demos(&self, id: i64) -> Result<Vec<DemoRecord>, ApiError> {
        let all = self.demos.list().map_err(store_error)?;
        Ok(all.into_iter().filter(|d| d.has(SystemTag::Session(id))).collect())
    }

    /// The session's jobs and the results the machine still needs.
    fn seen(&self, record: &SessionRecord) -> Result<Seen, ApiError> {
        let mut seen = Seen::default();
        for slot in JobSlot::ALL {
            let Some(id) = slot.job(record) else { continue };
            match self.jobs.get(id) {
                Ok(job) => {
                    let done = job.state == jobs::JobState::Done;
                    seen.jobs[slot as usize] = Some(JobSeen { state: job.state, error: job.error.clone() });
                    let needed = match slot {
                        JobSlot::Ranking => record.pi0_success.is_none(),
                        JobSlot::FinalEval => record.final_success.is_none(),
                        _ => false,
                    };
                    if done && needed {
                        let bytes = self.jobs.result_file(id, RANKING_FILE)?;
                        let ranking: Ranking = serde_json::from_slice(&bytes)
                            .map_err(|e| internal(format!("job {id}'s {RANKING_FILE}: {e}")))?;
                        let outcome = RankOutcome {
                            success_rate: ranking.success_rate,
                            entries: ranking
                                .entries
                                .into_iter()
                                .map(|e| (e.init, e.episode_return, e.success))
                                .collect(),
                            filled_with_successes: ranking.filled_with_successes > 0,
                        };
                        match slot {
                            JobSlot::Ranking => seen.ranking = Some(outcome),
                            _ => seen.final_eval = Some(outcome),
                        }
                    }
                }
                Err(JobError::NotFound(_)) => {}
                Err(e) => return Err(e.into()),
            }
        }
        Ok(seen)
    }

    /// Submits a job, or finds the one submitted under its name before a crash.
    fn submit(&self, record: &SessionRecord, submit: &machine::Submit) -> Result<i64, JobError> {
        if let Some(existing) = self.jobs.list()?.into_iter().find(|j| j.name == submit.name) {
            return Ok(existing.id);
        }
        let mut request = match &submit.work {
            Work::Train(demos) => JobRequest::train(demos.clone(), record.request.train.clone()),
            Work::Rank { policy_job, worst } => JobRequest::rank(RankConfig {
                policy_job: *policy_job,
                eval: EvalStates {
                    space: InitSpace::Full,
                    count: record.request.eval_states,
                    seed: record.request.eval_seed(),
                },
                worst: *worst,
            }),
        };
        request.name = Some(submit.name.clone());
        self.jobs.create(request).map(|j| j.id)
    }

    /// Runs the machine on every event until `shutdown`: demos changed, a job changed, and every
    /// [`SAFETY_TICK`] in case an event was missed (a lagging channel, a store that cannot
    /// announce changes from elsewhere).
    pub fn spawn(
        self: Arc<Self>,
        mut demos_changed: broadcast::Receiver<()>,
        mut shutdown: capture::shutdown::Shutdown,
    ) -> tokio::task::JoinHandle<()> {
        let mut jobs_changed = self.jobs.subscribe();
        tokio::spawn(async move {
            let mut safety = tokio::time::interval(SAFETY_TICK);
            loop {
                tokio::select! {
                    _ = shutdown.recv() => break,
                    _ = demos_changed.recv() => {}
                    _ = jobs_changed.recv() => {}
                    _ = safety.tick() => {}
                }
                let sessions = self.clone();
                match tokio::task::spawn_blocking(move || sessions.tick()).await {
                    Ok(Ok(_)) => {}
                    Ok(Err(e)) => tracing::warn!("moving the session on: {e}"),
                    Err(e) => tracing::error!("the session pass panicked: {e}"),
                }
            }
        })
    }
}

/// How often the running session is moved on without an event.
pub const SAFETY_TICK: Duration = Duration::from_secs(5);

/// Why a running session arms nothing now.
fn nothing_to_record(view: &SessionView) -> String {
    let why = match view.stage {
        protocol::Stage::TrainingPi0 => format!("π0 is training (job {})", view.jobs.pi0.unwrap_or_default()),
        protocol::Stage::Ranking => {
            format!("π0's failures are being ranked (job {})", view.jobs.ranking.unwrap_or_default())
        }
        protocol::Stage::TrainingFinal => {
            format!("the final policy is training (job {})", view.jobs.final_.unwrap_or_default())
        }
        protocol::Stage::Failed => format!("it failed ({}); retry or cancel it", view.error.as_deref().unwrap_or("")),
        other => format!("it is {}", other.as_str()),
    };
    format!(
        "session {} has no state to record now: {why}; cancel the session (POST /api/sessions/{}/cancel) to record \
         freely",
        view.id, view.id
    )
}

/// A session's `train` as the jobs will take it: the whole configuration, checked like a job's
/// (422 naming the field, `train.…`).
fn check_train(train: &serde_json::Value) -> Result<train::TrainConfig, ApiError> {
    let field = |e: JobError| {
        let text = e.to_string();
        let text = text.strip_prefix("config").map_or(text.clone(), |rest| format!("train{rest}"));
        let text = text.replace("in `config`", "in `train`");
        ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, text)
    };
    let config = jobs::parse_config(train).map_err(field)?;
    config.validate().map_err(|e| field(JobError::Invalid(format!("config.{e}; change that field in `config`"))))?;
    jobs::bounds::check_config(&config).map_err(field)?;
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::InitState;

    #[test]
    fn a_sessions_train_config_is_checked_like_a_jobs_naming_train() {
        let e = check_train(&serde_json::json!({"bc": {"epoch": 1}})).unwrap_err();
        assert_eq!(e.status(), StatusCode::UNPROCESSABLE_ENTITY);
        assert!(e.to_string().starts_with("train.bc.epoch: unknown field `epoch`"), "{e}");
        let e = check_train(&serde_json::json!({"iterations": 1_000_000})).unwrap_err().to_string();
        assert!(e.starts_with("train.iterations = 1000000: at most 10000"), "{e}");
        let c = check_train(&serde_json::json!({"iterations": 3})).unwrap();
        assert_eq!((c.iterations, c.bc.epochs, c.traj_per_iter), (3, 5, 200));
    }

    #[test]
    fn a_demo_from_a_session_state_gets_its_tags() {
        let next = SessionNext {
            kind: protocol::SlotKind::Extra,
            index: 0,
            of: 2,
            label: "extra 1 of 2".into(),
            rank: Some(1),
            init: InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
        };
        assert_eq!(Armed { session: 7, next }.tags(), ["session:7".to_string(), "extra".to_string()]);
    }
}
