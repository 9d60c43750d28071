//! The connection accounting shared by the node's two servers (XML-RPC in [`super::slave`],
//! the TCPROS handshake in [`super::tcpros`]), and the thin non-blocking socket wrapper both
//! event loops use.
//!
//! Why an event loop and a table instead of a thread per connection: a peer that opens
//! hundreds of connections, or keeps a few alive by trickling one byte every few seconds
//! (slowloris), must not cost a thread each nor lock `rostopic`/`rosnode` out. Each server
//! runs one thread that owns a [`ConnTable`] with three bounds:
//!
//! * a **whole-request deadline**: a request (XML-RPC: request line, headers and body; TCPROS:
//!   the connection header) must be complete within [`Limits::request_deadline`] of its start,
//!   however often bytes trickle in — not a per-read idle timeout, which a trickle resets;
//! * an **idle timeout** for a connection with no request in progress;
//! * a **cap per peer address and in total**: a new connection over either cap closes the
//!   oldest *idle* connection (of that peer, or of all) first, and only when none is idle the
//!   one whose request started longest ago (the closest to its deadline, the most suspect:
//!   a real tool's request completes in milliseconds). A new connection is therefore always
//!   served, and a flood only ever displaces itself.
//!
//! [`ConnTable`] is sans-IO (time is an argument), so the policy is unit-tested without
//! sockets; every closure is counted by reason ([`Counts`]) and published through
//! [`ServerStats`] into `/diagnostics`.

use crate::log_limit::Throttles;
use std::io::{self, Read, Write};
use std::net::{IpAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The bounds of one server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Most connections held at once (all peers).
    pub max_connections: usize,
    /// Most connections held at once from one peer address.
    pub max_per_peer: usize,
    /// A request must be complete (and, for XML-RPC, its response written) this long after
    /// it started.
    pub request_deadline: Duration,
    /// A connection without a request in progress is closed after this long.
    pub idle_timeout: Duration,
}

/// Why the table closed a connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Closure {
    /// Displaced by a new connection over a cap; it had no request in progress.
    EvictedIdle,
    /// Displaced by a new connection over a cap while its request was in progress (no idle
    /// connection was left to close).
    EvictedBusy,
    /// Its request was not complete within [`Limits::request_deadline`].
    Deadline,
    /// Idle for [`Limits::idle_timeout`].
    IdleTimeout,
}

impl Closure {
    /// A short name for log lines.
    pub fn name(self) -> &'static str {
        match self {
            Self::EvictedIdle => "evicted_idle",
            Self::EvictedBusy => "evicted_busy",
            Self::Deadline => "deadline",
            Self::IdleTimeout => "idle_timeout",
        }
    }
}

/// Connections admitted and closed by the table, by reason, since the server started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Connections admitted.
    pub accepted: u64,
    /// Closed: displaced while idle.
    pub evicted_idle: u64,
    /// Closed: displaced with a request in progress.
    pub evicted_busy: u64,
    /// Closed: request deadline passed.
    pub deadline: u64,
    /// Closed: idle timeout.
    pub idle_timeout: u64,
}

impl Counts {
    fn count(&mut self, why: Closure) {
        match why {
            Closure::EvictedIdle => self.evicted_idle += 1,
            Closure::EvictedBusy => self.evicted_busy += 1,
            Closure::Deadline => self.deadline += 1,
            Closure::IdleTimeout => self.idle_timeout += 1,
        }
    }
}

/// One connection held by a [`ConnTable`], with the payload `T` the server keeps for it.
#[derive(Debug)]
pub struct Entry<T> {
    /// The peer's address (the cap is per address, not per port).
    pub peer: IpAddr,
    /// When it was admitted.
    pub opened: Instant,
    last_activity: Instant,
    busy_since: Option<Instant>,
    /// The server's state of this connection (socket, buffers).
    pub conn: T,
}

impl<T> Entry<T> {
    /// Marks a request in progress since `since` (kept when already in progress, so a
    /// trickle cannot move its own deadline).
    pub fn begin(&mut self, since: Instant) {
        self.busy_since.get_or_insert(since);
    }

    /// Marks the request done at `now`: the connection is idle from then on.
    pub fn finish(&mut self, now: Instant) {
        self.busy_since = None;
        self.last_activity = now;
    }

    /// Whether a request is in progress.
    pub fn busy(&self) -> bool {
        self.busy_since.is_some()
    }
}

/// The connections of one server, bounded by [`Limits`]; see the module documentation for
/// the policy. Time is always an argument.
#[derive(Debug)]
pub struct ConnTable<T> {
    limits: Limits,
    entries: Vec<Entry<T>>,
    counts: Counts,
}

impl<T> ConnTable<T> {
    /// An empty table. A zero cap is taken as one (a server that can hold nothing would
    /// refuse every tool).
    pub fn new(mut limits: Limits) -> Self {
        limits.max_connections = limits.max_connections.max(1);
        limits.max_per_peer = limits.max_per_peer.clamp(1, limits.max_connections);
        Self {
            limits,
            entries: Vec::with_capacity(limits.max_connections),
            counts: Counts::default(),
        }
    }

    /// Admits a connection from `peer` at `now`; returns the connection displaced to make
    /// room, if a cap was reached (the caller closes it).
    pub fn admit(&mut self, peer: IpAddr, now: Instant, conn: T) -> Option<(T, Closure)> {
        let from_peer = self.entries.iter().filter(|e| e.peer == peer).count();
        let victim = if from_peer >= self.limits.max_per_peer {
            self.victim(|e| e.peer == peer)
        } else if self.entries.len() >= self.limits.max_connections {
            self.victim(|_| true)
        } else {
            None
        };
        let evicted = victim.map(|(i, why)| {
            self.counts.count(why);
            (self.entries.swap_remove(i).conn, why)
        });
        self.counts.accepted += 1;
        self.entries.push(Entry {
            peer,
            opened: now,
            last_activity: now,
            busy_since: None,
            conn,
        });
        evicted
    }

    /// The oldest idle connection matching `pick`, else the busy one that started first.
    fn victim(&self, pick: impl Fn(&Entry<T>) -> bool) -> Option<(usize, Closure)> {
        let candidates = || self.entries.iter().enumerate().filter(|(_, e)| pick(e));
        let idle = candidates()
            .filter(|(_, e)| e.busy_since.is_none())
            .min_by_key(|(_, e)| e.last_activity)
            .map(|(i, _)| (i, Closure::EvictedIdle));
        idle.or_else(|| {
            candidates()
                .min_by_key(|(_, e)| e.busy_since)
                .map(|(i, _)| (i, Closure::EvictedBusy))
        })
    }

    /// Removes and returns every connection past its deadline or idle timeout at `now`.
    pub fn expire(&mut self, now: Instant) -> Vec<(T, Closure)> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < self.entries.len() {
            let e = &self.entries[i];
            let why = match e.busy_since {
                Some(t) if now.saturating_duration_since(t) >= self.limits.request_deadline => {
                    Some(Closure::Deadline)
                }
                None if now.saturating_duration_since(e.last_activity)
                    >= self.limits.idle_timeout =>
                {
                    Some(Closure::IdleTimeout)
                }
                _ => None,
            };
            match why {
                Some(why) => {
                    self.counts.count(why);
                    out.push((self.entries.swap_remove(i).conn, why));
                }
                None => i += 1,
            }
        }
        out
    }

    /// Keeps the connections for which `f` returns true; the others are dropped (closed by
    /// their owner, e.g. after the peer hung up). Not counted: an ordinary end.
    pub fn retain_mut(&mut self, f: impl FnMut(&mut Entry<T>) -> bool) {
        self.entries.retain_mut(f);
    }

    /// Removes every connection (shutdown).
    pub fn drain(&mut self) -> impl Iterator<Item = T> + '_ {
        self.entries.drain(..).map(|e| e.conn)
    }

    /// Connections held now.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no connection is held.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The counters so far.
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// The limits in force.
    pub fn limits(&self) -> Limits {
        self.limits
    }
}

/// Counters of one server, written by its thread and read by `/diagnostics`.
#[derive(Debug, Default)]
pub struct ServerCounters {
    open: AtomicU64,
    accepted: AtomicU64,
    evicted_idle: AtomicU64,
    evicted_busy: AtomicU64,
    deadline: AtomicU64,
    idle_timeout: AtomicU64,
    malformed: AtomicU64,
    refused: AtomicU64,
}

impl ServerCounters {
    /// Publishes the table's counts and its size.
    pub(crate) fn store<T>(&self, table: &ConnTable<T>) {
        let c = table.counts();
        self.open.store(table.len() as u64, Ordering::Relaxed);
        self.accepted.store(c.accepted, Ordering::Relaxed);
        self.evicted_idle.store(c.evicted_idle, Ordering::Relaxed);
        self.evicted_busy.store(c.evicted_busy, Ordering::Relaxed);
        self.deadline.store(c.deadline, Ordering::Relaxed);
        self.idle_timeout.store(c.idle_timeout, Ordering::Relaxed);
    }

    /// Counts a request or header that could not be parsed (answered with a Fault or an
    /// `error=` header).
    pub(crate) fn count_malformed(&self) {
        self.malformed.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts a well-formed request refused (a wrong md5sum, an unknown topic, a full
    /// connection bound).
    pub(crate) fn count_refused(&self) {
        self.refused.fetch_add(1, Ordering::Relaxed);
    }

    /// A copy of the counters now.
    pub fn snapshot(&self) -> ServerSnapshot {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        ServerSnapshot {
            open: l(&self.open),
            accepted: l(&self.accepted),
            evicted_idle: l(&self.evicted_idle),
            evicted_busy: l(&self.evicted_busy),
            deadline: l(&self.deadline),
            idle_timeout: l(&self.idle_timeout),
            malformed: l(&self.malformed),
            refused: l(&self.refused),
        }
    }
}

/// The counters of one server at one moment (see [`ServerCounters`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServerSnapshot {
    /// Connections held by the server now (XML-RPC: all; TCPROS: handshakes in progress).
    pub open: u64,
    /// Connections admitted since start.
    pub accepted: u64,
    /// Closed idle to make room for a new connection over a cap.
    pub evicted_idle: u64,
    /// Closed with a request in progress to make room (no idle one was left).
    pub evicted_busy: u64,
    /// Closed because the request (or connection header) missed its deadline.
    pub deadline: u64,
    /// Closed after the idle timeout.
    pub idle_timeout: u64,
    /// Malformed requests or connection headers (each answered when the socket took it).
    pub malformed: u64,
    /// Well-formed requests refused (wrong md5sum, unknown topic, a connection bound).
    pub refused: u64,
}

impl ServerSnapshot {
    /// Connections the server closed or refused (every reason but an ordinary end).
    pub fn refusals(&self) -> u64 {
        self.evicted_idle
            + self.evicted_busy
            + self.deadline
            + self.idle_timeout
            + self.malformed
            + self.refused
    }
}

/// The counters of both servers of a node ([`super::Node::server_stats`]).
#[derive(Debug, Default)]
pub struct ServerStats {
    /// The XML-RPC (slave API) server.
    pub xmlrpc: ServerCounters,
    /// The TCPROS server (topic and service connection handshakes).
    pub tcpros: ServerCounters,
}

/// What one non-blocking read gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ReadOutcome {
    /// Bytes appended (maybe 0 when the buffer is at its bound).
    Data(usize),
    /// Nothing available now.
    WouldBlock,
    /// The peer closed its sending side.
    Eof,
    /// The socket failed.
    Failed,
}

/// A non-blocking socket with its input buffer (bounded by the caller) and pending output.
#[derive(Debug)]
pub(crate) struct Conn {
    pub(crate) stream: TcpStream,
    pub(crate) input: Vec<u8>,
    output: Vec<u8>,
    written: usize,
}

impl Conn {
    pub(crate) fn new(stream: TcpStream) -> io::Result<Self> {
        stream.set_nonblocking(true)?;
        Ok(Self {
            stream,
            input: Vec::new(),
            output: Vec::new(),
            written: 0,
        })
    }

    /// Reads what is available, keeping `input` at most `bound` bytes long.
    pub(crate) fn read_some(&mut self, bound: usize) -> ReadOutcome {
        let mut chunk = [0u8; 4096];
        let mut total = 0;
        loop {
            let room = bound.saturating_sub(self.input.len()).min(chunk.len());
            if room == 0 {
                return ReadOutcome::Data(total);
            }
            match self.stream.read(&mut chunk[..room]) {
                Ok(0) if total == 0 => return ReadOutcome::Eof,
                Ok(0) => return ReadOutcome::Data(total),
                Ok(n) => {
                    self.input.extend_from_slice(&chunk[..n]);
                    total += n;
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    return if total == 0 {
                        ReadOutcome::WouldBlock
                    } else {
                        ReadOutcome::Data(total)
                    };
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(_) => return ReadOutcome::Failed,
            }
        }
    }

    /// Queues bytes to send.
    pub(crate) fn queue(&mut self, bytes: &[u8]) {
        self.output.extend_from_slice(bytes);
    }

    /// Whether queued bytes are still unsent.
    pub(crate) fn sending(&self) -> bool {
        self.written < self.output.len()
    }

    /// Writes what the socket takes now; `Ok(true)` when everything queued is sent.
    pub(crate) fn flush_some(&mut self) -> io::Result<bool> {
        while self.sending() {
            match self.stream.write(&self.output[self.written..]) {
                Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
                Ok(n) => self.written += n,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(false),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        self.output.clear();
        self.written = 0;
        Ok(true)
    }
}

/// How long an event loop sleeps when a pass did nothing: short after activity, longer when
/// quiet, so an idle node costs (almost) no CPU and a request waits at most [`MAX_NAP`].
#[derive(Debug, Default)]
pub(crate) struct Backoff {
    quiet_passes: u32,
}

/// Longest nap of an idle event loop (the added latency of a request on a quiet server).
pub const MAX_NAP: Duration = Duration::from_millis(10);

impl Backoff {
    /// Sleeps after a pass: not at all after progress, then 1, 2, ... up to [`MAX_NAP`] ms.
    pub(crate) fn pause(&mut self, progressed: bool) {
        if progressed {
            self.quiet_passes = 0;
            return;
        }
        self.quiet_passes = self.quiet_passes.saturating_add(1);
        let ms = u64::from(self.quiet_passes).min(MAX_NAP.as_millis() as u64);
        std::thread::sleep(Duration::from_millis(ms));
    }
}

/// Most connections accepted in one pass of an event loop, so a flood cannot starve the
/// connections already held.
pub const MAX_ACCEPTS_PER_PASS: usize = 64;

/// One rate-limited log line per kind of closure per second (a flood of 500 connections
/// logs a handful of lines, each with its held-back count).
#[derive(Debug, Default)]
pub(crate) struct ClosureLog {
    throttles: Throttles<4>,
}

impl ClosureLog {
    pub(crate) fn log(&mut self, server: &'static str, why: Closure, now: Instant) {
        let kind = match why {
            Closure::EvictedIdle => 0,
            Closure::EvictedBusy => 1,
            Closure::Deadline => 2,
            Closure::IdleTimeout => 3,
        };
        let Some(held_back) = self.throttles.check(kind, now) else {
            return;
        };
        match why {
            // An idle keep-alive connection timing out is ordinary: not worth a warning.
            Closure::IdleTimeout => {
                tracing::debug!(held_back, server, "idle connection closed")
            }
            Closure::Deadline => tracing::warn!(
                held_back,
                server,
                "connection closed: request not complete within its deadline (slow or hostile peer)"
            ),
            Closure::EvictedIdle | Closure::EvictedBusy => tracing::warn!(
                held_back,
                server,
                reason = why.name(),
                "connection cap reached: an older connection closed to make room"
            ),
        }
    }
}

/// Accepts what is pending on a non-blocking `listener` (at most [`MAX_ACCEPTS_PER_PASS`]),
/// admitting each into `table` (closing what it displaces); `make` wraps the socket. Returns
/// whether anything was accepted.
pub(crate) fn accept_pending<T>(
    listener: &TcpListener,
    table: &mut ConnTable<T>,
    log: &mut ClosureLog,
    server: &'static str,
    now: Instant,
    make: impl Fn(TcpStream) -> io::Result<T>,
) -> bool {
    let mut accepted = false;
    for _ in 0..MAX_ACCEPTS_PER_PASS {
        match listener.accept() {
            Ok((stream, addr)) => {
                accepted = true;
                match make(stream) {
                    Ok(conn) => {
                        if let Some((old, why)) = table.admit(addr.ip(), now, conn) {
                            log.log(server, why, now);
                            drop(old);
                        }
                    }
                    Err(e) => crate::throttled!(WARN, server, "cannot set up a connection: {e}"),
                }
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => {
                // EMFILE and the like: leave the rest in the backlog, retry next pass.
                crate::throttled!(WARN, server, "accept failed: {e}");
                break;
            }
        }
    }
    accepted
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::Ipv4Addr;

    const LIMITS: Limits = Limits {
        max_connections: 4,
        max_per_peer: 2,
        request_deadline: Duration::from_secs(2),
        idle_timeout: Duration::from_secs(10),
    };

    fn ip(last: u8) -> IpAddr {
        IpAddr::V4(Ipv4Addr::new(10, 0, 0, last))
    }

    fn ms(t0: Instant, ms: u64) -> Instant {
        t0 + Duration::from_millis(ms)
    }

    #[test]
    fn a_trickle_does_not_move_the_deadline() {
        let t0 = Instant::now();
        let mut t = ConnTable::new(LIMITS);
        assert!(t.admit(ip(1), t0, "slow").is_none());
        // A byte every 500 ms: each one "begins" again, the start stays at the first byte.
        for k in 0..4 {
            t.retain_mut(|e| {
                e.begin(ms(t0, 500 * k));
                true
            });
            assert!(t.expire(ms(t0, 500 * k)).is_empty());
        }
        assert_eq!(t.expire(ms(t0, 1999)), vec![]);
        assert_eq!(t.expire(ms(t0, 2000)), vec![("slow", Closure::Deadline)]);
        assert!(t.is_empty());
        assert_eq!(t.counts().deadline, 1);
    }

    #[test]
    fn a_finished_request_rests_until_the_idle_timeout() {
        let t0 = Instant::now();
        let mut t = ConnTable::new(LIMITS);
        t.admit(ip(1), t0, "keepalive");
        t.retain_mut(|e| {
            e.begin(t0);
            e.finish(ms(t0, 100));
            true
        });
        assert!(t.expire(ms(t0, 5000)).is_empty(), "no deadline once done");
        assert_eq!(
            t.expire(ms(t0, 10_100)),
            vec![("keepalive", Closure::IdleTimeout)]
        );
        assert_eq!(t.counts().idle_timeout, 1);
    }

    #[test]
    fn over_the_peer_cap_the_oldest_idle_goes_first_then_the_oldest_busy() {
        let t0 = Instant::now();
        let mut t = ConnTable::new(LIMITS);
        t.admit(ip(1), t0, "busy");
        t.admit(ip(1), ms(t0, 10), "idle");
        t.retain_mut(|e| {
            if e.conn == "busy" {
                e.begin(ms(t0, 20));
            }
            true
        });
        // Another peer is not affected by peer 1's cap.
        assert_eq!(t.admit(ip(2), ms(t0, 30), "other"), None);
        assert_eq!(
            t.admit(ip(1), ms(t0, 40), "new1"),
            Some(("idle", Closure::EvictedIdle))
        );
        // "new1" is idle (newer), "busy" is busy: the idle one goes before the busy one.
        assert_eq!(
            t.admit(ip(1), ms(t0, 50), "new2"),
            Some(("new1", Closure::EvictedIdle))
        );
        t.retain_mut(|e| {
            if e.conn == "new2" {
                e.begin(ms(t0, 60));
            }
            true
        });
        assert_eq!(
            t.admit(ip(1), ms(t0, 70), "new3"),
            Some(("busy", Closure::EvictedBusy)),
            "no idle left: the request that started first"
        );
        let c = t.counts();
        assert_eq!((c.accepted, c.evicted_idle, c.evicted_busy), (6, 2, 1));
        assert_eq!(t.len(), 3);
    }

    #[test]
    fn over_the_total_cap_the_oldest_idle_of_any_peer_goes() {
        let t0 = Instant::now();
        let mut t = ConnTable::new(LIMITS);
        for (k, name) in ["a", "b", "c", "d"].into_iter().enumerate() {
            assert_eq!(t.admit(ip(k as u8), ms(t0, k as u64), name), None);
        }
        assert_eq!(
            t.admit(ip(9), ms(t0, 10), "e"),
            Some(("a", Closure::EvictedIdle))
        );
        assert_eq!(t.len(), 4);
    }

    #[test]
    fn a_flood_keeps_the_table_at_its_cap_and_counts_every_closure() {
        let t0 = Instant::now();
        let mut t = ConnTable::new(LIMITS);
        let mut evicted = 0;
        for k in 0..500u64 {
            evicted += usize::from(t.admit(ip(1), ms(t0, k), k).is_some());
            assert!(t.len() <= LIMITS.max_per_peer);
        }
        assert_eq!(evicted, 498);
        assert_eq!(t.counts().evicted_idle, 498);
        // The newest survive.
        let mut left: Vec<u64> = t.drain().collect();
        left.sort_unstable();
        assert_eq!(left, vec![498, 499]);
    }

    #[test]
    fn zero_caps_are_taken_as_one() {
        let mut t = ConnTable::new(Limits {
            max_connections: 0,
            max_per_peer: 0,
            ..LIMITS
        });
        let t0 = Instant::now();
        assert_eq!(t.admit(ip(1), t0, 1), None);
        assert_eq!(t.admit(ip(1), t0, 2), Some((1, Closure::EvictedIdle)));
        assert_eq!(t.limits().max_per_peer, 1);
    }

    #[test]
    fn refusals_sum_every_reason_but_ordinary_ends() {
        let s = ServerSnapshot {
            open: 3,
            accepted: 100,
            evicted_idle: 1,
            evicted_busy: 2,
            deadline: 3,
            idle_timeout: 4,
            malformed: 5,
            refused: 6,
        };
        assert_eq!(s.refusals(), 21);
    }
}
