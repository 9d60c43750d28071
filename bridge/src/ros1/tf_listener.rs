//! The node's TF listener: subscribes `/tf` and `/tf_static` (tf2_msgs/TFMessage) as tf2_ros'
//! `TransformListener` does, and feeds a bounded [`TfBuffer`] on the thread that polls it.
//!
//! `/tf_static` is latched by its publishers (tf2_ros' `StaticTransformBroadcaster`), so a
//! static transform published before serocs started arrives as soon as the subscription
//! connects: the publisher writes its latched message right after the connection header.
//! serocs' own `/tf` (the robot's links) is received too, so a camera mounted on the arm
//! resolves through the arm's published frames.
//!
//! Rejected transforms are counted per [`RejectReason`] and logged at most once per reason
//! per second.

use super::node::{Node, NodeError};
use super::subscriber::Subscriber;
use super::tf_buffer::{LookupError, RejectReason, TfBuffer, TfLimits, TfStats};
use crate::log_limit::Throttles;
use nalgebra::Vector3;
use serocs_ros1_msgs::{Time, tf2_msgs::TFMessage};
use std::time::Instant;

/// The dynamic transforms topic.
pub const TF_TOPIC: &str = "/tf";
/// The latched static transforms topic.
pub const TF_STATIC_TOPIC: &str = "/tf_static";
/// Received `/tf` messages buffered before the oldest are dropped (the bridge thread drains
/// them at least every 10 ms, so this covers a `/tf` well above 1 kHz).
pub const TF_QUEUE: usize = 64;
/// Received `/tf_static` messages buffered (published once and on change).
pub const TF_STATIC_QUEUE: usize = 16;

/// Counters of a [`TfListener`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TfListenerStats {
    /// The buffer's counters (stored, rejected by reason, frames held).
    pub buffer: TfStats,
    /// `/tf` and `/tf_static` messages received.
    pub messages: u64,
    /// Messages lost because the bridge thread lagged, or that did not decode.
    pub lost: u64,
    /// Points transformed into the wanted frame.
    pub points_transformed: u64,
    /// Points with no transform to the wanted frame.
    pub points_unresolved: u64,
}

/// Subscribers of `/tf` and `/tf_static` and the buffer they fill.
#[derive(Debug)]
pub struct TfListener {
    tf: Subscriber<TFMessage>,
    tf_static: Subscriber<TFMessage>,
    buffer: TfBuffer,
    messages: u64,
    points_transformed: u64,
    points_unresolved: u64,
    warn: Throttles<{ RejectReason::COUNT }>,
}

impl TfListener {
    /// Subscribes to `/tf` and `/tf_static` on `node`, into a buffer with these bounds.
    pub fn new(node: &Node, limits: TfLimits) -> Result<Self, NodeError> {
        Ok(Self {
            tf: node.subscribe(TF_TOPIC, TF_QUEUE)?,
            tf_static: node.subscribe(TF_STATIC_TOPIC, TF_STATIC_QUEUE)?,
            buffer: TfBuffer::new(limits),
            messages: 0,
            points_transformed: 0,
            points_unresolved: 0,
            warn: Throttles::default(),
        })
    }

    /// Moves every received message into the buffer (never blocks); statics first, so a
    /// dynamic frame below a static one is complete at once.
    pub fn poll(&mut self) {
        for (sub, is_static) in [(&self.tf_static, true), (&self.tf, false)] {
            while let Some(msg) = sub.try_recv() {
                self.messages += 1;
                for e in self.buffer.insert_message(&msg, is_static) {
                    let reason = e.reason();
                    if let Some(held_back) = self.warn.check(reason.index(), Instant::now()) {
                        tracing::warn!(
                            topic = sub.topic(),
                            reason = reason.as_str(),
                            held_back,
                            "TF transform refused: {e}"
                        );
                    }
                }
            }
        }
    }

    /// `p` in frame `source` at `stamp` (zero: the latest), expressed in `target`; the
    /// result is counted as transformed or unresolved.
    pub fn transform_point(
        &mut self,
        target: &str,
        source: &str,
        stamp: Time,
        p: &Vector3<f64>,
    ) -> Result<Vector3<f64>, LookupError> {
        let result = self.buffer.transform_point(target, source, stamp, p);
        match result {
            Ok(_) => self.points_transformed += 1,
            Err(_) => self.points_unresolved += 1,
        }
        result
    }

    /// The buffer.
    pub fn buffer(&self) -> &TfBuffer {
        &self.buffer
    }

    /// Counters.
    pub fn stats(&self) -> TfListenerStats {
        let (a, b) = (self.tf.stats(), self.tf_static.stats());
        TfListenerStats {
            buffer: self.buffer.stats(),
            messages: self.messages,
            lost: a.queue.dropped + b.queue.dropped + a.decode_errors + b.decode_errors,
            points_transformed: self.points_transformed,
            points_unresolved: self.points_unresolved,
        }
    }
}
