//! [`DemoStore`]: what the recorder, the REST API and the job queue need of wherever demos are
//! kept — the SQLite index and files of one machine ([`crate::store::Store`]) or, shared by
//! every station, a JetStream cluster's buckets ([`nats::NatsDemoStore`]). Every call blocks:
//! async code runs them with `spawn_blocking`, never from the real-time loop.
//!
//! [`SessionStore`] keeps the sessions beside the demos they gather, in the same place: the
//! `sessions` table of the local index, or keys `session.<id>` of the demo KV bucket.

pub mod nats;

use protocol::{DemoRecord, SessionRecord, SessionRequest};
use tokio::sync::broadcast;

use crate::store::{DamagedFile, NewDemo, StoreError};

/// A store of demonstrations: each a record (its index entry) and an episode file whose
/// SHA-256 the record keeps. A demo becomes visible whole or not at all.
pub trait DemoStore: Send + Sync + std::fmt::Debug {
    /// The station name stamped on the demos this store saves.
    fn station(&self) -> &str;
    /// Stores `bytes` as a new demo with extension `ext` (e.g. `mcap`); returns its record.
    fn insert(&self, demo: NewDemo, bytes: &[u8], ext: &str) -> Result<DemoRecord, StoreError>;
    /// Every demo, newest first.
    fn list(&self) -> Result<Vec<DemoRecord>, StoreError>;
    /// One demo.
    fn get(&self, id: i64) -> Result<Option<DemoRecord>, StoreError>;
    /// A demo's file, checked against the record's checksum (the inner error says how it differs).
    fn read_verified(&self, rec: &DemoRecord) -> Result<Result<Vec<u8>, DamagedFile>, StoreError>;
    /// Deletes a demo; false when there was none.
    fn delete(&self, id: i64) -> Result<bool, StoreError>;
    /// Replaces a demo's tags in the index (its file keeps the tags it was saved with); `None`
    /// when there is no such demo. The caller checks the tags (`protocol::check_tags`).
    fn set_tags(&self, id: i64, tags: &[String]) -> Result<Option<DemoRecord>, StoreError>;
    /// Changes made elsewhere (another station, another process) as they happen, for stores
    /// that can tell; `None` for one that cannot (changes through this process are announced
    /// by the daemon itself).
    fn changes(&self) -> Option<broadcast::Receiver<()>> {
        None
    }
}

/// Where sessions are kept: with the demos (see the module's doc). Every call blocks.
pub trait SessionStore: Send + Sync + std::fmt::Debug {
    /// Creates a session of `request` created at `wall_us` with a fresh id; returns its record.
    fn create_session(&self, request: SessionRequest, wall_us: i64) -> Result<SessionRecord, StoreError>;
    /// Replaces session `record.id`'s record.
    fn put_session(&self, record: &SessionRecord) -> Result<(), StoreError>;
    /// One session.
    fn session(&self, id: i64) -> Result<Option<SessionRecord>, StoreError>;
    /// Every session, newest first.
    fn sessions(&self) -> Result<Vec<SessionRecord>, StoreError>;
}

impl SessionStore for crate::store::Store {
    fn create_session(&self, request: SessionRequest, wall_us: i64) -> Result<SessionRecord, StoreError> {
        crate::store::Store::create_session(self, request, wall_us)
    }
    fn put_session(&self, record: &SessionRecord) -> Result<(), StoreError> {
        crate::store::Store::put_session(self, record)
    }
    fn session(&self, id: i64) -> Result<Option<SessionRecord>, StoreError> {
        crate::store::Store::session(self, id)
    }
    fn sessions(&self) -> Result<Vec<SessionRecord>, StoreError> {
        crate::store::Store::sessions(self)
    }
}

impl DemoStore for crate::store::Store {
    fn station(&self) -> &str {
        crate::store::Store::station(self)
    }
    fn insert(&self, demo: NewDemo, bytes: &[u8], ext: &str) -> Result<DemoRecord, StoreError> {
        crate::store::Store::insert(self, demo, bytes, ext)
    }
    fn list(&self) -> Result<Vec<DemoRecord>, StoreError> {
        crate::store::Store::list(self)
    }
    fn get(&self, id: i64) -> Result<Option<DemoRecord>, StoreError> {
        crate::store::Store::get(self, id)
    }
    fn read_verified(&self, rec: &DemoRecord) -> Result<Result<Vec<u8>, DamagedFile>, StoreError> {
        crate::store::Store::read_verified(self, rec)
    }
    fn delete(&self, id: i64) -> Result<bool, StoreError> {
        crate::store::Store::delete(self, id)
    }
    fn set_tags(&self, id: i64, tags: &[String]) -> Result<Option<DemoRecord>, StoreError> {
        crate::store::Store::set_tags(self, id, tags)
    }
}
