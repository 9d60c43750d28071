//! LCM for the legacy lab stack: serocs publishes its telemetry as `serocs.*` LCM messages
//! (types generated from `lcm_types/lcm/*.lcm`) and receives the human's wrist and action from a
//! tracker. Written in Rust end to end because no Rust LCM crate is usable.
//!
//! Layers, sans-IO first:
//! - [`url`]: `udpm://` URLs, `LCM_DEFAULT_URL`, the default URL.
//! - [`packet`]: LC02/LC03 datagram codec and liblcm's fragmentation rule.
//! - [`reassembly`]: bounded fragment reassembly keyed by (sender, sequence), time as input.
//! - [`eventlog`]: the `.lcmlog` reader and writer.
//! - [`transport`]: UDP multicast sockets set up as liblcm does.
//! - [`publisher`]: a thread fed by a drop-oldest queue, so publishing never blocks the loop.
//! - [`subscriber`]: the human input thread.
//! - [`command`]: the operator's command channel and its replies.
//! - [`telemetry`]: the mapping between the cell's telemetry record and the messages.
//! - [`mcap`]: the telemetry in an MCAP recording (ROS 1 form) and back to LCM on replay.
//!
//! See `docs/lcm.md` for watching serocs in lcm-spy and recording it with lcm-logger.

pub mod command;
pub mod eventlog;
pub mod mcap;
pub mod packet;
pub mod publisher;
pub mod reassembly;
pub mod subscriber;
pub mod telemetry;
pub mod transport;
pub mod url;

pub use command::{CommandServer, CommandStats};
pub use eventlog::{Event, EventLogReader, EventLogWriter};
pub use publisher::{Batch, LcmPublisher, PublisherConfig, PublisherStats, PublisherStatsHandle};
pub use subscriber::{HumanInputSubscriber, ReceivedSample, SubscriberStats};
pub use telemetry::{Channels, HumanSample, MappingNames, TelemetryMessages, channel};
pub use transport::{Lcm, LcmReceiver, LcmSender, Message, PublishError, ReceiveStats};
pub use url::{DEFAULT_URL, LcmUrl, UrlError};

/// The generated message types and their codec (crate `serocs-lcm-types`).
pub use serocs_lcm_types as types;

use serocs_control::telemetry::Telemetry;

/// The telemetry publisher `serocs run` uses: [`LcmPublisher`] over [`Telemetry`] records with
/// the [`telemetry`] mapping.
pub type TelemetryPublisher = LcmPublisher<Telemetry>;

impl LcmPublisher<Telemetry> {
    /// Starts a telemetry publisher on `url` whose queue holds `capacity` records.
    /// `joint_names` are the robot model's, in the order of the record's joint vectors.
    pub fn spawn_telemetry(
        url: &LcmUrl,
        capacity: usize,
        joint_names: &[String],
    ) -> std::io::Result<Self> {
        let config = PublisherConfig {
            url: Some(*url),
            capacity,
            log_path: None,
        };
        Self::spawn_telemetry_with(config, joint_names)
    }

    /// Starts a telemetry publisher with a full configuration (network and/or `.lcmlog`).
    pub fn spawn_telemetry_with(
        config: PublisherConfig,
        joint_names: &[String],
    ) -> std::io::Result<Self> {
        let names = telemetry::MappingNames {
            joints: joint_names.to_vec(),
            ..Default::default()
        };
        Self::spawn_telemetry_named(config, names)
    }

    /// Starts a telemetry publisher with a full configuration and the robot's joint and link
    /// names and the cell's channels (what `serocs run` uses).
    pub fn spawn_telemetry_named(
        config: PublisherConfig,
        names: telemetry::MappingNames,
    ) -> std::io::Result<Self> {
        Self::spawn(
            config,
            Box::new(
                move |t: &Telemetry, stats: &PublisherStats, batch: &mut Batch| {
                    telemetry::encode_telemetry(t, &names, stats, batch)
                },
            ),
        )
    }
}
