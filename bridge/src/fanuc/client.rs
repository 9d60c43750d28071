//! [`FanucClient`]: the thin std-socket transport over [`MotionLink`] and [`StateLink`], one
//! thread per connection (plus a reader per motion connection).
//!
//! The control loop talks to it without blocking: [`FanucClient::command`] drops the newest
//! setpoint into a single-slot mailbox (a newer one replaces it) and wakes the motion thread;
//! [`FanucClient::state`] and [`FanucClient::health`] copy the latest values out. Each call
//! holds a mutex only for a copy of a small `Copy` value and never allocates.
//!
//! Both connections reconnect forever with a bounded exponential backoff
//! ([`FanucClientConfig::backoff_min`] doubling up to [`FanucClientConfig::backoff_max`]); the
//! backoff restarts from the minimum only after a connection that lasted at least a second.
//!
//! [`FanucClient::drop_connections`] closes both sockets from this side and holds reconnection
//! off for a while: the commissioning drill of a cable pull against a real controller.

use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use serocs_control::motion::JointVector;
use serocs_control::telemetry::LinkFaultKind;

use crate::log_limit::Throttles;
use crate::rt::stats::Histogram;
use crate::sync::lock;

use super::codec::{ByteOrder, DecodeError, MAX_PACKET, encode};
use super::health::{LinkError, LinkHealth, Port};
use super::message::{Body, Message};
use super::motion_link::{JointCommand, MotionLink, MotionLinkConfig};
use super::state_link::{RobotStateSample, StateLink};
use super::stream::StreamDecoder;

/// Settings of the client.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FanucClientConfig {
    /// The motion port (`ros_relay`, 11000 on a controller).
    pub motion_addr: SocketAddr,
    /// The state port (`ros_state`, 11002 on a controller).
    pub state_addr: SocketAddr,
    /// Byte order on the wire (FANUC: big-endian).
    pub byte_order: ByteOrder,
    /// Streaming settings (ack timeout, J2/J3 coupling, limits, field defaults).
    pub motion: MotionLinkConfig,
    /// Longest silence tolerated on the state connection before it is reconnected.
    pub state_timeout: Duration,
    /// Timeout of one connect attempt.
    pub connect_timeout: Duration,
    /// First reconnect delay.
    pub backoff_min: Duration,
    /// Largest reconnect delay.
    pub backoff_max: Duration,
}

impl FanucClientConfig {
    /// Defaults for a controller at `motion_addr` / `state_addr`: big-endian, J23 factor 1,
    /// LR Mate 200iD/7L limits, 2 s ack timeout, 1 s state timeout, backoff 50 ms … 1 s.
    pub fn new(motion_addr: SocketAddr, state_addr: SocketAddr) -> Self {
        Self {
            motion_addr,
            state_addr,
            byte_order: ByteOrder::BigEndian,
            motion: MotionLinkConfig::default(),
            state_timeout: Duration::from_secs(1),
            connect_timeout: Duration::from_secs(1),
            backoff_min: Duration::from_millis(50),
            backoff_max: Duration::from_secs(1),
        }
    }

    /// Defaults for a KAREL controller at `ip` on its standard ports 11000 and 11002.
    pub fn for_controller(ip: std::net::IpAddr) -> Self {
        Self::new(SocketAddr::new(ip, 11000), SocketAddr::new(ip, 11002))
    }
}

/// What wakes the motion thread.
enum Event {
    /// A setpoint, a stop, a fault clear or shutdown was requested.
    Wake,
    /// A message from the reader of connection `generation`.
    Message(u64, Message),
    /// Undecodable bytes on connection `generation`.
    Decode(u64, DecodeError),
    /// Connection `generation` closed or failed.
    Closed(u64, io::ErrorKind),
}

#[derive(Default)]
struct Shared {
    /// The newest setpoint, when it was handed over, and the arrival of the state it was the
    /// first answer to (for [`FanucClient::state_to_wire`]).
    mailbox: Mutex<Option<(JointCommand, Instant, Option<Instant>)>>,
    /// A resync: clear the fault, then the hold point (joints, id) handed over at the instant.
    resync: Mutex<Option<(JointVector, u64, Instant)>>,
    /// One log line per fault kind per second, from the I/O threads.
    fault_log: Mutex<FaultLog>,
    replaced_in_mailbox: AtomicU64,
    dropped_before_connect: AtomicU64,
    stop: AtomicBool,
    clear_fault: AtomicBool,
    shutdown: AtomicBool,
    /// Bumped by [`FanucClient::drop_connections`]; a connection of an older count closes.
    drops: AtomicU64,
    /// No reconnection before this (set with `drops`).
    reconnect_after: Mutex<Option<Instant>>,
    /// The motion link's health and when its last error was recorded.
    motion_health: Mutex<(LinkHealth, Option<Instant>)>,
    state: Mutex<StateShared>,
    /// Bumped for every new state sample (not for age updates of the same one).
    state_seq: AtomicU64,
    /// The thread to unpark on a new state sample (the control thread).
    state_waker: Mutex<Option<thread::Thread>>,
    /// State arrival → its first setpoint written to the motion socket.
    state_to_wire: Mutex<Histogram>,
}

#[derive(Default)]
struct StateShared {
    sample: Option<RobotStateSample>,
    connected: bool,
    last_error: Option<(LinkError, Instant)>,
    counts: (u64, u64, u64, u64),
}

/// Logs each link error once, with its reason, at most one line per kind per second (a
/// controller refusing every point at the control rate must not flood the log or `/rosout`).
/// Called from the client's I/O threads only, never from the control loop.
struct FaultLog {
    throttles: Throttles<{ LinkFaultKind::COUNT }>,
    /// The last error logged per port (the same error, seen again, is not new).
    last: [Option<LinkError>; 2],
}

impl Default for FaultLog {
    fn default() -> Self {
        Self {
            throttles: Throttles::new(crate::log_limit::DEFAULT_INTERVAL),
            last: [None; 2],
        }
    }
}

impl FaultLog {
    /// Logs `error` on `port` unless it is the one already logged; `latched` says whether the
    /// link latched it (the robot holds) or only retries.
    fn note(&mut self, port: Port, error: Option<LinkError>, latched: bool) {
        let slot = &mut self.last[port as usize];
        if error == *slot {
            return;
        }
        *slot = error;
        let Some(e) = error else { return };
        let kind = e.kind();
        if let Some(held_back) = self.throttles.check(kind.index(), Instant::now()) {
            if latched {
                tracing::warn!(
                    held_back,
                    "FANUC link fault ({}): {e}; the robot holds until the session resynchronises",
                    kind.name()
                );
            } else {
                tracing::warn!(held_back, "FANUC link ({}): {e}; retrying", kind.name());
            }
        }
    }
}

/// The FANUC simple_message client. See the [module documentation](self).
pub struct FanucClient {
    shared: Arc<Shared>,
    wake: SyncSender<Event>,
    motion_thread: Option<JoinHandle<()>>,
    state_thread: Option<JoinHandle<()>>,
}

impl FanucClient {
    /// Starts the client's threads; they connect (and keep reconnecting) in the background.
    pub fn connect(config: FanucClientConfig) -> FanucClient {
        let shared = Arc::new(Shared::default());
        // Bounded: the reader blocks when the motion thread lags, and wakes are dropped
        // when one is already queued.
        let (tx, rx) = mpsc::sync_channel(32);
        let motion_thread = {
            let shared = Arc::clone(&shared);
            let tx = tx.clone();
            thread::Builder::new()
                .name("fanuc-motion".into())
                .spawn(move || motion_thread(config, shared, tx, rx))
                .expect("spawn the FANUC motion thread")
        };
        let state_thread = {
            let shared = Arc::clone(&shared);
            thread::Builder::new()
                .name("fanuc-state".into())
                .spawn(move || state_thread(config, shared))
                .expect("spawn the FANUC state thread")
        };
        FanucClient {
            shared,
            wake: tx,
            motion_thread: Some(motion_thread),
            state_thread: Some(state_thread),
        }
    }

    /// Hands over the newest joint setpoint. Never blocks on the network: it replaces an
    /// unsent setpoint and returns.
    pub fn command(&self, command: JointCommand) {
        self.hand_over(command, None);
    }

    /// Like [`command`](Self::command), for the first setpoint computed from the state that
    /// arrived at `state_stamp` ([`RobotStateSample::stamp`]): the motion thread then records
    /// how long that state took to become a setpoint on the wire ([`state_to_wire`](Self::state_to_wire)).
    pub fn command_for_state(&self, command: JointCommand, state_stamp: Instant) {
        self.hand_over(command, Some(state_stamp));
    }

    fn hand_over(&self, command: JointCommand, origin: Option<Instant>) {
        let mut mailbox = lock(&self.shared.mailbox);
        let old = mailbox.take();
        // A replaced setpoint's state is still unanswered on the wire: the newer setpoint
        // answers it.
        let origin = origin.or(old.and_then(|(_, _, o)| o));
        *mailbox = Some((command, Instant::now(), origin));
        drop(mailbox);
        if old.is_some() {
            self.shared
                .replaced_in_mailbox
                .fetch_add(1, Ordering::Relaxed);
        }
        self.wake();
    }

    /// Counts the state samples received so far: a changed value means a new sample. Lock-free,
    /// for polling between ticks.
    pub fn state_seq(&self) -> u64 {
        self.shared.state_seq.load(Ordering::Acquire)
    }

    /// Unparks `thread` whenever a new state sample arrives, so a control thread waiting in
    /// [`Ticker::wait_next_or`](crate::rt::Ticker::wait_next_or) runs its tick at once.
    pub fn wake_on_state(&self, thread: thread::Thread) {
        *lock(&self.shared.state_waker) = Some(thread);
    }

    /// The distribution of "state in → command out": from a state sample's arrival to the
    /// moment the first setpoint computed from it ([`command_for_state`](Self::command_for_state))
    /// was written to the motion socket. Includes waiting for the previous point's ack.
    pub fn state_to_wire(&self) -> Histogram {
        lock(&self.shared.state_to_wire).clone()
    }

    /// The latest robot state with its age now, `None` before the first.
    pub fn state(&self) -> Option<RobotStateSample> {
        let s = lock(&self.shared.state).sample;
        s.map(|mut s| {
            s.age = s.stamp.elapsed();
            s
        })
    }

    /// The link health now.
    pub fn health(&self) -> LinkHealth {
        let (mut h, motion_error_at) = *lock(&self.shared.motion_health);
        let st = lock(&self.shared.state);
        h.state_connected = st.connected;
        h.state_age = st.sample.map(|s| s.stamp.elapsed());
        let (messages, statuses, decode_errors, connects) = st.counts;
        h.counters.state_messages = messages;
        h.counters.status_messages = statuses;
        h.counters.decode_errors += decode_errors;
        h.counters.state_connects = connects;
        h.counters.setpoints_replaced += self.shared.replaced_in_mailbox.load(Ordering::Relaxed);
        h.counters.setpoints_dropped += self.shared.dropped_before_connect.load(Ordering::Relaxed);
        // The newest error of either connection.
        if let Some((e, at)) = st.last_error
            && motion_error_at.is_none_or(|m| at >= m)
        {
            h.last_error = Some(e);
        }
        h
    }

    /// Stops the arm (STOP_TRAJECTORY) and discards the unsent setpoint; streaming resumes with
    /// the next [`command`](Self::command).
    pub fn stop(&self) {
        lock(&self.shared.mailbox).take();
        self.shared.stop.store(true, Ordering::Release);
        self.wake();
    }

    /// The session's resync after a fault: clears the latched fault and streams one point at
    /// `q` (the measured joints) with zero velocity; its acknowledgement by the controller is
    /// reported as [`LinkHealth::hold_acked`] = `id`. Replaces an unsent setpoint. Never
    /// blocks.
    pub fn resync(&self, q: JointVector, id: u64) {
        lock(&self.shared.mailbox).take();
        *lock(&self.shared.resync) = Some((q, id, Instant::now()));
        self.wake();
    }

    /// Clears the latched fault (see [`LinkHealth::fault`]) so setpoints are streamed again.
    pub fn clear_fault(&self) {
        self.shared.clear_fault.store(true, Ordering::Release);
        self.wake();
    }

    /// Closes both connections from this side now, as a cable pull would, and does not
    /// reconnect for `hold_off`; then the usual reconnection (with its backoff) resumes. The
    /// control loop sees the link lost and the state go stale. Never blocks.
    pub fn drop_connections(&self, hold_off: Duration) {
        *lock(&self.shared.reconnect_after) = Some(Instant::now() + hold_off);
        self.shared.drops.fetch_add(1, Ordering::AcqRel);
        self.wake();
    }

    /// Sends STOP_TRAJECTORY if connected, closes both connections and joins the threads.
    pub fn shutdown(mut self) {
        self.close();
    }

    fn close(&mut self) {
        self.shared.shutdown.store(true, Ordering::Release);
        self.wake();
        for t in [self.motion_thread.take(), self.state_thread.take()]
            .into_iter()
            .flatten()
        {
            let _ = t.join();
        }
    }

    fn wake(&self) {
        match self.wake.try_send(Event::Wake) {
            Ok(()) | Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {}
        }
    }
}

impl Drop for FanucClient {
    fn drop(&mut self) {
        self.close();
    }
}

/// Sleeps up to `total`, waking early on shutdown.
fn nap(shared: &Shared, total: Duration) {
    let end = Instant::now() + total;
    while !shared.shutdown.load(Ordering::Acquire) {
        let now = Instant::now();
        if now >= end {
            return;
        }
        thread::sleep((end - now).min(Duration::from_millis(10)));
    }
}

/// Waits out a hold-off set by [`FanucClient::drop_connections`].
fn hold_off(shared: &Shared) {
    let until = *lock(&shared.reconnect_after);
    if let Some(until) = until {
        nap(shared, until.saturating_duration_since(Instant::now()));
    }
}

/// Whether [`FanucClient::drop_connections`] was called since `seen` was read.
fn dropped_since(shared: &Shared, seen: u64) -> bool {
    shared.drops.load(Ordering::Acquire) != seen
}

fn connect(addr: SocketAddr, timeout: Duration) -> io::Result<TcpStream> {
    let stream = TcpStream::connect_timeout(&addr, timeout)?;
    // Connecting to a local port nobody listens on can connect the socket to itself (TCP
    // simultaneous open when the kernel picks the same port as the source): not a controller.
    if stream.local_addr()? == stream.peer_addr()? {
        return Err(io::ErrorKind::ConnectionRefused.into());
    }
    stream.set_nodelay(true)?;
    Ok(stream)
}

fn motion_thread(
    config: FanucClientConfig,
    shared: Arc<Shared>,
    tx: SyncSender<Event>,
    rx: Receiver<Event>,
) {
    let mut link = MotionLink::new(config.motion);
    let mut backoff = config.backoff_min;
    let mut generation = 0u64;
    let mut out = [0u8; MAX_PACKET];
    let mut error_at: Option<Instant> = None;
    let publish = |link: &MotionLink, error_at: Option<Instant>| {
        let mut guard = lock(&shared.motion_health);
        guard.0 = LinkHealth {
            motion_connected: link.is_connected(),
            point_in_flight: link.point_in_flight(),
            fault: link.fault(),
            last_error: link.last_error(),
            hold_acked: link.hold_acked(),
            counters: link.counters(),
            ..LinkHealth::default()
        };
        guard.1 = error_at;
        drop(guard);
        // The connection serocs closes itself on shutdown is not a fault to report.
        if !shared.shutdown.load(Ordering::Acquire) {
            let mut log = lock(&shared.fault_log);
            match link.fault() {
                Some(f) => log.note(Port::Motion, Some(f), true),
                None => log.note(
                    Port::Motion,
                    link.last_error().filter(|_| !link.is_connected()),
                    false,
                ),
            }
        }
    };
    while !shared.shutdown.load(Ordering::Acquire) {
        hold_off(&shared);
        let drops = shared.drops.load(Ordering::Acquire);
        let stream = match connect(config.motion_addr, config.connect_timeout) {
            Ok(s) => s,
            Err(e) => {
                link.on_connect_failed(LinkError::ConnectFailed {
                    port: Port::Motion,
                    kind: e.kind(),
                });
                error_at = Some(Instant::now());
                publish(&link, error_at);
                nap(&shared, backoff);
                backoff = (backoff * 2).min(config.backoff_max);
                continue;
            }
        };
        let connected_at = Instant::now();
        generation += 1;
        let reader = match stream.try_clone() {
            Ok(r) => r,
            Err(_) => continue,
        };
        // Wakes and events of earlier connections are stale: drop them before the new reader
        // starts (a wake is not lost: the mailbox is read on the first pass anyway).
        while rx.try_recv().is_ok() {}
        let reader_tx = tx.clone();
        let order = config.byte_order;
        let reader_thread = thread::Builder::new()
            .name("fanuc-motion-rx".into())
            .spawn(move || read_motion(reader, order, generation, reader_tx))
            .expect("spawn the FANUC motion reader");
        link.on_connected(Instant::now());
        let closed = run_connection(
            &config,
            &shared,
            &mut link,
            (&stream, connected_at, generation, drops),
            &rx,
            &mut out,
            &publish,
            &mut error_at,
        );
        let _ = stream.shutdown(Shutdown::Both);
        // The reader may be blocked handing over an event: drain until it has ended.
        while !reader_thread.is_finished() {
            while rx.try_recv().is_ok() {}
            thread::sleep(Duration::from_millis(1));
        }
        let _ = reader_thread.join();
        let now = Instant::now();
        let before = link.last_error();
        link.on_disconnected(
            now,
            LinkError::Disconnected {
                port: Port::Motion,
                kind: closed,
            },
        );
        if link.last_error() != before {
            error_at = Some(now);
        }
        publish(&link, error_at);
        backoff = pause_after(&shared, &config, connected_at, backoff);
    }
}

/// Waits before reconnecting. A connection that lived less than [`HEALTHY`] (a peer that
/// accepts and then sends garbage or closes) keeps growing the backoff, so such a peer is not
/// hammered; after a healthy one the backoff starts again from the minimum.
fn pause_after(
    shared: &Shared,
    config: &FanucClientConfig,
    connected_at: Instant,
    backoff: Duration,
) -> Duration {
    let backoff = if connected_at.elapsed() >= HEALTHY {
        config.backoff_min
    } else {
        backoff
    };
    nap(shared, backoff);
    (backoff * 2).min(config.backoff_max)
}

/// How long a connection must last to count as healthy for the backoff.
const HEALTHY: Duration = Duration::from_secs(1);

/// Serves one motion connection until it closes, a fault drops it, or shutdown. Returns the
/// reason it closed.
#[allow(clippy::too_many_arguments)]
fn run_connection(
    config: &FanucClientConfig,
    shared: &Shared,
    link: &mut MotionLink,
    (mut stream, connected_at, generation, drops): (&TcpStream, Instant, u64, u64),
    rx: &Receiver<Event>,
    out: &mut [u8; MAX_PACKET],
    publish: &dyn Fn(&MotionLink, Option<Instant>),
    error_at: &mut Option<Instant>,
) -> io::ErrorKind {
    // The arrival of the state whose first setpoint is in the link, not yet on the wire.
    let mut origin: Option<Instant> = None;
    loop {
        let now = Instant::now();
        if shared.clear_fault.swap(false, Ordering::AcqRel) {
            link.clear_fault();
        }
        if let Some((q, id, stamp)) = lock(&shared.resync).take() {
            if stamp >= connected_at {
                link.set_hold_point(stamp, q, id);
            } else {
                // Asked for before this connection existed: the session sees the new fault
                // (the drop in between) and resynchronises again.
                shared
                    .dropped_before_connect
                    .fetch_add(1, Ordering::Relaxed);
            }
        }
        if let Some((command, stamp, from_state)) = lock(&shared.mailbox).take() {
            if stamp >= connected_at {
                link.set_command(stamp, command);
                origin = from_state.or(origin);
            } else {
                // Handed over before this connection existed: never replayed.
                shared
                    .dropped_before_connect
                    .fetch_add(1, Ordering::Relaxed);
            }
        }
        let shutting_down = shared.shutdown.load(Ordering::Acquire);
        if shared.stop.swap(false, Ordering::AcqRel) || shutting_down {
            link.request_stop();
        }
        link.handle_timeout(now);
        let before = link.last_error();
        while let Some(msg) = link.poll_transmit(now) {
            let n = encode(&msg, config.byte_order, out).expect("MAX_PACKET holds every message");
            if let Err(e) = stream.write_all(&out[..n]) {
                publish(link, *error_at);
                return e.kind();
            }
            if let Body::JointTrajPt(p) = msg.body
                && p.sequence >= 0
                && let Some(o) = origin.take()
            {
                lock(&shared.state_to_wire).record(Instant::now().duration_since(o).as_secs_f64());
            }
        }
        if link.last_error() != before {
            *error_at = Some(now);
        }
        publish(link, *error_at);
        if shutting_down {
            return io::ErrorKind::Interrupted;
        }
        if link.wants_disconnect() || dropped_since(shared, drops) {
            return io::ErrorKind::ConnectionAborted;
        }
        let wait = link
            .poll_timeout()
            .map_or(Duration::from_millis(100), |t| {
                t.saturating_duration_since(now)
            })
            .min(Duration::from_millis(100));
        let event = match rx.recv_timeout(wait) {
            Ok(e) => e,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return io::ErrorKind::BrokenPipe,
        };
        let before = link.last_error();
        let now = Instant::now();
        match event {
            Event::Wake => {}
            Event::Message(g, msg) if g == generation => link.on_message(now, &msg),
            Event::Decode(g, e) if g == generation => link.on_decode_error(e),
            Event::Closed(g, kind) if g == generation => return kind,
            _ => {}
        }
        if link.last_error() != before {
            *error_at = Some(now);
        }
    }
}

/// The reader of one motion connection: decodes and forwards until the socket closes.
fn read_motion(mut stream: TcpStream, order: ByteOrder, generation: u64, tx: SyncSender<Event>) {
    let mut decoder = StreamDecoder::new(order);
    loop {
        let n = match stream.read(decoder.space()) {
            Ok(0) => {
                let _ = tx.send(Event::Closed(generation, io::ErrorKind::UnexpectedEof));
                return;
            }
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => {
                let _ = tx.send(Event::Closed(generation, e.kind()));
                return;
            }
        };
        decoder.filled(n);
        while let Some(result) = decoder.next_message() {
            let event = match result {
                Ok(msg) => Event::Message(generation, msg),
                Err(e) => Event::Decode(generation, e),
            };
            let failed = matches!(event, Event::Decode(..));
            if tx.send(event).is_err() || failed {
                return;
            }
        }
    }
}

fn state_thread(config: FanucClientConfig, shared: Arc<Shared>) {
    let mut link = StateLink::new(config.motion.conversion, config.state_timeout);
    let mut decoder = StreamDecoder::new(config.byte_order);
    let mut backoff = config.backoff_min;
    let publish = |link: &StateLink| {
        let now = Instant::now();
        let mut st = lock(&shared.state);
        if let Some(s) = link.sample(now) {
            let new = st.sample.is_none_or(|old| old.stamp != s.stamp);
            st.sample = Some(s);
            if new {
                shared.state_seq.fetch_add(1, Ordering::AcqRel);
                if let Some(t) = &*lock(&shared.state_waker) {
                    t.unpark();
                }
            }
        }
        st.connected = link.is_connected();
        if let Some(e) = link.last_error()
            && st.last_error.map(|(old, _)| old) != Some(e)
        {
            st.last_error = Some((e, now));
        }
        if !shared.shutdown.load(Ordering::Acquire) {
            lock(&shared.fault_log).note(
                Port::State,
                link.last_error()
                    .filter(|_| !link.is_connected() || link.wants_disconnect()),
                false,
            );
        }
        st.counts = link.counts();
    };
    while !shared.shutdown.load(Ordering::Acquire) {
        hold_off(&shared);
        let drops = shared.drops.load(Ordering::Acquire);
        let mut stream = match connect(config.state_addr, config.connect_timeout) {
            Ok(s) => s,
            Err(e) => {
                link.on_connect_failed(LinkError::ConnectFailed {
                    port: Port::State,
                    kind: e.kind(),
                });
                publish(&link);
                nap(&shared, backoff);
                backoff = (backoff * 2).min(config.backoff_max);
                continue;
            }
        };
        let connected_at = Instant::now();
        // Short reads so silence and shutdown are noticed without a second thread.
        let _ = stream.set_read_timeout(Some(Duration::from_millis(50)));
        decoder.reset();
        link.on_connected(Instant::now());
        publish(&link);
        let closed = loop {
            if shared.shutdown.load(Ordering::Acquire) {
                break io::ErrorKind::Interrupted;
            }
            if dropped_since(&shared, drops) {
                break io::ErrorKind::ConnectionAborted;
            }
            match stream.read(decoder.space()) {
                Ok(0) => break io::ErrorKind::UnexpectedEof,
                Ok(n) => {
                    decoder.filled(n);
                    let now = Instant::now();
                    while let Some(result) = decoder.next_message() {
                        match result {
                            Ok(msg) => link.on_message(now, &msg),
                            Err(e) => link.on_decode_error(e),
                        }
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock
                            | io::ErrorKind::TimedOut
                            | io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => break e.kind(),
            }
            link.handle_timeout(Instant::now());
            publish(&link);
            if link.wants_disconnect() {
                break io::ErrorKind::ConnectionAborted;
            }
        };
        let _ = stream.shutdown(Shutdown::Both);
        link.on_disconnected(LinkError::Disconnected {
            port: Port::State,
            kind: closed,
        });
        publish(&link);
        backoff = pause_after(&shared, &config, connected_at, backoff);
    }
}
