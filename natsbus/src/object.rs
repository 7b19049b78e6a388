//! Object buckets: opened or created ([`Bus::object_store`]) and read without consumers
//! ([`ObjectBucket`]).

use std::time::Duration;

use async_nats::jetstream::{object_store, stream};

use crate::bus::Bus;
use crate::error::BusError;
use crate::stream::subjects;

impl Bus {
    /// The object bucket `bucket`, created when missing.
    pub async fn object_store(&self, bucket: &str) -> Result<ObjectBucket, BusError> {
        let what = || format!("object bucket {bucket}");
        let js = self.jetstream();
        let store = match js.get_object_store(bucket).await {
            Ok(store) => store,
            Err(_) => {
                let config = object_store::Config {
                    bucket: bucket.to_string(),
                    num_replicas: self.options().replicas,
                    storage: stream::StorageType::File,
                    ..Default::default()
                };
                match js.create_object_store(config).await {
                    Ok(store) => store,
                    // Another process created it in the meantime.
                    Err(create) => js.get_object_store(bucket).await.map_err(|_| BusError::setup(what(), create))?,
                }
            }
        };
        let stream = js.get_stream(format!("OBJ_{bucket}")).await.map_err(|e| BusError::setup(what(), e))?;
        Ok(ObjectBucket { store, stream, name: bucket.to_string() })
    }
}

/// An object bucket, read without consumers.
///
/// `async-nats` reads an object through an ordered consumer, and nats-server 2.9 may place
/// that (R1) consumer on a peer that is down: after a node of a cluster is lost, about every
/// other read then times out, for as long as the node stays down. This type reads the meta
/// entry and the chunks with direct gets instead, which any live replica answers, and checks
/// the size and SHA-256 digest the meta entry records.
#[derive(Clone)]
pub struct ObjectBucket {
    store: object_store::ObjectStore,
    stream: stream::Stream,
    name: String,
}

impl std::fmt::Debug for ObjectBucket {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObjectBucket").field("name", &self.name).finish_non_exhaustive()
    }
}

impl ObjectBucket {
    /// The bucket's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// An object's bytes, checked against its recorded size and digest; `None` when there is
    /// no such object.
    pub async fn get(&self, name: &str) -> Result<Option<Vec<u8>>, BusError> {
        use base64::Engine;
        let what = || format!("read object {name} of bucket {}", self.name);
        // The meta entry from the leader: a replica may not have the newest one yet.
        let meta_subject = format!("$O.{}.M.{}", self.name, base64::engine::general_purpose::URL_SAFE.encode(name));
        let meta = match self.stream.get_last_raw_message_by_subject(&meta_subject).await {
            Ok(m) => m,
            Err(e) if e.kind() == stream::LastRawMessageErrorKind::NoMessageFound => return Ok(None),
            Err(e) => return Err(BusError::op(what(), e)),
        };
        let info: object_store::ObjectInfo =
            serde_json::from_slice(&meta.payload).map_err(|e| BusError::op(what(), format!("its meta entry: {e}")))?;
        if info.deleted {
            return Ok(None);
        }
        let subject = format!("$O.{}.C.{}", self.name, info.nuid);
        let mut bytes = Vec::with_capacity(info.size);
        let mut next = 0u64;
        for _ in 0..info.chunks {
            let chunk = self.chunk(&subject, next).await.map_err(|e| BusError::op(what(), e))?;
            next = chunk.sequence + 1;
            bytes.extend_from_slice(&chunk.payload);
        }
        if bytes.len() != info.size {
            return Err(BusError::op(what(), format!("{} bytes read, the object has {}", bytes.len(), info.size)));
        }
        if let Some(recorded) = &info.digest {
            use sha2::Digest;
            let got =
                format!("SHA-256={}", base64::engine::general_purpose::URL_SAFE.encode(sha2::Sha256::digest(&bytes)));
            if &got != recorded {
                return Err(BusError::op(what(), format!("digest {got} differs from the recorded {recorded}")));
            }
        }
        Ok(Some(bytes))
    }

    /// The first chunk message on `subject` at or after `from`, by direct get (any replica
    /// answers); a replica still catching up on a chunk the leader's meta entry names is given
    /// a moment.
    async fn chunk(
        &self,
        subject: &str,
        from: u64,
    ) -> Result<async_nats::jetstream::message::StreamMessage, stream::DirectGetError> {
        let mut tries = 0;
        loop {
            match self.stream.direct_get_next_for_subject(subject, Some(from)).await {
                Ok(m) => return Ok(m),
                Err(e) if e.kind() == stream::DirectGetErrorKind::NotFound && tries < 20 => {
                    tries += 1;
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Stores `bytes` as object `name` (replacing it).
    pub async fn put(&self, name: &str, bytes: &[u8]) -> Result<(), BusError> {
        let mut reader = bytes;
        self.store.put(name, &mut reader).await.map_err(|e| BusError::op(format!("put object {name}"), e))?;
        Ok(())
    }

    /// Deletes object `name`; a missing object is not an error.
    pub async fn delete(&self, name: &str) -> Result<(), BusError> {
        match self.store.delete(name).await {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == object_store::DeleteErrorKind::NotFound => Ok(()),
            Err(e) => Err(BusError::op(format!("delete object {name}"), e)),
        }
    }

    /// The names of the objects in the bucket (deleted ones left out).
    pub async fn names(&self) -> Result<Vec<String>, BusError> {
        let what = || format!("list objects of bucket {}", self.name);
        let prefix = format!("$O.{}.M.", self.name);
        let subjects = subjects(&self.stream, &format!("{prefix}>")).await.map_err(|e| BusError::op(what(), e))?;
        let mut names = Vec::new();
        for subject in subjects {
            use base64::Engine;
            let encoded = subject.trim_start_matches(&prefix);
            let Ok(raw) = base64::engine::general_purpose::URL_SAFE.decode(encoded) else { continue };
            let Ok(name) = String::from_utf8(raw) else { continue };
            match self.store.info(&name).await {
                Ok(info) if !info.deleted => names.push(name),
                Ok(_) => {}
                Err(e) if e.kind() == object_store::InfoErrorKind::NotFound => {}
                Err(e) => return Err(BusError::op(what(), e)),
            }
        }
        Ok(names)
    }
}
