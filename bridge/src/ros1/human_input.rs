//! The human inputs a lab feeds serocs from its own skeleton tracker: the right wrist as
//! `geometry_msgs/PointStamped` and the action label as `std_msgs/Int32`, on topics the lab
//! remaps (`human/right_wrist:=/skeleton/right_wrist`).
//!
//! serocs runs no TF listener, so the wrist must arrive in the configured frame (by default
//! the robot's `base_link`, [`frame_matches`]); a point in another frame, or non-finite, is
//! rejected and counted by reason ([`HumanInput::rejected_by_reason`]: `wrong_frame`,
//! `non_finite`, `malformed` for a frame that does not decode or a negative action label) rather
//! than silently used in the wrong coordinates, and logged at most once per reason per second.

use super::names::frame_id;
use super::node::{Node, NodeError};
use super::subscriber::{Subscriber, SubscriberStats};
use crate::log_limit::Throttles;
use nalgebra::Vector3;
use serocs_control::telemetry::RejectReason;
use serocs_ros1_msgs::{Time, geometry_msgs::PointStamped, std_msgs::Int32};
use std::time::Instant;

/// Default wrist topic (relative, remappable).
pub const WRIST_TOPIC: &str = "human/right_wrist";
/// Default action-label topic (relative, remappable).
pub const ACTION_TOPIC: &str = "human/action";
/// Received messages buffered per input before the oldest are dropped.
pub const INPUT_QUEUE: usize = 64;

/// One accepted wrist observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristObservation {
    /// The header stamp of the observation.
    pub stamp: Time,
    /// Position in the configured frame, metres.
    pub position: Vector3<f64>,
}

/// Subscribers of the human inputs.
#[derive(Debug)]
pub struct HumanInput {
    wrist: Subscriber<PointStamped>,
    action: Subscriber<Int32>,
    frame: String,
    rejected: [u64; RejectReason::COUNT],
    throttles: Throttles<{ RejectReason::COUNT }>,
    last_action: Option<u32>,
}

/// Whether a point whose header names the frame `stamped` is in the `expected` frame (a
/// leading `/` ignored on both; an empty `stamped`, which many trackers leave unset, is taken
/// as the expected frame). The one frame check of the wrist input: a TF lookup wraps around it.
pub fn frame_matches(expected: &str, stamped: &str) -> bool {
    stamped.is_empty() || frame_id(stamped) == frame_id(expected)
}

impl HumanInput {
    /// Subscribes to the wrist and action topics; the wrist must be in `frame`.
    pub fn new(
        node: &Node,
        wrist_topic: &str,
        action_topic: &str,
        frame: &str,
    ) -> Result<Self, NodeError> {
        Ok(Self {
            wrist: node.subscribe(wrist_topic, INPUT_QUEUE)?,
            action: node.subscribe(action_topic, INPUT_QUEUE)?,
            frame: frame_id(frame).to_string(),
            rejected: [0; RejectReason::COUNT],
            throttles: Throttles::default(),
            last_action: None,
        })
    }

    /// The next accepted wrist observation, if any (never blocks).
    pub fn poll_wrist(&mut self) -> Option<WristObservation> {
        while let Some(msg) = self.wrist.try_recv() {
            let p = Vector3::new(msg.point.x, msg.point.y, msg.point.z);
            let reason = if !frame_matches(&self.frame, &msg.header.frame_id) {
                RejectReason::WrongFrame
            } else if !p.iter().all(|x| x.is_finite()) {
                RejectReason::NonFinite
            } else {
                return Some(WristObservation {
                    stamp: msg.header.stamp,
                    position: p,
                });
            };
            self.reject(reason, &msg.header.frame_id);
        }
        None
    }

    fn reject(&mut self, reason: RejectReason, frame: &str) {
        self.rejected[reason.index()] += 1;
        if let Some(held_back) = self.throttles.check(reason.index(), Instant::now()) {
            tracing::warn!(
                reason = reason.name(),
                frame,
                expected = %self.frame,
                held_back,
                "wrist observation on {} rejected",
                self.wrist.topic()
            );
        }
    }

    /// The latest action label received (negative labels are rejected), if any.
    pub fn poll_action(&mut self) -> Option<u32> {
        while let Some(msg) = self.action.try_recv() {
            match u32::try_from(msg.data) {
                Ok(a) => self.last_action = Some(a),
                Err(_) => self.reject(RejectReason::Malformed, ""),
            }
        }
        self.last_action
    }

    /// Observations rejected (wrong frame, non-finite, negative label, undecodable frames).
    pub fn rejected(&self) -> u64 {
        self.rejected_by_reason().iter().sum()
    }

    /// The rejections by [`RejectReason`] (index [`RejectReason::index`]); `malformed`
    /// includes the wrist frames that did not decode.
    pub fn rejected_by_reason(&self) -> [u64; RejectReason::COUNT] {
        let mut r = self.rejected;
        r[RejectReason::Malformed.index()] += self.wrist.stats().decode_errors;
        r
    }

    /// Subscriber counters of the wrist topic.
    pub fn wrist_stats(&self) -> SubscriberStats {
        self.wrist.stats()
    }
}
