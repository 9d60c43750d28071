//! The bodies of the fuzz targets, one function per target (named as the target), shared by
//! the cargo-fuzz binaries in fuzz_targets/ (`#[path]`-included) and by the stable corpus
//! replay test (tests/tests/fuzz_corpus.rs), so every committed seed and crash input goes
//! through exactly the decoder entry points the fuzzer exercises, on every `cargo test`.
//!
//! Each `run` panics on a property violation (that is the fuzzer's signal); an error returned
//! by the decoder is a fine outcome for hostile input.
#![allow(dead_code)]

/// Target `config_parse`.
pub(crate) mod config_parse {
    use serocs_bridge::config::RunConfig;

    /// One input (see the target's description in fuzz_targets/config_parse.rs).
    pub(crate) fn run(data: &[u8]) {
        let Ok(text) = std::str::from_utf8(data) else {
            return;
        };
        if let Ok(config) = RunConfig::parse(text, "fuzz.toml") {
            let _ = config.validate();
        }
        let mut config = RunConfig::default();
        if let Some((k, v)) = text.split_once('=') {
            let _ = config.apply_override(k, v);
            let _ = config.validate();
        }
    }
}

/// Target `fanuc_decode`.
pub(crate) mod fanuc_decode {
    use serocs_bridge::fanuc::codec::{ByteOrder, decode, encode_to_vec};
    use serocs_bridge::fanuc::stream::StreamDecoder;

    /// One input (see the target's description in fuzz_targets/fanuc_decode.rs).
    pub(crate) fn run(data: &[u8]) {
        for order in [ByteOrder::BigEndian, ByteOrder::LittleEndian] {
            if let Ok((msg, n)) = decode(data, order) {
                assert!(n <= data.len());
                let again = encode_to_vec(&msg, order);
                // PING accepts a 40-byte zero body but encodes empty; everything else is exact.
                if again.len() == n {
                    assert_eq!(&again[..], &data[..n]);
                }
            }
            let mut stream = StreamDecoder::new(order);
            let mut rest = data;
            while !rest.is_empty() {
                let taken = stream.feed(rest);
                rest = &rest[taken..];
                while let Some(r) = stream.next_message() {
                    if r.is_err() {
                        break;
                    }
                }
                if taken == 0 {
                    break;
                }
            }
        }
    }
}

/// Target `lcm_eventlog`.
pub(crate) mod lcm_eventlog {
    use serocs_bridge::lcm::EventLogReader;

    /// One input (see the target's description in fuzz_targets/lcm_eventlog.rs).
    pub(crate) fn run(data: &[u8]) {
        let mut r = EventLogReader::with_max_data(data, 1 << 20);
        let mut n = 0usize;
        for e in r.by_ref() {
            let e = e.expect("reading a slice cannot fail");
            assert!(!e.channel.is_empty() && e.data.len() <= 1 << 20);
            n += 28 + e.channel.len() + e.data.len();
        }
        assert_eq!(n as u64 + r.skipped_bytes(), data.len() as u64);
    }
}

/// Calls `$check::<T>($data)` for every serocs LCM type (both LCM targets take the same list,
/// so a new type is fuzzed by both once it is added here).
macro_rules! for_each_serocs_type {
    ($check:ident, $data:expr) => {
        $check::<Vec3>($data);
        $check::<HumanObservation>($data);
        $check::<HumanState>($data);
        $check::<Prediction>($data);
        $check::<RobotState>($data);
        $check::<RobotCommand>($data);
        $check::<Plan>($data);
        $check::<Safety>($data);
        $check::<Timing>($data);
        $check::<Faults>($data);
        $check::<LinkHealth>($data);
        $check::<HumanInput>($data);
    };
}

/// Target `lcm_message`.
pub(crate) mod lcm_message {
    use serocs_bridge::lcm::types::LcmType;
    use serocs_bridge::lcm::types::serocs::*;

    fn check<T: LcmType>(data: &[u8]) {
        let mut bytes = T::FINGERPRINT.to_be_bytes().to_vec();
        bytes.extend_from_slice(data);
        if let Ok(m) = T::decode(&bytes) {
            let again = m.encode().expect("a decoded message re-encodes");
            // Booleans other than 0/1 decode as true and re-encode as 1; everything else is exact.
            assert_eq!(again.len(), bytes.len());
        }
        let _ = T::decode(data);
    }

    /// One input (see the target's description in fuzz_targets/lcm_message.rs).
    pub(crate) fn run(data: &[u8]) {
        for_each_serocs_type!(check, data);
    }
}

/// Target `lcm_packet`.
pub(crate) mod lcm_packet {
    use std::net::SocketAddr;
    use std::time::{Duration, Instant};

    use serocs_bridge::lcm::packet::Packet;
    use serocs_bridge::lcm::reassembly::{Reassembler, ReassemblyLimits};

    /// One input (see the target's description in fuzz_targets/lcm_packet.rs).
    pub(crate) fn run(data: &[u8]) {
        let limits = ReassemblyLimits {
            max_total_bytes: 1 << 20,
            max_message_size: 1 << 20,
            ..Default::default()
        };
        let mut r = Reassembler::new(limits);
        let t0 = Instant::now();
        // Treat the input as a sequence of length-prefixed datagrams from a few senders.
        let mut rest = data;
        let mut i = 0u64;
        while rest.len() >= 3 {
            let n = usize::from(u16::from_be_bytes([rest[0], rest[1]])).min(rest.len() - 3);
            let sender = SocketAddr::from(([127, 0, 0, 1], u16::from(rest[2] % 4)));
            let dg = &rest[3..3 + n];
            if let Ok(Packet::Fragment(f)) = Packet::parse(dg) {
                let _ = r.push(sender, &f, t0 + Duration::from_millis(i * 100));
            }
            assert!(r.held_bytes() <= 1 << 20);
            rest = &rest[3 + n..];
            i += 1;
        }
    }
}

/// Target `lcm_ros1`.
pub(crate) mod lcm_ros1 {
    use serocs_bridge::lcm::types::Ros1Message;
    use serocs_bridge::lcm::types::serocs::*;

    fn check<T: Ros1Message>(data: &[u8]) {
        if let Ok(m) = T::from_ros1(data) {
            let again = m.to_ros1().expect("a decoded message re-encodes");
            assert_eq!(again.len(), data.len());
            m.encode().expect("a decoded message encodes to LCM");
        }
    }

    /// One input (see the target's description in fuzz_targets/lcm_ros1.rs).
    pub(crate) fn run(data: &[u8]) {
        for_each_serocs_type!(check, data);
    }
}

/// Target `record_replay`.
pub(crate) mod record_replay {
    use std::io::Cursor;
    use std::path::Path;

    use serocs_bridge::record::{ReplayOptions, SimClock, replay_from};

    /// One input (see the target's description in fuzz_targets/record_replay.rs).
    pub(crate) fn run(data: &[u8]) {
        let options = ReplayOptions {
            speed: f64::INFINITY,
            ..ReplayOptions::default()
        };
        let _ = replay_from(
            Cursor::new(data),
            Path::new("fuzz.mcap"),
            &options,
            &mut SimClock::default(),
            |m| {
                let _ = (m.topic.len(), m.data.len(), m.definition.len());
                Ok::<(), std::io::Error>(())
            },
        );
    }
}

/// Target `ros1_header`.
pub(crate) mod ros1_header {
    use serocs_bridge::ros1::header::Header;
    use serocs_bridge::ros1::msgs::{RosMessage, sensor_msgs, tf2_msgs, visualization_msgs};

    /// One input (see the target's description in fuzz_targets/ros1_header.rs).
    pub(crate) fn run(data: &[u8]) {
        if let Ok((header, used)) = Header::decode(data) {
            let again = header.encode();
            assert_eq!(Header::decode(&again).map(|(h, _)| h), Ok(header));
            assert!(used <= data.len());
        }
        let _ = tf2_msgs::TFMessage::from_bytes(data);
        let _ = sensor_msgs::JointState::from_bytes(data);
        let _ = visualization_msgs::MarkerArray::from_bytes(data);
    }
}

/// Target `ros1_tf_buffer`.
pub(crate) mod ros1_tf_buffer {
    use serocs_bridge::ros1::msgs::{
        RosMessage, Time, geometry_msgs, std_msgs, tf2_msgs::TFMessage,
    };
    use serocs_bridge::ros1::tf_buffer::{TfBuffer, TfLimits};

    const NAMES: [&str; 6] = ["", "base_link", "/base_link", "camera_link", "a", "b"];

    fn value(b: u8, raw: i8) -> f64 {
        match b % 8 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 0.0,
            4 => 1e300,
            _ => f64::from(raw) / 64.0,
        }
    }

    /// One input (see the target's description in fuzz_targets/ros1_tf_buffer.rs).
    pub(crate) fn run(data: &[u8]) {
        let limits = TfLimits {
            max_frames: 8,
            history: 4,
            max_name_len: 16,
            ..TfLimits::default()
        };
        let mut buffer = TfBuffer::new(limits);
        let mut offered = 0u64;
        if let Ok(msg) = TFMessage::from_bytes(data) {
            offered += msg.transforms.len() as u64;
            buffer.insert_message(&msg, data.first().is_some_and(|b| b & 1 == 1));
        }
        for op in data.chunks_exact(12) {
            let t = geometry_msgs::TransformStamped {
                header: std_msgs::Header {
                    seq: 0,
                    stamp: Time {
                        sec: u32::from(op[2] % 16),
                        nsec: u32::from(op[3]) * 10_000_000,
                    },
                    frame_id: NAMES[usize::from(op[0]) % NAMES.len()].into(),
                },
                child_frame_id: NAMES[usize::from(op[1]) % NAMES.len()].into(),
                transform: geometry_msgs::Transform {
                    translation: geometry_msgs::Vector3 {
                        x: value(op[4], op[5] as i8),
                        y: value(op[5], op[6] as i8),
                        z: value(op[6], op[7] as i8),
                    },
                    rotation: geometry_msgs::Quaternion {
                        x: value(op[8], op[8] as i8),
                        y: value(op[9], op[9] as i8),
                        z: value(op[10], op[10] as i8),
                        w: value(op[11], op[11] as i8),
                    },
                },
            };
            offered += 1;
            let _ = buffer.insert(&t, op[4] & 0x80 != 0);
        }
        let stats = buffer.stats();
        assert!(stats.frames <= limits.max_frames);
        assert_eq!(stats.stored + stats.rejected_total(), offered);
        for target in NAMES {
            for source in NAMES {
                for stamp in [0, 1_000_000_000, 15_500_000_000] {
                    if let Ok(t) = buffer.lookup(target, source, stamp) {
                        assert!(t.rotation.coords.iter().all(|v| v.is_finite()));
                    }
                }
            }
        }
    }
}

/// Target `ros1_xmlrpc`.
pub(crate) mod ros1_xmlrpc {
    use serocs_bridge::ros1::{http, xmlrpc};

    /// One input (see the target's description in fuzz_targets/ros1_xmlrpc.rs).
    pub(crate) fn run(data: &[u8]) {
        if let Ok(call) = xmlrpc::parse_call(data) {
            let doc = xmlrpc::encode_call(&call.method, &call.params);
            assert!(xmlrpc::parse_call(doc.as_bytes()).is_ok());
        }
        let _ = xmlrpc::parse_response(data);
        let _ = http::read_message(&mut std::io::BufReader::new(data));
    }
}
