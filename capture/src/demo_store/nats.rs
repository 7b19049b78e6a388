//! [`NatsDemoStore`]: the demos of every capture station in one JetStream cluster.
//!
//! - Episode files are objects of the bucket `<prefix>_demos`, named `demo-<id>-<sha8>.<ext>`
//!   (the object store checks each object's SHA-256 digest as it is read; the record keeps its
//!   own, checked again by [`DemoStore::read_verified`]).
//! - The index is the key-value bucket `<prefix>_demos`: key `demo.<id>` holds the
//!   [`DemoRecord`] as JSON, key `next_id` the id counter (a compare-and-set, so ids are unique
//!   across stations).
//! - A demo is stored object first, record second: a listing sees a demo whole or not at all.
//!   A station that dies in between leaves an object without a record, which no listing shows
//!   (and [`NatsDemoStore::orphans`] finds). Deleting goes the other way: record, then object.
//! - Every station subscribes to the index's subjects (`$KV.<prefix>_demos.demo.*`, one per
//!   demo), so its page hears of a demo saved on another station as it happens
//!   ([`DemoStore::changes`]).
//! - Sessions ([`SessionStore`]) live in the same index: key `session.<id>` holds the
//!   [`protocol::SessionRecord`] as JSON, key `next_session_id` their id counter.
//! - Nothing here reads through a JetStream consumer (see [`natsbus::ObjectBucket`]): with a
//!   node of the cluster down, every read is answered by a live replica.

use std::sync::Arc;
use std::time::Duration;

use async_nats::jetstream::kv;
use futures::StreamExt;
use natsbus::{Bus, BusError, with_retry};
use protocol::DemoRecord;
use sha2::{Digest, Sha256};
use tokio::sync::broadcast;

use super::{DemoStore, SessionStore};
use crate::store::{DamagedFile, NewDemo, StoreError};
use protocol::{SessionRecord, SessionRequest};

/// The id counter's key.
const NEXT_ID: &str = "next_id";

/// The session id counter's key.
const NEXT_SESSION_ID: &str = "next_session_id";

/// The record key of session `id`.
fn session_key(id: i64) -> String {
    format!("session.{id}")
}

/// The record key of demo `id`.
fn key(id: i64) -> String {
    format!("demo.{id}")
}

/// The demos of every station, on a JetStream cluster.
pub struct NatsDemoStore {
    bus: Arc<Bus>,
    station: String,
    bucket: String,
    index: kv::Store,
    files: natsbus::ObjectBucket,
    changed: broadcast::Sender<()>,
}

impl std::fmt::Debug for NatsDemoStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NatsDemoStore").field("bus", &self.bus).field("station", &self.station).finish_non_exhaustive()
    }
}

fn op(what: impl Into<String>, e: impl Into<natsbus::Cause>) -> StoreError {
    StoreError::Bus(BusError::op(what, e))
}

impl NatsDemoStore {
    /// Opens (creating when missing) the demo buckets on `bus`; new demos carry `station`.
    pub fn open(bus: Arc<Bus>, station: impl Into<String>) -> Result<Self, StoreError> {
        let bucket = bus.name("demos");
        let (index, files) = bus.block_on(async {
            let index = bus.key_value(&bucket, 1).await?;
            let files = bus.object_store(&bucket).await?;
            Ok::<_, BusError>((index, files))
        })?;
        let (changed, _) = broadcast::channel(64);
        let store = NatsDemoStore { bus, station: station.into(), bucket, index, files, changed };
        store.watch();
        Ok(store)
    }

    /// Announces every change of the index on [`DemoStore::changes`], from the index's
    /// subjects (one per demo, see [`natsbus::kv_changes`]); subscribes again if the
    /// subscription ends.
    fn watch(&self) {
        let client = self.bus.client().clone();
        let bucket = self.bucket.clone();
        let changed = self.changed.clone();
        self.bus.spawn(async move {
            loop {
                match natsbus::kv_changes(&client, &bucket, "demo.*").await {
                    Ok(feed) => {
                        let mut feed = std::pin::pin!(feed);
                        while feed.next().await.is_some() {
                            let _ = changed.send(());
                        }
                    }
                    Err(e) => tracing::warn!(error = %e, "cannot follow the demo index; retrying"),
                }
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        });
    }

    async fn record(&self, id: i64) -> Result<Option<DemoRecord>, StoreError> {
        let what = format!("read demo record {id}");
        let read = with_retry(&what, || async { self.index.get(key(id)).await.map_err(|e| BusError::op(&what, e)) });
        let Some(value) = read.await? else {
            return Ok(None);
        };
        serde_json::from_slice(&value)
            .map(Some)
            .map_err(|e| StoreError::Corrupt { id, reason: format!("its record in the demo index: {e}") })
    }

    async fn ids(&self) -> Result<Vec<i64>, StoreError> {
        let keys = with_retry("list the demo index", || natsbus::kv_keys(self.bus.jetstream(), &self.bucket, "demo.*"))
            .await?;
        Ok(keys.iter().filter_map(|k| k.strip_prefix("demo.")?.parse().ok()).collect())
    }

    /// Episode files that no record names (a station died between storing a file and its
    /// record); they are never listed, and safe to delete once no station is saving.
    pub fn orphans(&self) -> Result<Vec<String>, StoreError> {
        self.bus.block_on(async {
            let mut named = std::collections::HashSet::new();
            for id in self.ids().await? {
                if let Some(r) = self.record(id).await? {
                    named.insert(r.file);
                }
            }
            let orphans: Vec<String> = self.files.names().await?.into_iter().filter(|n| !named.contains(n)).collect();
            Ok(orphans)
        })
    }
}

impl DemoStore for NatsDemoStore {
    fn station(&self) -> &str {
        &self.station
    }

    fn insert(&self, demo: NewDemo, bytes: &[u8], ext: &str) -> Result<DemoRecord, StoreError> {
        let sha256 = hex::encode(Sha256::digest(bytes));
        self.bus.block_on(async {
            let id = natsbus::counter_next(&self.index, NEXT_ID).await?;
            let file = format!("demo-{id:06}-{}.{ext}", &sha256[..8]);
            with_retry("store a demo file", || self.files.put(&file, bytes)).await?;
            let rec = demo.into_record(id, &self.station, file, sha256, bytes.len());
            let value: bytes::Bytes =
                serde_json::to_vec(&rec).map_err(|e| op(format!("encode demo record {id}"), e))?.into();
            let what = format!("store demo record {id}");
            // Ours is the record naming our file with our digest and station (anything else
            // holding the id is not ours).
            let is_ours = |held: &[u8]| {
                serde_json::from_slice::<DemoRecord>(held)
                    .is_ok_and(|r| r.sha256 == rec.sha256 && r.station == rec.station && r.file == rec.file)
            };
            match natsbus::kv_create(&self.index, &key(id), value, &what, is_ours).await {
                Ok(natsbus::Created::Stored) => Ok(rec),
                Ok(natsbus::Created::Taken) => {
                    Err(op(what, "the id is taken by another record (is another deployment using this prefix?)"))
                }
                Err(e) => {
                    // Nobody can see the file without its record: take it back.
                    let _ = self.files.delete(&rec.file).await;
                    Err(e.into())
                }
            }
        })
    }

    fn list(&self) -> Result<Vec<DemoRecord>, StoreError> {
        self.bus.block_on(async {
            let ids = self.ids().await?;
            let records = futures::future::join_all(ids.iter().map(|id| self.record(*id))).await;
            let mut list = Vec::with_capacity(records.len());
            for r in records {
                // A record deleted between the listing of keys and its read is simply gone.
                if let Some(r) = r? {
                    list.push(r);
                }
            }
            list.sort_by_key(|r| std::cmp::Reverse(r.id));
            Ok(list)
        })
    }

    fn get(&self, id: i64) -> Result<Option<DemoRecord>, StoreError> {
        self.bus.block_on(self.record(id))
    }

    fn read_verified(&self, rec: &DemoRecord) -> Result<Result<Vec<u8>, DamagedFile>, StoreError> {
        let bucket = &self.bucket;
        let read = with_retry("read a demo file", || self.files.get(&rec.file));
        let Some(bytes) = self.bus.block_on(read)? else {
            let place = format!("object bucket {bucket}");
            return Ok(Err(DamagedFile::Missing { demo: rec.id, file: rec.file.clone(), place }));
        };
        let got = hex::encode(Sha256::digest(&bytes));
        Ok(if got == rec.sha256 {
            Ok(bytes)
        } else {
            Err(DamagedFile::Checksum { file: format!("{bucket}/{}", rec.file), stored: rec.sha256.clone(), got })
        })
    }

    fn delete(&self, id: i64) -> Result<bool, StoreError> {
        self.bus.block_on(async {
            let Some(rec) = self.record(id).await? else { return Ok(false) };
            let what = format!("delete demo record {id}");
            with_retry(&what, || async { self.index.purge(key(id)).await.map_err(|e| BusError::op(&what, e)) }).await?;
            with_retry("delete a demo file", || self.files.delete(&rec.file)).await?;
            Ok(true)
        })
    }

    fn set_tags(&self, id: i64, tags: &[String]) -> Result<Option<DemoRecord>, StoreError> {
        self.bus.block_on(async {
            // Compare-and-set on the record's revision: a station changing the same record at
            // once makes one of the two read it again.
            for _ in 0..10 {
                let what = format!("read demo record {id}");
                let entry =
                    with_retry(&what, || async { self.index.entry(key(id)).await.map_err(|e| BusError::op(&what, e)) })
                        .await?;
                let Some(entry) = entry.filter(|e| e.operation == kv::Operation::Put) else { return Ok(None) };
                let mut rec: DemoRecord = serde_json::from_slice(&entry.value)
                    .map_err(|e| StoreError::Corrupt { id, reason: format!("its record in the demo index: {e}") })?;
                rec.tags = tags.to_vec();
                let value: bytes::Bytes =
                    serde_json::to_vec(&rec).map_err(|e| op(format!("encode demo record {id}"), e))?.into();
                match self.index.update(key(id), value, entry.revision).await {
                    Ok(_) => return Ok(Some(rec)),
                    Err(e) if e.kind() == kv::UpdateErrorKind::WrongLastRevision => continue,
                    Err(e) => return Err(op(format!("update demo record {id}"), e)),
                }
            }
            Err(op(format!("update demo record {id}"), "it kept changing under us; try again"))
        })
    }

    fn changes(&self) -> Option<broadcast::Receiver<()>> {
        Some(self.changed.subscribe())
    }
}

impl NatsDemoStore {
    async fn session_record(&self, id: i64) -> Result<Option<SessionRecord>, StoreError> {
        let what = format!("read session record {id}");
        let read =
            with_retry(&what, || async { self.index.get(session_key(id)).await.map_err(|e| BusError::op(&what, e)) });
        let Some(value) = read.await? else { return Ok(None) };
        serde_json::from_slice(&value)
            .map(Some)
            .map_err(|e| StoreError::Corrupt { id, reason: format!("its session record in the demo index: {e}") })
    }

    async fn write_session(&self, record: &SessionRecord) -> Result<(), StoreError> {
        let id = record.id;
        let value: bytes::Bytes =
            serde_json::to_vec(record).map_err(|e| op(format!("encode session record {id}"), e))?.into();
        let what = format!("store session record {id}");
        with_retry(&what, || async {
            self.index.put(session_key(id), value.clone()).await.map_err(|e| BusError::op(&what, e))
        })
        .await?;
        Ok(())
    }
}

impl SessionStore for NatsDemoStore {
    fn create_session(&self, request: SessionRequest, wall_us: i64) -> Result<SessionRecord, StoreError> {
        self.bus.block_on(async {
            let id = natsbus::counter_next(&self.index, NEXT_SESSION_ID).await?;
            let record = SessionRecord::new(id, request, wall_us);
            self.write_session(&record).await?;
            Ok(record)
        })
    }

    fn put_session(&self, record: &SessionRecord) -> Result<(), StoreError> {
        self.bus.block_on(self.write_session(record))
    }

    fn session(&self, id: i64) -> Result<Option<SessionRecord>, StoreError> {
        self.bus.block_on(self.session_record(id))
    }

    fn sessions(&self) -> Result<Vec<SessionRecord>, StoreError> {
        self.bus.block_on(async {
            let keys =
                with_retry("list the sessions", || natsbus::kv_keys(self.bus.jetstream(), &self.bucket, "session.*"))
                    .await?;
            let ids: Vec<i64> = keys.iter().filter_map(|k| k.strip_prefix("session.")?.parse().ok()).collect();
            let mut list = Vec::with_capacity(ids.len());
            for id in ids {
                if let Some(r) = self.session_record(id).await? {
                    list.push(r);
                }
            }
            list.sort_by_key(|r| std::cmp::Reverse(r.id));
            Ok(list)
        })
    }
}
