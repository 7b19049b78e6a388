//! The crate's error types, one per job: writing MCAP, reading MCAP, importing leapjs
//! recordings, and DAPG pickles. Each names the file (or target), the place and the reason.

/// Writing an MCAP file failed or a record was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    /// The file could not be created, written or flushed.
    #[error("{target}: {source}")]
    Io {
        /// File (or `<memory>`) being written.
        target: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed; the file is readable up to its last flush.
    #[error("{target}: MCAP write failed: {source}")]
    Mcap {
        /// File being written.
        target: String,
        /// What the `mcap` crate reported.
        #[source]
        source: mcap::McapError,
    },
    /// A previous write failed; the writer refuses everything but being dropped.
    #[error("{target}: an earlier write failed ({first}); the writer refuses further writes")]
    Failed {
        /// File being written.
        target: String,
        /// The first failure.
        first: String,
    },
    /// A record was refused before anything was written (the writer stays usable).
    #[error("{target}: {what} refused: {reason}")]
    Invalid {
        /// File being written.
        target: String,
        /// Which record, e.g. `frame 17` or `step 3`.
        what: String,
        /// Why.
        reason: String,
    },
}

/// Reading an MCAP file failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not an MCAP file at all.
    #[error("{file}: not an MCAP file: {reason}")]
    NotMcap {
        /// The file.
        file: String,
        /// What was found instead.
        reason: String,
    },
    /// The MCAP structure is damaged or cut short (strict mode).
    #[error(
        "{file}: damaged or truncated MCAP after {messages_read} messages: {source} \
         (recovery mode keeps everything before the damage)"
    )]
    Corrupt {
        /// The file.
        file: String,
        /// Messages read before the damage.
        messages_read: usize,
        /// What the `mcap` crate reported.
        #[source]
        source: mcap::McapError,
    },
    /// The file is MCAP but lacks a channel this reader needs.
    #[error("{file}: no {topic} channel; channels are: {channels}")]
    NoChannel {
        /// The file.
        file: String,
        /// The topic looked for.
        topic: String,
        /// The topics present, with their schema names.
        channels: String,
    },
    /// The channel exists but its schema or encoding is not one this build reads.
    #[error("{file}: channel {topic}: {reason}")]
    Schema {
        /// The file.
        file: String,
        /// The channel's topic.
        topic: String,
        /// What is wrong with the schema or encoding.
        reason: String,
    },
    /// One message could not be decoded or failed validation.
    #[error("{file}: {topic} message {index}: {reason}")]
    Message {
        /// The file.
        file: String,
        /// The channel's topic.
        topic: String,
        /// Index of the message on its channel, in file order.
        index: usize,
        /// Why it was refused.
        reason: String,
    },
    /// The messages decode but do not form a valid episode.
    #[error("{file}: not a valid episode: {reason}")]
    Episode {
        /// The file.
        file: String,
        /// What is inconsistent.
        reason: String,
    },
}

/// Importing a leapjs-playback recording failed; nothing was written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImportError {
    /// The input could not be read.
    #[error("{file}: {source}")]
    Io {
        /// The input file.
        file: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The input is empty.
    #[error("{file}: empty file (no recording)")]
    Empty {
        /// The input file.
        file: String,
    },
    /// The input is not a leapjs-playback recording (corrupt, truncated or foreign).
    #[error("{file}: not a leapjs-playback recording: {reason}")]
    Format {
        /// The input file.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// One frame is malformed or converts to an invalid hand frame.
    #[error("{file}: frame {frame_index}{}: {reason}", frame_id.map(|id| format!(" (id {id})")).unwrap_or_default())]
    Frame {
        /// The input file.
        file: String,
        /// Index of the frame in the recording's `frames` array (after the key map in format 2).
        frame_index: usize,
        /// The frame's `id`, when it could be read.
        frame_id: Option<u64>,
        /// What is wrong, naming the field.
        reason: String,
    },
    /// Writing the output failed; no output file was left behind.
    #[error("{file}: {source}")]
    Write {
        /// The input file.
        file: String,
        /// The write failure.
        #[source]
        source: WriteError,
    },
}

/// A DAPG demo pickle could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DapgError {
    /// Writing failed.
    #[error("{target}: {source}")]
    Io {
        /// Where the pickle was going.
        target: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a pickle this reader understands.
    #[error("not a readable pickle (byte {offset}): {reason}")]
    Pickle {
        /// Byte offset of the failing opcode.
        offset: usize,
        /// Why.
        reason: String,
    },
    /// The pickle loads but is not a list of DAPG demos.
    #[error("{path}: {reason}")]
    Structure {
        /// Where, e.g. `demos[2].observations`.
        path: String,
        /// What is wrong (shape, length, NaN, missing key...).
        reason: String,
    },
    /// The simulator refused to replay the demo (e.g. its `init_state_dict` puts the ball off the
    /// table).
    #[error("{path}: cannot replay it in the relocate environment: {source}")]
    Replay {
        /// Where, e.g. `demos[1].init_state_dict`.
        path: String,
        /// What the simulator said.
        #[source]
        source: sim::SimError,
    },
}

/// A demonstration file (episode MCAP or DAPG pickle) could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DemoFileError {
    /// The file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// An MCAP file that is not a valid, complete episode.
    #[error(transparent)]
    Episode(#[from] ReadError),
    /// A pickle that is not a list of valid DAPG demos.
    #[error("{file}: {source}")]
    Dapg {
        /// The file.
        file: String,
        /// What is wrong, and where in the pickle.
        #[source]
        source: DapgError,
    },
    /// A directory named as demonstrations holds none.
    #[error("{dir}: no .mcap or .pickle demonstrations in this directory")]
    EmptyDir {
        /// The directory.
        dir: String,
    },
    /// Neither an MCAP file nor a pickle.
    #[error(
        "{file}: not a demonstration file (expected an episode .mcap or a DAPG .pickle; the file starts with {head:02x?})"
    )]
    UnknownType {
        /// The file.
        file: String,
        /// Its first bytes.
        head: Vec<u8>,
    },
}

impl DapgError {
    pub(crate) fn structure(path: impl Into<String>, reason: impl Into<String>) -> Self {
        DapgError::Structure { path: path.into(), reason: reason.into() }
    }
}
