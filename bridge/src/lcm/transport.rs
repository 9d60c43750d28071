//! The UDP multicast transport over std/socket2 sockets, set up as liblcm's `lcm_udpm.c` does
//! on Linux: a send socket with `IP_MULTICAST_TTL` and `IP_MULTICAST_LOOP = 1`, and a receive
//! socket with `SO_REUSEADDR`, bound to the group's address and port, joined to the group on
//! `INADDR_ANY`, with an optional `SO_RCVBUF`.
//!
//! With TTL 0 nothing leaves the host, yet every local peer (liblcm, lcm-spy, lcm-logger) sees
//! the traffic. Messages of more than 65499 bytes (channel included) are fragmented.

use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::time::{Duration, Instant, SystemTime};

use socket2::{Domain, Protocol, Socket, Type};
use thiserror::Error;

use super::packet::{FrameError, MAX_DATAGRAM, Packet, SELF_TEST_CHANNEL, frame};
use super::reassembly::{Reassembler, ReassemblyLimits, ReassemblyStats};
use super::url::LcmUrl;

/// Why a publish failed.
#[derive(Debug, Error)]
pub enum PublishError {
    /// The channel or size breaks a protocol limit.
    #[error(transparent)]
    Frame(#[from] FrameError),
    /// The socket refused a datagram.
    #[error("sending LCM datagram: {0}")]
    Io(#[from] io::Error),
}

/// The sending half: one socket and one sequence counter shared by short and fragmented
/// messages, so all fragments of a message come from the same source address (receivers key
/// reassembly on it).
pub struct LcmSender {
    socket: UdpSocket,
    group: SocketAddrV4,
    seq: u32,
    scratch: Vec<u8>,
}

impl LcmSender {
    /// A send socket for `url` (TTL from the URL, multicast loopback on).
    pub fn new(url: &LcmUrl) -> io::Result<Self> {
        let socket = UdpSocket::bind(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0))?;
        socket.set_multicast_ttl_v4(u32::from(url.ttl))?;
        socket.set_multicast_loop_v4(true)?;
        Ok(Self {
            socket,
            group: url.group,
            seq: 0,
            scratch: Vec::with_capacity(MAX_DATAGRAM),
        })
    }

    /// Publishes one message (fingerprint and body) on `channel`. Returns the datagrams sent.
    /// Blocks only as long as the kernel takes to accept the datagrams.
    pub fn publish(&mut self, channel: &str, payload: &[u8]) -> Result<usize, PublishError> {
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let mut result = Ok(());
        let (socket, group) = (&self.socket, self.group);
        let n = frame(seq, channel, payload, &mut self.scratch, |d| {
            if result.is_ok() {
                result = socket.send_to(d, group).map(|_| ());
            }
        })?;
        result?;
        Ok(n)
    }

    /// Changes where datagrams go (the URL's group by default).
    pub fn set_destination(&mut self, to: SocketAddrV4) {
        self.group = to;
    }

    /// Where datagrams go.
    pub fn destination(&self) -> SocketAddrV4 {
        self.group
    }

    /// The local address datagrams come from (what receivers see as the sender).
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }
}

/// One received message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// Channel name.
    pub channel: String,
    /// The message bytes, fingerprint first.
    pub payload: Vec<u8>,
    /// The sender's address and port.
    pub sender: SocketAddr,
    /// The sender's sequence number.
    pub seq: u32,
    /// Wall-clock time the last datagram arrived (what lcm-logger records).
    pub received: SystemTime,
}

/// Counters of the receiving half.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReceiveStats {
    /// Datagrams read.
    pub datagrams: u64,
    /// Messages returned.
    pub messages: u64,
    /// Datagrams that did not parse (bad magic, truncated, bad channel, bad fragment header).
    pub malformed: u64,
    /// `LCM_SELF_TEST` messages skipped.
    pub self_test: u64,
    /// Reassembly's own counters.
    pub reassembly: ReassemblyStats,
}

/// The receiving half: a socket joined to the group and a bounded reassembly table.
pub struct LcmReceiver {
    socket: UdpSocket,
    buf: Vec<u8>,
    reassembler: Reassembler,
    stats: ReceiveStats,
}

impl LcmReceiver {
    /// A receive socket joined to `url`'s group, with the default reassembly limits.
    pub fn new(url: &LcmUrl) -> io::Result<Self> {
        Self::with_limits(url, ReassemblyLimits::default())
    }

    /// A receive socket with explicit reassembly limits.
    pub fn with_limits(url: &LcmUrl, limits: ReassemblyLimits) -> io::Result<Self> {
        let s = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
        s.set_reuse_address(true)?;
        if let Some(n) = url.recv_buf_size {
            s.set_recv_buffer_size(n)?;
        }
        s.bind(&SocketAddr::V4(url.group).into())?;
        s.join_multicast_v4(url.group.ip(), &Ipv4Addr::UNSPECIFIED)?;
        Ok(Self {
            socket: s.into(),
            buf: vec![0; MAX_DATAGRAM + 1],
            reassembler: Reassembler::new(limits),
            stats: ReceiveStats::default(),
        })
    }

    /// The kernel's receive buffer size (Linux reports twice what was asked).
    pub fn recv_buffer_size(&self) -> io::Result<usize> {
        socket2::SockRef::from(&self.socket).recv_buffer_size()
    }

    /// The counters.
    pub fn stats(&self) -> ReceiveStats {
        ReceiveStats {
            reassembly: self.reassembler.stats(),
            ..self.stats
        }
    }

    /// The next complete message, waiting at most `timeout`. `Ok(None)` on timeout. Malformed
    /// datagrams, the self-test channel and incomplete fragments are counted and skipped.
    pub fn recv_timeout(&mut self, timeout: Duration) -> io::Result<Option<Message>> {
        let deadline = Instant::now() + timeout;
        loop {
            let now = Instant::now();
            let left = deadline
                .saturating_duration_since(now)
                .max(Duration::from_micros(1));
            if now > deadline {
                return Ok(None);
            }
            self.socket.set_read_timeout(Some(left))?;
            let (n, sender) = match self.socket.recv_from(&mut self.buf) {
                Ok(x) => x,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            self.stats.datagrams += 1;
            if let Some(m) = self.accept(sender, n, Instant::now()) {
                self.stats.messages += 1;
                return Ok(Some(m));
            }
        }
    }

    fn accept(&mut self, sender: SocketAddr, n: usize, now: Instant) -> Option<Message> {
        let received = SystemTime::now();
        let (channel, payload, seq) = match Packet::parse(&self.buf[..n]) {
            Err(_) => {
                self.stats.malformed += 1;
                return None;
            }
            Ok(Packet::Short {
                seq,
                channel,
                payload,
            }) => (channel.to_string(), payload.to_vec(), seq),
            Ok(Packet::Fragment(f)) => {
                let m = self.reassembler.push(sender, &f, now)?;
                (m.channel, m.payload, m.seq)
            }
        };
        if channel == SELF_TEST_CHANNEL {
            self.stats.self_test += 1;
            return None;
        }
        Some(Message {
            channel,
            payload,
            sender,
            seq,
            received,
        })
    }
}

/// A sender and a receiver on one URL, like an `lcm_t`.
pub struct Lcm {
    /// Publishing half.
    pub sender: LcmSender,
    /// Receiving half.
    pub receiver: LcmReceiver,
}

impl Lcm {
    /// Both sockets for `url`.
    pub fn new(url: &LcmUrl) -> io::Result<Self> {
        Ok(Self {
            sender: LcmSender::new(url)?,
            receiver: LcmReceiver::new(url)?,
        })
    }

    /// See [`LcmSender::publish`].
    pub fn publish(&mut self, channel: &str, payload: &[u8]) -> Result<usize, PublishError> {
        self.sender.publish(channel, payload)
    }

    /// See [`LcmReceiver::recv_timeout`].
    pub fn recv_timeout(&mut self, timeout: Duration) -> io::Result<Option<Message>> {
        self.receiver.recv_timeout(timeout)
    }
}
