//! TCPROS publishing (notes §6.2-6.4): the subscriber-header check, latching, and the fan-out
//! through one bounded drop-oldest queue per subscriber connection.
//!
//! Why a queue per connection: a slow or stopped subscriber (a SIGSTOPped `rostopic echo`)
//! must never block the publishing thread nor the other subscribers (rosrust#211,
//! roslibrust#206). [`Publisher::publish`] serialises once into a shared frame, and each
//! connection's writer thread drains its own queue; when one falls behind, its oldest frames
//! are dropped and counted. A write that stalls longer than [`WRITE_TIMEOUT`] closes that
//! connection (a frame cannot be half-written and resumed).

use super::header::Header;
use crate::queue::DropOldest;
use crate::sync::lock;
use serocs_ros1_msgs::RosMessage;
use std::io::Write;
use std::marker::PhantomData;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A serialised message with its TCPROS `u32` length prefix, shared by every connection.
pub(crate) type Frame = Arc<Vec<u8>>;

/// Longest a writer may block on one subscriber socket before that connection is closed.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(3);

/// Most subscriber connections per topic; more are refused with an error header.
pub const MAX_CONNECTIONS_PER_TOPIC: usize = 64;

/// One subscriber connection of a published topic.
pub(crate) struct PubConn {
    pub(crate) id: u32,
    pub(crate) subscriber: String,
    pub(crate) peer: String,
    pub(crate) queue: DropOldest<Frame>,
    pub(crate) bytes_sent: AtomicU64,
    pub(crate) msgs_sent: AtomicU64,
    pub(crate) connected: AtomicBool,
    stream: TcpStream,
}

#[derive(Default)]
struct Links {
    conns: Vec<Arc<PubConn>>,
    latest: Option<Frame>,
}

/// The shared state of one advertised topic.
pub(crate) struct PubTopic {
    pub(crate) name: String,
    pub(crate) msg_type: &'static str,
    pub(crate) md5sum: &'static str,
    pub(crate) definition: &'static str,
    pub(crate) latched: bool,
    pub(crate) registered: AtomicBool,
    queue_capacity: usize,
    links: Mutex<Links>,
    published: AtomicU64,
    dropped_closed: AtomicU64,
}

impl PubTopic {
    pub(crate) fn new<M: RosMessage>(name: String, latched: bool, queue_capacity: usize) -> Self {
        Self {
            name,
            msg_type: M::TYPE,
            md5sum: M::MD5SUM,
            definition: M::DEFINITION,
            latched,
            registered: AtomicBool::new(false),
            queue_capacity,
            links: Mutex::new(Links::default()),
            published: AtomicU64::new(0),
            dropped_closed: AtomicU64::new(0),
        }
    }

    /// Fans a frame out to every connection; never blocks on a socket.
    pub(crate) fn publish_frame(&self, frame: Frame) {
        self.published.fetch_add(1, Ordering::Relaxed);
        let mut links = lock(&self.links);
        for conn in &links.conns {
            conn.queue.push(Arc::clone(&frame));
        }
        if self.latched {
            links.latest = Some(frame);
        }
    }

    /// The connections now (for getBusInfo / getBusStats).
    pub(crate) fn connections(&self) -> Vec<Arc<PubConn>> {
        lock(&self.links).conns.clone()
    }

    pub(crate) fn stats(&self) -> PublisherStats {
        let links = lock(&self.links);
        let dropped_live: u64 = links.conns.iter().map(|c| c.queue.stats().dropped).sum();
        PublisherStats {
            published: self.published.load(Ordering::Relaxed),
            connections: links.conns.len(),
            dropped: dropped_live + self.dropped_closed.load(Ordering::Relaxed),
        }
    }

    /// The reply header for an accepted subscriber.
    pub(crate) fn reply_header(&self, caller_id: &str) -> Header {
        Header::new([
            ("callerid", caller_id),
            ("latching", if self.latched { "1" } else { "0" }),
            ("md5sum", self.md5sum),
            ("message_definition", self.definition),
            ("topic", self.name.as_str()),
            ("type", self.msg_type),
        ])
    }

    /// Registers an accepted connection (queueing the latched frame first) and runs its
    /// writer loop on the calling thread until the subscriber goes away or `stop` is set.
    pub(crate) fn serve(
        &self,
        id: u32,
        subscriber: String,
        stream: TcpStream,
        stop: &AtomicBool,
    ) -> std::io::Result<()> {
        let peer = stream
            .peer_addr()
            .map(|a| a.to_string())
            .unwrap_or_default();
        stream.set_write_timeout(Some(WRITE_TIMEOUT))?;
        let conn = Arc::new(PubConn {
            id,
            subscriber,
            peer,
            queue: DropOldest::new(self.queue_capacity),
            bytes_sent: AtomicU64::new(0),
            msgs_sent: AtomicU64::new(0),
            connected: AtomicBool::new(true),
            stream: stream.try_clone()?,
        });
        {
            let mut links = lock(&self.links);
            if let Some(latest) = &links.latest {
                conn.queue.push(Arc::clone(latest));
            }
            links.conns.push(Arc::clone(&conn));
        }
        let result = write_loop(&conn, &stream, stop);
        conn.connected.store(false, Ordering::Relaxed);
        let _ = conn.stream.shutdown(std::net::Shutdown::Both);
        let mut links = lock(&self.links);
        links.conns.retain(|c| c.id != conn.id);
        self.dropped_closed
            .fetch_add(conn.queue.stats().dropped, Ordering::Relaxed);
        result
    }

    pub(crate) fn connection_count(&self) -> usize {
        lock(&self.links).conns.len()
    }

    /// Closes every connection (shutdown).
    pub(crate) fn close_all(&self) {
        for conn in lock(&self.links).conns.iter() {
            conn.queue.close();
            let _ = conn.stream.shutdown(std::net::Shutdown::Both);
        }
    }
}

fn write_loop(conn: &PubConn, mut stream: &TcpStream, stop: &AtomicBool) -> std::io::Result<()> {
    while !stop.load(Ordering::Relaxed) && !conn.queue.is_closed() {
        let Some(frame) = conn.queue.pop_timeout(Duration::from_millis(200)) else {
            // Idle (e.g. a latched topic published once): notice subscribers that left, so
            // their slots free up without waiting for the next write to fail.
            if peer_closed(stream) {
                return Ok(());
            }
            continue;
        };
        stream.write_all(&frame)?;
        conn.bytes_sent
            .fetch_add(frame.len() as u64, Ordering::Relaxed);
        conn.msgs_sent.fetch_add(1, Ordering::Relaxed);
    }
    Ok(())
}

/// Whether the subscriber closed its end. Subscribers send nothing after their header, so a
/// zero-length peek means EOF; pending bytes (never expected) are left alone.
fn peer_closed(stream: &TcpStream) -> bool {
    if stream.set_nonblocking(true).is_err() {
        return true;
    }
    let mut byte = [0u8; 1];
    let closed = match stream.peek(&mut byte) {
        Ok(0) => true,
        Ok(_) => false,
        Err(e) => e.kind() != std::io::ErrorKind::WouldBlock,
    };
    let _ = stream.set_nonblocking(false);
    closed
}

/// Checks a subscriber's connection header against our topic (roscpp `validateHeader`,
/// rospy tcpros_pubsub): required fields present, `md5sum` ours or `*`, `type` ours or `*`.
/// `Err` carries the text of the `error=` reply.
pub fn check_subscriber_header(
    header: &Header,
    topic: &str,
    msg_type: &str,
    md5sum: &str,
) -> Result<(), String> {
    let (Some(caller), Some(their_topic), Some(their_md5)) = (
        header.get("callerid"),
        header.get("topic"),
        header.get("md5sum"),
    ) else {
        return Err(
            "Header from subscriber did not have the required elements: md5sum, topic, callerid"
                .into(),
        );
    };
    if their_topic != topic {
        return Err(format!(
            "Client [{caller}] wants topic [{their_topic}], not published here"
        ));
    }
    let their_type = header.get("type").unwrap_or("*");
    let type_ok = their_type == "*" || their_type == msg_type;
    let md5_ok = their_md5 == "*" || their_md5 == md5sum || md5sum == "*";
    if !type_ok || !md5_ok {
        return Err(format!(
            "Client [{caller}] wants topic [{topic}] to have datatype/md5sum [{their_type}/{their_md5}], \
             but our version has [{msg_type}/{md5sum}] Dropping connection."
        ));
    }
    Ok(())
}

/// Counters of one publisher.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublisherStats {
    /// Messages passed to `publish`.
    pub published: u64,
    /// Subscriber connections now.
    pub connections: usize,
    /// Frames dropped because a subscriber fell behind (all connections, ever).
    pub dropped: u64,
}

/// A handle for publishing `M` on one topic. Cheap to clone; `publish` never blocks.
pub struct Publisher<M: RosMessage> {
    pub(crate) topic: Arc<PubTopic>,
    pub(crate) _type: PhantomData<fn(M)>,
}

impl<M: RosMessage> std::fmt::Debug for Publisher<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Publisher<{}>({})", M::TYPE, self.topic.name)
    }
}

impl<M: RosMessage> Clone for Publisher<M> {
    fn clone(&self) -> Self {
        Self {
            topic: Arc::clone(&self.topic),
            _type: PhantomData,
        }
    }
}

impl<M: RosMessage> Publisher<M> {
    /// Serialises `message` once and queues it to every subscriber (and keeps it as the
    /// latched message when latched). Allocates one frame; never blocks on the network.
    pub fn publish(&self, message: &M) {
        let len = message.wire_len();
        let mut frame = Vec::with_capacity(4 + len);
        frame.extend_from_slice(&(len as u32).to_le_bytes());
        message.write(&mut frame);
        self.topic.publish_frame(Arc::new(frame));
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic.name
    }

    /// Subscriber connections now.
    pub fn subscriber_count(&self) -> usize {
        self.topic.connection_count()
    }

    /// Published / dropped counters.
    pub fn stats(&self) -> PublisherStats {
        self.topic.stats()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sub_header(md5: &str, ty: &str) -> Header {
        Header::new([
            ("callerid", "/probe"),
            ("topic", "/chatter"),
            ("md5sum", md5),
            ("type", ty),
        ])
    }

    const MD5: &str = "992ce8a1687cec8c8bd883ec73ca41d1";

    #[test]
    fn accepts_exact_and_star_subscribers() {
        assert!(
            check_subscriber_header(
                &sub_header(MD5, "std_msgs/String"),
                "/chatter",
                "std_msgs/String",
                MD5
            )
            .is_ok()
        );
        assert!(
            check_subscriber_header(&sub_header("*", "*"), "/chatter", "std_msgs/String", MD5)
                .is_ok()
        );
    }

    #[test]
    fn refuses_wrong_md5_with_rospys_text() {
        let err = check_subscriber_header(
            &sub_header("0123", "std_msgs/String"),
            "/chatter",
            "std_msgs/String",
            MD5,
        )
        .unwrap_err();
        assert_eq!(
            err,
            format!(
                "Client [/probe] wants topic [/chatter] to have datatype/md5sum [std_msgs/String/0123], \
                 but our version has [std_msgs/String/{MD5}] Dropping connection."
            )
        );
    }

    #[test]
    fn refuses_incomplete_headers() {
        let h = Header::new([("callerid", "/probe"), ("topic", "/chatter")]);
        assert!(
            check_subscriber_header(&h, "/chatter", "std_msgs/String", MD5)
                .unwrap_err()
                .contains("required")
        );
    }
}
