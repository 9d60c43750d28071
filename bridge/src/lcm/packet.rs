//! LC02 (short) and LC03 (fragment) datagrams of the LCM UDP multicast protocol
//! (`docs/content/udp-multicast-protocol.md`, `lcm/udpm_util.h`). Sans-IO: bytes in, bytes out.
//! All integers are big-endian.

use thiserror::Error;

/// Magic of a short message: "LC02".
pub const MAGIC_SHORT: u32 = 0x4c43_3032;
/// Magic of a fragment: "LC03".
pub const MAGIC_FRAGMENT: u32 = 0x4c43_3033;
/// Longest channel name liblcm publishes or accepts.
pub const MAX_CHANNEL_LEN: usize = 63;
/// A message is sent short iff channel + NUL + payload fit in this many bytes (65507, the IPv4
/// UDP maximum, less the 8-byte header).
pub const SHORT_MESSAGE_MAX_SIZE: usize = 65499;
/// Data bytes per fragment (channel included in fragment 0), as liblcm sends.
pub const FRAGMENT_MAX_PAYLOAD: usize = 65487;
/// Largest datagram this module produces or expects.
pub const MAX_DATAGRAM: usize = 65507;
/// liblcm's self-test channel: its traffic is not application data.
pub const SELF_TEST_CHANNEL: &str = "LCM_SELF_TEST";

const SHORT_HEADER: usize = 8;
const FRAGMENT_HEADER: usize = 20;

/// A parsed datagram borrowing its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Packet<'a> {
    /// A whole message in one datagram.
    Short {
        /// The sender's sequence number.
        seq: u32,
        /// Channel name.
        channel: &'a str,
        /// The message bytes (fingerprint first).
        payload: &'a [u8],
    },
    /// One fragment of a larger message.
    Fragment(Fragment<'a>),
}

/// One LC03 fragment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fragment<'a> {
    /// Sequence number, the same in every fragment of one message.
    pub seq: u32,
    /// Total payload bytes of the message (channel not counted).
    pub payload_size: u32,
    /// Where `data` sits within the payload.
    pub fragment_offset: u32,
    /// Index of this fragment, `0..n_fragments`.
    pub fragment_number: u16,
    /// Fragments in the message.
    pub n_fragments: u16,
    /// The channel, present in fragment 0 only.
    pub channel: Option<&'a str>,
    /// This fragment's payload bytes.
    pub data: &'a [u8],
}

/// Why a datagram was not understood.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum PacketError {
    /// Shorter than its header.
    #[error("datagram of {0} bytes is shorter than its header")]
    Truncated(usize),
    /// Neither LC02 nor LC03.
    #[error("unknown magic {0:#010x}")]
    BadMagic(u32),
    /// No NUL after the channel name, or the name is longer than 63 bytes.
    #[error("channel name missing its NUL or longer than {MAX_CHANNEL_LEN} bytes")]
    BadChannel,
    /// The channel is not UTF-8.
    #[error("channel name is not UTF-8")]
    ChannelNotUtf8,
    /// Fragment numbering or sizes are inconsistent.
    #[error("inconsistent fragment header: {0}")]
    BadFragment(&'static str),
}

fn be32(b: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn be16(b: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([b[at], b[at + 1]])
}

/// Splits `bytes` at the channel's NUL, checking its length and UTF-8.
fn channel(bytes: &[u8]) -> Result<(&str, &[u8]), PacketError> {
    let nul = bytes
        .iter()
        .take(MAX_CHANNEL_LEN + 1)
        .position(|&b| b == 0)
        .ok_or(PacketError::BadChannel)?;
    let name = std::str::from_utf8(&bytes[..nul]).map_err(|_| PacketError::ChannelNotUtf8)?;
    Ok((name, &bytes[nul + 1..]))
}

impl<'a> Packet<'a> {
    /// Parses one datagram. Never panics; every malformation is a [`PacketError`].
    pub fn parse(bytes: &'a [u8]) -> Result<Self, PacketError> {
        if bytes.len() < 4 {
            return Err(PacketError::Truncated(bytes.len()));
        }
        match be32(bytes, 0) {
            MAGIC_SHORT => {
                if bytes.len() < SHORT_HEADER {
                    return Err(PacketError::Truncated(bytes.len()));
                }
                let (channel, payload) = channel(&bytes[SHORT_HEADER..])?;
                Ok(Packet::Short {
                    seq: be32(bytes, 4),
                    channel,
                    payload,
                })
            }
            MAGIC_FRAGMENT => {
                if bytes.len() < FRAGMENT_HEADER {
                    return Err(PacketError::Truncated(bytes.len()));
                }
                let seq = be32(bytes, 4);
                let payload_size = be32(bytes, 8);
                let fragment_offset = be32(bytes, 12);
                let fragment_number = be16(bytes, 16);
                let n_fragments = be16(bytes, 18);
                if n_fragments == 0 || fragment_number >= n_fragments {
                    return Err(PacketError::BadFragment("fragment number out of range"));
                }
                let body = &bytes[FRAGMENT_HEADER..];
                let (channel, data) = if fragment_number == 0 {
                    let (c, d) = channel(body)?;
                    (Some(c), d)
                } else {
                    (None, body)
                };
                if u64::from(fragment_offset) + data.len() as u64 > u64::from(payload_size) {
                    return Err(PacketError::BadFragment(
                        "fragment runs past the payload size",
                    ));
                }
                Ok(Packet::Fragment(Fragment {
                    seq,
                    payload_size,
                    fragment_offset,
                    fragment_number,
                    n_fragments,
                    channel,
                    data,
                }))
            }
            other => Err(PacketError::BadMagic(other)),
        }
    }
}

/// Why a message cannot be framed.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// Longer than 63 bytes, empty, or holding a NUL.
    #[error("channel {0:?} is empty, longer than {MAX_CHANNEL_LEN} bytes or holds a NUL")]
    BadChannel(String),
    /// More than 65535 fragments (about 4 GiB).
    #[error("message of {0} bytes needs more than 65535 fragments")]
    TooLarge(usize),
}

/// Frames one message into datagrams exactly as liblcm's `lcm_udpm_publish` does: LC02 when
/// channel + NUL + payload ≤ [`SHORT_MESSAGE_MAX_SIZE`], else LC03 fragments of
/// [`FRAGMENT_MAX_PAYLOAD`] data bytes (channel included in the first).
///
/// `emit` is called once per datagram, in order, with a buffer reused between calls.
pub fn frame(
    seq: u32,
    channel: &str,
    payload: &[u8],
    scratch: &mut Vec<u8>,
    mut emit: impl FnMut(&[u8]),
) -> Result<usize, FrameError> {
    if channel.is_empty() || channel.len() > MAX_CHANNEL_LEN || channel.as_bytes().contains(&0) {
        return Err(FrameError::BadChannel(channel.into()));
    }
    let chan_nul = channel.len() + 1;
    if chan_nul + payload.len() <= SHORT_MESSAGE_MAX_SIZE {
        scratch.clear();
        scratch.extend_from_slice(&MAGIC_SHORT.to_be_bytes());
        scratch.extend_from_slice(&seq.to_be_bytes());
        scratch.extend_from_slice(channel.as_bytes());
        scratch.push(0);
        scratch.extend_from_slice(payload);
        emit(scratch);
        return Ok(1);
    }
    let total = chan_nul + payload.len();
    let n = total.div_ceil(FRAGMENT_MAX_PAYLOAD);
    let n_fragments = u16::try_from(n).map_err(|_| FrameError::TooLarge(payload.len()))?;
    let payload_size =
        u32::try_from(payload.len()).map_err(|_| FrameError::TooLarge(payload.len()))?;
    let mut offset = 0usize;
    for number in 0..n_fragments {
        scratch.clear();
        scratch.extend_from_slice(&MAGIC_FRAGMENT.to_be_bytes());
        scratch.extend_from_slice(&seq.to_be_bytes());
        scratch.extend_from_slice(&payload_size.to_be_bytes());
        scratch.extend_from_slice(&(offset as u32).to_be_bytes());
        scratch.extend_from_slice(&number.to_be_bytes());
        scratch.extend_from_slice(&n_fragments.to_be_bytes());
        let room = if number == 0 {
            scratch.extend_from_slice(channel.as_bytes());
            scratch.push(0);
            FRAGMENT_MAX_PAYLOAD - chan_nul
        } else {
            FRAGMENT_MAX_PAYLOAD
        };
        let end = (offset + room).min(payload.len());
        scratch.extend_from_slice(&payload[offset..end]);
        emit(scratch);
        offset = end;
    }
    Ok(usize::from(n_fragments))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(seq: u32, channel: &str, payload: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        frame(seq, channel, payload, &mut Vec::new(), |d| {
            out.push(d.to_vec())
        })
        .unwrap();
        out
    }

    #[test]
    fn short_message_golden_bytes() {
        let d = frames(7, "AB", &[0xde, 0xad]);
        assert_eq!(
            d,
            vec![vec![
                0x4c, 0x43, 0x30, 0x32, 0, 0, 0, 7, b'A', b'B', 0, 0xde, 0xad
            ]]
        );
        assert_eq!(
            Packet::parse(&d[0]).unwrap(),
            Packet::Short {
                seq: 7,
                channel: "AB",
                payload: &[0xde, 0xad]
            }
        );
    }

    #[test]
    fn the_short_limit_is_liblcms() {
        // channel "X" + NUL + payload = 65499 → one LC02 datagram of 65507 bytes.
        let d = frames(1, "X", &vec![1; SHORT_MESSAGE_MAX_SIZE - 2]);
        assert_eq!((d.len(), d[0].len()), (1, MAX_DATAGRAM));
        let d = frames(1, "X", &vec![1; SHORT_MESSAGE_MAX_SIZE - 1]);
        assert_eq!(d.len(), 2);
        assert_eq!(&d[0][..4], b"LC03");
    }

    #[test]
    fn fragments_follow_lcm_udpm_publish() {
        let payload: Vec<u8> = (0..200_000u32).map(|i| (i % 251) as u8).collect();
        let d = frames(0x01020304, "SEROCS_PLAN", &payload);
        // (12 + 200000) / 65487 rounded up = 4 fragments.
        assert_eq!(d.len(), 4);
        let mut rebuilt = vec![0u8; payload.len()];
        for (i, dg) in d.iter().enumerate() {
            assert!(dg.len() <= MAX_DATAGRAM);
            let Packet::Fragment(f) = Packet::parse(dg).unwrap() else {
                panic!("not LC03")
            };
            assert_eq!(
                (f.seq, f.payload_size, f.fragment_number, f.n_fragments),
                (0x01020304, 200_000, i as u16, 4)
            );
            assert_eq!(f.channel, (i == 0).then_some("SEROCS_PLAN"));
            if i == 0 {
                assert_eq!(f.fragment_offset, 0);
                assert_eq!(f.data.len(), FRAGMENT_MAX_PAYLOAD - 12);
            }
            let o = f.fragment_offset as usize;
            rebuilt[o..o + f.data.len()].copy_from_slice(f.data);
        }
        assert_eq!(rebuilt, payload);
        // Header golden bytes of fragment 1: magic, seq, payload_size, offset 65475, 1, 4.
        assert_eq!(
            &d[1][..20],
            &[
                0x4c, 0x43, 0x30, 0x33, 1, 2, 3, 4, 0, 0x03, 0x0d, 0x40, 0, 0, 0xff, 0xc3, 0, 1, 0,
                4
            ]
        );
    }

    #[test]
    fn hostile_datagrams_are_errors() {
        assert_eq!(Packet::parse(b"LC0"), Err(PacketError::Truncated(3)));
        assert_eq!(
            Packet::parse(b"XXXXYYYY"),
            Err(PacketError::BadMagic(0x58585858))
        );
        assert_eq!(
            Packet::parse(b"LC02\0\0\0\0ABC"),
            Err(PacketError::BadChannel)
        );
        let long = [b"LC02\0\0\0\0".as_slice(), &[b'a'; 64], &[0]].concat();
        assert_eq!(Packet::parse(&long), Err(PacketError::BadChannel));
        assert_eq!(
            Packet::parse(b"LC02\0\0\0\0\xff\0"),
            Err(PacketError::ChannelNotUtf8)
        );
        let mut f = frames(1, "C", &vec![0; 70_000])[1].clone();
        f[18..20].copy_from_slice(&1u16.to_be_bytes()); // number 1 of 1
        assert!(matches!(
            Packet::parse(&f),
            Err(PacketError::BadFragment(_))
        ));
        let mut f = frames(1, "C", &vec![0; 70_000])[1].clone();
        f[8..12].copy_from_slice(&10u32.to_be_bytes()); // payload_size smaller than offset
        assert!(matches!(
            Packet::parse(&f),
            Err(PacketError::BadFragment(_))
        ));
        assert!(frame(0, &"c".repeat(64), &[], &mut Vec::new(), |_| {}).is_err());
        assert!(frame(0, "", &[], &mut Vec::new(), |_| {}).is_err());
    }
}
