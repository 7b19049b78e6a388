//! Reading an MCAP file held in memory into channels and raw messages, strictly or in recovery
//! mode (everything before the first damaged or missing record, i.e. up to the last complete
//! chunk of a file whose writer was killed).
//!
//! Built on `mcap`'s sans-io [`mcap::sans_io::LinearReader`] with chunk CRCs
//! checked before a chunk's records are used, so a half-written chunk contributes nothing.
//! Hostile lengths are refused first ([`crate::mcap_bounds`]): the chunks' decompressed sizes
//! against the file's budget before reading, every record's inner lengths before parsing it.

use std::collections::BTreeMap;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{ReadError, SchemaError};
use crate::mcap_bounds::{BoundsProblem, check_chunks, check_record, decompressed_budget};
use crate::schemas::{MESSAGE_ENCODING, SCHEMA_ENCODING, SchemaDef, check_schema};

/// How to treat a file that is damaged or cut short.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReadMode {
    /// Any damage, including a missing footer, is an error.
    #[default]
    Strict,
    /// Keep everything before the damage and report where reading stopped.
    Recover,
}

/// Where recovery stopped reading a damaged file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Truncation {
    /// Messages (all channels) read before the damage.
    pub messages_read: usize,
    /// What the MCAP reader reported at the damage.
    pub reason: String,
}

/// One channel as found in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChannelInfo {
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
}

/// One message, undecoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct RawMessage {
    pub channel: u16,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// Everything read from one file.
#[derive(Debug, Default)]
pub(crate) struct McapContents {
    pub file: String,
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub messages: Vec<RawMessage>,
    pub truncation: Option<Truncation>,
}

/// Where reading stopped: the `mcap` crate's report, or a length our checks refused.
enum Damage {
    Mcap(mcap::McapError),
    Bounds(BoundsProblem),
}

/// Reads `bytes` (the whole file) named `file` in error messages.
pub(crate) fn read_mcap(bytes: &[u8], file: &str, mode: ReadMode) -> Result<McapContents, ReadError> {
    check_magic(bytes, file)?;
    let mut out = McapContents { file: file.to_string(), ..Default::default() };
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    // The budget bounds what the chunks may decompress to in all; it also caps any one record
    // or chunk, which the reader buffers whole (a record inside a chunk claiming more than the
    // chunk holds is buffered up to this before the reader notices).
    let budget = decompressed_budget(bytes.len());
    let bounds = |reason| ReadError::Bounds { file: file.to_string(), reason };
    check_chunks(bytes, budget).map_err(bounds)?;
    let limit = usize::try_from(budget).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_prevalidate_chunk_crcs(true)
            .with_check_finishes_after_end_magic(true),
    );
    let mut rest = bytes;
    let mut past_data_end = false;
    let mut damage: Option<Damage> = None;
    let mut records_read = 0usize;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
            Err(e) => {
                damage = Some(Damage::Mcap(e));
                break;
            }
        };
        records_read += 1;
        if let Err(e) = check_record(opcode, data, records_read - 1) {
            damage = Some(Damage::Bounds(e));
            break;
        }
        let record = match mcap::parse_record(opcode, data) {
            Ok(r) => r,
            Err(e) => {
                damage = Some(Damage::Mcap(e));
                break;
            }
        };
        if past_data_end {
            continue; // the summary repeats schemas and channels
        }
        match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                out.channels.insert(
                    c.id,
                    ChannelInfo { topic: c.topic, message_encoding: c.message_encoding, schema_name, schema_encoding },
                );
            }
            Record::Message { header, data } => {
                out.messages.push(RawMessage {
                    channel: header.channel_id,
                    log_time: header.log_time,
                    data: data.into_owned(),
                });
            }
            Record::DataEnd(_) => past_data_end = true,
            _ => {}
        }
    }
    if let Some(damage) = damage {
        let messages_read = out.messages.len();
        match (mode, damage) {
            (ReadMode::Strict, Damage::Mcap(source)) => {
                return Err(ReadError::Corrupt { file: file.to_string(), messages_read, source });
            }
            (ReadMode::Strict, Damage::Bounds(reason)) => return Err(bounds(reason)),
            (ReadMode::Recover, Damage::Mcap(source)) => {
                out.truncation = Some(Truncation { messages_read, reason: source.to_string() });
            }
            (ReadMode::Recover, Damage::Bounds(reason)) => {
                out.truncation = Some(Truncation { messages_read, reason: reason.to_string() });
            }
        }
    }
    Ok(out)
}

fn check_magic(bytes: &[u8], file: &str) -> Result<(), ReadError> {
    if bytes.is_empty() {
        return Err(ReadError::NotMcap { file: file.to_string(), reason: "the file is empty".into() });
    }
    if !bytes.starts_with(mcap::MAGIC) {
        let head: Vec<String> = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
        let hint = if bytes.len() < mcap::MAGIC.len() && mcap::MAGIC.starts_with(bytes) {
            " (cut inside the MCAP magic)".to_string()
        } else {
            String::new()
        };
        return Err(ReadError::NotMcap {
            file: file.to_string(),
            reason: format!("it starts with bytes {} instead of the MCAP magic{hint}", head.join(" ")),
        });
    }
    Ok(())
}

impl McapContents {
    /// `topic (schema)` for every channel, for error messages.
    pub(crate) fn channel_list(&self) -> String {
        if self.channels.is_empty() {
            return "(none)".to_string();
        }
        let list: Vec<String> =
            self.channels
                .values()
                .map(|c| {
                    if c.schema_name.is_empty() { c.topic.clone() } else { format!("{} ({})", c.topic, c.schema_name) }
                })
                .collect();
        list.join(", ")
    }

    /// The channel ids of `topic`, checked against `schema`; returns (ids, schema version).
    pub(crate) fn find_channel(&self, topic: &str, schema: &SchemaDef) -> Result<(Vec<u16>, u32), ReadError> {
        let ids: Vec<u16> = self.channels.iter().filter(|(_, c)| c.topic == topic).map(|(id, _)| *id).collect();
        if ids.is_empty() {
            return Err(ReadError::NoChannel {
                file: self.file.clone(),
                topic: topic.to_string(),
                channels: self.channel_list(),
            });
        }
        let mut version = 0;
        for id in &ids {
            let c = &self.channels[id];
            let bad = |reason| ReadError::Schema { file: self.file.clone(), topic: topic.to_string(), reason };
            if c.message_encoding != MESSAGE_ENCODING {
                let found = c.message_encoding.clone();
                return Err(bad(SchemaError::MessageEncoding { found, expected: MESSAGE_ENCODING }));
            }
            if c.schema_encoding != SCHEMA_ENCODING {
                let found = c.schema_encoding.clone();
                return Err(bad(SchemaError::SchemaEncoding { found, expected: SCHEMA_ENCODING }));
            }
            version = check_schema(schema, &c.schema_name).map_err(bad)?;
        }
        Ok((ids, version))
    }

    /// Messages of the given channels in log-time order (file order among equal times).
    pub(crate) fn messages_on(&self, ids: &[u16]) -> Vec<&RawMessage> {
        let mut m: Vec<&RawMessage> = self.messages.iter().filter(|m| ids.contains(&m.channel)).collect();
        m.sort_by_key(|m| m.log_time);
        m
    }
}
