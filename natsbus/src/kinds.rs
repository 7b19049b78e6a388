//! What the `async-nats` error kinds mean: which are a failure a cluster recovers from by
//! itself ([`is_transient`]), and the walk over an error's sources ([`chain`]). Transient: a request
//! or publish ack that timed out, a subject nobody answers on (a stream between leaders), a
//! lost connection, and the server saying JetStream is temporarily unavailable. Everything else
//! (a refusal, a wrong revision, a missing key or bucket) is not, with one exception: an object
//! put whose chunk or meta publish failed, of which `async-nats` keeps the text only, counts
//! as transient by its kind alone.
//!
//! `async-nats` wraps errors in one another (a key-value update error whose source is the
//! publish error that timed out, itself holding the request error), so an error is transient
//! when any error of its chain is of a transient kind.

use std::error::Error as StdError;

use async_nats::jetstream::{self, consumer, context, kv, object_store, stream};
use async_nats::{ConnectErrorKind, RequestErrorKind, StatusCode};

/// An error and its sources, outermost first. An `std::io::Error` is followed by the error it
/// wraps (its own `source` skips that one).
pub(crate) fn chain<'a>(error: &'a (dyn StdError + 'static)) -> impl Iterator<Item = &'a (dyn StdError + 'static)> {
    std::iter::successors(Some(error), |&e: &&'a (dyn StdError + 'static)| match e.downcast_ref::<std::io::Error>() {
        Some(io) => io.get_ref().map(|inner| inner as &(dyn StdError + 'static)),
        None => e.source(),
    })
}

/// Whether some error in `error`'s chain is of a transient kind.
pub(crate) fn is_transient(error: &(dyn StdError + 'static)) -> bool {
    chain(error).any(one_is_transient)
}

/// The error codes of a JetStream API answer that mean "ask again in a moment".
fn api_is_transient(error: &jetstream::Error) -> bool {
    let code = error.error_code();
    // 10008: a group (the meta group or a stream's) without a leader answers it once its
    // election takes long; 10163 is the newer servers' answer to a compare-and-set on a stream
    // whose leader is not ready for it yet.
    code == jetstream::ErrorCode::CLUSTER_NOT_AVAILABLE
        || code == jetstream::ErrorCode::STREAM_EXPECTED_LAST_SEQ_PER_SUBJECT_NOT_READY
}

/// A kind that says by itself whether its error is transient; `Api` when it carries the
/// server's answer.
trait Transient {
    fn transient(&self) -> bool;
}

macro_rules! timed_out {
    ($($kind:ty),* $(,)?) => {
        $(impl Transient for $kind {
            fn transient(&self) -> bool {
                matches!(self, <$kind>::TimedOut)
            }
        })*
    };
}

// Kinds whose only transient member is `TimedOut` (their other members either are refusals or
// wrap a source the chain looks at).
timed_out!(
    ConnectErrorKind,
    kv::EntryErrorKind,
    kv::UpdateErrorKind,
    object_store::DeleteErrorKind,
    object_store::InfoErrorKind,
    object_store::GetErrorKind,
    context::CreateKeyValueErrorKind,
    consumer::StreamErrorKind,
);

impl Transient for object_store::PutErrorKind {
    fn transient(&self) -> bool {
        use object_store::PutErrorKind as K;
        // A chunk or the meta entry whose publish (or its ack) failed: `async-nats` keeps only
        // the text of that publish error, so its kind is lost. What such a publish meets is
        // mostly what a cluster recovers from (the stream between leaders, a timeout, a lost
        // connection); a storage limit is met again by every try, and a put may be tried again
        // (it replaces the object).
        matches!(self, K::PublishChunks | K::PublishMetadata | K::TimedOut)
    }
}

impl Transient for RequestErrorKind {
    fn transient(&self) -> bool {
        // A core request (an ack to a delivery's reply subject) nobody answers: the consumer's
        // leader is gone for the moment.
        matches!(self, RequestErrorKind::TimedOut | RequestErrorKind::NoResponders)
    }
}

impl Transient for context::RequestErrorKind {
    fn transient(&self) -> bool {
        // `NoResponders` is "requested JetStream resource does not exist": every server with
        // JetStream answers its API subjects, so nobody answering is not a leader election.
        matches!(self, context::RequestErrorKind::TimedOut)
    }
}

impl Transient for context::PublishErrorKind {
    fn transient(&self) -> bool {
        // `StreamNotFound` is a publish nobody answered: the stream's subjects are served by its
        // leader alone, so between two leaders nobody does.
        use context::PublishErrorKind as K;
        matches!(self, K::StreamNotFound | K::TimedOut | K::BrokenPipe)
    }
}

impl Transient for context::CreateStreamErrorKind {
    fn transient(&self) -> bool {
        match self {
            context::CreateStreamErrorKind::TimedOut => true,
            context::CreateStreamErrorKind::JetStream(api) => api_is_transient(api),
            _ => false,
        }
    }
}

impl Transient for context::GetStreamErrorKind {
    fn transient(&self) -> bool {
        matches!(self, context::GetStreamErrorKind::JetStream(api) if api_is_transient(api))
    }
}

impl Transient for context::ConsumerInfoErrorKind {
    fn transient(&self) -> bool {
        use context::ConsumerInfoErrorKind as K;
        match self {
            K::TimedOut | K::NoResponders => true,
            K::JetStream(api) => api_is_transient(api),
            _ => false,
        }
    }
}

impl Transient for stream::DirectGetErrorKind {
    fn transient(&self) -> bool {
        match self {
            stream::DirectGetErrorKind::TimedOut => true,
            // No replica answering a direct get (they are all catching up or gone).
            stream::DirectGetErrorKind::ErrorResponse(status, _) => *status == StatusCode::NO_RESPONDERS,
            _ => false,
        }
    }
}

impl Transient for stream::LastRawMessageErrorKind {
    fn transient(&self) -> bool {
        matches!(self, stream::LastRawMessageErrorKind::JetStream(api) if api_is_transient(api))
    }
}

impl Transient for stream::ConsumerErrorKind {
    fn transient(&self) -> bool {
        match self {
            stream::ConsumerErrorKind::TimedOut => true,
            stream::ConsumerErrorKind::JetStream(api) => api_is_transient(api),
            _ => false,
        }
    }
}

impl Transient for stream::PurgeErrorKind {
    fn transient(&self) -> bool {
        match self {
            stream::PurgeErrorKind::TimedOut => true,
            stream::PurgeErrorKind::JetStream(api) => api_is_transient(api),
            stream::PurgeErrorKind::Request => false,
        }
    }
}

impl Transient for consumer::pull::MessagesErrorKind {
    fn transient(&self) -> bool {
        matches!(self, consumer::pull::MessagesErrorKind::NoResponders)
    }
}

impl Transient for consumer::pull::OrderedErrorKind {
    fn transient(&self) -> bool {
        matches!(self, consumer::pull::OrderedErrorKind::NoResponders)
    }
}

/// Whether `error` itself (not its sources) is of a transient kind.
fn one_is_transient(error: &(dyn StdError + 'static)) -> bool {
    macro_rules! kinds {
        ($($kind:ty),* $(,)?) => {
            $(if let Some(e) = error.downcast_ref::<async_nats::error::Error<$kind>>() {
                return e.kind().transient();
            })*
        };
    }
    kinds!(
        ConnectErrorKind,
        RequestErrorKind,
        context::RequestErrorKind,
        context::PublishErrorKind,
        context::CreateStreamErrorKind,
        context::GetStreamErrorKind,
        context::ConsumerInfoErrorKind,
        context::CreateKeyValueErrorKind,
        kv::EntryErrorKind,
        kv::UpdateErrorKind,
        object_store::PutErrorKind,
        object_store::DeleteErrorKind,
        object_store::InfoErrorKind,
        object_store::GetErrorKind,
        stream::DirectGetErrorKind,
        stream::LastRawMessageErrorKind,
        stream::ConsumerErrorKind,
        stream::PurgeErrorKind,
        consumer::StreamErrorKind,
        consumer::pull::MessagesErrorKind,
        consumer::pull::OrderedErrorKind,
    );
    if let Some(api) = error.downcast_ref::<jetstream::Error>() {
        return api_is_transient(api);
    }
    if let Some(io) = error.downcast_ref::<std::io::Error>() {
        return matches!(io.kind(), std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::TimedOut);
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use async_nats::error::Error;

    fn api(code: u64) -> jetstream::Error {
        serde_json::from_value(serde_json::json!({"code": 503, "err_code": code, "description": "d"})).unwrap()
    }

    #[test]
    fn a_kind_anywhere_in_the_chain_decides() {
        // A compare-and-set whose publish nobody answered (the stream between two leaders).
        let publish = Error::new(context::PublishErrorKind::StreamNotFound);
        let update: kv::UpdateError = publish.into();
        assert_eq!(update.kind(), kv::UpdateErrorKind::Other);
        assert!(is_transient(&update));
        // A create whose update lost the race is a refusal, whatever it wraps.
        let lost: kv::UpdateError = Error::new(context::PublishErrorKind::WrongLastSequence).into();
        let create: kv::CreateError = lost.into();
        assert_eq!(create.kind(), kv::CreateErrorKind::AlreadyExists);
        assert!(!is_transient(&create));
        // A read whose request timed out, three errors deep.
        let request = Error::new(context::RequestErrorKind::TimedOut);
        let raw = Error::with_source(stream::LastRawMessageErrorKind::Other, request);
        let entry = Error::with_source(kv::EntryErrorKind::Other, raw);
        assert!(is_transient(&entry));
        assert!(!is_transient(&Error::new(kv::EntryErrorKind::InvalidKey)));
    }

    #[test]
    fn the_servers_answer_counts_by_its_code() {
        let unavailable = Error::new(stream::LastRawMessageErrorKind::JetStream(api(10008)));
        assert!(is_transient(&unavailable));
        let not_found = Error::new(stream::LastRawMessageErrorKind::JetStream(api(10059)));
        assert!(!is_transient(&not_found));
        assert!(is_transient(&Error::with_source(kv::EntryErrorKind::Other, api(10008))));
    }

    #[test]
    fn no_responders_is_transient_for_core_requests_and_direct_gets_only() {
        assert!(is_transient(&Error::new(RequestErrorKind::NoResponders)));
        assert!(!is_transient(&Error::new(context::RequestErrorKind::NoResponders)));
        let direct =
            Error::new(stream::DirectGetErrorKind::ErrorResponse(StatusCode::NO_RESPONDERS, "no responders".into()));
        assert!(is_transient(&direct));
        assert!(!is_transient(&Error::new(stream::DirectGetErrorKind::NotFound)));
    }

    #[test]
    fn an_object_put_whose_publish_failed_is_transient() {
        // What `async-nats` makes of a chunk whose ack found no stream leader.
        let chunk = Error::with_source(
            object_store::PutErrorKind::PublishChunks,
            "failed getting chunk ack: no stream found for given subject",
        );
        assert!(is_transient(&chunk));
        assert!(is_transient(&Error::new(object_store::PutErrorKind::PublishMetadata)));
        assert!(!is_transient(&Error::new(object_store::PutErrorKind::InvalidName)));
    }

    #[test]
    fn a_wrapped_io_error_is_looked_into() {
        let pipe = std::io::Error::from(std::io::ErrorKind::BrokenPipe);
        assert!(is_transient(&Error::with_source(object_store::DeleteErrorKind::Other, pipe)));
        let refused = std::io::Error::from(std::io::ErrorKind::ConnectionRefused);
        assert!(!is_transient(&Error::with_source(object_store::DeleteErrorKind::Other, refused)));
        let inner = Error::new(context::RequestErrorKind::TimedOut);
        assert!(is_transient(&std::io::Error::other(inner)));
    }
}
