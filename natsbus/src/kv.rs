//! Key-value buckets: opened or created ([`Bus::key_value`]), their keys listed ([`kv_keys`])
//! and followed ([`kv_changes`]) without consumers, a create that survives its own lost reply
//! ([`kv_create`]), and a cluster-wide counter ([`counter_next`]).

use async_nats::jetstream::{self, kv, stream};

use crate::bus::Bus;
use crate::error::BusError;
use crate::retry::with_retry;
use crate::stream::subjects;

impl Bus {
    /// The key-value bucket `bucket` keeping `history` values per key, created when missing.
    ///
    /// The oldest server supported is 2.9 (Debian's `nats-server` package). Its account-info
    /// reply does not parse in `async-nats` 0.53, which `create_key_value` needs, so this creates
    /// the bucket's stream itself, with the configuration `create_key_value` would give it, and
    /// opens it with `get_key_value` (which needs no account info).
    pub async fn key_value(&self, bucket: &str, history: i64) -> Result<kv::Store, BusError> {
        let what = || format!("key-value bucket {bucket}");
        let js = self.jetstream();
        if let Ok(store) = js.get_key_value(bucket).await {
            return Ok(store);
        }
        let config = stream::Config {
            name: format!("KV_{bucket}"),
            subjects: vec![format!("$KV.{bucket}.>")],
            max_messages_per_subject: history.max(1),
            storage: stream::StorageType::File,
            num_replicas: self.options().replicas,
            allow_rollup: true,
            deny_delete: true,
            // Reads go to the stream leader: a direct get may be answered by a replica that has
            // not applied the last write yet, and a compare-and-set decided on a stale value
            // would refuse a valid lease.
            allow_direct: false,
            discard: stream::DiscardPolicy::New,
            ..Default::default()
        };
        js.get_or_create_stream(config).await.map_err(|e| BusError::setup(what(), e))?;
        js.get_key_value(bucket).await.map_err(|e| BusError::setup(what(), e))
    }
}

/// The keys of key-value bucket `bucket` matching `filter` (`job.*`), without a consumer (see
/// [`crate::ObjectBucket`] for why). A key whose last value is a delete or purge marker is
/// listed too: reading it finds no value.
pub async fn kv_keys(js: &jetstream::Context, bucket: &str, filter: &str) -> Result<Vec<String>, BusError> {
    let what = || format!("list keys {filter} of bucket {bucket}");
    let stream = js.get_stream(format!("KV_{bucket}")).await.map_err(|e| BusError::op(what(), e))?;
    let prefix = format!("$KV.{bucket}.");
    let subjects = subjects(&stream, &format!("{prefix}{filter}")).await.map_err(|e| BusError::op(what(), e))?;
    Ok(subjects.into_iter().map(|s| s.trim_start_matches(&prefix).to_string()).collect())
}

/// Every write to keys `filter` of key-value bucket `bucket` as it happens: a core NATS
/// subscription to the bucket's subjects (one per key), which a lost node does not break (the
/// client resubscribes on the node it reconnects to). Items are (key, value, is a put).
pub async fn kv_changes(
    client: &async_nats::Client,
    bucket: &str,
    filter: &str,
) -> Result<impl futures::Stream<Item = (String, bytes::Bytes, bool)> + use<>, BusError> {
    let prefix = format!("$KV.{bucket}.");
    let sub = client
        .subscribe(format!("{prefix}{filter}"))
        .await
        .map_err(|e| BusError::op(format!("subscribe to {prefix}{filter}"), e))?;
    Ok(futures::StreamExt::map(sub, move |m| {
        let is_put = m
            .headers
            .as_ref()
            .and_then(|h| h.get("KV-Operation"))
            .is_none_or(|op| op.as_str() != "DEL" && op.as_str() != "PURGE");
        (m.subject.as_str().trim_start_matches(&prefix).to_string(), m.payload, is_put)
    }))
}

/// What [`kv_create`] found at the key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Created {
    /// The key holds this call's value: it stored it, or a try of its own whose reply was lost
    /// did.
    Stored,
    /// The key holds another writer's value (or held it and was deleted since).
    Taken,
}

/// Creates `key` of `bucket` holding `value`, retrying transient failures ([`with_retry`]).
/// A key that exists already is read back and judged by `is_ours`: a try whose reply was lost
/// leaves the key holding this call's own value, which must count as stored, not as a clash.
/// Keys named by an id from [`counter_next`] are never handed out twice, so a clash means another
/// deployment writes under the same prefix.
pub async fn kv_create(
    bucket: &kv::Store,
    key: &str,
    value: bytes::Bytes,
    what: &str,
    is_ours: impl Fn(&[u8]) -> bool,
) -> Result<Created, BusError> {
    let created = with_retry(what, || async {
        match bucket.create(key, value.clone()).await {
            Ok(_) => Ok(true),
            Err(e) if e.kind() == kv::CreateErrorKind::AlreadyExists => Ok(false),
            Err(e) => Err(BusError::op(what, e)),
        }
    })
    .await?;
    if created {
        return Ok(Created::Stored);
    }
    let held = with_retry(what, || async { bucket.get(key).await.map_err(|e| BusError::op(what, e)) }).await?;
    Ok(if held.is_some_and(|held| is_ours(&held)) { Created::Stored } else { Created::Taken })
}

/// Compare-and-set attempts a counter makes before it gives up (each lost race means another
/// process took an id in between).
const COUNTER_ATTEMPTS: usize = 32;

/// The next value of the counter at `key` of `bucket` (1 for a counter that does not exist yet):
/// a compare-and-set on the key's revision, so every caller on the cluster gets its own value.
pub async fn counter_next(bucket: &kv::Store, key: &str) -> Result<i64, BusError> {
    // A lost reply may have advanced the counter already: that id is skipped, never reused.
    with_retry("advance a counter", || counter_step(bucket, key)).await
}

async fn counter_step(bucket: &kv::Store, key: &str) -> Result<i64, BusError> {
    let what = || format!("counter {key} of bucket {}", bucket.name);
    let write_failed = |e: crate::Cause| BusError::op(format!("write {}", what()), e);
    for _ in 0..COUNTER_ATTEMPTS {
        let current = bucket.entry(key).await.map_err(|e| BusError::op(format!("read {}", what()), e))?;
        // A lost race (another process wrote the key in between) is tried again.
        match current.filter(|e| e.operation == kv::Operation::Put) {
            None => match bucket.create(key, "2".into()).await {
                Ok(_) => return Ok(1),
                Err(e) if e.kind() == kv::CreateErrorKind::AlreadyExists => {}
                Err(e) => return Err(write_failed(e.into())),
            },
            Some(entry) => {
                let id: i64 = std::str::from_utf8(&entry.value)
                    .ok()
                    .and_then(|t| t.trim().parse().ok())
                    .filter(|n| *n > 0)
                    .ok_or_else(|| BusError::op(format!("read {}", what()), "not a positive integer"))?;
                match bucket.update(key, (id + 1).to_string().into(), entry.revision).await {
                    Ok(_) => return Ok(id),
                    Err(e) if e.kind() == kv::UpdateErrorKind::WrongLastRevision => {}
                    Err(e) => return Err(write_failed(e.into())),
                }
            }
        }
    }
    Err(BusError::op(format!("advance {}", what()), "it kept changing under us; try again"))
}
