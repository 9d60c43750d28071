//! The node's one TCPROS port (topics and services, as in roscpp): the connection-header
//! handshake on one event-loop thread, then a hand-off of each accepted connection.
//!
//! Why the split: before its header is complete a connection is only a promise, and a peer
//! can open hundreds of them (or trickle a header a byte at a time); they live in a
//! [`ConnTable`] on one thread, non-blocking, bounded per peer and in total, each with
//! [`HEADER_DEADLINE`] from accept to a complete header ([`super::server`]). Only a connection
//! whose header is valid and names one of our topics or services gets a thread: a
//! publisher's writer (which owns the subscriber's drop-oldest queue) or a service handler,
//! at most [`MAX_TCPROS_CONNECTIONS`] and [`service::MAX_SERVICE_CONNECTIONS`] of them.
//!
//! Every refused or malformed header gets an `error=...` reply header when the socket still
//! takes one (what roscpp and rospy send), then the write side is shut and the connection
//! drained for [`LINGER`] so the reply is not lost to a reset. [`parse_handshake`],
//! [`truncated`] and [`error_reply`] are the sans-IO part, tested on bytes.

use super::header::{Header, MAX_HEADER};
use super::node::Inner;
use super::publisher::{self, PubTopic};
use super::server::{
    Backoff, ClosureLog, Conn, ConnTable, Entry, Limits, ReadOutcome, accept_pending,
};
use super::service::{self, SrvEntry};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Most established TCPROS connections to our topics (all topics), each with its writer
/// thread; one more is refused with an `error=` header. Handshakes are bounded separately.
pub const MAX_TCPROS_CONNECTIONS: usize = 128;
/// Most connections held at once before their header is complete (all peers).
pub const MAX_HANDSHAKES: usize = 64;
/// Most such connections from one peer address; over it, the peer's oldest connection that
/// sent nothing yet is closed first.
pub const MAX_HANDSHAKES_PER_PEER: usize = 32;
/// The whole connection header must arrive within this long of the accept.
pub const HEADER_DEADLINE: Duration = Duration::from_secs(2);
/// How long a refused connection is drained after its `error=` reply before it is closed.
pub const LINGER: Duration = Duration::from_millis(500);

/// The handshake table's bounds: a connection that sent nothing is "idle" and times out
/// at [`HEADER_DEADLINE`] after the accept, as does one that started a header.
pub const LIMITS: Limits = Limits {
    max_connections: MAX_HANDSHAKES,
    max_per_peer: MAX_HANDSHAKES_PER_PEER,
    request_deadline: HEADER_DEADLINE,
    idle_timeout: HEADER_DEADLINE,
};

/// What the bytes received so far on a new connection amount to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Handshake {
    /// The header is not complete yet.
    Incomplete,
    /// A complete, well-formed header; `used` bytes of the buffer (a service client may
    /// send its request right behind it).
    Complete {
        /// The decoded header.
        header: Header,
        /// Bytes the header took, length prefix included.
        used: usize,
    },
    /// The header can never be valid; the text is the `error=` reply.
    Malformed(String),
}

/// Classifies the first bytes of a connection (sans-IO). A length over [`MAX_HEADER`] is
/// refused from its 4 bytes, before anything else is read or allocated.
pub fn parse_handshake(buf: &[u8]) -> Handshake {
    let Some(prefix) = buf.first_chunk::<4>() else {
        return Handshake::Incomplete;
    };
    let total = u32::from_le_bytes(*prefix) as usize;
    if total > MAX_HEADER {
        return Handshake::Malformed(format!(
            "malformed connection header: length {total} exceeds {MAX_HEADER} bytes"
        ));
    }
    let Some(body) = buf.get(4..4 + total) else {
        return Handshake::Incomplete;
    };
    match Header::decode_body(body) {
        Ok(header) => Handshake::Complete {
            header,
            used: 4 + total,
        },
        // Field offsets in the text count from the start of the connection.
        Err(e) => Handshake::Malformed(format!(
            "malformed connection header (field offsets after the 4-byte length): {e}"
        )),
    }
}

/// The `error=` text for a connection that stopped sending before its header was complete.
pub fn truncated(buf: &[u8]) -> String {
    match buf.first_chunk::<4>() {
        None => format!(
            "truncated connection header: {} of the 4 length bytes before the end of input",
            buf.len()
        ),
        Some(prefix) => format!(
            "truncated connection header: {} of {} bytes before the end of input",
            buf.len() - 4,
            u32::from_le_bytes(*prefix)
        ),
    }
}

/// The `error=` text for a header that missed [`HEADER_DEADLINE`].
pub fn deadline_text() -> String {
    format!(
        "connection header not complete within {} s",
        HEADER_DEADLINE.as_secs_f64()
    )
}

/// The reply refusing a connection: a header with only `error=<text>`.
pub fn error_reply(text: &str) -> Vec<u8> {
    Header::new([("error", text)]).encode()
}

struct Pending {
    io: Conn,
    /// Set once refused: the reply is being sent, then the input drained until then.
    closing_until: Option<Instant>,
}

enum Step {
    Progress,
    Quiet,
    Close,
    /// Handed off to its own thread (no longer ours to close).
    HandedOff,
}

/// The TCPROS accept and handshake loop; returns when the node stops.
pub(crate) fn serve(listener: TcpListener, inner: Arc<Inner>) {
    let established = Arc::new(AtomicUsize::new(0));
    let mut table = ConnTable::new(LIMITS);
    let mut log = ClosureLog::default();
    let mut backoff = Backoff::default();
    while !inner.stopped() {
        let now = Instant::now();
        let mut progressed =
            accept_pending(&listener, &mut table, &mut log, "TCPROS", now, |stream| {
                Ok(Pending {
                    io: Conn::new(stream)?,
                    closing_until: None,
                })
            });
        table.retain_mut(|e| match step(e, &inner, &established, now) {
            Step::Progress => {
                progressed = true;
                true
            }
            Step::Quiet => true,
            Step::Close | Step::HandedOff => {
                progressed = true;
                false
            }
        });
        for (mut pending, why) in table.expire(now) {
            log.log("TCPROS", why, now);
            if pending.closing_until.is_none() && !pending.io.input.is_empty() {
                // Best effort, never waiting: tell a slow peer why it is cut.
                pending.io.queue(&error_reply(&deadline_text()));
                let _ = pending.io.flush_some();
            }
        }
        inner.server_stats.tcpros.store(&table);
        backoff.pause(progressed);
    }
    inner.server_stats.tcpros.store(&table);
    drop(table.drain());
}

fn step(
    e: &mut Entry<Pending>,
    inner: &Arc<Inner>,
    established: &Arc<AtomicUsize>,
    now: Instant,
) -> Step {
    if let Some(until) = e.conn.closing_until {
        return linger(&mut e.conn, until, now);
    }
    let bound = 4 + MAX_HEADER + 4 + service::MAX_REQUEST;
    let eof = match e.conn.io.read_some(bound) {
        ReadOutcome::Data(0) | ReadOutcome::WouldBlock => false,
        ReadOutcome::Data(_) => {
            // The header's deadline counts from the accept, not from its first byte.
            e.begin(e.opened);
            match parse_handshake(&e.conn.io.input) {
                Handshake::Incomplete => false,
                Handshake::Complete { header, used } => {
                    let rest = e.conn.io.input.split_off(used);
                    return route(e, header, rest, inner, established, now);
                }
                Handshake::Malformed(text) => {
                    inner.server_stats.tcpros.count_malformed();
                    crate::throttled!(WARN, peer = %e.peer, "refusing a TCPROS connection: {text}");
                    return refuse(e, &text, now);
                }
            }
        }
        ReadOutcome::Eof => true,
        ReadOutcome::Failed => return Step::Close,
    };
    if !eof {
        return Step::Quiet;
    }
    if e.conn.io.input.is_empty() {
        // Connected and left (a port probe): nothing to answer.
        return Step::Close;
    }
    let text = truncated(&e.conn.io.input);
    inner.server_stats.tcpros.count_malformed();
    crate::throttled!(WARN, peer = %e.peer, "refusing a TCPROS connection: {text}");
    refuse(e, &text, now)
}

/// Sends the `error=` reply (what the socket takes now), shuts the write side once it is
/// out, and drains the input until the peer closes or [`LINGER`] passes.
fn refuse(e: &mut Entry<Pending>, text: &str, now: Instant) -> Step {
    e.conn.io.queue(&error_reply(text));
    e.conn.closing_until = Some(now + LINGER);
    // Idle from here: the linger, not the header deadline, ends it.
    e.finish(now);
    linger(&mut e.conn, now + LINGER, now)
}

fn linger(p: &mut Pending, until: Instant, now: Instant) -> Step {
    if p.io.sending() {
        match p.io.flush_some() {
            Ok(true) => {
                let _ = p.io.stream.shutdown(Shutdown::Write);
            }
            Ok(false) if now < until => return Step::Quiet,
            Ok(false) | Err(_) => return Step::Close,
        }
    }
    if now >= until {
        return Step::Close;
    }
    let read = p.io.read_some(64 * 1024);
    p.io.input.clear();
    match read {
        ReadOutcome::Data(_) => Step::Progress,
        ReadOutcome::WouldBlock => Step::Quiet,
        ReadOutcome::Eof | ReadOutcome::Failed => Step::Close,
    }
}

/// A complete header: a service call, a topic subscription, or a refusal.
fn route(
    e: &mut Entry<Pending>,
    header: Header,
    rest: Vec<u8>,
    inner: &Arc<Inner>,
    established: &Arc<AtomicUsize>,
    now: Instant,
) -> Step {
    let stats = &inner.server_stats.tcpros;
    let node = inner.names.node_name();
    let caller = header.get("callerid").unwrap_or("?").to_string();
    let refused = |e: &mut Entry<Pending>, text: String| {
        stats.count_refused();
        crate::throttled!(ERROR, caller = %caller, peer = %e.peer, "refusing a TCPROS connection: {text}");
        refuse(e, &text, now)
    };
    if let Some(name) = header.get("service") {
        let Some(entry) = inner.service(name) else {
            return refused(e, format!("no service [{name}] provided by {node}"));
        };
        if let Err(text) = service::check_client_header(&header, &entry.name, entry.md5sum) {
            return refused(e, text);
        }
        if inner.service_connections.fetch_add(1, Ordering::Relaxed)
            >= service::MAX_SERVICE_CONNECTIONS
        {
            inner.service_connections.fetch_sub(1, Ordering::Relaxed);
            return refused(
                e,
                format!(
                    "too many connections to the services of {node} (at most {})",
                    service::MAX_SERVICE_CONNECTIONS
                ),
            );
        }
        let Some(stream) = take_stream(e) else {
            inner.service_connections.fetch_sub(1, Ordering::Relaxed);
            return Step::Close;
        };
        let inner2 = Arc::clone(inner);
        let spawned = std::thread::Builder::new()
            .name("ros1-srv".into())
            .spawn(move || {
                serve_service(&stream, &header, rest, &entry, &inner2);
                inner2.service_connections.fetch_sub(1, Ordering::Relaxed);
            });
        if let Err(err) = spawned {
            inner.service_connections.fetch_sub(1, Ordering::Relaxed);
            crate::throttled!(ERROR, "cannot start a service connection thread: {err}");
        }
        return Step::HandedOff;
    }
    let topic_name = header.get("topic").unwrap_or("");
    let Some(topic) = inner.publication(topic_name) else {
        return refused(e, format!("no topic [{topic_name}] published by {node}"));
    };
    if let Err(text) =
        publisher::check_subscriber_header(&header, &topic.name, topic.msg_type, topic.md5sum)
    {
        return refused(e, text);
    }
    if topic.connection_count() >= publisher::MAX_CONNECTIONS_PER_TOPIC {
        return refused(e, format!("too many subscribers on [{}]", topic.name));
    }
    if established.fetch_add(1, Ordering::Relaxed) >= MAX_TCPROS_CONNECTIONS {
        established.fetch_sub(1, Ordering::Relaxed);
        return refused(
            e,
            format!("too many subscriber connections to {node} (at most {MAX_TCPROS_CONNECTIONS})"),
        );
    }
    let Some(stream) = take_stream(e) else {
        established.fetch_sub(1, Ordering::Relaxed);
        return Step::Close;
    };
    let (inner2, established2) = (Arc::clone(inner), Arc::clone(established));
    let spawned = std::thread::Builder::new()
        .name("ros1-pub".into())
        .spawn(move || {
            if let Err(err) = serve_subscriber(stream, &header, &topic, &inner2) {
                tracing::debug!("TCPROS connection ended: {err}");
            }
            established2.fetch_sub(1, Ordering::Relaxed);
        });
    if let Err(err) = spawned {
        established.fetch_sub(1, Ordering::Relaxed);
        crate::throttled!(ERROR, "cannot start a subscriber connection thread: {err}");
    }
    Step::HandedOff
}

/// The socket of an accepted connection, back in blocking mode for its own thread.
fn take_stream(e: &mut Entry<Pending>) -> Option<TcpStream> {
    let stream = e.conn.io.stream.try_clone().ok()?;
    stream.set_nonblocking(false).ok()?;
    Some(stream)
}

fn serve_service(
    stream: &TcpStream,
    header: &Header,
    rest: Vec<u8>,
    entry: &SrvEntry,
    inner: &Inner,
) {
    let _ = stream.set_write_timeout(Some(service::IDLE_TIMEOUT));
    if let Err(err) = service::serve(
        stream,
        &rest,
        header,
        entry,
        inner.names.node_name(),
        &inner.stop,
    ) {
        tracing::debug!(service = %entry.name, "service connection ended: {err}");
    }
}

fn serve_subscriber(
    stream: TcpStream,
    header: &Header,
    topic: &PubTopic,
    inner: &Inner,
) -> std::io::Result<()> {
    stream.set_write_timeout(Some(publisher::WRITE_TIMEOUT))?;
    if header.get("tcp_nodelay") == Some("1") {
        stream.set_nodelay(true)?;
    }
    topic
        .reply_header(inner.names.node_name())
        .write_to(&mut &stream)?;
    let subscriber = header.get("callerid").unwrap_or("").to_string();
    let id = inner.next_id.fetch_add(1, Ordering::Relaxed);
    topic.serve(id, subscriber, stream, &inner.stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(bytes: &mut Vec<u8>, f: &[u8]) {
        bytes.extend_from_slice(&(f.len() as u32).to_le_bytes());
        bytes.extend_from_slice(f);
    }

    /// The exact bytes of `error=<text>`: total length, field length, the field.
    fn golden(text: &str) -> Vec<u8> {
        let f = format!("error={text}");
        let mut out = ((f.len() + 4) as u32).to_le_bytes().to_vec();
        field(&mut out, f.as_bytes());
        out
    }

    fn malformed(bytes: &[u8]) -> String {
        match parse_handshake(bytes) {
            Handshake::Malformed(text) => text,
            other => panic!("{bytes:?} gave {other:?}"),
        }
    }

    #[test]
    fn a_2_pow_31_length_is_refused_from_its_four_bytes() {
        let text = malformed(&0x8000_0000u32.to_le_bytes());
        assert_eq!(
            text,
            "malformed connection header: length 2147483648 exceeds 262144 bytes"
        );
        assert_eq!(
            error_reply(&text),
            golden("malformed connection header: length 2147483648 exceeds 262144 bytes")
        );
    }

    #[test]
    fn a_field_overrunning_the_header_is_refused() {
        // total 8: one field claiming 100 bytes with 4 left.
        let bytes = [8, 0, 0, 0, 100, 0, 0, 0, b'a', b'=', b'b', b'c'];
        let text = malformed(&bytes);
        assert_eq!(
            text,
            "malformed connection header (field offsets after the 4-byte length): \
             field at byte 0 claims 100 bytes, only 4 left"
        );
        let reply = error_reply(&text);
        assert_eq!(reply, golden(&text));
        assert_eq!(&reply[..4], &((text.len() + 10) as u32).to_le_bytes());
    }

    #[test]
    fn a_truncated_field_length_and_a_field_without_equals_are_refused() {
        let text = malformed(&[7, 0, 0, 0, 2, 0, 0, 0, b'a', b'=', 9]);
        assert!(text.ends_with("truncated field length at byte 6"), "{text}");
        let mut bytes = 5u32.to_le_bytes().to_vec();
        field(&mut bytes, b"a");
        assert!(malformed(&bytes).ends_with("field at byte 0 has no '='"));
    }

    #[test]
    fn a_connection_ending_early_gets_the_truncated_text() {
        assert_eq!(
            truncated(&[1, 0]),
            "truncated connection header: 2 of the 4 length bytes before the end of input"
        );
        let mut bytes = 40u32.to_le_bytes().to_vec();
        field(&mut bytes, b"topic=/x");
        assert_eq!(parse_handshake(&bytes), Handshake::Incomplete);
        let text = truncated(&bytes);
        assert_eq!(
            text,
            "truncated connection header: 12 of 40 bytes before the end of input"
        );
        assert_eq!(
            error_reply(&text),
            golden("truncated connection header: 12 of 40 bytes before the end of input")
        );
        assert_eq!(
            error_reply(&deadline_text()),
            golden("connection header not complete within 2 s")
        );
    }

    #[test]
    fn a_complete_header_leaves_what_follows_it() {
        let mut bytes =
            Header::new([("callerid", "/c"), ("service", "/s"), ("md5sum", "*")]).encode();
        let used = bytes.len();
        bytes.extend_from_slice(&[0, 0, 0, 0]);
        for cut in 0..used {
            assert_eq!(parse_handshake(&bytes[..cut]), Handshake::Incomplete);
        }
        match parse_handshake(&bytes) {
            Handshake::Complete { header, used: u } => {
                assert_eq!(u, used);
                assert_eq!(header.get("service"), Some("/s"));
            }
            other => panic!("{other:?}"),
        }
    }

    /// Sends `bytes` (then, when `half_close`, ends its output) and reads all the server says.
    fn exchange(addr: &str, bytes: &[u8], half_close: bool) -> Vec<u8> {
        use std::io::{Read, Write};
        let s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        (&s).write_all(bytes).unwrap();
        if half_close {
            s.shutdown(Shutdown::Write).unwrap();
        }
        let mut out = Vec::new();
        let _ = (&s).read_to_end(&mut out);
        out
    }

    #[test]
    fn every_malformed_header_gets_its_error_reply_on_the_wire() {
        use super::super::node::{Node, NodeOptions};
        // No master needed: the node serves its ports regardless.
        let node = Node::start(NodeOptions::loopback("http://127.0.0.1:1/", "wire")).unwrap();
        let addr = node
            .rosrpc_uri()
            .trim_start_matches("rosrpc://")
            .to_string();
        assert_eq!(
            exchange(&addr, &0x8000_0000u32.to_le_bytes(), false),
            golden("malformed connection header: length 2147483648 exceeds 262144 bytes")
        );
        assert_eq!(
            exchange(
                &addr,
                &[8, 0, 0, 0, 100, 0, 0, 0, b'a', b'=', b'b', b'c'],
                false
            ),
            golden(
                "malformed connection header (field offsets after the 4-byte length): \
                 field at byte 0 claims 100 bytes, only 4 left"
            )
        );
        let mut partial = 40u32.to_le_bytes().to_vec();
        field(&mut partial, b"topic=/x");
        assert_eq!(
            exchange(&addr, &partial, true),
            golden("truncated connection header: 12 of 40 bytes before the end of input")
        );
        let no_md5 = Header::new([("callerid", "/probe"), ("topic", "/rosout")]).encode();
        assert_eq!(
            exchange(&addr, &no_md5, false),
            golden(
                "Header from subscriber did not have the required elements: md5sum, topic, callerid"
            )
        );
        let unknown = Header::new([("callerid", "/p"), ("topic", "/nope"), ("md5sum", "*")]);
        assert_eq!(
            exchange(&addr, &unknown.encode(), false),
            golden("no topic [/nope] published by /wire")
        );
        let stats = node.server_stats().tcpros.snapshot();
        assert_eq!((stats.malformed, stats.refused), (3, 2), "{stats:?}");
        node.shutdown();
    }

    #[test]
    fn a_header_trickled_past_the_deadline_is_cut_with_its_reply() {
        use super::super::node::{Node, NodeOptions};
        use std::io::{Read, Write};
        let node = Node::start(NodeOptions::loopback("http://127.0.0.1:1/", "slow")).unwrap();
        let addr = node
            .rosrpc_uri()
            .trim_start_matches("rosrpc://")
            .to_string();
        let s = TcpStream::connect(&addr).unwrap();
        // One byte every 300 ms (12 at most: 3.6 s), stopping at the reply: each byte resets
        // nothing, the deadline counts from the accept.
        s.set_read_timeout(Some(Duration::from_millis(300)))
            .unwrap();
        let header = Header::new([("callerid", "/p"), ("topic", "/rosout"), ("md5sum", "*")]);
        let mut out = Vec::new();
        for byte in header.encode().into_iter().take(12) {
            if (&s).write_all(&[byte]).is_err() {
                break;
            }
            let mut buf = [0u8; 256];
            match (&s).read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    out.extend_from_slice(&buf[..n]);
                    break;
                }
                Err(_) => {}
            }
        }
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let _ = (&s).read_to_end(&mut out);
        assert_eq!(out, golden("connection header not complete within 2 s"));
        assert_eq!(node.server_stats().tcpros.snapshot().deadline, 1);
        node.shutdown();
    }

    #[test]
    fn a_header_missing_fields_gets_the_roscpp_text() {
        // Complete but without md5sum: the handshake parses it, the topic check refuses it.
        let h = Header::new([("callerid", "/probe"), ("topic", "/chatter")]);
        let Handshake::Complete { header, .. } = parse_handshake(&h.encode()) else {
            panic!("complete");
        };
        let text = publisher::check_subscriber_header(&header, "/chatter", "std_msgs/String", "*")
            .unwrap_err();
        assert_eq!(
            error_reply(&text),
            golden(
                "Header from subscriber did not have the required elements: md5sum, topic, callerid"
            )
        );
    }
}
