//! Reassembly of LC03 fragments into messages, keyed by (sender, sequence number) as liblcm's
//! `_recv_message_fragment` does, with hard memory bounds. Sans-IO: time is passed in.
//!
//! Limits ([`ReassemblyLimits`]): the largest message accepted, the bytes held by all partial
//! messages together, how many may be partial at once, and how long a partial message may wait
//! for its next fragment. Beyond them the least recently touched partial message is evicted and
//! counted. Unlike liblcm, duplicate fragments are detected (a bit per fragment) and a message
//! completes only when its fragments cover exactly `payload_size` bytes.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use super::packet::Fragment;

/// Bounds of the reassembly table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReassemblyLimits {
    /// Largest `payload_size` accepted, bytes (liblcm: 256 MiB; serocs' plans are well under 1 MiB).
    pub max_message_size: usize,
    /// Bytes all partial messages may hold together (liblcm: 16 MiB).
    pub max_total_bytes: usize,
    /// Partial messages held at once (liblcm: 1000).
    pub max_partial: usize,
    /// A partial message with no new fragment for this long is dropped.
    pub stale_after: Duration,
}

impl Default for ReassemblyLimits {
    fn default() -> Self {
        Self {
            max_message_size: 16 << 20,
            max_total_bytes: 32 << 20,
            max_partial: 64,
            stale_after: Duration::from_secs(2),
        }
    }
}

/// Counters of what reassembly dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReassemblyStats {
    /// Messages completed.
    pub completed: u64,
    /// Fragments refused: message too large, or disagreeing with the partial message's header.
    pub rejected_fragments: u64,
    /// Fragments seen twice.
    pub duplicate_fragments: u64,
    /// Partial messages evicted to stay within the limits.
    pub evicted: u64,
    /// Partial messages dropped for waiting longer than `stale_after`.
    pub stale: u64,
    /// Messages whose fragments did not cover the payload exactly.
    pub malformed: u64,
}

struct Partial {
    sender: SocketAddr,
    seq: u32,
    channel: Option<String>,
    payload_size: u32,
    n_fragments: u16,
    received: Vec<u64>,
    n_received: u16,
    bytes_received: u64,
    data: Vec<u8>,
    last_touch: Instant,
}

impl Partial {
    fn footprint(&self) -> usize {
        self.data.len() + self.received.len() * 8
    }
}

/// A complete message out of the reassembler.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reassembled {
    /// Who sent it.
    pub sender: SocketAddr,
    /// Its sequence number.
    pub seq: u32,
    /// Its channel.
    pub channel: String,
    /// The message bytes.
    pub payload: Vec<u8>,
}

/// The table of partial messages.
pub struct Reassembler {
    limits: ReassemblyLimits,
    partials: Vec<Partial>,
    total_bytes: usize,
    stats: ReassemblyStats,
}

impl Reassembler {
    /// An empty table with these limits.
    pub fn new(limits: ReassemblyLimits) -> Self {
        Self {
            limits,
            partials: Vec::new(),
            total_bytes: 0,
            stats: ReassemblyStats::default(),
        }
    }

    /// The counters.
    pub fn stats(&self) -> ReassemblyStats {
        self.stats
    }

    /// Partial messages held now.
    pub fn partial_count(&self) -> usize {
        self.partials.len()
    }

    /// Bytes held by partial messages now.
    pub fn held_bytes(&self) -> usize {
        self.total_bytes
    }

    fn remove(&mut self, i: usize) -> Partial {
        let p = self.partials.swap_remove(i);
        self.total_bytes -= p.footprint();
        p
    }

    /// Drops partial messages that waited longer than `stale_after`.
    pub fn expire(&mut self, now: Instant) {
        let mut i = 0;
        while i < self.partials.len() {
            if now.saturating_duration_since(self.partials[i].last_touch) > self.limits.stale_after
            {
                self.remove(i);
                self.stats.stale += 1;
            } else {
                i += 1;
            }
        }
    }

    fn evict_lru(&mut self) {
        if let Some((i, _)) = self
            .partials
            .iter()
            .enumerate()
            .min_by_key(|(_, p)| p.last_touch)
        {
            self.remove(i);
            self.stats.evicted += 1;
        }
    }

    /// Adds one fragment from `sender`. Returns the message when this fragment completes it.
    pub fn push(
        &mut self,
        sender: SocketAddr,
        f: &Fragment<'_>,
        now: Instant,
    ) -> Option<Reassembled> {
        self.expire(now);
        let size = f.payload_size as usize;
        let words = usize::from(f.n_fragments).div_ceil(64);
        let footprint = size + words * 8;
        if size > self.limits.max_message_size || footprint > self.limits.max_total_bytes {
            self.stats.rejected_fragments += 1;
            return None;
        }
        let found = self
            .partials
            .iter()
            .position(|p| p.sender == sender && p.seq == f.seq);
        let i = match found {
            Some(i)
                if self.partials[i].payload_size == f.payload_size
                    && self.partials[i].n_fragments == f.n_fragments =>
            {
                i
            }
            other => {
                if let Some(i) = other {
                    // Same key, different header: liblcm discards the old buffer.
                    self.remove(i);
                    self.stats.rejected_fragments += 1;
                }
                while !self.partials.is_empty()
                    && (self.partials.len() >= self.limits.max_partial
                        || self.total_bytes + footprint > self.limits.max_total_bytes)
                {
                    self.evict_lru();
                }
                self.partials.push(Partial {
                    sender,
                    seq: f.seq,
                    channel: None,
                    payload_size: f.payload_size,
                    n_fragments: f.n_fragments,
                    received: vec![0; words],
                    n_received: 0,
                    bytes_received: 0,
                    data: vec![0; size],
                    last_touch: now,
                });
                self.total_bytes += footprint;
                self.partials.len() - 1
            }
        };
        let p = &mut self.partials[i];
        p.last_touch = now;
        let (word, bit) = (usize::from(f.fragment_number) / 64, f.fragment_number % 64);
        if p.received[word] & (1 << bit) != 0 {
            self.stats.duplicate_fragments += 1;
            return None;
        }
        p.received[word] |= 1 << bit;
        p.n_received += 1;
        let off = f.fragment_offset as usize;
        // Packet::parse guarantees offset + len ≤ payload_size.
        p.data[off..off + f.data.len()].copy_from_slice(f.data);
        p.bytes_received += f.data.len() as u64;
        if let Some(c) = f.channel {
            p.channel = Some(c.to_string());
        }
        if p.n_received < p.n_fragments {
            return None;
        }
        let p = self.remove(i);
        match p.channel {
            Some(channel) if p.bytes_received == u64::from(p.payload_size) => {
                self.stats.completed += 1;
                Some(Reassembled {
                    sender: p.sender,
                    seq: p.seq,
                    channel,
                    payload: p.data,
                })
            }
            _ => {
                self.stats.malformed += 1;
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::packet::{Packet, frame};
    use super::*;

    fn fragments(seq: u32, payload: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        frame(seq, "BIG", payload, &mut Vec::new(), |d| {
            out.push(d.to_vec())
        })
        .unwrap();
        out
    }

    fn frag(d: &[u8]) -> Fragment<'_> {
        match Packet::parse(d).unwrap() {
            Packet::Fragment(f) => f,
            Packet::Short { .. } => panic!("short"),
        }
    }

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    #[test]
    fn reassembles_out_of_order_and_interleaved_senders() {
        let a: Vec<u8> = (0..150_000u32).map(|i| i as u8).collect();
        let b: Vec<u8> = (0..140_000u32).map(|i| (i * 7) as u8).collect();
        let (fa, fb) = (fragments(5, &a), fragments(5, &b));
        let mut r = Reassembler::new(ReassemblyLimits::default());
        let t = Instant::now();
        assert!(r.push(addr(1), &frag(&fa[2]), t).is_none());
        assert!(r.push(addr(2), &frag(&fb[1]), t).is_none());
        assert!(r.push(addr(1), &frag(&fa[0]), t).is_none());
        assert!(r.push(addr(2), &frag(&fb[0]), t).is_none());
        assert!(r.push(addr(1), &frag(&fa[0]), t).is_none()); // duplicate
        let got = r.push(addr(1), &frag(&fa[1]), t).unwrap();
        assert_eq!(
            (got.channel.as_str(), got.seq, got.payload == a),
            ("BIG", 5, true)
        );
        let got = r.push(addr(2), &frag(&fb[2]), t).unwrap();
        assert_eq!(got.payload, b);
        assert_eq!(r.partial_count(), 0);
        assert_eq!(r.held_bytes(), 0);
        assert_eq!(r.stats().duplicate_fragments, 1);
        assert_eq!(r.stats().completed, 2);
    }

    #[test]
    fn stale_partials_are_dropped() {
        let f = fragments(1, &[3u8; 100_000]);
        let mut r = Reassembler::new(ReassemblyLimits::default());
        let t = Instant::now();
        r.push(addr(1), &frag(&f[0]), t);
        assert_eq!(r.partial_count(), 1);
        r.expire(t + Duration::from_secs(3));
        assert_eq!((r.partial_count(), r.stats().stale), (0, 1));
        // The late second fragment starts a new partial instead of completing garbage.
        assert!(
            r.push(addr(1), &frag(&f[1]), t + Duration::from_secs(3))
                .is_none()
        );
    }

    #[test]
    fn memory_stays_bounded_under_a_flood_of_first_fragments() {
        let limits = ReassemblyLimits {
            max_partial: 8,
            max_total_bytes: 1 << 20,
            ..Default::default()
        };
        let mut r = Reassembler::new(limits);
        let t = Instant::now();
        for seq in 0..1000u32 {
            let f = fragments(seq, &[0u8; 100_000]);
            r.push(
                addr(9),
                &frag(&f[0]),
                t + Duration::from_micros(u64::from(seq)),
            );
            assert!(r.partial_count() <= 8);
            assert!(r.held_bytes() <= 1 << 20);
        }
        assert!(r.stats().evicted >= 990);
        // Too large for the limits: refused before allocating.
        let big = fragments(7, &vec![0u8; 2 << 20]);
        r.push(addr(9), &frag(&big[0]), t);
        assert_eq!(r.stats().rejected_fragments, 1);
    }

    #[test]
    fn a_header_change_under_the_same_key_restarts_the_message() {
        let f1 = fragments(4, &[1u8; 100_000]);
        let f2 = fragments(4, &[2u8; 90_000]);
        let mut r = Reassembler::new(ReassemblyLimits::default());
        let t = Instant::now();
        r.push(addr(1), &frag(&f1[0]), t);
        r.push(addr(1), &frag(&f2[0]), t);
        assert_eq!(r.stats().rejected_fragments, 1);
        let m = r.push(addr(1), &frag(&f2[1]), t).unwrap();
        assert_eq!(m.payload, vec![2u8; 90_000]);
    }
}
