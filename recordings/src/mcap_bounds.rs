//! What an MCAP file may make its reader allocate: every length inside a record (strings,
//! byte fields, maps) checked against the bytes left in that record before the `mcap` crate
//! parses it, and the chunks' declared decompressed sizes summed against a budget before any
//! chunk is decompressed ([`BoundsProblem`] says which was exceeded).
//!
//! The `mcap` crate (0.26, via `binrw`) reserves a string's declared length before reading it,
//! so a 55-byte file whose Schema name claims `ff ff ff ff` bytes costs 4 GiB; and it
//! decompresses each chunk into a buffer of the chunk's declared size, so a few KB of zstd can
//! claim gigabytes. [`check_record`] runs on every record (top-level and inside chunks) before
//! [`mcap::parse_record`]; [`check_chunks`] walks the top-level records once before reading.

use mcap::records::op;

/// Decompressed chunk bytes a file may hold in all, per byte of file. Episode MCAPs written
/// here (zstd, 1 MiB chunks) decompress to about 3.6× their size; 8× leaves room for better
/// compressing takes.
pub const DECOMPRESSED_PER_FILE_BYTE: u64 = 8;
/// ... but at least this (16 MiB), so a small file of honest chunks always reads.
pub const DECOMPRESSED_FLOOR_BYTES: u64 = 16 << 20;

/// The decompressed bytes a file of `file_len` bytes may hold:
/// `max(DECOMPRESSED_FLOOR_BYTES, DECOMPRESSED_PER_FILE_BYTE × file_len)`. The same number caps
/// any one record, since a record inside a chunk is buffered whole.
pub fn decompressed_budget(file_len: usize) -> u64 {
    (file_len as u64).saturating_mul(DECOMPRESSED_PER_FILE_BYTE).max(DECOMPRESSED_FLOOR_BYTES)
}

/// A length in the file larger than what holds it, or chunks that would decompress past the
/// budget.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BoundsProblem {
    /// A field's declared length runs past the end of its record.
    #[error("{record} record {index}: {field} claims {claimed} bytes, only {left} left in the record")]
    FieldLength {
        /// The record kind (`Schema`, `Channel`...).
        record: &'static str,
        /// Records read before it (all levels, in file order).
        index: usize,
        /// The field, e.g. `name` or `metadata`.
        field: &'static str,
        /// The length the field declares.
        claimed: u64,
        /// Bytes left in the record at that field.
        left: usize,
    },
    /// The chunks declare more decompressed bytes than the file may hold.
    #[error(
        "chunk at byte {offset} brings the declared decompressed size to {total} bytes, over this file's \
         budget of {budget} bytes (max(16 MiB, 8 × the file's size))"
    )]
    Decompressed {
        /// File offset of the chunk record that went over.
        offset: usize,
        /// Declared decompressed bytes of the chunks up to and including it.
        total: u64,
        /// The budget ([`decompressed_budget`]).
        budget: u64,
    },
}

/// Walks the top-level records of `bytes` (after the magic) and sums the chunks' declared
/// decompressed sizes against `budget`. Stops quietly at a record cut short: the reader reports
/// that damage itself, without allocating past what the file holds.
pub fn check_chunks(bytes: &[u8], budget: u64) -> Result<(), BoundsProblem> {
    let mut pos = mcap::MAGIC.len();
    let mut total = 0u64;
    while let Some(head) = bytes.get(pos..pos + 9) {
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let body_start = pos + 9;
        let left = (bytes.len() - body_start) as u64;
        if len > left {
            return Ok(());
        }
        if opcode == op::CHUNK
            && let Some(size) = bytes.get(body_start + 16..body_start + 24)
        {
            let uncompressed = u64::from_le_bytes(size.try_into().unwrap_or([0; 8]));
            total = total.saturating_add(uncompressed);
            if total > budget {
                return Err(BoundsProblem::Decompressed { offset: pos, total, budget });
            }
        }
        pos = body_start + len as usize;
    }
    Ok(())
}

/// Checks every length inside record `body` (opcode `opcode`, the `index`th record read)
/// against the bytes that hold it, for the records `mcap::parse_record` parses field by field.
/// Message and unknown records have no inner lengths; chunk bodies are checked by the reader.
pub fn check_record(opcode: u8, body: &[u8], index: usize) -> Result<(), BoundsProblem> {
    let mut c = Fields { body, pos: 0, record: record_name(opcode), index };
    match opcode {
        op::HEADER => {
            c.string("profile")?;
            c.string("library")?;
        }
        op::SCHEMA => {
            c.fixed("id", 2)?;
            c.string("name")?;
            c.string("encoding")?;
            c.bytes32("data")?;
        }
        op::CHANNEL => {
            c.fixed("ids", 4)?;
            c.string("topic")?;
            c.string("message_encoding")?;
            c.string_map("metadata")?;
        }
        op::MESSAGE_INDEX => {
            c.fixed("channel_id", 2)?;
            c.bytes32("records")?;
        }
        op::CHUNK_INDEX => {
            c.fixed("times and offsets", 32)?;
            c.bytes32("message_index_offsets")?;
            c.fixed("message_index_length", 8)?;
            c.string("compression")?;
        }
        op::ATTACHMENT => {
            c.fixed("times", 16)?;
            c.string("name")?;
            c.string("media_type")?;
            c.bytes64("data")?;
        }
        op::ATTACHMENT_INDEX => {
            c.fixed("offsets, times and size", 40)?;
            c.string("name")?;
            c.string("media_type")?;
        }
        op::STATISTICS => {
            c.fixed("counts and times", 42)?;
            c.bytes32("channel_message_counts")?;
        }
        op::METADATA => {
            c.string("name")?;
            c.string_map("metadata")?;
        }
        op::METADATA_INDEX => {
            c.fixed("offset and length", 16)?;
            c.string("name")?;
        }
        _ => {}
    }
    Ok(())
}

fn record_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "MessageIndex",
        op::CHUNK_INDEX => "ChunkIndex",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "AttachmentIndex",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "MetadataIndex",
        op::SUMMARY_OFFSET => "SummaryOffset",
        op::DATA_END => "DataEnd",
        _ => "unknown",
    }
}

/// A cursor over one record's fields.
struct Fields<'a> {
    body: &'a [u8],
    pos: usize,
    record: &'static str,
    index: usize,
}

impl Fields<'_> {
    fn left(&self) -> usize {
        self.body.len() - self.pos
    }

    fn too_long(&self, field: &'static str, claimed: u64) -> BoundsProblem {
        BoundsProblem::FieldLength { record: self.record, index: self.index, field, claimed, left: self.left() }
    }

    /// Skips `n` bytes of fixed-size fields.
    fn fixed(&mut self, field: &'static str, n: usize) -> Result<(), BoundsProblem> {
        if n > self.left() {
            return Err(self.too_long(field, n as u64));
        }
        self.pos += n;
        Ok(())
    }

    /// A length prefix of `N` bytes, then that many bytes.
    fn prefixed<const N: usize>(&mut self, field: &'static str) -> Result<(), BoundsProblem> {
        self.fixed(field, N)?;
        let mut b = [0u8; 8];
        b[..N].copy_from_slice(&self.body[self.pos - N..self.pos]);
        let claimed = u64::from_le_bytes(b);
        if claimed > self.left() as u64 {
            return Err(self.too_long(field, claimed));
        }
        self.pos += claimed as usize;
        Ok(())
    }

    fn string(&mut self, field: &'static str) -> Result<(), BoundsProblem> {
        self.prefixed::<4>(field)
    }

    fn bytes32(&mut self, field: &'static str) -> Result<(), BoundsProblem> {
        self.prefixed::<4>(field)
    }

    fn bytes64(&mut self, field: &'static str) -> Result<(), BoundsProblem> {
        self.prefixed::<8>(field)
    }

    /// A map of strings to strings: its byte length, then key/value strings, each checked.
    fn string_map(&mut self, field: &'static str) -> Result<(), BoundsProblem> {
        self.fixed(field, 4)?;
        let claimed = u64::from(u32::from_le_bytes(self.body[self.pos - 4..self.pos].try_into().unwrap_or([0; 4])));
        if claimed > self.left() as u64 {
            return Err(self.too_long(field, claimed));
        }
        let end = self.pos + claimed as usize;
        while self.pos < end {
            self.string(field)?;
            self.string(field)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
        let mut r = vec![opcode];
        r.extend((body.len() as u64).to_le_bytes());
        r.extend(body);
        r
    }

    #[test]
    fn a_string_longer_than_its_record_is_refused_before_parsing() {
        // Schema id 1, name of ff ff ff ff bytes, two bytes: the 4 GiB probe.
        let body = [1, 0, 0xff, 0xff, 0xff, 0xff, b'a', b'b'];
        let e = check_record(op::SCHEMA, &body, 1).unwrap_err();
        assert_eq!(
            e,
            BoundsProblem::FieldLength { record: "Schema", index: 1, field: "name", claimed: 0xffff_ffff, left: 2 }
        );
        assert_eq!(e.to_string(), "Schema record 1: name claims 4294967295 bytes, only 2 left in the record");
        // A channel whose metadata map holds a key claiming more than is left.
        let mut ch = vec![1, 0, 1, 0];
        for s in ["/t", "json"] {
            ch.extend((s.len() as u32).to_le_bytes());
            ch.extend(s.as_bytes());
        }
        ch.extend(8u32.to_le_bytes());
        ch.extend(1000u32.to_le_bytes());
        ch.extend(b"abcd");
        let e = check_record(op::CHANNEL, &ch, 4).unwrap_err();
        assert!(matches!(e, BoundsProblem::FieldLength { field: "metadata", claimed: 1000, left: 4, .. }), "{e}");
        // The same record with an honest map passes, and so does a message of any content.
        let mut ok = ch[..ch.len() - 12].to_vec();
        ok.extend(10u32.to_le_bytes());
        for s in ["k", "v"] {
            ok.extend((s.len() as u32).to_le_bytes());
            ok.extend(s.as_bytes());
        }
        assert_eq!(check_record(op::CHANNEL, &ok, 4), Ok(()));
        assert_eq!(check_record(op::MESSAGE, &[0xff; 3], 5), Ok(()));
        // A cut fixed field is refused too.
        assert!(matches!(check_record(op::SCHEMA, &[1], 0), Err(BoundsProblem::FieldLength { field: "id", .. })));
    }

    #[test]
    fn chunks_are_summed_against_the_budget_before_decompressing() {
        let mut file = mcap::MAGIC.to_vec();
        let mut chunk = vec![0u8; 16];
        chunk.extend(10_000_000u64.to_le_bytes());
        chunk.extend([0u8; 4 + 4 + 8]);
        for _ in 0..3 {
            file.extend(record(op::CHUNK, &chunk));
        }
        assert_eq!(check_chunks(&file, 30_000_000), Ok(()));
        let e = check_chunks(&file, 25_000_000).unwrap_err();
        let third = 8 + 2 * (9 + chunk.len());
        assert_eq!(e, BoundsProblem::Decompressed { offset: third, total: 30_000_000, budget: 25_000_000 });
        // A record claiming more than the file holds ends the walk (the reader reports it).
        let mut cut = mcap::MAGIC.to_vec();
        cut.push(op::CHUNK);
        cut.extend(u64::MAX.to_le_bytes());
        assert_eq!(check_chunks(&cut, 0), Ok(()));
        assert_eq!(decompressed_budget(1000), 16 << 20);
        assert_eq!(decompressed_budget(10 << 20), 80 << 20);
    }
}
