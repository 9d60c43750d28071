//! What the recorder is fed: a topic's identity (made once) and serialised messages.

use std::collections::BTreeMap;
use std::sync::Arc;

/// Everything the file needs to know about one topic, built once by its publisher and shared by
/// every message through an [`Arc`] (cloning it per message costs one atomic increment).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// The resolved ROS topic name, e.g. `/joint_states`.
    pub topic: String,
    /// The ROS type, `package/Type`, e.g. `sensor_msgs/JointState`. Becomes the schema name.
    pub type_name: String,
    /// The md5sum ROS uses for this type (32 lowercase hex digits). Stored as the channel
    /// metadata key `md5sum` so a replay can publish without regenerating it.
    pub md5sum: String,
    /// The full message definition (genmsg full text: the main `.msg`, then every dependency
    /// after a line of 80 `=` and `MSG: pkg/Type`). Becomes the `ros1msg` schema data.
    pub definition: String,
    /// The publishing node (`callerid` channel metadata of the ros1 profile), e.g. `/serocs`.
    pub callerid: String,
    /// Whether the topic is latched (`latching` channel metadata of the ros1 profile).
    pub latching: bool,
    /// Further channel metadata (e.g. `lcm_channel` and `lcm_type` on the channels that hold
    /// LCM telemetry, see [`crate::record_session`]). Keys must not be `callerid`, `latching` or
    /// `md5sum`, which the fields above set.
    pub metadata: BTreeMap<String, String>,
}

impl TopicInfo {
    /// A topic description; `callerid` empty and not latched (set the fields to change them).
    pub fn new(
        topic: impl Into<String>,
        type_name: impl Into<String>,
        md5sum: impl Into<String>,
        definition: impl Into<String>,
    ) -> Self {
        Self {
            topic: topic.into(),
            type_name: type_name.into(),
            md5sum: md5sum.into(),
            definition: definition.into(),
            callerid: String::new(),
            latching: false,
            metadata: BTreeMap::new(),
        }
    }

    /// Checks what the `ros1` profile needs: an absolute topic name, a `pkg/Type` type name, a
    /// 32-hex-digit md5sum and a non-empty definition. Returns the offending field's complaint.
    pub fn validate(&self) -> Result<(), String> {
        if !self.topic.starts_with('/') || self.topic.len() < 2 {
            return Err(format!(
                "topic `{}`: must be an absolute ROS name",
                self.topic
            ));
        }
        let mut parts = self.type_name.split('/');
        let ok_type = matches!(
            (parts.next(), parts.next(), parts.next()),
            (Some(p), Some(t), None) if !p.is_empty() && !t.is_empty()
        );
        if !ok_type {
            return Err(format!(
                "type_name `{}`: must be `package/Type`",
                self.type_name
            ));
        }
        if self.md5sum.len() != 32
            || !self
                .md5sum
                .bytes()
                .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
        {
            return Err(format!(
                "md5sum `{}`: must be 32 lowercase hex digits",
                self.md5sum
            ));
        }
        if let Some(k) = self
            .metadata
            .keys()
            .find(|k| ["callerid", "latching", "md5sum"].contains(&k.as_str()))
        {
            return Err(format!(
                "metadata `{k}`: set by the field of the same name, not in metadata"
            ));
        }
        if self.definition.is_empty() {
            return Err("definition: must not be empty (ros1msg needs the full text)".into());
        }
        Ok(())
    }
}

/// One message to record: the ROS 1 serialisation (no TCPROS length prefix) of a message of
/// `topic`, with its times in nanoseconds since the Unix epoch.
#[derive(Debug, Clone)]
pub struct RecordItem {
    /// The topic it was published on.
    pub topic: Arc<TopicInfo>,
    /// When the recorder should say it was logged (receipt / tick time), ns.
    pub log_time_ns: u64,
    /// When it was published (the header stamp, or the log time when there is none), ns.
    pub publish_time_ns: u64,
    /// The ROS 1 serialised message.
    pub data: Vec<u8>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string_topic() -> TopicInfo {
        TopicInfo::new(
            "/chatter",
            "std_msgs/String",
            "992ce8a1687cec8c8bd883ec73ca41d1",
            "string data\n",
        )
    }

    #[test]
    fn a_good_topic_validates() {
        assert_eq!(string_topic().validate(), Ok(()));
    }

    #[test]
    fn each_bad_field_is_named() {
        let mut t = string_topic();
        t.topic = "chatter".into();
        assert!(t.validate().unwrap_err().starts_with("topic"));
        let mut t = string_topic();
        t.type_name = "String".into();
        assert!(t.validate().unwrap_err().starts_with("type_name"));
        let mut t = string_topic();
        t.md5sum = "992CE8A1687CEC8C8BD883EC73CA41D1".into();
        assert!(t.validate().unwrap_err().starts_with("md5sum"));
        let mut t = string_topic();
        t.definition.clear();
        assert!(t.validate().unwrap_err().starts_with("definition"));
    }
}
