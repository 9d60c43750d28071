//! A simulated FANUC controller that behaves as the KAREL programs `ros_relay` (motion) and
//! `ros_state` (state) do, over real TCP sockets, with the arm moved by the shared joint
//! motion model ([`serocs_control::motion`]).
//!
//! Behaviour reproduced (see `docs/fanuc.md` for the list and the differences):
//! - one client per port; after a disconnect the next client is accepted;
//! - motion port: fixed 60-byte read shape (+8 bytes for JOINT_TRAJ_PT with `length ≥ 64`);
//!   acknowledge first (60-byte JOINT_POSITION, SERVICE_REPLY, SUCCESS, sequence echoed), then
//!   check the joint limits (FAILURE reply and disconnect when out of range), then wait for
//!   the motion's "ready" flag and latch the point; sequence −4 stops and is acknowledged,
//!   −1/−2/−3 (and other negatives) are ignored without a reply;
//! - state port: JOINT_POSITION topic every 24 ms, STATUS every 11th cycle; the socket is never
//!   read.
//!
//! The real driver moves at a fixed 20 % override; the simulator defaults to 100 %
//! ([`SimConfig::speed_override`]) because the closed loop needs the arm to follow setpoints
//! streamed at the control rate. Fault injection: [`SimController::set_e_stop`],
//! [`SimController::set_drives_powered`], [`SimController::drop_connections`],
//! [`SimController::set_ack_delay`], [`SimController::lose_acks`],
//! [`SimController::send_garbage`].

mod relay;
mod state;
mod world;

use std::io::{self, Write};
use std::net::{IpAddr, Ipv4Addr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use serocs_control::motion::{JointSample, JointVector, MotionLimits};

use super::codec::ByteOrder;
use super::health::Port;
use super::joints::JointConversion;
use super::message::{RobotStatus, WireJoints};

use crate::sync::lock;
use world::World;

/// Settings of the simulated controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Address to bind (default 127.0.0.1: the simulator is for this machine only).
    pub bind: IpAddr,
    /// Motion port (`ros_relay`): 11000 by default, 0 for an ephemeral port.
    pub motion_port: u16,
    /// State port (`ros_state`): 11002 by default, 0 for an ephemeral port.
    pub state_port: u16,
    /// Byte order on the wire (FANUC: big-endian).
    pub byte_order: ByteOrder,
    /// Joint limits the controller enforces (J_IN_RANGE) and moves within, URDF convention.
    pub limits: MotionLimits,
    /// Where the arm starts, rad.
    pub initial_positions: JointVector,
    /// Speed override, a fraction (the real driver: 0.2; default here 1.0).
    pub speed_override: f64,
    /// Blend zone fraction (0.5 ≈ the driver's CNT 50).
    pub blend_fraction: f64,
    /// J2/J3 coupling: the controller converts its wire joints with it (J23 factor 1 on the
    /// LR Mate 200iD/7L), as the PC side does.
    pub conversion: JointConversion,
    /// State loop period (`ros_state`: 24 ms).
    pub state_period: Duration,
    /// A STATUS is sent every this many state cycles (`ros_state`: 11).
    pub status_every: u32,
    /// Step of the motion model, s.
    pub model_step: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            motion_port: 11000,
            state_port: 11002,
            byte_order: ByteOrder::BigEndian,
            limits: MotionLimits::lrmate200id7l(),
            initial_positions: JointVector::zeros(),
            speed_override: 1.0,
            blend_fraction: 0.5,
            conversion: JointConversion::default(),
            state_period: Duration::from_millis(24),
            status_every: 11,
            model_step: 0.002,
        }
    }
}

impl SimConfig {
    /// The defaults on ephemeral loopback ports (for tests running in parallel).
    pub fn ephemeral() -> Self {
        Self {
            motion_port: 0,
            state_port: 0,
            ..Self::default()
        }
    }

    /// `ros_relay`'s range check (`J_IN_RANGE`) of a received point: the wire joints
    /// converted back to the URDF convention the way the controller side does it (f32 values,
    /// J3 + factor·J2), then checked against [`SimConfig::limits`]. `Ok` with the target, or
    /// the first joint out of range (index, value) — the point is then answered FAILURE.
    pub fn check_range(&self, joints: &WireJoints) -> Result<JointVector, (usize, f64)> {
        let q = self.conversion.from_wire(joints);
        match self.limits.first_violation(&q) {
            None => Ok(q),
            Some(v) => Err(v),
        }
    }
}

/// What the simulated controller has seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimCounters {
    /// Clients accepted on the motion port.
    pub motion_clients: u64,
    /// Clients accepted on the state port.
    pub state_clients: u64,
    /// Trajectory points (sequence ≥ 0) received.
    pub points: u64,
    /// Trajectory points latched into the motion.
    pub points_executed: u64,
    /// STOP_TRAJECTORY requests received.
    pub stops: u64,
    /// Points refused as out of range (FAILURE sent, then disconnect).
    pub failures: u64,
    /// Negative sequences other than −4 (ignored without a reply).
    pub ignored: u64,
    /// Packets whose `msg_type` was not JOINT_TRAJ_PT (read with the fixed shape anyway).
    pub foreign_packets: u64,
    /// Sequence of the last point received, −1 before any.
    pub last_sequence: i64,
}

struct SimShared {
    config: SimConfig,
    world: Mutex<World>,
    shutdown: AtomicBool,
    /// Bumped by [`SimController::drop_connections`]; sessions end when it changes.
    drops: AtomicU64,
    ack_delay_us: AtomicU64,
    acks_to_lose: AtomicU32,
    connections: [Mutex<Option<TcpStream>>; 2],
    counters: Mutex<SimCounters>,
}

impl SimShared {
    fn world(&self) -> MutexGuard<'_, World> {
        lock(&self.world)
    }

    fn counters(&self) -> MutexGuard<'_, SimCounters> {
        lock(&self.counters)
    }

    fn connection(&self, port: Port) -> MutexGuard<'_, Option<TcpStream>> {
        lock(&self.connections[port as usize])
    }

    fn stopping(&self) -> bool {
        self.shutdown.load(Ordering::Acquire)
    }
}

/// A running simulated controller. Dropping it (or [`shutdown`](Self::shutdown)) closes
/// its sockets and joins its threads.
pub struct SimController {
    shared: Arc<SimShared>,
    motion_addr: SocketAddr,
    state_addr: SocketAddr,
    threads: Vec<JoinHandle<()>>,
}

impl SimController {
    /// Binds both ports and starts serving.
    pub fn spawn(config: SimConfig) -> io::Result<Self> {
        let motion = TcpListener::bind(SocketAddr::new(config.bind, config.motion_port))?;
        let state = TcpListener::bind(SocketAddr::new(config.bind, config.state_port))?;
        let motion_addr = motion.local_addr()?;
        let state_addr = state.local_addr()?;
        let shared = Arc::new(SimShared {
            config,
            world: Mutex::new(World::new(&config, Instant::now())),
            shutdown: AtomicBool::new(false),
            drops: AtomicU64::new(0),
            ack_delay_us: AtomicU64::new(0),
            acks_to_lose: AtomicU32::new(0),
            connections: [Mutex::new(None), Mutex::new(None)],
            counters: Mutex::new(SimCounters {
                last_sequence: -1,
                ..SimCounters::default()
            }),
        });
        let threads = vec![
            {
                let shared = Arc::clone(&shared);
                thread::Builder::new()
                    .name("sim-ros-relay".into())
                    .spawn(move || relay::serve(motion, shared))?
            },
            {
                let shared = Arc::clone(&shared);
                thread::Builder::new()
                    .name("sim-ros-state".into())
                    .spawn(move || state::serve(state, shared))?
            },
        ];
        Ok(Self {
            shared,
            motion_addr,
            state_addr,
            threads,
        })
    }

    /// The bound motion address.
    pub fn motion_addr(&self) -> SocketAddr {
        self.motion_addr
    }

    /// The bound state address.
    pub fn state_addr(&self) -> SocketAddr {
        self.state_addr
    }

    /// The arm now (URDF convention).
    pub fn joints(&self) -> JointSample {
        let mut w = self.shared.world();
        w.advance(Instant::now());
        w.motion.sample()
    }

    /// The STATUS the controller would send now.
    pub fn status(&self) -> RobotStatus {
        let mut w = self.shared.world();
        w.advance(Instant::now());
        w.status()
    }

    /// The counters.
    pub fn counters(&self) -> SimCounters {
        *self.shared.counters()
    }

    /// Presses (`true`) or releases the emergency stop. Pressing halts the arm at once and
    /// cuts servo power; the relay then waits, not taking new points, until it is released.
    pub fn set_e_stop(&self, pressed: bool) {
        self.shared.world().set_e_stop(pressed);
    }

    /// Switches servo power. Off halts the arm; points are acknowledged but not executed until
    /// power returns.
    pub fn set_drives_powered(&self, on: bool) {
        self.shared.world().set_drives(on);
    }

    /// Changes the speed override (fraction).
    pub fn set_speed_override(&self, fraction: f64) {
        self.shared.world().motion.set_speed_override(fraction);
    }

    /// Closes both client connections now (a cable pull seen from the controller). The
    /// programs go back to accepting.
    pub fn drop_connections(&self) {
        self.shared.drops.fetch_add(1, Ordering::AcqRel);
        for port in [Port::Motion, Port::State] {
            if let Some(s) = self.shared.connection(port).take() {
                let _ = s.shutdown(Shutdown::Both);
            }
        }
    }

    /// Delays every acknowledgement by `delay` (zero to stop delaying).
    pub fn set_ack_delay(&self, delay: Duration) {
        let us = u64::try_from(delay.as_micros()).unwrap_or(u64::MAX);
        self.shared.ack_delay_us.store(us, Ordering::Release);
    }

    /// Drops the next `n` acknowledgements (the points are still executed).
    pub fn lose_acks(&self, n: u32) {
        self.shared.acks_to_lose.store(n, Ordering::Release);
    }

    /// Writes raw `bytes` on the current connection of `port` (no-op without a client).
    pub fn send_garbage(&self, port: Port, bytes: &[u8]) -> io::Result<()> {
        match self.shared.connection(port).as_mut() {
            Some(s) => s.write_all(bytes),
            None => Ok(()),
        }
    }

    /// Stops serving and joins the threads.
    pub fn shutdown(mut self) {
        self.close();
    }

    fn close(&mut self) {
        self.shared.shutdown.store(true, Ordering::Release);
        self.drop_connections();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for SimController {
    fn drop(&mut self) {
        self.close();
    }
}

/// Accepts one client at a time on `listener` (non-blocking polls so shutdown is seen) and
/// runs `session` for it; after the session the next client is accepted.
fn accept_loop(
    listener: TcpListener,
    shared: &SimShared,
    port: Port,
    mut session: impl FnMut(TcpStream, u64),
) {
    if listener.set_nonblocking(true).is_err() {
        return;
    }
    while !shared.stopping() {
        match listener.accept() {
            Ok((stream, _)) => {
                if stream.set_nonblocking(false).is_err() || stream.set_nodelay(true).is_err() {
                    continue;
                }
                let generation = shared.drops.load(Ordering::Acquire);
                if let Ok(clone) = stream.try_clone() {
                    *shared.connection(port) = Some(clone);
                }
                {
                    let mut c = shared.counters();
                    match port {
                        Port::Motion => c.motion_clients += 1,
                        Port::State => c.state_clients += 1,
                    }
                }
                session(stream, generation);
                if let Some(s) = shared.connection(port).take() {
                    let _ = s.shutdown(Shutdown::Both);
                }
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                thread::sleep(Duration::from_millis(2));
            }
            Err(_) => thread::sleep(Duration::from_millis(10)),
        }
    }
}
