//! The LCM event-log format (`.lcmlog`, `docs/content/log-file-format.md`, `lcm/eventlog.c`):
//! a sequence of events, each a 28-byte big-endian header (sync word `0xEDA1DA01`, event number,
//! timestamp in µs since the Unix epoch, channel length, data length), the channel (no NUL) and
//! the message bytes.
//!
//! [`parse_event`] is the sans-IO decoder; [`EventLogReader`] runs it over any `Read`, resyncing
//! on the sync word after corruption as liblcm does, and [`EventLogWriter`] appends events.

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::Path;

/// The word that starts every event.
pub const SYNC_WORD: u32 = 0xEDA1_DA01;
/// Bytes of an event header.
pub const HEADER_LEN: usize = 28;
/// Longest channel a reader accepts (liblcm's reader requires 1..999).
pub const MAX_LOG_CHANNEL_LEN: usize = 999;
/// Largest event data [`parse_event`] accepts by default, bytes.
pub const DEFAULT_MAX_EVENT_DATA: usize = 64 << 20;

/// One logged message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// Event number as stored (0, 1, 2, … in a well-formed log).
    pub number: i64,
    /// Receive time, microseconds since the Unix epoch.
    pub timestamp_us: i64,
    /// Channel name.
    pub channel: String,
    /// The message bytes, fingerprint first.
    pub data: Vec<u8>,
}

/// What [`parse_event`] found at the start of a buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parsed {
    /// A whole event, which took `consumed` bytes.
    Event {
        /// The event.
        event: Event,
        /// Bytes it took.
        consumed: usize,
    },
    /// The buffer holds the start of an event; at least this many bytes are needed in all.
    NeedMore(usize),
    /// Not an event here: skip this many bytes to the next candidate sync word.
    Skip(usize),
}

fn be32(b: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn be64(b: &[u8], at: usize) -> i64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    i64::from_be_bytes(a)
}

/// Decodes the event at the start of `buf`. Never panics. A header with a channel length
/// outside 1..=999, a data length above `max_data` or a non-UTF-8 channel is skipped byte by
/// byte until the next sync word.
pub fn parse_event(buf: &[u8], max_data: usize) -> Parsed {
    if buf.len() < 4 {
        return Parsed::NeedMore(HEADER_LEN);
    }
    if be32(buf, 0) != SYNC_WORD {
        let next = buf.windows(4).skip(1).position(|w| be32(w, 0) == SYNC_WORD);
        // Keep the last 3 bytes: they may start a sync word split across reads.
        return Parsed::Skip(next.map_or(buf.len().saturating_sub(3).max(1), |p| p + 1));
    }
    if buf.len() < HEADER_LEN {
        return Parsed::NeedMore(HEADER_LEN);
    }
    let channel_len = be32(buf, 20) as usize;
    let data_len = be32(buf, 24) as usize;
    if channel_len == 0 || channel_len > MAX_LOG_CHANNEL_LEN || data_len > max_data {
        return Parsed::Skip(1);
    }
    let total = HEADER_LEN + channel_len + data_len;
    if buf.len() < total {
        return Parsed::NeedMore(total);
    }
    let Ok(channel) = std::str::from_utf8(&buf[HEADER_LEN..HEADER_LEN + channel_len]) else {
        return Parsed::Skip(1);
    };
    Parsed::Event {
        event: Event {
            number: be64(buf, 4),
            timestamp_us: be64(buf, 12),
            channel: channel.to_string(),
            data: buf[HEADER_LEN + channel_len..total].to_vec(),
        },
        consumed: total,
    }
}

/// Appends events to a log, numbering them 0, 1, 2, … as `lcm_eventlog_write_event` does.
pub struct EventLogWriter<W: Write> {
    out: W,
    next_number: i64,
}

impl EventLogWriter<BufWriter<File>> {
    /// Creates (truncates) a log file.
    pub fn create(path: impl AsRef<Path>) -> io::Result<Self> {
        Ok(Self::new(BufWriter::new(File::create(path)?)))
    }
}

impl<W: Write> EventLogWriter<W> {
    /// A writer appending to `out`.
    pub fn new(out: W) -> Self {
        Self {
            out,
            next_number: 0,
        }
    }

    /// Writes one event; the channel must be 1..=999 bytes.
    pub fn write_event(&mut self, timestamp_us: i64, channel: &str, data: &[u8]) -> io::Result<()> {
        if channel.is_empty() || channel.len() > MAX_LOG_CHANNEL_LEN {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "log channel must be 1..=999 bytes",
            ));
        }
        let data_len = u32::try_from(data.len())
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "event data over 4 GiB"))?;
        let mut header = [0u8; HEADER_LEN];
        header[0..4].copy_from_slice(&SYNC_WORD.to_be_bytes());
        header[4..12].copy_from_slice(&self.next_number.to_be_bytes());
        header[12..20].copy_from_slice(&timestamp_us.to_be_bytes());
        header[20..24].copy_from_slice(&(channel.len() as u32).to_be_bytes());
        header[24..28].copy_from_slice(&data_len.to_be_bytes());
        self.out.write_all(&header)?;
        self.out.write_all(channel.as_bytes())?;
        self.out.write_all(data)?;
        self.next_number += 1;
        Ok(())
    }

    /// Events written so far.
    pub fn events_written(&self) -> i64 {
        self.next_number
    }

    /// Flushes the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Reads events from any `Read`, skipping corrupt stretches.
pub struct EventLogReader<R: Read> {
    src: R,
    buf: Vec<u8>,
    start: usize,
    eof: bool,
    max_data: usize,
    skipped_bytes: u64,
}

impl EventLogReader<BufReader<File>> {
    /// Opens a log file.
    pub fn open(path: impl AsRef<Path>) -> io::Result<Self> {
        Ok(Self::new(BufReader::new(File::open(path)?)))
    }
}

impl<R: Read> EventLogReader<R> {
    /// A reader over `src` accepting events of up to [`DEFAULT_MAX_EVENT_DATA`] bytes.
    pub fn new(src: R) -> Self {
        Self::with_max_data(src, DEFAULT_MAX_EVENT_DATA)
    }

    /// A reader with its own bound on event data.
    pub fn with_max_data(src: R, max_data: usize) -> Self {
        Self {
            src,
            buf: Vec::new(),
            start: 0,
            eof: false,
            max_data,
            skipped_bytes: 0,
        }
    }

    /// Bytes skipped as corrupt so far (including a truncated last event).
    pub fn skipped_bytes(&self) -> u64 {
        self.skipped_bytes
    }

    fn fill(&mut self, need: usize) -> io::Result<()> {
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        let mut chunk = [0u8; 64 * 1024];
        while self.buf.len() < need && !self.eof {
            match self.src.read(&mut chunk) {
                Ok(0) => self.eof = true,
                Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

impl<R: Read> Iterator for EventLogReader<R> {
    type Item = io::Result<Event>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match parse_event(&self.buf[self.start..], self.max_data) {
                Parsed::Event { event, consumed } => {
                    self.start += consumed;
                    return Some(Ok(event));
                }
                Parsed::Skip(n) => {
                    self.start += n;
                    self.skipped_bytes += n as u64;
                }
                Parsed::NeedMore(need) => {
                    if self.eof {
                        self.skipped_bytes += (self.buf.len() - self.start) as u64;
                        self.start = self.buf.len();
                        return None;
                    }
                    if let Err(e) = self.fill(need) {
                        return Some(Err(e));
                    }
                    if self.eof && self.buf.len() - self.start < 4 {
                        self.skipped_bytes += (self.buf.len() - self.start) as u64;
                        self.start = self.buf.len();
                        return None;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_golden_bytes() {
        let mut w = EventLogWriter::new(Vec::new());
        w.write_event(0x0102030405060708, "AB", &[9, 8, 7]).unwrap();
        w.write_event(5, "C", &[]).unwrap();
        let bytes = w.into_inner();
        assert_eq!(
            &bytes[..33],
            &[
                0xed, 0xa1, 0xda, 0x01, 0, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 0, 0, 0, 2,
                0, 0, 0, 3, b'A', b'B', 9, 8, 7
            ]
        );
        assert_eq!(&bytes[33 + 4..33 + 12], &1i64.to_be_bytes());
        let events: Vec<_> = EventLogReader::new(bytes.as_slice())
            .map(Result::unwrap)
            .collect();
        assert_eq!(events.len(), 2);
        assert_eq!(
            (events[0].number, events[0].timestamp_us),
            (0, 0x0102030405060708)
        );
        assert_eq!(
            (events[0].channel.as_str(), events[0].data.as_slice()),
            ("AB", [9u8, 8, 7].as_slice())
        );
        assert_eq!((events[1].number, events[1].channel.as_str()), (1, "C"));
    }

    #[test]
    fn resyncs_after_garbage_and_drops_a_truncated_tail() {
        let mut w = EventLogWriter::new(Vec::new());
        w.write_event(1, "ONE", b"first").unwrap();
        let one = w.into_inner();
        let mut w = EventLogWriter::new(Vec::new());
        w.write_event(2, "TWO", b"second").unwrap();
        let two = w.into_inner();
        let mut bad_header = two.clone();
        bad_header[20..24].copy_from_slice(&5000u32.to_be_bytes()); // channel_len > 999
        let log = [
            b"junk\xed\xa1".as_slice(),
            &one,
            &bad_header,
            &two,
            &one[..one.len() - 2],
        ]
        .concat();
        let mut r = EventLogReader::new(log.as_slice());
        let got: Vec<_> = r.by_ref().map(|e| e.unwrap().channel).collect();
        assert_eq!(got, ["ONE", "TWO"]);
        assert_eq!(
            r.skipped_bytes(),
            (6 + bad_header.len() + one.len() - 2) as u64
        );
    }

    #[test]
    fn absurd_data_lengths_do_not_allocate() {
        let mut w = EventLogWriter::new(Vec::new());
        w.write_event(1, "X", b"d").unwrap();
        let mut log = w.into_inner();
        log[24..28].copy_from_slice(&u32::MAX.to_be_bytes());
        assert_eq!(parse_event(&log, DEFAULT_MAX_EVENT_DATA), Parsed::Skip(1));
        assert_eq!(EventLogReader::new(log.as_slice()).count(), 0);
    }
}
