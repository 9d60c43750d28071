//! `serocs sim-controller`: runs the simulated FANUC controller (KAREL `ros_relay` and
//! `ros_state`) until interrupted, logging its counters once a second.

use std::net::IpAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serocs_bridge::fanuc::codec::ByteOrder;
use serocs_bridge::fanuc::joints::JointConversion;
use serocs_bridge::fanuc::sim::{SimConfig, SimController};

use super::arg;

/// Arguments.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Address to bind. The default keeps the simulator on this machine.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// Motion port (`ros_relay`).
    #[arg(long, default_value_t = 11000)]
    motion_port: u16,
    /// State port (`ros_state`).
    #[arg(long, default_value_t = 11002)]
    state_port: u16,
    /// Speed override in percent, in [1, 100] (the real KAREL driver runs at a fixed 20).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true,
          value_parser = arg::real(arg::closed(1.0, 100.0)))]
    speed_override: f64,
    /// J2/J3 coupling factor (1 for the LR Mate 200iD/7L), in [-10, 10].
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true,
          value_parser = arg::real(serocs_bridge::config::J23_COUPLING))]
    j23_factor: f64,
    /// Speak little-endian instead of FANUC's big-endian.
    #[arg(long)]
    little_endian: bool,
    /// Stop after this many seconds, in [0, 31536000] (runs until Ctrl-C when absent).
    #[arg(long, allow_negative_numbers = true,
          value_parser = arg::real(serocs_bridge::config::DURATION_S))]
    duration: Option<f64>,
}

/// Runs the command.
pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let config = SimConfig {
        bind: args.bind,
        motion_port: args.motion_port,
        state_port: args.state_port,
        byte_order: if args.little_endian {
            ByteOrder::LittleEndian
        } else {
            ByteOrder::BigEndian
        },
        speed_override: args.speed_override / 100.0,
        conversion: JointConversion {
            j23_factor: args.j23_factor,
        },
        ..SimConfig::default()
    };
    let sim = SimController::spawn(config)?;
    tracing::info!(
        motion = %sim.motion_addr(),
        state = %sim.state_addr(),
        override_percent = config.speed_override * 100.0,
        "simulated FANUC controller running"
    );
    let stop = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&stop))?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&stop))?;
    let end = args
        .duration
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    let mut last_log = Instant::now();
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
        std::thread::sleep(Duration::from_millis(50));
        if last_log.elapsed() >= Duration::from_secs(1) {
            last_log = Instant::now();
            let c = sim.counters();
            let q = sim.joints().positions;
            tracing::info!(
                points = c.points,
                stops = c.stops,
                failures = c.failures,
                motion_clients = c.motion_clients,
                state_clients = c.state_clients,
                q = ?q.as_slice(),
                "sim-controller"
            );
        }
    }
    sim.shutdown();
    Ok(())
}
