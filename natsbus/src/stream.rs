//! Streams and their deliveries: the work-queue stream ([`Bus::work_queue`]), the subjects a
//! stream holds messages on (read from stream info, without a consumer), and the
//! acknowledgement of a delivery from any connection ([`ack_delivery`]).

use async_nats::jetstream::{self, stream};

use crate::bus::Bus;
use crate::error::{BusError, Cause};

impl Bus {
    /// The work-queue stream `name` on `subjects`, created when missing.
    pub async fn work_queue(&self, name: &str, subjects: Vec<String>) -> Result<stream::Stream, BusError> {
        let config = stream::Config {
            name: name.to_string(),
            subjects,
            retention: stream::RetentionPolicy::WorkQueue,
            num_replicas: self.options().replicas,
            storage: stream::StorageType::File,
            ..Default::default()
        };
        self.jetstream().get_or_create_stream(config).await.map_err(|e| BusError::setup(format!("stream {name}"), e))
    }
}

/// The subjects holding messages in `stream` that match `filter` (a stream-info request: no
/// consumer).
pub(crate) async fn subjects(stream: &stream::Stream, filter: &str) -> Result<Vec<String>, Cause> {
    let mut found = stream.info_with_subjects(filter).await?;
    let mut out = Vec::new();
    while let Some(item) = futures::StreamExt::next(&mut found).await {
        out.push(item?.0);
    }
    Ok(out)
}

/// Sends an acknowledgement (`+ACK`, `+TERM`, `+WPI`, …) for a JetStream delivery to its reply
/// subject, from any connection, and waits for the server's confirmation (a progress ack has
/// none: it is flushed).
pub async fn ack_delivery(client: &async_nats::Client, reply: &str, kind: jetstream::AckKind) -> Result<(), BusError> {
    let what = || format!("acknowledge {reply}");
    let payload: bytes::Bytes = kind.into();
    if matches!(kind, jetstream::AckKind::Progress) {
        client.publish(reply.to_string(), payload).await.map_err(|e| BusError::op(what(), e))?;
        return client.flush().await.map_err(|e| BusError::op(what(), e));
    }
    client.request(reply.to_string(), payload).await.map(|_| ()).map_err(|e| BusError::op(what(), e))
}
