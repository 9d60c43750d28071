//! The human inputs a lab feeds serocs from its own skeleton tracker: the right wrist as
//! `geometry_msgs/PointStamped` and the action label as `std_msgs/Int32`, on topics the lab
//! remaps (`human/right_wrist:=/skeleton/right_wrist`).
//!
//! The wrist is used in the configured frame (by default the robot's `base_link`). A point in
//! another frame (a tracker publishing in its `camera_link`) is transformed with the lab's
//! `/tf` and `/tf_static` at its stamp when the TF listener runs ([`HumanInput::listen_tf`]);
//! one with no transform to the configured frame ([`frame_matches`] is the frame check), or
//! non-finite, is rejected and counted by reason ([`HumanInput::rejected_by_reason`]:
//! `wrong_frame`, `non_finite`, `malformed` for a frame that does not decode or a negative
//! action label) rather than silently used in the wrong coordinates, and logged at most once
//! per reason per second.

use super::names::frame_id;
use super::node::{Node, NodeError};
use super::subscriber::{Subscriber, SubscriberStats};
use super::tf_buffer::{LookupError, TfLimits};
use super::tf_listener::{TfListener, TfListenerStats};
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
    tf: Option<TfListener>,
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
            tf: None,
        })
    }

    /// Subscribes to `/tf` and `/tf_static`, so wrist points in another frame are transformed
    /// into the configured one instead of being rejected.
    pub fn listen_tf(&mut self, node: &Node, limits: TfLimits) -> Result<(), NodeError> {
        self.tf = Some(TfListener::new(node, limits)?);
        Ok(())
    }

    /// The next accepted wrist observation, if any (never blocks).
    pub fn poll_wrist(&mut self) -> Option<WristObservation> {
        if let Some(tf) = &mut self.tf {
            tf.poll();
        }
        while let Some(mut msg) = self.wrist.try_recv() {
            if !self.express_in_frame(&mut msg) {
                continue;
            }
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

    /// Expresses `msg` in the configured frame through the lab's TF when it is in another
    /// one; `false` when there is no transform (the point is rejected as `wrong_frame`).
    fn express_in_frame(&mut self, msg: &mut PointStamped) -> bool {
        let source = frame_id(&msg.header.frame_id);
        if source.is_empty() || source == self.frame {
            return true;
        }
        let p = Vector3::new(msg.point.x, msg.point.y, msg.point.z);
        let result = match &mut self.tf {
            Some(tf) => tf.transform_point(&self.frame, source, msg.header.stamp, &p),
            None => Err(LookupError::UnknownFrame {
                frame: source.to_string(),
            }),
        };
        match result {
            Ok(q) => {
                (msg.point.x, msg.point.y, msg.point.z) = (q.x, q.y, q.z);
                msg.header.frame_id.clone_from(&self.frame);
                true
            }
            Err(e) => {
                self.reject_wrong_frame(source, &e);
                false
            }
        }
    }

    /// Counts a wrist point with no transform to the configured frame (reason `wrong_frame`)
    /// and says which frame, at most once a second.
    fn reject_wrong_frame(&mut self, frame: &str, why: &LookupError) {
        let reason = RejectReason::WrongFrame;
        self.rejected[reason.index()] += 1;
        if let Some(held_back) = self.throttles.check(reason.index(), Instant::now()) {
            tracing::warn!(
                frame,
                expected = %self.frame,
                reason = reason.name(),
                held_back,
                "wrist point in frame `{frame}` rejected: no transform to `{}` ({why})",
                self.frame
            );
        }
    }

    /// Counters of the TF listener, when it runs.
    pub fn tf_stats(&self) -> Option<TfListenerStats> {
        self.tf.as_ref().map(TfListener::stats)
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
