//! The demonstration store: episode files under `<data>/demos/` and a SQLite index beside them,
//! which also holds the station's corrective queue and its sessions (table `sessions`: each
//! [`protocol::SessionRecord`] as JSON).
//!
//! A file is written and synced under a temporary name; in one transaction its row is inserted
//! (naming the temporary file), the file is renamed to its final name and the row updated to it;
//! the SHA-256 is kept in the row. A crash at any point leaves either no demo or a whole one; the
//! temporary files of crashed writers are removed when a store is opened, those of live ones
//! kept. All calls block: async code reaches the store through `spawn_blocking`, never from the
//! real-time loop.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crashsafe::AtomicFile;
use protocol::{DemoMode, DemoRecord, QueueEntry, SessionRecord, SessionRequest};
use rusqlite::{Connection, OptionalExtension, params};
use sha2::{Digest, Sha256};

/// What a new demo is, before the store gives it an id and a file.
#[derive(Debug, Clone, PartialEq)]
pub struct NewDemo {
    /// See [`DemoRecord::created_wall_us`].
    pub created_wall_us: i64,
    /// See [`DemoRecord::operator`].
    pub operator: String,
    /// See [`DemoRecord::mode`].
    pub mode: DemoMode,
    /// See [`DemoRecord::init_state`].
    pub init_state: sim::InitState,
    /// See [`DemoRecord::task`].
    pub task: sim::Task,
    /// See [`DemoRecord::task_init`].
    pub task_init: Option<serde_json::Value>,
    /// See [`DemoRecord::steps`].
    pub steps: i64,
    /// See [`DemoRecord::success`].
    pub success: bool,
    /// See [`DemoRecord::tags`].
    pub tags: Vec<String>,
    /// See [`DemoRecord::complete`].
    pub complete: bool,
}

impl NewDemo {
    /// The record of this demo once stored as `file` (`bytes` long, SHA-256 `sha256`) with id
    /// `id` by `station`.
    pub fn into_record(self, id: i64, station: &str, file: String, sha256: String, bytes: usize) -> DemoRecord {
        DemoRecord {
            id,
            created_wall_us: self.created_wall_us,
            station: station.to_string(),
            operator: self.operator,
            mode: self.mode,
            init_state: self.init_state,
            task: self.task,
            task_init: self.task_init,
            steps: self.steps,
            success: self.success,
            tags: self.tags,
            file,
            sha256,
            bytes: bytes as i64,
            complete: self.complete,
        }
    }
}

/// Store failures.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    /// SQLite refused.
    #[error("store index {path}: {source}")]
    Sql {
        /// The database file.
        path: PathBuf,
        /// SQLite's error.
        source: rusqlite::Error,
    },
    /// A file operation failed (disk full, permissions...).
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The shared store on NATS JetStream failed (the server unreachable, a bucket refused).
    #[error(transparent)]
    Bus(#[from] natsbus::BusError),
    /// More states than a corrective queue holds.
    #[error(
        "the corrective queue takes at most {max} states; {given} given (keep the worst failures: dexrec failures --worst N)",
        max = protocol::MAX_QUEUE_ENTRIES
    )]
    QueueTooLong {
        /// How many were given.
        given: usize,
    },
    /// A stored row did not parse.
    #[error("store row {id}: {reason}")]
    Corrupt {
        /// Row id.
        id: i64,
        /// What was wrong.
        reason: String,
    },
}

/// A value as the index keeps it: JSON text (an initial state always serializes).
fn json_text<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|_| "null".into())
}

/// A demo's file that is not what its record says (the store itself answered: the demo is
/// damaged, not unreachable).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DamagedFile {
    /// The file's SHA-256 is not the record's.
    #[error("{file}: checksum mismatch (stored {stored}, file {got})")]
    Checksum {
        /// Where the file is (a path, or `bucket/name`).
        file: String,
        /// The record's SHA-256.
        stored: String,
        /// The file's.
        got: String,
    },
    /// The record names a file the store does not have.
    #[error("demo {demo}: its file {file} is missing from {place}")]
    Missing {
        /// The demo.
        demo: i64,
        /// Its file name.
        file: String,
        /// Where it should be.
        place: String,
    },
}

fn io_err(path: &Path, source: std::io::Error) -> StoreError {
    StoreError::Io { path: path.to_path_buf(), source }
}

/// The station name a store stamps on its demos unless told otherwise: the host name.
pub fn default_station() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "local".into())
}

/// The store: a directory and its index.
#[derive(Debug)]
pub struct Store {
    station: String,
    demos_dir: PathBuf,
    db_path: PathBuf,
    conn: Mutex<Connection>,
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS demos (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    created_wall_us INTEGER NOT NULL,
    operator        TEXT NOT NULL,
    mode            TEXT NOT NULL,
    init_state      TEXT NOT NULL,
    steps           INTEGER NOT NULL,
    success         INTEGER NOT NULL,
    tags            TEXT NOT NULL,
    file            TEXT NOT NULL UNIQUE,
    sha256          TEXT NOT NULL,
    bytes           INTEGER NOT NULL,
    complete        INTEGER NOT NULL,
    station         TEXT NOT NULL DEFAULT '',
    task            TEXT NOT NULL DEFAULT 'relocate',
    task_init       TEXT
);
CREATE TABLE IF NOT EXISTS queue (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    init_state      TEXT NOT NULL,
    created_wall_us INTEGER NOT NULL,
    done_demo       INTEGER
);
CREATE TABLE IF NOT EXISTS sessions (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    record          TEXT NOT NULL
);
";

impl Store {
    /// Opens (creating if needed) the store under `data_dir`.
    pub fn open(data_dir: &Path) -> Result<Self, StoreError> {
        let demos_dir = data_dir.join("demos");
        std::fs::create_dir_all(&demos_dir).map_err(|source| StoreError::Io { path: demos_dir.clone(), source })?;
        let db_path = data_dir.join("index.sqlite");
        let sql = |source| StoreError::Sql { path: db_path.clone(), source };
        let conn = Connection::open(&db_path).map_err(sql)?;
        conn.execute_batch("PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;").map_err(sql)?;
        conn.execute_batch(SCHEMA).map_err(sql)?;
        // Stores made before stations existed: their demos get an empty station.
        let has_station = conn
            .prepare("SELECT 1 FROM pragma_table_info('demos') WHERE name = 'station'")
            .and_then(|mut st| st.exists([]))
            .map_err(sql)?;
        if !has_station {
            conn.execute_batch("ALTER TABLE demos ADD COLUMN station TEXT NOT NULL DEFAULT ''").map_err(sql)?;
        }
        // Stores made before tasks existed hold relocate demos.
        let has_task = conn
            .prepare("SELECT 1 FROM pragma_table_info('demos') WHERE name = 'task'")
            .and_then(|mut st| st.exists([]))
            .map_err(sql)?;
        if !has_task {
            conn.execute_batch(
                "ALTER TABLE demos ADD COLUMN task TEXT NOT NULL DEFAULT 'relocate'; \
                 ALTER TABLE demos ADD COLUMN task_init TEXT",
            )
            .map_err(sql)?;
        }
        let store = Store { station: default_station(), demos_dir, db_path, conn: Mutex::new(conn) };
        store.remove_stale_temp_files();
        Ok(store)
    }

    /// The same store, stamping the demos it stores with `station`.
    pub fn with_station(mut self, station: impl Into<String>) -> Self {
        self.station = station.into();
        self
    }

    /// The station name stamped on new demos.
    pub fn station(&self) -> &str {
        &self.station
    }

    /// The SQLite index file (also home of the job tables, on their own connection).
    pub fn db_path(&self) -> PathBuf {
        self.db_path.clone()
    }

    /// Directory holding the demo files.
    pub fn demos_dir(&self) -> &Path {
        &self.demos_dir
    }

    fn sql_err(&self, source: rusqlite::Error) -> StoreError {
        StoreError::Sql { path: self.db_path.clone(), source }
    }

    fn conn(&self) -> std::sync::MutexGuard<'_, Connection> {
        // A panic while holding the lock cannot leave SQLite inconsistent (it has its own
        // transactions), so a poisoned lock is still usable.
        self.conn.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Temporary files of writes that never finished (a crash mid-insert). Several processes
    /// open one store (the daemon, `collect`, `experiment`), so a temporary file is only stale
    /// when the process named in it (`.tmp-<pid>-…`) is gone: removing a live writer's file
    /// would make its rename fail and lose the demo it was saving.
    fn remove_stale_temp_files(&self) {
        for path in crashsafe::leftovers::remove_stale(&self.demos_dir, crashsafe::TEMP_PREFIX) {
            tracing::info!(file = %path.display(), "removed an unfinished write's temporary file");
        }
    }

    /// Stores `bytes` as a new demo with extension `ext` (e.g. `mcap`); returns its record.
    pub fn insert(&self, demo: NewDemo, bytes: &[u8], ext: &str) -> Result<DemoRecord, StoreError> {
        let sha256 = hex::encode(Sha256::digest(bytes));
        let mut tmp = AtomicFile::in_dir(&self.demos_dir, &sha256[..16]).map_err(|e| io_err(&self.demos_dir, e))?;
        let tmp_path = tmp.temp_path().to_path_buf();
        tmp.file().write_all(bytes).map_err(|e| io_err(&tmp_path, e))?;
        let mut conn = self.conn();
        let tx = conn.transaction().map_err(|e| self.sql_err(e))?;
        let tags = serde_json::to_string(&demo.tags).unwrap_or_else(|_| "[]".into());
        let placeholder = tmp_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        tx.execute(
            "INSERT INTO demos (created_wall_us, operator, mode, init_state, steps, success, tags, file, sha256, \
             bytes, complete, station, task, task_init) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, \
             ?13, ?14)",
            params![
                demo.created_wall_us,
                demo.operator,
                demo.mode.as_str(),
                json_text(&demo.init_state),
                demo.steps,
                demo.success,
                tags,
                placeholder,
                sha256,
                bytes.len() as i64,
                demo.complete,
                self.station,
                demo.task.name(),
                demo.task_init.as_ref().map(|v| v.to_string()),
            ],
        )
        .map_err(|e| self.sql_err(e))?;
        // AUTOINCREMENT: an id is never handed out twice, even after deletes.
        let next = tx.last_insert_rowid();
        let file = format!("demo-{next:06}-{}.{ext}", &sha256[..8]);
        let dst = self.demos_dir.join(&file);
        tmp.commit_to(&dst).map_err(|e| io_err(&dst, e))?;
        let committed =
            tx.execute("UPDATE demos SET file = ?1 WHERE id = ?2", params![file, next]).and_then(|_| tx.commit());
        if let Err(e) = committed {
            let _ = std::fs::remove_file(&dst);
            return Err(self.sql_err(e));
        }
        Ok(demo.into_record(next, &self.station, file, sha256, bytes.len()))
    }

    /// Every demo, newest first.
    pub fn list(&self) -> Result<Vec<DemoRecord>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare(&format!("{SELECT} ORDER BY id DESC")).map_err(|e| self.sql_err(e))?;
        let rows = stmt.query_map([], row_to_raw).map_err(|e| self.sql_err(e))?;
        rows.map(|r| r.map_err(|e| self.sql_err(e)).and_then(RawRow::into_record)).collect()
    }

    /// One demo.
    pub fn get(&self, id: i64) -> Result<Option<DemoRecord>, StoreError> {
        let conn = self.conn();
        let raw = conn
            .query_row(&format!("{SELECT} WHERE id = ?1"), [id], row_to_raw)
            .optional()
            .map_err(|e| self.sql_err(e))?;
        raw.map(RawRow::into_record).transpose()
    }

    /// Path of a demo's file.
    pub fn path_of(&self, rec: &DemoRecord) -> PathBuf {
        self.demos_dir.join(&rec.file)
    }

    /// Reads a demo's file and checks it against its stored checksum.
    pub fn read_verified(&self, rec: &DemoRecord) -> Result<Result<Vec<u8>, DamagedFile>, StoreError> {
        let path = self.path_of(rec);
        let bytes = std::fs::read(&path).map_err(|source| StoreError::Io { path: path.clone(), source })?;
        let got = hex::encode(Sha256::digest(&bytes));
        Ok(if got == rec.sha256 {
            Ok(bytes)
        } else {
            Err(DamagedFile::Checksum { file: path.display().to_string(), stored: rec.sha256.clone(), got })
        })
    }

    /// Replaces demo `id`'s tags in the index (the episode file keeps the tags it was saved
    /// with); `None` when there is no such demo.
    pub fn set_tags(&self, id: i64, tags: &[String]) -> Result<Option<DemoRecord>, StoreError> {
        let text = serde_json::to_string(tags).unwrap_or_else(|_| "[]".into());
        let n = self
            .conn()
            .execute("UPDATE demos SET tags = ?1 WHERE id = ?2", params![text, id])
            .map_err(|e| self.sql_err(e))?;
        if n == 0 { Ok(None) } else { self.get(id) }
    }

    /// Deletes a demo (row first, then file); false when there was none.
    pub fn delete(&self, id: i64) -> Result<bool, StoreError> {
        let Some(rec) = self.get(id)? else { return Ok(false) };
        let n = self.conn().execute("DELETE FROM demos WHERE id = ?1", [id]).map_err(|e| self.sql_err(e))?;
        if n > 0 {
            let path = self.path_of(&rec);
            if let Err(source) = std::fs::remove_file(&path)
                && source.kind() != std::io::ErrorKind::NotFound
            {
                return Err(StoreError::Io { path, source });
            }
        }
        Ok(n > 0)
    }
}

impl Store {
    /// Makes `states` the corrective queue: pending entries are replaced, done ones kept. At most
    /// [`protocol::MAX_QUEUE_ENTRIES`] states (more is [`StoreError::QueueTooLong`], nothing
    /// changed); one prepared insert for all, so the time grows with the states.
    pub fn queue_replace(&self, states: &[sim::InitState], wall_us: i64) -> Result<Vec<QueueEntry>, StoreError> {
        if states.len() > protocol::MAX_QUEUE_ENTRIES {
            return Err(StoreError::QueueTooLong { given: states.len() });
        }
        let mut conn = self.conn();
        let tx = conn.transaction().map_err(|e| self.sql_err(e))?;
        tx.execute("DELETE FROM queue WHERE done_demo IS NULL", []).map_err(|e| self.sql_err(e))?;
        {
            let mut insert = tx
                .prepare("INSERT INTO queue (init_state, created_wall_us) VALUES (?1, ?2)")
                .map_err(|e| self.sql_err(e))?;
            for st in states {
                insert.execute(params![json_text(st), wall_us]).map_err(|e| self.sql_err(e))?;
            }
        }
        tx.commit().map_err(|e| self.sql_err(e))?;
        drop(conn);
        self.queue_list()
    }

    /// The whole queue, in order.
    pub fn queue_list(&self) -> Result<Vec<QueueEntry>, StoreError> {
        self.queue_select("SELECT id, init_state, created_wall_us, done_demo FROM queue ORDER BY id", [])
    }

    fn queue_select(&self, sql: &str, args: impl rusqlite::Params) -> Result<Vec<QueueEntry>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare(sql).map_err(|e| self.sql_err(e))?;
        let rows = stmt
            .query_map(args, |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?, r.get(2)?, r.get(3)?)))
            .map_err(|e| self.sql_err(e))?;
        rows.map(|r| {
            let (id, init, created_wall_us, done_demo) = r.map_err(|e| self.sql_err(e))?;
            let init_state = serde_json::from_str(&init)
                .map_err(|e| StoreError::Corrupt { id, reason: format!("queue init_state: {e}") })?;
            Ok(QueueEntry { id, init_state, created_wall_us, done_demo })
        })
        .collect()
    }

    /// Entry `id`, if there is one.
    pub fn queue_get(&self, id: i64) -> Result<Option<QueueEntry>, StoreError> {
        let sql = "SELECT id, init_state, created_wall_us, done_demo FROM queue WHERE id = ?1";
        Ok(self.queue_select(sql, [id])?.pop())
    }

    /// The first entry without a demo.
    pub fn queue_next(&self) -> Result<Option<QueueEntry>, StoreError> {
        let sql =
            "SELECT id, init_state, created_wall_us, done_demo FROM queue WHERE done_demo IS NULL ORDER BY id LIMIT 1";
        Ok(self.queue_select(sql, [])?.pop())
    }

    /// Marks an entry answered by `demo`.
    pub fn queue_mark_done(&self, entry: i64, demo: i64) -> Result<(), StoreError> {
        self.conn()
            .execute("UPDATE queue SET done_demo = ?1 WHERE id = ?2", params![demo, entry])
            .map_err(|e| self.sql_err(e))?;
        Ok(())
    }
}

impl Store {
    /// Creates a session with a fresh id (never reused, like a demo's).
    pub fn create_session(&self, request: SessionRequest, wall_us: i64) -> Result<SessionRecord, StoreError> {
        let mut conn = self.conn();
        let tx = conn.transaction().map_err(|e| self.sql_err(e))?;
        tx.execute("INSERT INTO sessions (record) VALUES ('null')", []).map_err(|e| self.sql_err(e))?;
        let record = SessionRecord::new(tx.last_insert_rowid(), request, wall_us);
        tx.execute("UPDATE sessions SET record = ?1 WHERE id = ?2", params![json_text(&record), record.id])
            .map_err(|e| self.sql_err(e))?;
        tx.commit().map_err(|e| self.sql_err(e))?;
        Ok(record)
    }

    /// Replaces a session's record.
    pub fn put_session(&self, record: &SessionRecord) -> Result<(), StoreError> {
        self.conn()
            .execute(
                "INSERT INTO sessions (id, record) VALUES (?1, ?2) ON CONFLICT(id) DO UPDATE SET record = ?2",
                params![record.id, json_text(record)],
            )
            .map_err(|e| self.sql_err(e))?;
        Ok(())
    }

    /// One session.
    pub fn session(&self, id: i64) -> Result<Option<SessionRecord>, StoreError> {
        Ok(self.session_select("SELECT id, record FROM sessions WHERE id = ?1", [id])?.pop())
    }

    /// Every session, newest first.
    pub fn sessions(&self) -> Result<Vec<SessionRecord>, StoreError> {
        self.session_select("SELECT id, record FROM sessions ORDER BY id DESC", [])
    }

    fn session_select(&self, sql: &str, args: impl rusqlite::Params) -> Result<Vec<SessionRecord>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare(sql).map_err(|e| self.sql_err(e))?;
        let rows =
            stmt.query_map(args, |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?))).map_err(|e| self.sql_err(e))?;
        rows.map(|r| {
            let (id, text) = r.map_err(|e| self.sql_err(e))?;
            serde_json::from_str(&text).map_err(|e| StoreError::Corrupt { id, reason: format!("session record: {e}") })
        })
        .collect()
    }
}

const SELECT: &str = "SELECT id, created_wall_us, operator, mode, init_state, steps, success, tags, file, sha256, \
                      bytes, complete, station, task, task_init FROM demos";

struct RawRow {
    id: i64,
    created_wall_us: i64,
    operator: String,
    mode: String,
    init_state: String,
    steps: i64,
    success: bool,
    tags: String,
    file: String,
    sha256: String,
    bytes: i64,
    complete: bool,
    station: String,
    task: String,
    task_init: Option<String>,
}

fn row_to_raw(r: &rusqlite::Row<'_>) -> rusqlite::Result<RawRow> {
    Ok(RawRow {
        id: r.get(0)?,
        created_wall_us: r.get(1)?,
        operator: r.get(2)?,
        mode: r.get(3)?,
        init_state: r.get(4)?,
        steps: r.get(5)?,
        success: r.get(6)?,
        tags: r.get(7)?,
        file: r.get(8)?,
        sha256: r.get(9)?,
        bytes: r.get(10)?,
        complete: r.get(11)?,
        station: r.get(12)?,
        task: r.get(13)?,
        task_init: r.get(14)?,
    })
}

impl RawRow {
    fn into_record(self) -> Result<DemoRecord, StoreError> {
        let corrupt = |reason: String| StoreError::Corrupt { id: self.id, reason };
        let init_state = serde_json::from_str(&self.init_state).map_err(|e| corrupt(format!("init_state: {e}")))?;
        let mode = self.mode.parse().map_err(|e| corrupt(format!("mode: {e}")))?;
        let tags = serde_json::from_str(&self.tags).map_err(|e| corrupt(format!("tags: {e}")))?;
        let task = self.task.parse().map_err(|e| corrupt(format!("task: {e}")))?;
        let task_init = match &self.task_init {
            None => None,
            Some(t) => Some(serde_json::from_str(t).map_err(|e| corrupt(format!("task_init: {e}")))?),
        };
        Ok(DemoRecord {
            id: self.id,
            station: self.station,
            created_wall_us: self.created_wall_us,
            operator: self.operator,
            mode,
            init_state,
            task,
            task_init,
            steps: self.steps,
            success: self.success,
            tags,
            file: self.file,
            sha256: self.sha256,
            bytes: self.bytes,
            complete: self.complete,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo(mode: &str) -> NewDemo {
        NewDemo {
            created_wall_us: 1,
            operator: "ana".into(),
            mode: mode.parse().unwrap(),
            init_state: sim::InitState::new([0.0, 0.1], [0.1, 0.0, 0.2]),
            task: sim::Task::Relocate,
            task_init: None,
            steps: 120,
            success: true,
            tags: vec!["simulated".into()],
            complete: true,
        }
    }

    #[test]
    fn sessions_are_kept_in_the_index_and_survive_a_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let request = SessionRequest::parse(br#"{"protocol": "corrective", "originals": 2}"#).unwrap();
        let a = store.create_session(request.clone(), 5).unwrap();
        let mut b = store.create_session(request, 6).unwrap();
        assert_eq!((a.id, b.id, a.created_wall_us), (1, 2, 5));
        b.stage = protocol::Stage::TrainingPi0;
        b.jobs.pi0 = Some(9);
        store.put_session(&b).unwrap();
        drop(store);
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.session(2).unwrap().unwrap(), b);
        assert_eq!(store.sessions().unwrap().iter().map(|s| s.id).collect::<Vec<_>>(), [2, 1]);
        assert_eq!(store.session(3).unwrap(), None);
        assert_eq!(store.create_session(a.request.clone(), 7).unwrap().id, 3);
    }

    #[test]
    fn insert_list_get_delete_and_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let a = store.insert(demo("full"), b"first file", "mcap").unwrap();
        let b = store.insert(demo("corrective"), b"second", "mcap").unwrap();
        assert_eq!((a.id, b.id), (1, 2));
        assert_eq!(a.sha256, hex::encode(Sha256::digest(b"first file")));
        let listed = store.list().unwrap();
        assert_eq!(listed.iter().map(|r| r.id).collect::<Vec<_>>(), vec![2, 1]);
        assert_eq!(store.get(1).unwrap().unwrap(), a);
        assert_eq!(store.read_verified(&a).unwrap().unwrap(), b"first file");
        drop(store);

        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.list().unwrap().len(), 2, "rows survive a reopen");
        assert!(store.delete(1).unwrap());
        assert!(!store.delete(1).unwrap());
        assert!(store.get(1).unwrap().is_none());
        assert!(!dir.path().join("demos").join(&a.file).exists());
        // Ids are never reused, even for the highest id after it is deleted.
        assert!(store.delete(2).unwrap());
        let c = store.insert(demo("full"), b"third", "mcap").unwrap();
        assert_eq!(c.id, 3);
    }

    #[test]
    fn the_queue_walks_entries_in_order_and_keeps_done_ones_on_replace() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let st = |x: f64| sim::InitState::new([x, 0.2], [0.0, 0.0, 0.2]);
        store.queue_replace(&[st(0.2), st(-0.2)], 1).unwrap();
        let first = store.queue_next().unwrap().unwrap();
        assert_eq!(first.init_state, st(0.2));
        store.queue_mark_done(first.id, 7).unwrap();
        assert_eq!(store.queue_next().unwrap().unwrap().init_state, st(-0.2));
        let q = store.queue_replace(&[st(0.22)], 2).unwrap();
        assert_eq!(q.len(), 2, "the done entry stays, the pending one is replaced");
        assert_eq!(q[0].done_demo, Some(7));
        assert_eq!(store.queue_next().unwrap().unwrap().init_state, st(0.22));
        assert_eq!(store.queue_get(q[1].id).unwrap().map(|e| e.init_state), Some(st(0.22)));
        assert_eq!(store.queue_get(999).unwrap(), None);
    }

    #[test]
    fn a_queue_over_the_maximum_is_refused_and_changes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let st = sim::InitState::new([0.1, 0.2], [0.0, 0.0, 0.2]);
        let full = store.queue_replace(&vec![st.clone(); protocol::MAX_QUEUE_ENTRIES], 1).unwrap();
        assert_eq!(full.len(), protocol::MAX_QUEUE_ENTRIES);
        let e = store.queue_replace(&vec![st; protocol::MAX_QUEUE_ENTRIES + 1], 2).unwrap_err();
        assert!(matches!(e, StoreError::QueueTooLong { given } if given == protocol::MAX_QUEUE_ENTRIES + 1), "{e}");
        assert_eq!(store.queue_list().unwrap(), full);
    }

    #[test]
    fn demos_carry_their_station_and_an_older_index_gains_the_column() {
        let dir = tempfile::tempdir().unwrap();
        // An index written before stations (and tasks) existed, with one demo in it.
        let conn = Connection::open(dir.path().join("index.sqlite")).unwrap();
        let old = SCHEMA.replace(
            ",\n    station         TEXT NOT NULL DEFAULT '',\n    task            TEXT NOT NULL DEFAULT 'relocate',\n    task_init       TEXT",
            "",
        );
        conn.execute_batch(&old).unwrap();
        conn.execute(
            "INSERT INTO demos (created_wall_us, operator, mode, init_state, steps, success, tags, file, sha256, \
             bytes, complete) VALUES (1, 'ana', 'full', '{\"obj_pos\": [0, 0, 0.035], \"target_pos\": [0, 0, 0.2]}', \
             3, 0, '[]', 'old.mcap', 'x', 0, 1)",
            [],
        )
        .unwrap();
        let columns: i64 = conn.query_row("SELECT count(*) FROM pragma_table_info('demos')", [], |r| r.get(0)).unwrap();
        assert_eq!(columns, 12, "the old schema has no station column");
        drop(conn);
        let store = Store::open(dir.path()).unwrap().with_station("bench-2");
        let old = store.get(1).unwrap().unwrap();
        assert_eq!(old.station, "", "an old demo has no station");
        assert_eq!((old.task, old.task_init), (sim::Task::Relocate, None), "an old demo is relocate's");
        let new = store.insert(demo("full"), b"x", "mcap").unwrap();
        assert_eq!(new.station, "bench-2");
        assert_eq!(store.get(new.id).unwrap().unwrap(), new);
    }

    #[test]
    fn a_demo_of_another_task_keeps_its_task_and_initial_state() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let door = sim::task::sample_v0_n(sim::Task::Door, 1, 5).remove(0);
        let json = serde_json::to_value(&door).unwrap();
        let d = NewDemo { task: sim::Task::Door, task_init: Some(json.clone()), ..demo("original") };
        let rec = store.insert(d, b"x", "mcap").unwrap();
        let back = store.get(rec.id).unwrap().unwrap();
        assert_eq!(back, rec);
        assert_eq!(back.task, sim::Task::Door);
        assert_eq!(sim::TaskState::from_json(sim::Task::Door, back.task_init.unwrap()).unwrap(), door);
        // A row with a task this build does not know is reported, not misread.
        store.conn().execute("UPDATE demos SET task = 'juggle' WHERE id = ?1", [rec.id]).unwrap();
        let e = store.get(rec.id).unwrap_err();
        assert!(matches!(&e, StoreError::Corrupt { reason, .. } if reason.starts_with("task:")), "{e}");
    }

    #[test]
    fn a_changed_file_fails_its_checksum() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let a = store.insert(demo("full"), b"payload", "mcap").unwrap();
        std::fs::write(store.path_of(&a), b"paylaod").unwrap();
        let e = store.read_verified(&a).unwrap().unwrap_err();
        assert!(matches!(&e, DamagedFile::Checksum { got, .. } if *got == hex::encode(Sha256::digest(b"paylaod"))));
        assert!(e.to_string().contains("checksum mismatch"), "{e}");
    }

    #[test]
    fn stale_temp_files_are_removed_on_open_and_live_writers_kept() {
        let dir = tempfile::tempdir().unwrap();
        drop(Store::open(dir.path()).unwrap());
        let demos = dir.path().join("demos");
        let gone = crashsafe::leftovers::gone_pid();
        let stale = demos.join(format!(".tmp-{gone}-0-abc"));
        let unnamed = demos.join(".tmp-x");
        // pid 1 (init) and this test process are alive: another process's save in flight.
        let live = demos.join(".tmp-1-0-abc");
        let ours = demos.join(format!(".tmp-{}-7-abc", std::process::id()));
        for f in [&stale, &unnamed, &live, &ours] {
            std::fs::write(f, b"half").unwrap();
        }
        drop(Store::open(dir.path()).unwrap());
        assert!(!stale.exists(), "a dead writer's temporary file is kept");
        assert!(!unnamed.exists(), "a temporary file without a pid is kept");
        assert!(live.exists(), "a live writer's temporary file was removed");
        assert!(ours.exists(), "our own temporary file was removed");
    }
}
