//! The MCAP writing core shared by [`FrameWriter`](crate::FrameWriter) and
//! [`EpisodeWriter`](crate::EpisodeWriter): writer options, JSON channels with their schemas,
//! the flush policy, the failed state, and a `finish` that reports its error (the `mcap`
//! crate's `Drop` discards it).
//!
//! A flush closes the current chunk and flushes the underlying stream, so a process killed at
//! any moment leaves a file that [`ReadMode::Recover`](crate::ReadMode::Recover) reads up to the
//! last flush (or the last chunk the writer closed on its own when it reached the chunk size).

use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};

use mcap::records::MessageHeader;

use crate::error::WriteError;
use crate::schemas::{MESSAGE_ENCODING, SCHEMA_ENCODING, SchemaDef};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// Zstandard (the default; what Foxglove and the `mcap` CLI expect most often).
    Zstd,
    /// LZ4 (faster, larger).
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// When the writer closes a chunk on its own (besides explicit `flush()` calls and the chunk
/// size limit).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlushPolicy {
    /// Only on `flush()`, `finish()` and when a chunk reaches the chunk size.
    Manual,
    /// After every `n` messages (all channels counted).
    EveryMessages(u32),
    /// When at least `us` microseconds passed since the last flush, measured on the clock the
    /// caller provides: each record's own host time (device time for imports), and `now_us` in
    /// `maybe_flush(now_us)` for callers that want a flush while no records arrive.
    Interval {
        /// Interval in µs.
        us: u64,
    },
}

/// Options for [`FrameWriter`](crate::FrameWriter) and [`EpisodeWriter`](crate::EpisodeWriter),
/// built with `with_*` methods.
///
/// Defaults: zstd, 1 MiB chunks, flush every second of record time, single-threaded
/// compression (no worker threads: predictable next to a real-time loop), no Foxglove poses.
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    compression: Compression,
    chunk_size_bytes: Option<u64>,
    flush: FlushPolicy,
    compression_level: u32,
    compression_threads: u32,
    foxglove_poses: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: Compression::Zstd,
            chunk_size_bytes: Some(mcap::WriteOptions::DEFAULT_CHUNK_SIZE),
            flush: FlushPolicy::Interval { us: 1_000_000 },
            compression_level: 0,
            compression_threads: 0,
            foxglove_poses: false,
        }
    }
}

impl WriterOptions {
    /// The defaults (see the type's documentation).
    pub fn new() -> Self {
        Self::default()
    }

    /// Chunk compression.
    pub fn with_compression(mut self, compression: Compression) -> Self {
        self.compression = compression;
        self
    }

    /// Target uncompressed chunk size; `None` closes chunks only on flushes.
    pub fn with_chunk_size_bytes(mut self, bytes: Option<u64>) -> Self {
        self.chunk_size_bytes = bytes;
        self
    }

    /// When to close chunks on the writer's own initiative.
    pub fn with_flush_policy(mut self, policy: FlushPolicy) -> Self {
        self.flush = policy;
        self
    }

    /// Compression level (0 = the compressor's default).
    pub fn with_compression_level(mut self, level: u32) -> Self {
        self.compression_level = level;
        self
    }

    /// zstd worker threads (0 = compress on the writing thread).
    pub fn with_compression_threads(mut self, threads: u32) -> Self {
        self.compression_threads = threads;
        self
    }

    /// Also write [`HAND_POSES_TOPIC`](crate::schemas::HAND_POSES_TOPIC) (`foxglove.PosesInFrame`,
    /// metres) next to every raw frame, for viewing in Foxglove.
    pub fn with_foxglove_poses(mut self, on: bool) -> Self {
        self.foxglove_poses = on;
        self
    }

    /// Whether Foxglove poses are written.
    pub fn foxglove_poses(&self) -> bool {
        self.foxglove_poses
    }

    /// The flush policy.
    pub fn flush_policy(&self) -> FlushPolicy {
        self.flush
    }

    fn mcap_options(&self) -> mcap::WriteOptions {
        let compression = match self.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(self.chunk_size_bytes)
            .compression_level(self.compression_level)
            .compression_threads(self.compression_threads)
            .library(format!("dexrec-recordings/{}", env!("CARGO_PKG_VERSION")))
    }
}

/// What a finished writer wrote.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct WriteStats {
    /// Messages on all channels.
    pub messages: u64,
    /// Messages per topic.
    pub messages_by_topic: BTreeMap<String, u64>,
    /// Chunks closed by flushes (explicit or by policy), not counting size-triggered ones.
    pub flushes: u64,
    /// File size in bytes.
    pub bytes: u64,
}

/// Microseconds (possibly negative or unknown) to MCAP nanoseconds.
pub(crate) fn us_to_ns(us: i64) -> u64 {
    u64::try_from(us).unwrap_or(0).saturating_mul(1000)
}

pub(crate) struct Sink<W: Write + Seek> {
    target: String,
    writer: mcap::Writer<W>,
    failed: Option<String>,
    policy: FlushPolicy,
    since_flush: u32,
    last_flush_us: Option<u64>,
    topics: HashMap<u16, &'static str>,
    sequence: HashMap<u16, u32>,
    stats: WriteStats,
}

impl<W: Write + Seek> Sink<W> {
    pub(crate) fn new(w: W, target: String, opts: &WriterOptions) -> Result<Self, WriteError> {
        let writer =
            opts.mcap_options().create(w).map_err(|source| WriteError::Mcap { target: target.clone(), source })?;
        Ok(Sink {
            target,
            writer,
            failed: None,
            policy: opts.flush,
            since_flush: 0,
            last_flush_us: None,
            topics: HashMap::new(),
            sequence: HashMap::new(),
            stats: WriteStats::default(),
        })
    }

    pub(crate) fn invalid(&self, what: impl Into<String>, reason: impl Into<String>) -> WriteError {
        WriteError::Invalid { target: self.target.clone(), what: what.into(), reason: reason.into() }
    }

    fn check_usable(&self) -> Result<(), WriteError> {
        match &self.failed {
            Some(first) => Err(WriteError::Failed { target: self.target.clone(), first: first.clone() }),
            None => Ok(()),
        }
    }

    fn fail(&mut self, source: mcap::McapError) -> WriteError {
        let e = WriteError::Mcap { target: self.target.clone(), source };
        self.failed = Some(e.to_string());
        e
    }

    /// Registers a JSON channel with its schema; returns the channel id.
    pub(crate) fn add_channel(&mut self, topic: &'static str, schema: &SchemaDef) -> Result<u16, WriteError> {
        self.check_usable()?;
        let schema_id = match self.writer.add_schema(schema.name, SCHEMA_ENCODING, schema.text.as_bytes()) {
            Ok(id) => id,
            Err(e) => return Err(self.fail(e)),
        };
        let channel = match self.writer.add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new()) {
            Ok(id) => id,
            Err(e) => return Err(self.fail(e)),
        };
        self.topics.insert(channel, topic);
        Ok(channel)
    }

    /// Writes one message, then applies the flush policy with `clock_us` as "now".
    pub(crate) fn write(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
        clock_us: u64,
    ) -> Result<(), WriteError> {
        self.check_usable()?;
        let seq = self.sequence.entry(channel).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header =
            MessageHeader { channel_id: channel, sequence: *seq, log_time: log_time_ns, publish_time: publish_time_ns };
        if let Err(e) = self.writer.write_to_known_channel(&header, data) {
            return Err(self.fail(e));
        }
        self.stats.messages += 1;
        let topic = self.topics.get(&channel).copied().unwrap_or("?");
        *self.stats.messages_by_topic.entry(topic.to_string()).or_insert(0) += 1;
        self.since_flush = self.since_flush.saturating_add(1);
        match self.policy {
            FlushPolicy::Manual => {}
            FlushPolicy::EveryMessages(n) => {
                if self.since_flush >= n.max(1) {
                    self.flush()?;
                }
            }
            FlushPolicy::Interval { .. } => {
                self.maybe_flush(clock_us)?;
            }
        }
        Ok(())
    }

    /// Closes the current chunk and flushes the stream.
    pub(crate) fn flush(&mut self) -> Result<(), WriteError> {
        self.check_usable()?;
        if let Err(e) = self.writer.flush() {
            return Err(self.fail(e));
        }
        self.since_flush = 0;
        self.stats.flushes += 1;
        Ok(())
    }

    /// Under [`FlushPolicy::Interval`], flushes when the interval has passed on the caller's
    /// clock; returns whether it flushed. The first call starts the clock.
    pub(crate) fn maybe_flush(&mut self, now_us: u64) -> Result<bool, WriteError> {
        let FlushPolicy::Interval { us } = self.policy else {
            return Ok(false);
        };
        let Some(last) = self.last_flush_us else {
            self.last_flush_us = Some(now_us);
            return Ok(false);
        };
        if now_us.saturating_sub(last) >= us && self.since_flush > 0 {
            self.flush()?;
            self.last_flush_us = Some(now_us);
            return Ok(true);
        }
        Ok(false)
    }

    /// Writes the summary and footer, flushes, and hands back the stream.
    pub(crate) fn finish(mut self) -> Result<(W, WriteStats), WriteError> {
        self.check_usable()?;
        if let Err(e) = self.writer.finish() {
            return Err(self.fail(e));
        }
        let target = self.target.clone();
        let mut w = self.writer.into_inner();
        let io = |source| WriteError::Io { target: target.clone(), source };
        w.flush().map_err(io)?;
        self.stats.bytes = w.stream_position().map_err(io)?;
        Ok((w, self.stats))
    }
}
