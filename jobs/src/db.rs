//! [`JobDb`]: the jobs' SQL — the `jobs` and `job_records` tables in the SQLite index file (the
//! demo store's file, on a connection of its own), rows to and from [`Job`]s, and the
//! transactions that claim, extend, complete and end leases. Each call holds the connection's lock
//! for its whole transaction, so two workers never interleave; SQLite's own locking (WAL, a busy
//! timeout) orders them against other connections and processes.

use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};
use serde::{Deserialize, Serialize};
use train::TrainConfig;
use train::trainer::IterationRecord;

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::error::{DbError, JobError};
use crate::model::{
    Curve, CurvePoint, Job, JobKind, JobPhase, JobProgress, JobState, MAX_LOST_LEASES, ProgressReport, RankConfig,
    RankingSummary,
};
use crate::rules;

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS jobs (
    id                    INTEGER PRIMARY KEY AUTOINCREMENT,
    name                  TEXT NOT NULL,
    created_wall_us       INTEGER NOT NULL,
    demos                 TEXT NOT NULL,
    config                TEXT NOT NULL,
    state                 TEXT NOT NULL,
    attempts              INTEGER NOT NULL DEFAULT 0,
    lost_leases           INTEGER NOT NULL DEFAULT 0,
    worker                TEXT,
    lease_token           TEXT,
    lease_s               REAL,
    lease_expires_wall_us INTEGER,
    started_wall_us       INTEGER,
    finished_wall_us      INTEGER,
    progress              TEXT NOT NULL DEFAULT '{}',
    bc                    TEXT,
    error                 TEXT,
    files                 TEXT NOT NULL DEFAULT '[]',
    checkpoint_iterations INTEGER,
    resumed_from          INTEGER,
    completed_by          TEXT,
    completions           INTEGER NOT NULL DEFAULT 0,
    kind                  TEXT NOT NULL DEFAULT 'train',
    rank                  TEXT,
    ranking               TEXT
);
CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs (state, id);
CREATE TABLE IF NOT EXISTS job_records (
    job             INTEGER NOT NULL,
    iteration       INTEGER NOT NULL,
    attempt         INTEGER NOT NULL,
    record          TEXT NOT NULL,
    PRIMARY KEY (job, iteration)
);
";

/// Columns added after the first release, with their definitions: a job table made before them
/// gains them when opened (every job in it a training job).
const ADDED_COLUMNS: [(&str, &str); 3] =
    [("kind", "TEXT NOT NULL DEFAULT 'train'"), ("rank", "TEXT"), ("ranking", "TEXT")];

/// The job tables.
#[derive(Debug)]
pub struct JobDb {
    db_path: PathBuf,
    conn: Mutex<Connection>,
}

/// The `progress` column: what the worker last said beyond its records.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct StoredProgress {
    phase: Option<JobPhase>,
    bc_epoch: Option<usize>,
    bc_epochs: Option<usize>,
    #[serde(default)]
    episodes_done: Option<usize>,
}

/// What a claim transaction did.
#[derive(Debug, Default)]
pub struct ClaimOutcome {
    /// The job claimed.
    pub claimed: Option<i64>,
    /// Jobs failed on the way because their lease expired too often.
    pub failed: Vec<i64>,
}

const COLUMNS: &str = "id, name, created_wall_us, demos, config, state, attempts, lost_leases, worker, lease_s, \
                       lease_expires_wall_us, started_wall_us, finished_wall_us, progress, bc, error, files, \
                       checkpoint_iterations, resumed_from, completed_by, completions, kind, rank, ranking";

struct Raw {
    id: i64,
    name: String,
    created_wall_us: i64,
    demos: String,
    config: String,
    state: String,
    attempts: u32,
    lost_leases: u32,
    worker: Option<String>,
    lease_s: Option<f64>,
    lease_expires_wall_us: Option<i64>,
    started_wall_us: Option<i64>,
    finished_wall_us: Option<i64>,
    progress: String,
    bc: Option<String>,
    error: Option<String>,
    files: String,
    checkpoint_iterations: Option<i64>,
    resumed_from: Option<i64>,
    completed_by: Option<String>,
    completions: u32,
    kind: String,
    rank: Option<String>,
    ranking: Option<String>,
}

fn raw(r: &rusqlite::Row<'_>) -> rusqlite::Result<Raw> {
    Ok(Raw {
        id: r.get(0)?,
        name: r.get(1)?,
        created_wall_us: r.get(2)?,
        demos: r.get(3)?,
        config: r.get(4)?,
        state: r.get(5)?,
        attempts: r.get(6)?,
        lost_leases: r.get(7)?,
        worker: r.get(8)?,
        lease_s: r.get(9)?,
        lease_expires_wall_us: r.get(10)?,
        started_wall_us: r.get(11)?,
        finished_wall_us: r.get(12)?,
        progress: r.get(13)?,
        bc: r.get(14)?,
        error: r.get(15)?,
        files: r.get(16)?,
        checkpoint_iterations: r.get(17)?,
        resumed_from: r.get(18)?,
        completed_by: r.get(19)?,
        completions: r.get(20)?,
        kind: r.get(21)?,
        rank: r.get(22)?,
        ranking: r.get(23)?,
    })
}

fn corrupt(id: i64, what: &str, e: impl std::fmt::Display) -> DbError {
    DbError::Corrupt { id, reason: format!("{what}: {e}") }
}

impl Raw {
    fn into_job(self, records: Vec<IterationRecord>) -> Result<Job, DbError> {
        let id = self.id;
        let config: TrainConfig = serde_json::from_str(&self.config).map_err(|e| corrupt(id, "config", e))?;
        let progress: StoredProgress = serde_json::from_str(&self.progress).map_err(|e| corrupt(id, "progress", e))?;
        let bc: Option<train::trainer::BcSummary> =
            self.bc.as_deref().map(serde_json::from_str).transpose().map_err(|e| corrupt(id, "bc", e))?;
        let curve = Curve {
            bc_eval_success_rate: bc.as_ref().and_then(|b| b.eval.as_ref()).map(|e| e.success_rate),
            points: records
                .iter()
                .map(|r| CurvePoint {
                    iteration: r.iteration,
                    sampled_success_rate: r.sampled_success_rate,
                    eval_success_rate: r.eval_success_rate,
                })
                .collect(),
        };
        let running = self.state == "running";
        let kind = JobKind::parse(&self.kind).ok_or_else(|| corrupt(id, "kind", &self.kind))?;
        let rank: Option<RankConfig> =
            self.rank.as_deref().map(serde_json::from_str).transpose().map_err(|e| corrupt(id, "rank", e))?;
        let ranking: Option<RankingSummary> =
            self.ranking.as_deref().map(serde_json::from_str).transpose().map_err(|e| corrupt(id, "ranking", e))?;
        Ok(Job {
            id,
            name: self.name,
            kind,
            ranking,
            created_wall_us: self.created_wall_us,
            demos: serde_json::from_str(&self.demos).map_err(|e| corrupt(id, "demos", e))?,
            progress: JobProgress {
                phase: progress.phase,
                bc_epoch: progress.bc_epoch,
                bc_epochs: progress.bc_epochs,
                iteration: records.len(),
                iterations: if kind == JobKind::Rank { 0 } else { config.iterations },
                last: records.last().cloned(),
                episodes_done: progress.episodes_done,
                episodes: rank.map(|r| r.eval.count),
            },
            rank,
            config,
            state: JobState::parse(&self.state).ok_or_else(|| corrupt(id, "state", &self.state))?,
            attempts: self.attempts,
            lost_leases: self.lost_leases,
            worker: self.worker,
            lease_s: self.lease_s,
            lease_expires_wall_us: if running { self.lease_expires_wall_us } else { None },
            started_wall_us: self.started_wall_us,
            finished_wall_us: self.finished_wall_us,
            bc,
            curve,
            error: self.error,
            files: serde_json::from_str(&self.files).map_err(|e| corrupt(id, "files", e))?,
            checkpoint_iterations: self.checkpoint_iterations.map(|k| k as usize),
            resumed_from: self.resumed_from.map(|k| k as usize),
            completed_by: self.completed_by,
            completions: self.completions,
        })
    }
}

/// Adds the [`ADDED_COLUMNS`] a job table made before them lacks.
fn add_missing_columns(conn: &Connection) -> rusqlite::Result<()> {
    let mut stmt = conn.prepare("SELECT name FROM pragma_table_info('jobs')")?;
    let have: Vec<String> = stmt.query_map([], |r| r.get(0))?.collect::<rusqlite::Result<_>>()?;
    for (name, definition) in ADDED_COLUMNS {
        if !have.iter().any(|h| h == name) {
            conn.execute_batch(&format!("ALTER TABLE jobs ADD COLUMN {name} {definition}"))?;
        }
    }
    Ok(())
}

/// The lease holder's view of a running job.
struct Lease {
    attempt: u32,
    lease_s: f64,
    worker: String,
}

impl JobDb {
    /// Opens the job tables in `db_path` (creating them if needed).
    pub fn open(db_path: &Path) -> Result<Self, DbError> {
        let sql = |source| DbError::Sql { path: db_path.to_path_buf(), source };
        let conn = Connection::open(db_path).map_err(sql)?;
        conn.execute_batch("PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;").map_err(sql)?;
        conn.execute_batch(SCHEMA).map_err(sql)?;
        add_missing_columns(&conn).map_err(sql)?;
        Ok(JobDb { db_path: db_path.to_path_buf(), conn: Mutex::new(conn) })
    }

    fn sql_err(&self, source: rusqlite::Error) -> DbError {
        DbError::Sql { path: self.db_path.clone(), source }
    }

    fn conn(&self) -> std::sync::MutexGuard<'_, Connection> {
        // A panic while holding the lock cannot leave SQLite inconsistent (it has its own
        // transactions), so a poisoned lock is still usable.
        self.conn.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn lease(&self, conn: &Connection, id: i64, token: &str) -> Result<Lease, JobError> {
        let row = conn
            .query_row("SELECT state, lease_token, attempts, lease_s, worker FROM jobs WHERE id = ?1", [id], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, Option<String>>(1)?,
                    r.get::<_, u32>(2)?,
                    r.get::<_, Option<f64>>(3)?,
                    r.get::<_, Option<String>>(4)?,
                ))
            })
            .optional()
            .map_err(|e| self.sql_err(e))?;
        let Some((state, current, attempts, lease_s, worker)) = row else { return Err(JobError::no_job(id)) };
        let worker = worker.unwrap_or_default();
        let state = JobState::parse(&state).ok_or_else(|| corrupt(id, "state", &state))?;
        rules::check_lease(id, state, attempts, &worker, current.as_deref(), token)?;
        Ok(Lease { attempt: attempts, lease_s: lease_s.unwrap_or(0.0), worker })
    }

    /// Queues a job (a ranking job when `rank` is given); returns its id.
    pub fn insert(
        &self,
        name: &str,
        now_us: i64,
        demos: &[i64],
        config: &TrainConfig,
        rank: Option<&RankConfig>,
    ) -> Result<i64, DbError> {
        let conn = self.conn();
        let demos = serde_json::to_string(demos).unwrap_or_else(|_| "[]".into());
        let config = serde_json::to_string(config).unwrap_or_else(|_| "{}".into());
        let kind = if rank.is_some() { JobKind::Rank } else { JobKind::Train };
        let rank = rank.map(|r| serde_json::to_string(r).unwrap_or_default());
        conn.execute(
            "INSERT INTO jobs (name, created_wall_us, demos, config, state, kind, rank) \
             VALUES (?1, ?2, ?3, ?4, 'queued', ?5, ?6)",
            params![name, now_us, demos, config, kind.as_str(), rank],
        )
        .map_err(|e| self.sql_err(e))?;
        Ok(conn.last_insert_rowid())
    }

    /// Every job id, newest first.
    pub fn ids(&self) -> Result<Vec<i64>, DbError> {
        let conn = self.conn();
        let mut stmt = conn.prepare("SELECT id FROM jobs ORDER BY id DESC").map_err(|e| self.sql_err(e))?;
        let ids = stmt.query_map([], |r| r.get(0)).map_err(|e| self.sql_err(e))?;
        ids.map(|r| r.map_err(|e| self.sql_err(e))).collect()
    }

    /// One job with its records.
    pub fn get(&self, id: i64) -> Result<Option<Job>, DbError> {
        let conn = self.conn();
        let row = conn
            .query_row(&format!("SELECT {COLUMNS} FROM jobs WHERE id = ?1"), [id], raw)
            .optional()
            .map_err(|e| self.sql_err(e))?;
        let Some(row) = row else { return Ok(None) };
        let mut stmt = conn
            .prepare("SELECT record FROM job_records WHERE job = ?1 ORDER BY iteration")
            .map_err(|e| self.sql_err(e))?;
        let texts = stmt.query_map([id], |r| r.get::<_, String>(0)).map_err(|e| self.sql_err(e))?;
        let mut records = Vec::new();
        for t in texts {
            let t = t.map_err(|e| self.sql_err(e))?;
            records.push(serde_json::from_str(&t).map_err(|e| corrupt(id, "record", e))?);
        }
        row.into_job(records).map(Some)
    }

    /// One transaction: the oldest job that is queued, or running with an expired lease, becomes
    /// running under `token` (attempt + 1). A job whose lease expired more than
    /// [`MAX_LOST_LEASES`] times fails instead and the search goes on.
    pub fn claim(&self, worker: &str, lease_s: f64, token: &str, now_us: i64) -> Result<ClaimOutcome, DbError> {
        let mut conn = self.conn();
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(|e| self.sql_err(e))?;
        let mut outcome = ClaimOutcome::default();
        loop {
            let row = tx
                .query_row(
                    "SELECT id, state, attempts, lost_leases, checkpoint_iterations, worker FROM jobs \
                     WHERE state = 'queued' OR (state = 'running' AND lease_expires_wall_us < ?1) \
                     ORDER BY id LIMIT 1",
                    [now_us],
                    |r| {
                        Ok((
                            r.get::<_, i64>(0)?,
                            r.get::<_, String>(1)?,
                            r.get::<_, u32>(2)?,
                            r.get::<_, u32>(3)?,
                            r.get::<_, Option<i64>>(4)?,
                            r.get::<_, Option<String>>(5)?,
                        ))
                    },
                )
                .optional()
                .map_err(|e| self.sql_err(e))?;
            let Some((id, state, attempts, lost, checkpoint, previous)) = row else { break };
            let lost = lost + u32::from(state == "running");
            if lost > MAX_LOST_LEASES {
                let error = rules::lost_leases_error(lost, &previous.unwrap_or_default());
                tx.execute(
                    "UPDATE jobs SET state = 'failed', lost_leases = ?2, error = ?3, lease_token = NULL, \
                     finished_wall_us = ?4 WHERE id = ?1",
                    params![id, lost, error, now_us],
                )
                .map_err(|e| self.sql_err(e))?;
                outcome.failed.push(id);
                continue;
            }
            let resume_from = checkpoint.unwrap_or(0);
            tx.execute("DELETE FROM job_records WHERE job = ?1 AND iteration >= ?2", params![id, resume_from])
                .map_err(|e| self.sql_err(e))?;
            if checkpoint.is_none() {
                tx.execute("UPDATE jobs SET bc = NULL WHERE id = ?1", [id]).map_err(|e| self.sql_err(e))?;
            }
            let expires = now_us + (lease_s * 1e6) as i64;
            tx.execute(
                "UPDATE jobs SET state = 'running', attempts = ?2, lost_leases = ?3, worker = ?4, lease_token = ?5, \
                 lease_s = ?6, lease_expires_wall_us = ?7, started_wall_us = COALESCE(started_wall_us, ?8), \
                 progress = '{}', resumed_from = ?9 WHERE id = ?1",
                params![id, attempts + 1, lost, worker, token, lease_s, expires, now_us, checkpoint],
            )
            .map_err(|e| self.sql_err(e))?;
            outcome.claimed = Some(id);
            break;
        }
        tx.commit().map_err(|e| self.sql_err(e))?;
        Ok(outcome)
    }

    /// Checks the lease and returns the attempt number.
    pub fn check_lease(&self, id: i64, token: &str) -> Result<u32, JobError> {
        let conn = self.conn();
        Ok(self.lease(&conn, id, token)?.attempt)
    }

    /// Extends the lease and stores the report; returns the new expiry.
    pub fn progress(&self, id: i64, report: &ProgressReport, now_us: i64) -> Result<i64, JobError> {
        let mut conn = self.conn();
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(|e| self.sql_err(e))?;
        let lease = self.lease(&tx, id, &report.lease)?;
        let expires = now_us + (lease.lease_s * 1e6) as i64;
        tx.execute("UPDATE jobs SET lease_expires_wall_us = ?2 WHERE id = ?1", params![id, expires])
            .map_err(|e| self.sql_err(e))?;
        if report.phase.is_some() || report.bc_epoch.is_some() || report.episodes_done.is_some() {
            let text: String = tx
                .query_row("SELECT progress FROM jobs WHERE id = ?1", [id], |r| r.get(0))
                .map_err(|e| self.sql_err(e))?;
            let mut p: StoredProgress = serde_json::from_str(&text).unwrap_or_default();
            p.phase = report.phase.or(p.phase);
            p.bc_epoch = report.bc_epoch.or(p.bc_epoch);
            p.bc_epochs = report.bc_epochs.or(p.bc_epochs);
            p.episodes_done = report.episodes_done.or(p.episodes_done);
            let text = serde_json::to_string(&p).unwrap_or_else(|_| "{}".into());
            tx.execute("UPDATE jobs SET progress = ?2 WHERE id = ?1", params![id, text])
                .map_err(|e| self.sql_err(e))?;
        }
        if let Some(bc) = &report.bc {
            let text = serde_json::to_string(bc).map_err(|e| JobError::BadRequest(format!("bc: {e}")))?;
            tx.execute("UPDATE jobs SET bc = ?2 WHERE id = ?1", params![id, text]).map_err(|e| self.sql_err(e))?;
        }
        for r in &report.records {
            let text = serde_json::to_string(r).map_err(|e| JobError::BadRequest(format!("records: {e}")))?;
            tx.execute(
                "INSERT OR REPLACE INTO job_records (job, iteration, attempt, record) VALUES (?1, ?2, ?3, ?4)",
                params![id, r.iteration as i64, lease.attempt, text],
            )
            .map_err(|e| self.sql_err(e))?;
        }
        tx.commit().map_err(|e| self.sql_err(e))?;
        Ok(expires)
    }

    /// Under the lease, runs `put` (which moves the checkpoint file into place) and records
    /// its iteration count.
    pub fn set_checkpoint(
        &self,
        id: i64,
        token: &str,
        iterations: usize,
        put: impl FnOnce() -> Result<(), JobError>,
    ) -> Result<(), JobError> {
        let conn = self.conn();
        self.lease(&conn, id, token)?;
        put()?;
        conn.execute("UPDATE jobs SET checkpoint_iterations = ?2 WHERE id = ?1", params![id, iterations as i64])
            .map_err(|e| self.sql_err(e))?;
        Ok(())
    }

    /// One transaction: checks the lease, runs `place(attempt)` (which moves the attempt's
    /// files into place and returns how to undo that, with a ranking job's summary), marks the
    /// job done. A commit failure undoes the move.
    pub fn complete(
        &self,
        id: i64,
        token: &str,
        now_us: i64,
        files: &[&str],
        place: impl FnOnce(u32) -> Result<(Box<dyn FnOnce()>, Option<RankingSummary>), JobError>,
    ) -> Result<(), JobError> {
        let mut conn = self.conn();
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(|e| self.sql_err(e))?;
        let lease = self.lease(&tx, id, token)?;
        let (undo, ranking) = place(lease.attempt)?;
        let by = format!("{} (attempt {})", lease.worker, lease.attempt);
        let files = serde_json::to_string(files).unwrap_or_else(|_| "[]".into());
        let ranking = ranking.map(|r| serde_json::to_string(&r).unwrap_or_default());
        let committed = tx
            .execute(
                "UPDATE jobs SET state = 'done', finished_wall_us = ?2, completions = completions + 1, \
                 completed_by = ?3, files = ?4, lease_token = NULL, error = NULL, progress = '{}', ranking = ?5 \
                 WHERE id = ?1",
                params![id, now_us, by, files, ranking],
            )
            .and_then(|_| tx.commit());
        if let Err(e) = committed {
            undo();
            return Err(self.sql_err(e).into());
        }
        Ok(())
    }

    /// Under the lease: the job fails with `error`.
    pub fn fail(&self, id: i64, token: &str, error: &str, now_us: i64) -> Result<(), JobError> {
        let mut conn = self.conn();
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(|e| self.sql_err(e))?;
        self.lease(&tx, id, token)?;
        tx.execute(
            "UPDATE jobs SET state = 'failed', error = ?2, finished_wall_us = ?3, lease_token = NULL WHERE id = ?1",
            params![id, error, now_us],
        )
        .and_then(|_| tx.commit())
        .map_err(|e| self.sql_err(e))?;
        Ok(())
    }

    /// Under the lease: the job is queued again.
    pub fn release(&self, id: i64, token: &str) -> Result<(), JobError> {
        let mut conn = self.conn();
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(|e| self.sql_err(e))?;
        self.lease(&tx, id, token)?;
        tx.execute("UPDATE jobs SET state = 'queued', lease_token = NULL, progress = '{}' WHERE id = ?1", [id])
            .and_then(|_| tx.commit())
            .map_err(|e| self.sql_err(e))?;
        Ok(())
    }

    /// A queued or running job becomes cancelled.
    pub fn cancel(&self, id: i64, now_us: i64) -> Result<(), JobError> {
        let mut conn = self.conn();
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(|e| self.sql_err(e))?;
        let state: Option<String> = tx
            .query_row("SELECT state FROM jobs WHERE id = ?1", [id], |r| r.get(0))
            .optional()
            .map_err(|e| self.sql_err(e))?;
        let state = state.ok_or_else(|| JobError::no_job(id))?;
        rules::check_cancellable(id, JobState::parse(&state).ok_or_else(|| corrupt(id, "state", &state))?)?;
        tx.execute(
            "UPDATE jobs SET state = 'cancelled', lease_token = NULL, finished_wall_us = ?2, \
             error = ?3 WHERE id = ?1",
            params![id, now_us, rules::CANCELLED],
        )
        .and_then(|_| tx.commit())
        .map_err(|e| self.sql_err(e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_table_from_before_ranking_jobs_gains_their_columns_and_its_jobs_train() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("index.sqlite");
        let old_schema = SCHEMA
            .replace(",\n    kind                  TEXT NOT NULL DEFAULT 'train'", "")
            .replace(",\n    rank                  TEXT", "")
            .replace(",\n    ranking               TEXT", "");
        assert!(!old_schema.contains("kind"), "{old_schema}");
        {
            let conn = Connection::open(&path).unwrap();
            conn.execute_batch(&old_schema).unwrap();
            conn.execute(
                "INSERT INTO jobs (name, created_wall_us, demos, config, state) VALUES ('old', 1, '[1]', '{}', 'queued')",
                [],
            )
            .unwrap();
        }
        let db = JobDb::open(&path).unwrap();
        let old = db.get(1).unwrap().unwrap();
        assert_eq!((old.name.as_str(), old.kind, old.rank, old.ranking), ("old", JobKind::Train, None, None));
        let rank = RankConfig {
            policy_job: 1,
            eval: crate::model::EvalStates { space: sim::InitSpace::Full, count: 20, seed: 0 },
            worst: 5,
        };
        let id = db.insert("r", 2, &[], &TrainConfig::default(), Some(&rank)).unwrap();
        let job = db.get(id).unwrap().unwrap();
        assert_eq!(
            (job.kind, job.rank, job.progress.iterations, job.progress.episodes),
            (JobKind::Rank, Some(rank), 0, Some(20))
        );
        drop(db);
        JobDb::open(&path).expect("opening again adds nothing twice");
    }
}
