//! The LCM telemetry in an MCAP recording, and back.
//!
//! MCAP has no registered LCM encoding (shared notes mcap.md §7), so each LCM message is
//! recorded in its ROS 1 form (generated with the types, [`Ros1Message`]): the file keeps the
//! `ros1` profile and Foxglove decodes these channels like every other. One channel per LCM
//! channel, topic `/lcm/<LCM channel>` (e.g. `/lcm/SEROCS_PLAN`), schema `serocs/<type>_t`
//! (`ros1msg`, the full definition), and channel metadata naming the original:
//!
//! | key | value |
//! |---|---|
//! | `lcm_channel` | the LCM channel, e.g. `SEROCS_PLAN` |
//! | `lcm_type` | the LCM type, e.g. `serocs.plan_t` |
//! | `lcm_fingerprint` | its fingerprint, `0x` + 16 hex digits |
//!
//! `serocs replay` reads those keys, decodes the ROS 1 bytes into the LCM type
//! ([`lcm_from_ros1`]), encodes it as LCM (fingerprint first) and publishes it on the original
//! channel, so an LCM subscriber receives exactly what was published live.

use std::collections::BTreeMap;
use std::sync::Arc;

use serocs_lcm_types::serocs::{
    Faults, HumanInput, HumanObservation, HumanState, LinkHealth, Plan, Prediction, RobotCommand,
    RobotState, Safety, Timing, Vec3,
};
use serocs_lcm_types::{DecodeError, EncodeError, LcmType, Ros1Message};

use super::telemetry::{TelemetryMessages, channel};
use crate::record::{RecordItem, TopicInfo};

/// Prefix of the MCAP topic of an LCM channel.
pub const TOPIC_PREFIX: &str = "/lcm/";
/// Channel metadata key: the LCM channel the messages were published on.
pub const LCM_CHANNEL_KEY: &str = "lcm_channel";
/// Channel metadata key: the LCM type (`serocs.plan_t`).
pub const LCM_TYPE_KEY: &str = "lcm_type";
/// Channel metadata key: the LCM type's fingerprint, `0x` + 16 lowercase hex digits.
pub const LCM_FINGERPRINT_KEY: &str = "lcm_fingerprint";

/// The MCAP topic of LCM channel `lcm_channel`.
pub fn topic_name(lcm_channel: &str) -> String {
    format!("{TOPIC_PREFIX}{lcm_channel}")
}

/// The recorded topic of LCM channel `lcm_channel` carrying `M`.
pub fn topic_info<M: Ros1Message>(lcm_channel: &str, callerid: &str) -> TopicInfo {
    let mut t = TopicInfo::new(
        topic_name(lcm_channel),
        M::ROS1_TYPE,
        M::ROS1_MD5SUM,
        M::ROS1_DEFINITION,
    );
    t.callerid = callerid.into();
    t.metadata = BTreeMap::from([
        (LCM_CHANNEL_KEY.to_string(), lcm_channel.to_string()),
        (LCM_TYPE_KEY.to_string(), M::TYPE_NAME.to_string()),
        (
            LCM_FINGERPRINT_KEY.to_string(),
            format!("{:#018x}", M::FINGERPRINT),
        ),
    ]);
    t
}

/// The recorded topics of every telemetry channel, in [`channel::PUBLISHED`] order.
#[derive(Debug, Clone)]
pub struct TelemetryTopics([Arc<TopicInfo>; 10]);

impl TelemetryTopics {
    /// The ten topics, published by `callerid` (the node name, e.g. `/serocs`).
    pub fn new(callerid: &str) -> Self {
        Self([
            Arc::new(topic_info::<HumanObservation>(channel::HUMAN, callerid)),
            Arc::new(topic_info::<HumanState>(channel::HUMAN_FILTERED, callerid)),
            Arc::new(topic_info::<Prediction>(channel::PREDICTION, callerid)),
            Arc::new(topic_info::<RobotState>(channel::ROBOT_STATE, callerid)),
            Arc::new(topic_info::<RobotCommand>(channel::ROBOT_COMMAND, callerid)),
            Arc::new(topic_info::<Plan>(channel::PLAN, callerid)),
            Arc::new(topic_info::<Safety>(channel::SAFETY, callerid)),
            Arc::new(topic_info::<Timing>(channel::TIMING, callerid)),
            Arc::new(topic_info::<Faults>(channel::FAULTS, callerid)),
            Arc::new(topic_info::<LinkHealth>(channel::LINK, callerid)),
        ])
    }

    /// The topics, in [`channel::PUBLISHED`] order.
    pub fn topics(&self) -> &[Arc<TopicInfo>; 10] {
        &self.0
    }

    /// One record's messages as recorder items logged at `log_time_ns`, in
    /// [`channel::PUBLISHED`] order.
    pub fn items(
        &self,
        m: &TelemetryMessages,
        log_time_ns: u64,
    ) -> Result<Vec<RecordItem>, EncodeError> {
        let t = &self.0;
        let item = |topic: &Arc<TopicInfo>, data: Vec<u8>| RecordItem {
            topic: Arc::clone(topic),
            log_time_ns,
            publish_time_ns: log_time_ns,
            data,
        };
        Ok(vec![
            item(&t[0], m.human.to_ros1()?),
            item(&t[1], m.human_state.to_ros1()?),
            item(&t[2], m.prediction.to_ros1()?),
            item(&t[3], m.robot_state.to_ros1()?),
            item(&t[4], m.robot_command.to_ros1()?),
            item(&t[5], m.plan.to_ros1()?),
            item(&t[6], m.safety.to_ros1()?),
            item(&t[7], m.timing.to_ros1()?),
            item(&t[8], m.faults.to_ros1()?),
            item(&t[9], m.link.to_ros1()?),
        ])
    }
}

/// Why a recorded LCM message could not be turned back into LCM.
#[derive(Debug, thiserror::Error)]
pub enum TranscodeError {
    /// The channel names an LCM type serocs does not know.
    #[error("unknown LCM type `{0}`")]
    UnknownType(String),
    /// The ROS 1 bytes do not decode as that type.
    #[error("{0}")]
    Decode(#[from] DecodeError),
    /// The decoded value does not encode as LCM (cannot happen for a value that decoded).
    #[error("{0}")]
    Encode(#[from] EncodeError),
}

/// Whether a recorded channel's `lcm_fingerprint` (`0x…`) is the fingerprint serocs' own
/// `lcm_type` has now: `Some(false)` means the file was recorded with another version of the
/// type and must not be decoded with this one; `None` when the type is unknown or the value
/// unreadable.
pub fn fingerprint_matches(lcm_type: &str, recorded: &str) -> Option<bool> {
    let (_, now) = serocs_lcm_types::ALL_TYPES
        .iter()
        .find(|(name, _)| *name == lcm_type)?;
    let hex = recorded.strip_prefix("0x")?;
    let then = u64::from_str_radix(hex, 16).ok()?;
    Some(then == *now)
}

fn transcode<M: Ros1Message>(ros1: &[u8]) -> Result<Vec<u8>, TranscodeError> {
    Ok(M::from_ros1(ros1)?.encode()?)
}

/// The LCM message (fingerprint and body) of a recorded ROS 1 message of LCM type `lcm_type`.
pub fn lcm_from_ros1(lcm_type: &str, ros1: &[u8]) -> Result<Vec<u8>, TranscodeError> {
    match lcm_type {
        Vec3::TYPE_NAME => transcode::<Vec3>(ros1),
        HumanObservation::TYPE_NAME => transcode::<HumanObservation>(ros1),
        HumanState::TYPE_NAME => transcode::<HumanState>(ros1),
        Prediction::TYPE_NAME => transcode::<Prediction>(ros1),
        RobotState::TYPE_NAME => transcode::<RobotState>(ros1),
        RobotCommand::TYPE_NAME => transcode::<RobotCommand>(ros1),
        Plan::TYPE_NAME => transcode::<Plan>(ros1),
        Safety::TYPE_NAME => transcode::<Safety>(ros1),
        Timing::TYPE_NAME => transcode::<Timing>(ros1),
        Faults::TYPE_NAME => transcode::<Faults>(ros1),
        LinkHealth::TYPE_NAME => transcode::<LinkHealth>(ros1),
        HumanInput::TYPE_NAME => transcode::<HumanInput>(ros1),
        other => Err(TranscodeError::UnknownType(other.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lcm::publisher::{Batch, PublisherStats};
    use serocs_control::telemetry::Telemetry;

    fn messages() -> TelemetryMessages {
        let mut t = Telemetry::empty("nn");
        t.t = 3.25;
        t.tick = 406;
        t.plan.len = 12;
        t.plan.q[11][4] = -0.5;
        t.prediction.horizon = 3;
        t.human.tracked = true;
        let names: Vec<String> = (1..=6).map(|i| format!("joint_{i}")).collect();
        TelemetryMessages::from_telemetry(&t, &names, &PublisherStats::default())
    }

    #[test]
    fn recorded_items_turn_back_into_the_published_lcm_bytes() {
        let m = messages();
        let topics = TelemetryTopics::new("/serocs");
        let items = topics.items(&m, 42).unwrap();
        let mut batch = Batch::default();
        m.encode_into(&mut batch).unwrap();
        assert_eq!(items.len(), batch.len());
        for (item, (ch, lcm)) in items.iter().zip(batch.iter()) {
            item.topic.validate().unwrap();
            assert_eq!(item.topic.topic, topic_name(ch));
            assert_eq!(item.topic.metadata[LCM_CHANNEL_KEY], ch);
            let ty = &item.topic.metadata[LCM_TYPE_KEY];
            assert_eq!(lcm_from_ros1(ty, &item.data).unwrap(), lcm, "{ch}");
            let fp = u64::from_str_radix(&item.topic.metadata[LCM_FINGERPRINT_KEY][2..], 16);
            assert_eq!(fp.unwrap().to_be_bytes(), lcm[..8]);
        }
        assert_eq!(
            fingerprint_matches(Plan::TYPE_NAME, &format!("{:#018x}", Plan::FINGERPRINT)),
            Some(true)
        );
        assert_eq!(
            fingerprint_matches(Plan::TYPE_NAME, "0x0000000000000001"),
            Some(false)
        );
        assert_eq!(fingerprint_matches("serocs.nope_t", "0x1"), None);
        assert!(matches!(
            lcm_from_ros1("serocs.nope_t", &[]),
            Err(TranscodeError::UnknownType(_))
        ));
        assert!(matches!(
            lcm_from_ros1(Plan::TYPE_NAME, &items[0].data),
            Err(TranscodeError::Decode(_))
        ));
    }
}
