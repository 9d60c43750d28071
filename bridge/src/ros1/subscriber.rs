//! TCPROS subscribing (notes §6.2, §6.5): one link per publisher, negotiated with
//! `requestTopic`, kept in step with every `publisherUpdate` (the full list: new URIs get a
//! link, vanished ones are dropped), and retried with backoff while the publisher is listed.
//!
//! Received frames go into one bounded drop-oldest queue per topic; decoding happens in
//! [`Subscriber::try_recv`] on the consumer's thread. A frame longer than the configured
//! maximum closes the link (it is a hostile or broken peer) and counts as a link error.

use super::header::Header;
use super::rpc;
use super::xmlrpc::Value;
use crate::queue::{DropOldest, QueueStats};
use crate::sync::lock;
use serocs_ros1_msgs::RosMessage;
use std::collections::BTreeMap;
use std::io::Read;
use std::marker::PhantomData;
use std::net::{TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Most publisher links per subscribed topic; extra URIs in a `publisherUpdate` are ignored.
pub const MAX_LINKS_PER_TOPIC: usize = 32;
/// Timeout for `requestTopic`, the TCP connect and the header exchange.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(3);
/// Longest wait between two reconnection attempts.
pub const MAX_BACKOFF: Duration = Duration::from_secs(2);

/// One link to one publisher.
pub(crate) struct SubLink {
    pub(crate) id: u32,
    pub(crate) uri: String,
    pub(crate) wanted: AtomicBool,
    pub(crate) connected: AtomicBool,
    pub(crate) bytes_received: AtomicU64,
    pub(crate) messages: AtomicU64,
    stream: Mutex<Option<TcpStream>>,
}

impl SubLink {
    fn drop_link(&self) {
        self.wanted.store(false, Ordering::Relaxed);
        if let Some(s) = lock(&self.stream).take() {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
    }
}

/// The shared state of one subscribed topic.
pub(crate) struct SubTopic {
    pub(crate) name: String,
    pub(crate) msg_type: &'static str,
    pub(crate) md5sum: &'static str,
    definition: &'static str,
    pub(crate) registered: AtomicBool,
    pub(crate) queue: DropOldest<Vec<u8>>,
    links: Mutex<BTreeMap<String, Arc<SubLink>>>,
    max_message: usize,
    decode_errors: AtomicU64,
    link_errors: AtomicU64,
}

/// What a link thread needs from the node.
#[derive(Debug, Clone)]
pub(crate) struct LinkContext {
    pub(crate) caller_id: String,
    pub(crate) stop: Arc<AtomicBool>,
    pub(crate) next_id: Arc<AtomicU32>,
}

impl SubTopic {
    pub(crate) fn new<M: RosMessage>(name: String, capacity: usize, max_message: usize) -> Self {
        Self {
            name,
            msg_type: M::TYPE,
            md5sum: M::MD5SUM,
            definition: M::DEFINITION,
            registered: AtomicBool::new(false),
            queue: DropOldest::new(capacity),
            links: Mutex::new(BTreeMap::new()),
            max_message,
            decode_errors: AtomicU64::new(0),
            link_errors: AtomicU64::new(0),
        }
    }

    pub(crate) fn links(&self) -> Vec<Arc<SubLink>> {
        lock(&self.links).values().cloned().collect()
    }

    /// Reconciles the links against the full publisher list of a `publisherUpdate` or a
    /// `registerSubscriber` reply.
    pub(crate) fn reconcile(self: &Arc<Self>, uris: &[String], ctx: &LinkContext) {
        let mut links = lock(&self.links);
        links.retain(|uri, link| {
            let keep = uris.contains(uri) && link.wanted.load(Ordering::Relaxed);
            if !keep {
                link.drop_link();
            }
            keep
        });
        for uri in uris {
            if links.contains_key(uri) || links.len() >= MAX_LINKS_PER_TOPIC {
                continue;
            }
            let link = Arc::new(SubLink {
                id: ctx.next_id.fetch_add(1, Ordering::Relaxed),
                uri: uri.clone(),
                wanted: AtomicBool::new(true),
                connected: AtomicBool::new(false),
                bytes_received: AtomicU64::new(0),
                messages: AtomicU64::new(0),
                stream: Mutex::new(None),
            });
            links.insert(uri.clone(), Arc::clone(&link));
            let topic = Arc::clone(self);
            let ctx = ctx.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("ros1-sub{}", link.id))
                .spawn(move || topic.run_link(&link, &ctx));
            if let Err(e) = spawned {
                tracing::error!(topic = %self.name, "cannot start a subscriber link thread: {e}");
            }
        }
    }

    pub(crate) fn close_all(&self) {
        for link in lock(&self.links).values() {
            link.drop_link();
        }
        self.queue.close();
    }

    fn run_link(&self, link: &SubLink, ctx: &LinkContext) {
        let mut backoff = Duration::from_millis(100);
        while link.wanted.load(Ordering::Relaxed) && !ctx.stop.load(Ordering::Relaxed) {
            match self.connect_once(link, ctx) {
                Ok(()) => backoff = Duration::from_millis(100),
                Err(e) => {
                    self.link_errors.fetch_add(1, Ordering::Relaxed);
                    tracing::debug!(topic = %self.name, uri = %link.uri, "subscriber link: {e}");
                }
            }
            link.connected.store(false, Ordering::Relaxed);
            let mut slept = Duration::ZERO;
            while slept < backoff
                && link.wanted.load(Ordering::Relaxed)
                && !ctx.stop.load(Ordering::Relaxed)
            {
                std::thread::sleep(Duration::from_millis(20));
                slept += Duration::from_millis(20);
            }
            backoff = (backoff * 2).min(MAX_BACKOFF);
        }
    }

    fn connect_once(&self, link: &SubLink, ctx: &LinkContext) -> Result<(), String> {
        let reply = rpc::call(
            &link.uri,
            "requestTopic",
            &[
                Value::str(&ctx.caller_id),
                Value::str(&self.name),
                Value::Array(vec![Value::Array(vec![Value::str("TCPROS")])]),
            ],
            HANDSHAKE_TIMEOUT,
        )
        .map_err(|e| e.to_string())?;
        let params = reply.as_array().unwrap_or_default();
        let (Some("TCPROS"), Some(host), Some(port)) = (
            params.first().and_then(Value::as_str),
            params.get(1).and_then(Value::as_str),
            params.get(2).and_then(Value::as_int),
        ) else {
            return Err(format!(
                "requestTopic reply not [TCPROS, host, port]: {reply:?}"
            ));
        };
        let port = u16::try_from(port).map_err(|_| format!("bad port {port}"))?;
        let addr = (host, port)
            .to_socket_addrs()
            .map_err(|e| e.to_string())?
            .next()
            .ok_or("no address")?;
        let stream =
            TcpStream::connect_timeout(&addr, HANDSHAKE_TIMEOUT).map_err(|e| e.to_string())?;
        let _ = stream.set_nodelay(true);
        stream
            .set_read_timeout(Some(HANDSHAKE_TIMEOUT))
            .map_err(|e| e.to_string())?;
        stream
            .set_write_timeout(Some(HANDSHAKE_TIMEOUT))
            .map_err(|e| e.to_string())?;
        *lock(&link.stream) = Some(stream.try_clone().map_err(|e| e.to_string())?);
        if !link.wanted.load(Ordering::Relaxed) {
            return Ok(());
        }
        Header::new([
            ("callerid", ctx.caller_id.as_str()),
            ("md5sum", self.md5sum),
            ("message_definition", self.definition),
            ("tcp_nodelay", "1"),
            ("topic", self.name.as_str()),
            ("type", self.msg_type),
        ])
        .write_to(&mut &stream)
        .map_err(|e| e.to_string())?;
        let reply = Header::read_from(&mut &stream).map_err(|e| e.to_string())?;
        if let Some(error) = reply.get("error") {
            return Err(format!("publisher refused: {error}"));
        }
        let their_md5 = reply.get("md5sum").unwrap_or("");
        if their_md5 != self.md5sum && their_md5 != "*" {
            return Err(format!(
                "publisher md5sum {their_md5} differs from {}",
                self.md5sum
            ));
        }
        stream.set_read_timeout(None).map_err(|e| e.to_string())?;
        link.connected.store(true, Ordering::Relaxed);
        tracing::info!(topic = %self.name, uri = %link.uri, "subscribed");
        let mut reader = std::io::BufReader::with_capacity(64 * 1024, &stream);
        loop {
            let mut len = [0u8; 4];
            if let Err(e) = reader.read_exact(&mut len) {
                return if link.wanted.load(Ordering::Relaxed) {
                    Err(e.to_string())
                } else {
                    Ok(())
                };
            }
            let len = u32::from_le_bytes(len) as usize;
            if len > self.max_message {
                return Err(format!(
                    "frame of {len} bytes exceeds the {} limit",
                    self.max_message
                ));
            }
            let mut body = vec![0; len];
            reader.read_exact(&mut body).map_err(|e| e.to_string())?;
            link.bytes_received
                .fetch_add(4 + len as u64, Ordering::Relaxed);
            link.messages.fetch_add(1, Ordering::Relaxed);
            self.queue.push(body);
        }
    }
}

/// Counters of one subscriber.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    /// The receive queue (pushed, dropped because the consumer lagged, waiting).
    pub queue: QueueStats,
    /// Frames that did not decode as the message type.
    pub decode_errors: u64,
    /// Failed or dropped publisher links (each retried while the publisher is listed).
    pub link_errors: u64,
    /// Publisher links connected now.
    pub connected_links: usize,
}

/// A handle receiving `M` from one topic; `try_recv` never blocks.
pub struct Subscriber<M: RosMessage> {
    pub(crate) topic: Arc<SubTopic>,
    pub(crate) _type: PhantomData<fn() -> M>,
}

impl<M: RosMessage> std::fmt::Debug for Subscriber<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Subscriber<{}>({})", M::TYPE, self.topic.name)
    }
}

impl<M: RosMessage> Subscriber<M> {
    /// The oldest received message not yet taken, if any. Frames that fail to decode are
    /// skipped and counted in [`SubscriberStats::decode_errors`].
    pub fn try_recv(&self) -> Option<M> {
        while let Some(body) = self.topic.queue.try_pop() {
            match M::from_bytes(&body) {
                Ok(m) => return Some(m),
                Err(e) => {
                    self.topic.decode_errors.fetch_add(1, Ordering::Relaxed);
                    // Per message: a peer publishing garbage must not flood the log.
                    crate::throttled!(WARN, topic = %self.topic.name, "undecodable {}: {e}", M::TYPE);
                }
            }
        }
        None
    }

    /// Waits up to `timeout` for a message (for tools and tests, not the control loop).
    pub fn recv_timeout(&self, timeout: Duration) -> Option<M> {
        let body = self.topic.queue.pop_timeout(timeout)?;
        match M::from_bytes(&body) {
            Ok(m) => Some(m),
            Err(_) => {
                self.topic.decode_errors.fetch_add(1, Ordering::Relaxed);
                None
            }
        }
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic.name
    }

    /// Counters.
    pub fn stats(&self) -> SubscriberStats {
        SubscriberStats {
            queue: self.topic.queue.stats(),
            decode_errors: self.topic.decode_errors.load(Ordering::Relaxed),
            link_errors: self.topic.link_errors.load(Ordering::Relaxed),
            connected_links: self
                .topic
                .links()
                .iter()
                .filter(|l| l.connected.load(Ordering::Relaxed))
                .count(),
        }
    }
}
