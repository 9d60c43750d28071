//! A bounded, panic-free linear MCAP reader: every length is checked before it is used.
//!
//! Why not the `mcap` crate's reader: mcap 0.26 trusts lengths inside records. A 23-byte file
//! whose Header claims a 4.1 GB profile string makes its record parser allocate that much (the
//! process aborts), and a 66-byte file with an uncompressed chunk whose inner record is longer
//! than the chunk makes its linear reader subtract with overflow (a panic in builds with
//! overflow checks). docs/recording.md `## Hostile files` has the bytes. So replay does not
//! use the crate's readers at all: this module walks the records itself (the crate still
//! writes the files).
//!
//! The checks, in order, before any allocation or slice:
//! * every record's length (opcode + u64 length) against [`ScanOptions::max_record_bytes`]
//!   (64 MiB by default, the limit docs/recording.md promises) and against what is left of the
//!   file;
//! * every length-prefixed field inside a record (strings, byte arrays, maps, arrays), for every
//!   record kind of the MCAP spec, against what is left of that record ([`check_record`], pure
//!   over a byte slice);
//! * a chunk's declared uncompressed size against the same limit, its decompressed length
//!   against the declared one, and its CRC; each record inside it against what is left of the
//!   chunk.
//!
//! Damage that leaves the record framing intact (a bad field, a bad chunk, a message on an
//! unknown channel, an unknown opcode) skips that record and is counted by kind
//! ([`SkipKind`]); damage to the framing itself (a length past the end, over the limit) ends
//! the read there, and [`ScanEnd::Truncated`] says at which byte and why.

use std::collections::HashMap;
use std::fmt;
use std::io::{Read, Seek, SeekFrom};
use std::sync::Arc;

use std::collections::BTreeMap;

/// Default largest record (and largest decompressed chunk) accepted, bytes. Chunks of serocs
/// recordings are at most `record.chunk_size_kib` (4 MiB by default), so this only ever refuses hostile or corrupt lengths.
pub const MAX_RECORD_BYTES: usize = 64 * 1024 * 1024;

/// Opcode + u64 length in front of every record.
const RECORD_HEAD: u64 = 9;

/// MCAP record opcodes (MCAP specification, "Records").
pub mod op {
    /// Header.
    pub const HEADER: u8 = 0x01;
    /// Footer.
    pub const FOOTER: u8 = 0x02;
    /// Schema.
    pub const SCHEMA: u8 = 0x03;
    /// Channel.
    pub const CHANNEL: u8 = 0x04;
    /// Message.
    pub const MESSAGE: u8 = 0x05;
    /// Chunk.
    pub const CHUNK: u8 = 0x06;
    /// Message index.
    pub const MESSAGE_INDEX: u8 = 0x07;
    /// Chunk index.
    pub const CHUNK_INDEX: u8 = 0x08;
    /// Attachment.
    pub const ATTACHMENT: u8 = 0x09;
    /// Attachment index.
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    /// Statistics.
    pub const STATISTICS: u8 = 0x0B;
    /// Metadata.
    pub const METADATA: u8 = 0x0C;
    /// Metadata index.
    pub const METADATA_INDEX: u8 = 0x0D;
    /// Summary offset.
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    /// Data end.
    pub const DATA_END: u8 = 0x0F;
}

/// Name of a record opcode, for reports ("opcode 0x42" for unknown ones is formatted by the
/// caller).
pub fn opcode_name(opcode: u8) -> &'static str {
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

/// A field inside a record that does not fit: what [`check_record`] reports.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{record} record: field `{field}` at byte {at} of the record needs {need} bytes, {have} left"
)]
pub struct FieldError {
    /// The record kind.
    pub record: &'static str,
    /// The field at fault.
    pub field: &'static str,
    /// Its offset inside the record body.
    pub at: usize,
    /// Bytes it claims (its length prefix plus what that prefix announces).
    pub need: u64,
    /// Bytes left in the record.
    pub have: u64,
}

/// A cursor over one record body that refuses every field not fitting in what is left.
struct Fields<'a> {
    record: &'static str,
    body: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    fn new(opcode: u8, body: &'a [u8]) -> Self {
        Self {
            record: opcode_name(opcode),
            body,
            pos: 0,
        }
    }

    fn left(&self) -> usize {
        self.body.len() - self.pos
    }

    fn err(&self, field: &'static str, need: u64) -> FieldError {
        FieldError {
            record: self.record,
            field,
            at: self.pos,
            need,
            have: self.left() as u64,
        }
    }

    fn bytes(&mut self, n: u64, field: &'static str) -> Result<&'a [u8], FieldError> {
        if n > self.left() as u64 {
            return Err(self.err(field, n));
        }
        let s = &self.body[self.pos..self.pos + n as usize];
        self.pos += n as usize;
        Ok(s)
    }

    fn u16(&mut self, field: &'static str) -> Result<u16, FieldError> {
        let b = self.bytes(2, field)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, FieldError> {
        let b = self.bytes(4, field)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self, field: &'static str) -> Result<u64, FieldError> {
        let b = self.bytes(8, field)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    /// A u32 length prefix and that many bytes (strings, schema data, maps, arrays).
    fn prefixed32(&mut self, field: &'static str) -> Result<&'a [u8], FieldError> {
        let start = self.pos;
        let n = self.u32(field)?;
        if u64::from(n) > self.left() as u64 {
            let e = FieldError {
                at: start,
                need: 4 + u64::from(n),
                have: (self.body.len() - start) as u64,
                ..self.err(field, 0)
            };
            self.pos = start;
            return Err(e);
        }
        self.bytes(u64::from(n), field)
    }

    /// A u64 length prefix and that many bytes (attachment data).
    fn prefixed64(&mut self, field: &'static str) -> Result<&'a [u8], FieldError> {
        let start = self.pos;
        let n = self.u64(field)?;
        if n > self.left() as u64 {
            let e = FieldError {
                at: start,
                need: n.saturating_add(8),
                have: (self.body.len() - start) as u64,
                ..self.err(field, 0)
            };
            self.pos = start;
            return Err(e);
        }
        self.bytes(n, field)
    }

    fn string(&mut self, field: &'static str) -> Result<&'a [u8], FieldError> {
        self.prefixed32(field)
    }

    /// `map<string, string>`: a u32 byte length, then strings that must end exactly there.
    fn string_map(&mut self, field: &'static str) -> Result<&'a [u8], FieldError> {
        let at = self.pos + 4;
        let map = self.prefixed32(field)?;
        let mut inner = Fields {
            record: self.record,
            body: map,
            pos: 0,
        };
        while inner.left() > 0 {
            inner
                .string(field)
                .map_err(|e| FieldError { at: at + e.at, ..e })?;
            if inner.left() == 0 {
                // A key without its value.
                return Err(FieldError {
                    at: at + inner.pos,
                    ..inner.err(field, 4)
                });
            }
            inner
                .string(field)
                .map_err(|e| FieldError { at: at + e.at, ..e })?;
        }
        Ok(map)
    }

    /// An array or int map of fixed-size entries: a u32 byte length, a whole number of entries.
    fn fixed_entries(&mut self, field: &'static str, entry: usize) -> Result<(), FieldError> {
        let start = self.pos;
        let a = self.prefixed32(field)?;
        if !a.len().is_multiple_of(entry) {
            return Err(FieldError {
                at: start,
                need: (a.len() / entry + 1) as u64 * entry as u64 + 4,
                have: a.len() as u64 + 4,
                ..self.err(field, 0)
            });
        }
        Ok(())
    }
}

/// Checks that every field of one record body fits: fixed fields present, every length prefix
/// within what is left of the record, maps and arrays made of whole entries. Pure; never
/// allocates. Unknown opcodes pass (the spec tells readers to skip them). After `Ok`, parsing
/// the body with any MCAP record parser allocates at most the body's own size.
pub fn check_record(opcode: u8, body: &[u8]) -> Result<(), FieldError> {
    let mut f = Fields::new(opcode, body);
    match opcode {
        op::HEADER => {
            f.string("profile")?;
            f.string("library")?;
        }
        op::FOOTER => {
            f.bytes(
                8 + 8 + 4,
                "summary_start, summary_offset_start, summary_crc",
            )?;
        }
        op::SCHEMA => {
            f.u16("id")?;
            f.string("name")?;
            f.string("encoding")?;
            f.prefixed32("data")?;
        }
        op::CHANNEL => {
            f.bytes(4, "id, schema_id")?;
            f.string("topic")?;
            f.string("message_encoding")?;
            f.string_map("metadata")?;
        }
        op::MESSAGE => {
            f.bytes(
                2 + 4 + 8 + 8,
                "channel_id, sequence, log_time, publish_time",
            )?;
        }
        op::CHUNK => {
            f.bytes(8 + 8 + 8 + 4, "message times, uncompressed_size, crc")?;
            f.string("compression")?;
            let n = f.u64("compressed_size")?;
            f.bytes(n, "records")?;
        }
        op::MESSAGE_INDEX => {
            f.u16("channel_id")?;
            f.fixed_entries("records", 16)?;
        }
        op::CHUNK_INDEX => {
            f.bytes(8 * 4, "message times, chunk_start_offset, chunk_length")?;
            f.fixed_entries("message_index_offsets", 2 + 8)?;
            f.u64("message_index_length")?;
            f.string("compression")?;
            f.bytes(8 + 8, "compressed_size, uncompressed_size")?;
        }
        op::ATTACHMENT => {
            f.bytes(8 + 8, "log_time, create_time")?;
            f.string("name")?;
            f.string("media_type")?;
            f.prefixed64("data")?;
            f.u32("crc")?;
        }
        op::ATTACHMENT_INDEX => {
            f.bytes(8 * 5, "offset, length, times, data_size")?;
            f.string("name")?;
            f.string("media_type")?;
        }
        op::STATISTICS => {
            f.bytes(8 + 2 + 4 * 4 + 8 + 8, "counts, message times")?;
            f.fixed_entries("channel_message_counts", 2 + 8)?;
        }
        op::METADATA => {
            f.string("name")?;
            f.string_map("metadata")?;
        }
        op::METADATA_INDEX => {
            f.bytes(8 + 8, "offset, length")?;
            f.string("name")?;
        }
        op::SUMMARY_OFFSET => {
            f.bytes(1 + 8 + 8, "group_opcode, group_start, group_length")?;
        }
        op::DATA_END => {
            f.u32("data_section_crc")?;
        }
        _ => {}
    }
    Ok(())
}

/// A schema as recorded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// Schema id (≥ 1).
    pub id: u16,
    /// Name, e.g. `sensor_msgs/JointState`.
    pub name: String,
    /// Encoding, e.g. `ros1msg`.
    pub encoding: String,
    /// Data: for `ros1msg`, the full message definition.
    pub data: Vec<u8>,
}

/// A channel as recorded, with its schema resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Message encoding, e.g. `ros1`.
    pub message_encoding: String,
    /// Metadata.
    pub metadata: BTreeMap<String, String>,
    /// The schema (`None` for schema id 0, "no schema").
    pub schema: Option<Arc<SchemaInfo>>,
}

/// One message read, borrowed from the reader's buffer.
#[derive(Debug, Clone)]
pub struct ScannedMessage<'a> {
    /// Its channel.
    pub channel: &'a Arc<ChannelInfo>,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// Log time, ns.
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// The serialised message.
    pub data: &'a [u8],
}

/// Why a record was skipped (the read went on after it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SkipKind {
    /// A field inside the record does not fit in it ([`check_record`]), or a string is not
    /// UTF-8.
    BadRecord,
    /// A chunk whose CRC does not match its records.
    BadChunkCrc,
    /// A chunk that did not decompress to its declared size, declared more than the limit, or
    /// whose inner records overran it.
    BadChunk,
    /// A chunk compressed with a codec this build does not have (only `lz4` and none).
    UnsupportedCompression,
    /// A message whose channel was never defined, or a channel whose schema was not.
    UnknownChannel,
    /// An opcode the MCAP spec does not define (the spec says to skip these).
    UnknownOpcode,
}

impl SkipKind {
    /// Every kind, in report order.
    pub const ALL: [SkipKind; 6] = [
        SkipKind::BadRecord,
        SkipKind::BadChunkCrc,
        SkipKind::BadChunk,
        SkipKind::UnsupportedCompression,
        SkipKind::UnknownChannel,
        SkipKind::UnknownOpcode,
    ];

    /// A short stable name.
    pub fn name(self) -> &'static str {
        match self {
            SkipKind::BadRecord => "bad_record",
            SkipKind::BadChunkCrc => "bad_chunk_crc",
            SkipKind::BadChunk => "bad_chunk",
            SkipKind::UnsupportedCompression => "unsupported_compression",
            SkipKind::UnknownChannel => "unknown_channel",
            SkipKind::UnknownOpcode => "unknown_opcode",
        }
    }
}

/// Counts of skipped records of one kind, with the first one's explanation (one string per
/// kind at most: the report stays bounded whatever the file holds).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Skipped {
    /// Records skipped.
    pub count: u64,
    /// What was wrong with the first one (byte offset and field).
    pub first: Option<String>,
}

/// How a read ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScanEnd {
    /// Footer and end magic read: a finished recording.
    Complete,
    /// The file ends (or its framing breaks) before the footer: a cut or damaged recording,
    /// readable up to `offset`.
    Truncated {
        /// Byte offset of the first record that could not be read.
        offset: u64,
        /// Why.
        reason: String,
    },
}

/// Counters of one read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ScanStats {
    /// Records read, by opcode (index = opcode; 0 counts unknown opcodes), including those
    /// inside chunks.
    pub records: [u64; 16],
    /// Messages handed out.
    pub messages: u64,
    /// Skipped records by kind, in [`SkipKind::ALL`] order.
    pub skipped: [Skipped; 6],
    /// First and last message log time handed out, ns.
    pub log_time_range: Option<(u64, u64)>,
    /// The Header's profile, once read.
    pub profile: Option<String>,
}

impl ScanStats {
    fn skip(&mut self, kind: SkipKind, why: impl FnOnce() -> String) {
        let i = SkipKind::ALL.iter().position(|k| *k == kind).unwrap_or(0);
        let s = &mut self.skipped[i];
        s.count += 1;
        if s.first.is_none() {
            s.first = Some(why());
        }
    }

    /// Records skipped, all kinds.
    pub fn skipped_total(&self) -> u64 {
        self.skipped.iter().map(|s| s.count).sum()
    }
}

/// Why a file cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    /// Reading the source failed.
    #[error("reading: {0}")]
    Io(#[from] std::io::Error),
    /// No MCAP magic at byte 0.
    #[error("not an MCAP file: no MCAP magic at byte 0")]
    BadMagic,
}

/// How to read.
#[derive(Debug, Clone, Copy)]
pub struct ScanOptions {
    /// Largest record, and largest decompressed chunk, accepted, bytes. Default
    /// [`MAX_RECORD_BYTES`].
    pub max_record_bytes: usize,
}

impl Default for ScanOptions {
    fn default() -> Self {
        Self {
            max_record_bytes: MAX_RECORD_BYTES,
        }
    }
}

/// Where the reader is inside the current chunk's records.
struct ChunkCursor {
    /// Offset of the chunk record in the file, for reports.
    file_offset: u64,
    pos: usize,
}

/// The reader. Memory: one record buffer and one decompressed chunk, each at most
/// [`ScanOptions::max_record_bytes`] (and never more than the file holds, for the record
/// buffer), plus the schema and channel tables (u16 ids: at most 65 536 entries each, each no
/// larger than its record).
pub struct McapScan<R> {
    src: R,
    options: ScanOptions,
    file_len: u64,
    pos: u64,
    record: Vec<u8>,
    chunk: Vec<u8>,
    in_chunk: Option<ChunkCursor>,
    schemas: HashMap<u16, Arc<SchemaInfo>>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    stats: ScanStats,
    end: Option<ScanEnd>,
}

impl<R> fmt::Debug for McapScan<R> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("McapScan")
            .field("pos", &self.pos)
            .field("file_len", &self.file_len)
            .field("stats", &self.stats)
            .field("end", &self.end)
            .finish()
    }
}

/// What one record turned into.
enum Step {
    Continue,
    Message { channel: u16, at: Location },
}

#[derive(Clone, Copy)]
enum Location {
    Record,
    Chunk { start: usize, end: usize },
}

impl<R: Read + Seek> McapScan<R> {
    /// Checks the start magic and gets ready to read.
    pub fn new(mut src: R, options: ScanOptions) -> Result<Self, ScanError> {
        let file_len = src.seek(SeekFrom::End(0))?;
        src.seek(SeekFrom::Start(0))?;
        let mut magic = [0u8; 8];
        if file_len < 8 {
            return Err(ScanError::BadMagic);
        }
        src.read_exact(&mut magic)?;
        if magic[..] != *MAGIC {
            return Err(ScanError::BadMagic);
        }
        Ok(Self {
            src,
            options,
            file_len,
            pos: 8,
            record: Vec::new(),
            chunk: Vec::new(),
            in_chunk: None,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            stats: ScanStats::default(),
            end: None,
        })
    }

    /// The counters so far.
    pub fn stats(&self) -> &ScanStats {
        &self.stats
    }

    /// How the read ended (`None` while messages remain).
    pub fn end(&self) -> Option<&ScanEnd> {
        self.end.as_ref()
    }

    /// Channels defined so far, by id.
    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.channels.values()
    }

    /// The next message, or `None` at the end of the file (then [`end`](Self::end) says how
    /// it ended). Never panics, whatever the bytes.
    pub fn next_message(&mut self) -> Option<ScannedMessage<'_>> {
        let (channel, at) = loop {
            if self.end.is_some() {
                return None;
            }
            let step = if self.in_chunk.is_some() {
                self.chunk_step()
            } else {
                self.file_step()
            };
            if let Step::Message { channel, at } = step {
                break (channel, at);
            }
        };
        // Known: `Tables::apply` only returns messages of defined channels, of at least the
        // 22-byte header `check_record` demands.
        let channel = self.channels.get(&channel)?;
        let (header, data) = match at {
            Location::Record => (&self.record[..22], &self.record[22..]),
            Location::Chunk { start, end } => {
                (&self.chunk[start..start + 22], &self.chunk[start + 22..end])
            }
        };
        let le64 = |b: &[u8]| {
            let mut a = [0u8; 8];
            a.copy_from_slice(b);
            u64::from_le_bytes(a)
        };
        let log_time = le64(&header[6..14]);
        self.stats.messages += 1;
        self.stats.log_time_range = Some(match self.stats.log_time_range {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
        Some(ScannedMessage {
            channel,
            sequence: u32::from_le_bytes([header[2], header[3], header[4], header[5]]),
            log_time,
            publish_time: le64(&header[14..22]),
            data,
        })
    }

    fn truncate(&mut self, offset: u64, reason: String) -> Step {
        self.end = Some(ScanEnd::Truncated { offset, reason });
        Step::Continue
    }

    /// Reads the next top-level record into `self.record` and handles it.
    fn file_step(&mut self) -> Step {
        let at = self.pos;
        let left = self.file_len.saturating_sub(at);
        if left == 0 {
            return self.truncate(at, "the file ends without a footer".into());
        }
        if left < RECORD_HEAD {
            return self.truncate(
                at,
                format!("{left} bytes at the end are too short for a record"),
            );
        }
        let mut head = [0u8; 9];
        if let Err(e) = self.src.read_exact(&mut head) {
            return self.truncate(at, format!("reading byte {at}: {e}"));
        }
        let opcode = head[0];
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&head[1..]);
        let len = u64::from_le_bytes(len8);
        let name = opcode_name(opcode);
        if len > self.options.max_record_bytes as u64 {
            return self.truncate(
                at,
                format!(
                    "{name} record (opcode 0x{opcode:02x}) at byte {at} claims {len} bytes, over the {} byte limit",
                    self.options.max_record_bytes
                ),
            );
        }
        if len > left - RECORD_HEAD {
            return self.truncate(
                at,
                format!(
                    "{name} record (opcode 0x{opcode:02x}) at byte {at} claims {len} bytes, the file has {} left",
                    left - RECORD_HEAD
                ),
            );
        }
        // Both checks passed: at most min(limit, file size) bytes.
        self.record.clear();
        self.record.resize(len as usize, 0);
        if let Err(e) = self.src.read_exact(&mut self.record) {
            return self.truncate(at, format!("reading the {name} record at byte {at}: {e}"));
        }
        self.pos = at + RECORD_HEAD + len;
        self.count(opcode);
        if let Err(e) = check_record(opcode, &self.record) {
            self.stats
                .skip(SkipKind::BadRecord, || format!("record at byte {at}: {e}"));
            return Step::Continue;
        }
        match opcode {
            op::FOOTER => {
                self.end = Some(match self.file_len - self.pos {
                    8 => {
                        let mut magic = [0u8; 8];
                        match self.src.read_exact(&mut magic) {
                            Ok(()) if magic[..] == *MAGIC => ScanEnd::Complete,
                            _ => ScanEnd::Truncated {
                                offset: self.pos,
                                reason: format!("no end magic after the footer at byte {at}"),
                            },
                        }
                    }
                    n => ScanEnd::Truncated {
                        offset: self.pos,
                        reason: format!(
                            "{n} bytes after the footer at byte {at}, expected the 8-byte end magic"
                        ),
                    },
                });
                Step::Continue
            }
            op::CHUNK => {
                self.open_chunk(at);
                Step::Continue
            }
            _ => self.handle(opcode, at, Location::Record),
        }
    }

    fn count(&mut self, opcode: u8) {
        let i = if (1..16).contains(&opcode) {
            opcode as usize
        } else {
            0
        };
        self.stats.records[i] += 1;
    }

    /// Decompresses (or copies) the chunk in `self.record` into `self.chunk` and checks it.
    fn open_chunk(&mut self, at: u64) {
        // check_record passed: the fixed fields and the records fit.
        let b = &self.record;
        let le64 = |s: &[u8]| {
            let mut a = [0u8; 8];
            a.copy_from_slice(s);
            u64::from_le_bytes(a)
        };
        let uncompressed_size = le64(&b[16..24]);
        let crc = u32::from_le_bytes([b[24], b[25], b[26], b[27]]);
        let clen = u32::from_le_bytes([b[28], b[29], b[30], b[31]]) as usize;
        let compression = &b[32..32 + clen];
        let csize = le64(&b[32 + clen..40 + clen]) as usize;
        let records = &b[40 + clen..40 + clen + csize];
        let limit = self.options.max_record_bytes;
        if uncompressed_size > limit as u64 {
            self.stats.skip(SkipKind::BadChunk, || {
                format!(
                    "chunk at byte {at} declares {uncompressed_size} uncompressed bytes, over the {limit} byte limit"
                )
            });
            return;
        }
        self.chunk.clear();
        match compression {
            b"" => {
                if records.len() as u64 != uncompressed_size {
                    self.stats.skip(SkipKind::BadChunk, || {
                        format!(
                            "uncompressed chunk at byte {at} holds {} bytes of records, declares {uncompressed_size}",
                            records.len()
                        )
                    });
                    return;
                }
                self.chunk.extend_from_slice(records);
            }
            b"lz4" => {
                let got = lz4::Decoder::new(records).and_then(|d| {
                    // One byte more than declared tells a longer stream from an exact one.
                    d.take(uncompressed_size + 1).read_to_end(&mut self.chunk)
                });
                match got {
                    Ok(n) if n as u64 == uncompressed_size => {}
                    Ok(n) => {
                        self.stats.skip(SkipKind::BadChunk, || {
                            format!(
                                "lz4 chunk at byte {at} decompresses to {}{n} bytes, declares {uncompressed_size}",
                                if n as u64 > uncompressed_size { "more than " } else { "" }
                            )
                        });
                        return;
                    }
                    Err(e) => {
                        self.stats.skip(SkipKind::BadChunk, || {
                            format!("lz4 chunk at byte {at} does not decompress: {e}")
                        });
                        return;
                    }
                }
            }
            other => {
                let name = String::from_utf8_lossy(other).into_owned();
                self.stats.skip(SkipKind::UnsupportedCompression, || {
                    format!("chunk at byte {at} is compressed with `{name}` (this build reads lz4 and uncompressed chunks)")
                });
                return;
            }
        }
        if crc != 0 {
            let calculated = crc32fast::hash(&self.chunk);
            if calculated != crc {
                self.stats.skip(SkipKind::BadChunkCrc, || {
                    format!("chunk at byte {at}: CRC {calculated:08x}, recorded {crc:08x}")
                });
                return;
            }
        }
        self.in_chunk = Some(ChunkCursor {
            file_offset: at,
            pos: 0,
        });
    }

    /// Handles the next record inside the current chunk.
    fn chunk_step(&mut self) -> Step {
        let Some(cursor) = self.in_chunk.as_mut() else {
            return Step::Continue;
        };
        let (chunk_at, pos) = (cursor.file_offset, cursor.pos);
        let left = self.chunk.len() - pos;
        if left == 0 {
            self.in_chunk = None;
            return Step::Continue;
        }
        if left < RECORD_HEAD as usize {
            self.in_chunk = None;
            self.stats.skip(SkipKind::BadChunk, || {
                format!(
                    "chunk at byte {chunk_at}: {left} bytes at its end are too short for a record"
                )
            });
            return Step::Continue;
        }
        let opcode = self.chunk[pos];
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&self.chunk[pos + 1..pos + 9]);
        let len = u64::from_le_bytes(len8);
        if len > (left - RECORD_HEAD as usize) as u64 {
            self.in_chunk = None;
            self.stats.skip(SkipKind::BadChunk, || {
                format!(
                    "chunk at byte {chunk_at}: {} record at byte {pos} of its records claims {len} bytes, {} left",
                    opcode_name(opcode),
                    left - RECORD_HEAD as usize
                )
            });
            return Step::Continue;
        }
        let start = pos + RECORD_HEAD as usize;
        let end = start + len as usize;
        cursor.pos = end;
        self.count(opcode);
        if let Err(e) = check_record(opcode, &self.chunk[start..end]) {
            self.stats.skip(SkipKind::BadRecord, || {
                format!("chunk at byte {chunk_at}, record at byte {pos} of its records: {e}")
            });
            return Step::Continue;
        }
        match opcode {
            // Only schemas, channels and messages belong in a chunk.
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                self.handle(opcode, chunk_at, Location::Chunk { start, end })
            }
            _ => Step::Continue,
        }
    }

    /// Acts on one checked record (top level or in a chunk).
    fn handle(&mut self, opcode: u8, at: u64, loc: Location) -> Step {
        let body: &[u8] = match loc {
            Location::Record => &self.record,
            Location::Chunk { start, end } => &self.chunk[start..end],
        };
        let mut tables = Tables {
            schemas: &mut self.schemas,
            channels: &mut self.channels,
            stats: &mut self.stats,
        };
        match tables.apply(opcode, at, body) {
            Ok(Some(channel)) => Step::Message { channel, at: loc },
            Ok(None) => Step::Continue,
            Err(e) => {
                self.stats
                    .skip(SkipKind::BadRecord, || format!("near byte {at}: {e}"));
                Step::Continue
            }
        }
    }
}

/// The reader's tables, borrowed apart from its buffers.
struct Tables<'s> {
    schemas: &'s mut HashMap<u16, Arc<SchemaInfo>>,
    channels: &'s mut HashMap<u16, Arc<ChannelInfo>>,
    stats: &'s mut ScanStats,
}

fn utf8(opcode: u8, b: Result<&[u8], FieldError>, field: &str) -> Result<String, String> {
    let b = b.map_err(|e| e.to_string())?;
    std::str::from_utf8(b)
        .map(str::to_owned)
        .map_err(|e| format!("{} record field `{field}`: {e}", opcode_name(opcode)))
}

impl Tables<'_> {
    /// Applies one record that passed [`check_record`]: schemas and channels go into the
    /// tables; a message on a known channel returns its channel id. `Err` is a string field
    /// that is not UTF-8.
    fn apply(&mut self, opcode: u8, at: u64, body: &[u8]) -> Result<Option<u16>, String> {
        let mut f = Fields::new(opcode, body);
        let e = |e: FieldError| e.to_string();
        match opcode {
            op::HEADER => {
                let profile = f.string("profile").map_err(e)?;
                self.stats.profile = Some(String::from_utf8_lossy(profile).into_owned());
            }
            op::SCHEMA => {
                let id = f.u16("id").map_err(e)?;
                let name = utf8(opcode, f.string("name"), "name")?;
                let encoding = utf8(opcode, f.string("encoding"), "encoding")?;
                let data = f.prefixed32("data").map_err(e)?.to_vec();
                // Id 0 means "no schema": a record claiming it defines nothing.
                if id != 0 {
                    let schema = SchemaInfo {
                        id,
                        name,
                        encoding,
                        data,
                    };
                    self.schemas.insert(id, Arc::new(schema));
                }
            }
            op::CHANNEL => {
                let id = f.u16("id").map_err(e)?;
                let schema_id = f.u16("schema_id").map_err(e)?;
                let topic = utf8(opcode, f.string("topic"), "topic")?;
                let message_encoding =
                    utf8(opcode, f.string("message_encoding"), "message_encoding")?;
                let map = f.string_map("metadata").map_err(e)?;
                let mut m = Fields::new(opcode, map);
                let mut metadata = BTreeMap::new();
                while m.left() > 0 {
                    let k = utf8(opcode, m.string("metadata"), "metadata")?;
                    let v = utf8(opcode, m.string("metadata"), "metadata")?;
                    metadata.insert(k, v);
                }
                let schema = match schema_id {
                    0 => None,
                    s => match self.schemas.get(&s) {
                        Some(s) => Some(Arc::clone(s)),
                        None => {
                            self.stats.skip(SkipKind::UnknownChannel, || {
                                format!(
                                    "channel {id} ({topic}) near byte {at} names schema {s}, never defined"
                                )
                            });
                            return Ok(None);
                        }
                    },
                };
                let channel = ChannelInfo {
                    id,
                    topic,
                    message_encoding,
                    metadata,
                    schema,
                };
                self.channels.insert(id, Arc::new(channel));
            }
            op::MESSAGE => {
                let channel = f.u16("channel_id").map_err(e)?;
                if !self.channels.contains_key(&channel) {
                    self.stats.skip(SkipKind::UnknownChannel, || {
                        format!("message near byte {at} on channel {channel}, never defined")
                    });
                    return Ok(None);
                }
                return Ok(Some(channel));
            }
            o if opcode_name(o) == "unknown" => {
                self.stats.skip(SkipKind::UnknownOpcode, || {
                    format!("record at byte {at} has opcode 0x{o:02x}")
                });
            }
            _ => {}
        }
        Ok(None)
    }
}

/// What `serocs replay --check` reports about a file: how it ends, what it holds, what was
/// skipped and why. Built by [`check`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckReport {
    /// How the read ended.
    pub end: ScanEnd,
    /// Everything counted on the way.
    pub stats: ScanStats,
    /// Messages per topic, with the schema name, sorted by topic.
    pub topics: Vec<(String, String, u64)>,
}

impl CheckReport {
    /// Whether the file could be read at all: a valid Header record was read (a file with
    /// only the magic, or garbage after it, is not a recording).
    pub fn readable(&self) -> bool {
        self.stats.profile.is_some()
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.stats;
        let span = s.log_time_range.map(|(a, b)| (b - a) as f64 * 1e-9);
        match &self.end {
            ScanEnd::Complete => writeln!(f, "complete (footer and end magic present)")?,
            ScanEnd::Truncated { offset, reason } => writeln!(
                f,
                "truncated at t = {} (byte {offset}): {reason}",
                span.map_or("– (no message)".into(), |t| format!("{t:.3} s"))
            )?,
        }
        writeln!(
            f,
            "profile {:?}, {} messages on {} topics over {}",
            s.profile.as_deref().unwrap_or("(no header)"),
            s.messages,
            self.topics.len(),
            span.map_or("no time".into(), |t| format!("{t:.3} s"))
        )?;
        let records: Vec<String> = (1..16u8)
            .filter(|&o| s.records[usize::from(o)] > 0)
            .map(|o| format!("{} {}", opcode_name(o), s.records[usize::from(o)]))
            .chain((s.records[0] > 0).then(|| format!("unknown {}", s.records[0])))
            .collect();
        writeln!(f, "records: {}", records.join(", "))?;
        if s.skipped_total() == 0 {
            writeln!(f, "records skipped: none")?;
        } else {
            writeln!(f, "records skipped: {}", s.skipped_total())?;
            for (kind, k) in SkipKind::ALL.iter().zip(&s.skipped) {
                if k.count > 0 {
                    writeln!(
                        f,
                        "  {} {} (first: {})",
                        kind.name(),
                        k.count,
                        k.first.as_deref().unwrap_or("")
                    )?;
                }
            }
        }
        for (topic, schema, n) in &self.topics {
            writeln!(f, "  {topic} ({schema}): {n}")?;
        }
        Ok(())
    }
}

/// Reads the whole of `src` without handing messages anywhere and reports on it. `Err` only
/// when it is not MCAP at all (no magic) or cannot be read.
pub fn check<R: Read + Seek>(src: R, options: ScanOptions) -> Result<CheckReport, ScanError> {
    let mut scan = McapScan::new(src, options)?;
    let mut per_channel: HashMap<u16, u64> = HashMap::new();
    while let Some(m) = scan.next_message() {
        *per_channel.entry(m.channel.id).or_default() += 1;
    }
    let mut topics: Vec<(String, String, u64)> = scan
        .channels()
        .map(|c| {
            let schema = c.schema.as_ref().map_or("", |s| s.name.as_str());
            let n = per_channel.get(&c.id).copied().unwrap_or(0);
            (c.topic.clone(), schema.to_string(), n)
        })
        .collect();
    topics.sort();
    Ok(CheckReport {
        end: scan.end().cloned().unwrap_or(ScanEnd::Complete),
        stats: scan.stats().clone(),
        topics,
    })
}

/// The MCAP magic, at both ends of a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_string_longer_than_its_record_is_refused() {
        // Header: profile claims 0xf6ffff09 bytes, 2 bytes follow.
        let body = [0x09, 0xff, 0xff, 0xf6, 0, 0];
        let e = check_record(op::HEADER, &body).unwrap_err();
        assert_eq!((e.field, e.at, e.have), ("profile", 0, 6));
        assert_eq!(e.need, 4 + 0xf6ff_ff09);
    }

    #[test]
    fn every_known_record_kind_refuses_a_short_body() {
        for opcode in 1..=15u8 {
            // An empty body lacks the first field of every defined record.
            assert!(
                check_record(opcode, &[]).is_err(),
                "{}",
                opcode_name(opcode)
            );
        }
        assert!(check_record(0x42, &[]).is_ok());
    }

    #[test]
    fn maps_must_be_whole_key_value_pairs() {
        // Channel: id, schema_id, topic "/a", encoding "", metadata with a key and no value.
        let mut b = vec![1, 0, 1, 0, 2, 0, 0, 0, b'/', b'a', 0, 0, 0, 0];
        b.extend_from_slice(&5u32.to_le_bytes());
        b.extend_from_slice(&1u32.to_le_bytes());
        b.push(b'k');
        let e = check_record(op::CHANNEL, &b).unwrap_err();
        assert_eq!(e.field, "metadata");
        // With the value it passes.
        let mut ok = vec![1, 0, 1, 0, 2, 0, 0, 0, b'/', b'a', 0, 0, 0, 0];
        ok.extend_from_slice(&10u32.to_le_bytes());
        ok.extend_from_slice(&1u32.to_le_bytes());
        ok.push(b'k');
        ok.extend_from_slice(&1u32.to_le_bytes());
        ok.push(b'v');
        check_record(op::CHANNEL, &ok).unwrap();
    }

    #[test]
    fn arrays_must_be_whole_entries() {
        let mut b = vec![1, 0];
        b.extend_from_slice(&17u32.to_le_bytes());
        b.extend_from_slice(&[0; 17]);
        assert_eq!(
            check_record(op::MESSAGE_INDEX, &b).unwrap_err().field,
            "records"
        );
    }

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    /// The 23-byte file of docs/recording.md: mcap 0.26 reserves 4 143 972 105 bytes for the
    /// Header's profile (an abort under a memory limit). Here: the record is skipped and the
    /// file reported truncated.
    #[test]
    fn upstream_header_allocation_file_is_refused() {
        let bytes = hex("894d434150300d0a01060000000000000009fffff60000");
        assert_eq!(bytes.len(), 23);
        let r = check(std::io::Cursor::new(bytes), ScanOptions::default()).unwrap();
        assert_eq!(r.stats.skipped[0].count, 1, "{r}");
        assert!(!r.readable());
        assert!(
            matches!(r.end, ScanEnd::Truncated { offset: 23, .. }),
            "{r}"
        );
    }

    /// The 66-byte file of docs/recording.md: an uncompressed chunk whose inner record claims
    /// more than the chunk holds (mcap 0.26: "attempt to subtract with overflow").
    #[test]
    fn upstream_chunk_overflow_file_is_refused() {
        let bytes = hex(concat!(
            "894d434150300d0a0631000000000000000000000000000000000000000000000009000000000000",
            "0000000000000000000100000000000000050000000000000000"
        ));
        assert_eq!(bytes.len(), 66);
        let r = check(std::io::Cursor::new(bytes), ScanOptions::default()).unwrap();
        // The chunk declares 9 uncompressed bytes but holds 1: skipped as a bad chunk.
        assert_eq!(r.stats.skipped[2].count, 1, "{r}");
        assert_eq!(r.stats.messages, 0);
    }

    /// A record longer than the file, and one over the limit, end the read before anything
    /// is allocated for them.
    #[test]
    fn record_lengths_are_checked_against_file_and_limit() {
        let mut b = MAGIC.to_vec();
        b.push(op::SCHEMA);
        b.extend_from_slice(&(1u64 << 40).to_le_bytes());
        let r = check(std::io::Cursor::new(&b), ScanOptions::default()).unwrap();
        let ScanEnd::Truncated { offset, reason } = &r.end else {
            panic!("{r}")
        };
        assert_eq!(*offset, 8);
        assert!(reason.contains("over the 67108864 byte limit"), "{reason}");
        let mut b = MAGIC.to_vec();
        b.push(op::SCHEMA);
        b.extend_from_slice(&100u64.to_le_bytes());
        b.extend_from_slice(&[0; 10]);
        let r = check(std::io::Cursor::new(&b), ScanOptions::default()).unwrap();
        let ScanEnd::Truncated { reason, .. } = &r.end else {
            panic!("{r}")
        };
        assert!(
            reason.contains("claims 100 bytes, the file has 10 left"),
            "{reason}"
        );
    }
}
