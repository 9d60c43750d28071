//! The simulated controller against a minimal hand-written client that follows the byte
//! layouts of the notes (big-endian words, fixed offsets), not the project's codec, so the
//! simulator and the codec are checked independently.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::thread;
use std::time::{Duration, Instant};

use serocs_bridge::fanuc::sim::{SimConfig, SimController};

/// Big-endian words → bytes.
fn words(w: &[u32]) -> Vec<u8> {
    w.iter().flat_map(|x| x.to_be_bytes()).collect()
}

fn word(b: &[u8], i: usize) -> u32 {
    u32::from_be_bytes(b[4 * i..4 * i + 4].try_into().unwrap())
}

fn connect(addr: SocketAddr) -> TcpStream {
    let s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
    s
}

fn read_n(s: &mut TcpStream, n: usize) -> Vec<u8> {
    let mut b = vec![0; n];
    s.read_exact(&mut b).expect("bytes within the read timeout");
    b
}

/// JOINT_TRAJ_PT request (68 B) with `seq` and joints in the controller convention.
fn traj_pt(seq: i32, joints: [f32; 6]) -> Vec<u8> {
    let mut w = vec![0x40, 11, 2, 0, seq as u32];
    w.extend(joints.iter().map(|j| j.to_bits()));
    w.extend([0; 4]);
    w.extend([0.1f32.to_bits(), 5.0f32.to_bits()]);
    words(&w)
}

/// The 60-byte `ros_relay` reply: JOINT_POSITION, SERVICE_REPLY, `code`, `seq`, 10 × 0.0.
fn expected_reply(seq: i32, code: u32) -> Vec<u8> {
    let mut w = vec![0x38, 10, 3, code, seq as u32];
    w.extend([0; 10]);
    words(&w)
}

/// The REP's golden request (seq 1, velocity 0.1, duration 5.0), from the notes.
const GOLDEN_TRAJ_PT: [u32; 17] = [
    0x40,
    0x0B,
    0x02,
    0x00,
    0x01,
    0x8000_0000,
    0x3EA7_CDE8,
    0xBF5D_9E57,
    0xC049_0FDB,
    0x3F34_815F,
    0xC049_0FDB,
    0,
    0,
    0,
    0,
    0x3DCC_CCCD,
    0x40A0_0000,
];

/// Reads state packets until one JOINT_POSITION matches `pred` (bounded).
fn state_until(s: &mut TcpStream, mut pred: impl FnMut(&[f32; 6]) -> bool) -> [f32; 6] {
    let end = Instant::now() + Duration::from_secs(5);
    while Instant::now() < end {
        let head = read_n(s, 8);
        let len = word(&head, 0) as usize;
        let body = read_n(s, len - 4);
        if word(&head, 1) == 10 {
            let j: [f32; 6] = std::array::from_fn(|i| f32::from_bits(word(&body, 3 + i)));
            if pred(&j) {
                return j;
            }
        }
    }
    panic!("state never matched");
}

#[test]
fn state_port_sends_joint_position_every_cycle_and_status_every_11th() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let mut s = connect(sim.state_addr());
    let mut kinds = Vec::new();
    for _ in 0..36 {
        let head = read_n(&mut s, 16);
        let (len, kind, comm, reply) = (
            word(&head, 0),
            word(&head, 1),
            word(&head, 2),
            word(&head, 3),
        );
        assert_eq!((comm, reply), (1, 0), "topics only");
        let body = read_n(&mut s, len as usize - 12);
        match kind {
            10 => {
                assert_eq!(len, 0x38);
                assert_eq!(word(&body, 0), 0, "sequence 0");
                assert!((6..10).all(|i| word(&body, 1 + i) == 0), "slots 7-10 zero");
            }
            13 => {
                assert_eq!(len, 0x28);
                // drives 1, e-stop 0, error 0, in_error 0, in_motion 0, AUTO, possible 1
                assert_eq!(
                    (0..7).map(|i| word(&body, i)).collect::<Vec<_>>(),
                    [1, 0, 0, 0, 0, 2, 1]
                );
            }
            other => panic!("unexpected msg_type {other} on the state port"),
        }
        kinds.push(kind);
    }
    let status_at: Vec<usize> = (0..kinds.len()).filter(|&i| kinds[i] == 13).collect();
    // After JOINT_POSITION number 11, 22 and 33 (counting from 1).
    assert_eq!(status_at, [11, 23, 35], "{kinds:?}");
}

#[test]
fn relay_acks_then_executes_stops_and_ignores_other_specials() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let mut m = connect(sim.motion_addr());
    let mut st = connect(sim.state_addr());
    m.write_all(&words(&GOLDEN_TRAJ_PT)).unwrap();
    assert_eq!(read_n(&mut m, 60), expected_reply(1, 1));
    // The state reports the controller-convention joints that were sent, once reached.
    let golden: [f32; 6] = std::array::from_fn(|i| f32::from_bits(GOLDEN_TRAJ_PT[5 + i]));
    state_until(&mut st, |j| (0..6).all(|i| (j[i] - golden[i]).abs() < 1e-5));
    // −1, −2, −3 get no reply: the next bytes on the wire are the reply to the STOP.
    for seq in [-1, -2, -3, -7] {
        m.write_all(&traj_pt(seq, [0.0; 6])).unwrap();
    }
    m.write_all(&traj_pt(-4, [0.0; 6])).unwrap();
    assert_eq!(read_n(&mut m, 60), expected_reply(-4, 1));
    let c = sim.counters();
    assert_eq!((c.ignored, c.stops, c.points), (4, 1, 1));
    // A STOP mid-motion halts the arm short of the target.
    m.write_all(&traj_pt(2, [2.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .unwrap();
    assert_eq!(read_n(&mut m, 60), expected_reply(2, 1));
    let moving = state_until(&mut st, |j| j[0] > 0.3);
    m.write_all(&traj_pt(-4, [0.0; 6])).unwrap();
    assert_eq!(read_n(&mut m, 60), expected_reply(-4, 1));
    let mut last = moving;
    let mut same = 0;
    let rest = state_until(&mut st, |j| {
        same = if *j == last { same + 1 } else { 0 };
        last = *j;
        same >= 3
    });
    assert!(
        rest[0] > moving[0] && rest[0] < 1.9,
        "stopped at {}",
        rest[0]
    );
}

#[test]
fn out_of_range_point_gets_success_then_failure_then_disconnect_and_re_accept() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let mut m = connect(sim.motion_addr());
    // J1 = 3.0 rad is beyond ±170°.
    m.write_all(&traj_pt(0, [3.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .unwrap();
    assert_eq!(read_n(&mut m, 60), expected_reply(0, 1));
    assert_eq!(read_n(&mut m, 60), expected_reply(0, 2));
    let mut rest = [0u8; 1];
    assert_eq!(m.read(&mut rest).unwrap(), 0, "the controller disconnects");
    // The TP J3 is checked in the URDF convention: J3_urdf = J3_fanuc + J2 = 2.5 + 1.4 > 213°.
    let mut m = connect(sim.motion_addr());
    m.write_all(&traj_pt(5, [0.0, 1.4, 2.5, 0.0, 0.0, 0.0]))
        .unwrap();
    assert_eq!(read_n(&mut m, 60), expected_reply(5, 1));
    assert_eq!(read_n(&mut m, 60), expected_reply(5, 2));
    assert_eq!(sim.counters().motion_clients, 2);
}

#[test]
fn one_client_per_port_the_next_is_served_after_a_disconnect() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let mut first = connect(sim.state_addr());
    read_n(&mut first, 60);
    let mut second = connect(sim.state_addr()); // sits in the backlog
    second
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut b = [0u8; 4];
    let err = second.read(&mut b).unwrap_err();
    assert!(
        matches!(err.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut),
        "{err}"
    );
    drop(first);
    second
        .set_read_timeout(Some(Duration::from_secs(3)))
        .unwrap();
    let head = read_n(&mut second, 60);
    assert_eq!((word(&head, 0), word(&head, 1)), (0x38, 10));
    // Same on the motion port.
    let mut m1 = connect(sim.motion_addr());
    m1.write_all(&traj_pt(0, [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .unwrap();
    assert_eq!(read_n(&mut m1, 60), expected_reply(0, 1));
    let mut m2 = connect(sim.motion_addr());
    m2.write_all(&traj_pt(0, [0.0; 6])).unwrap();
    m2.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    assert!(
        m2.read(&mut b).is_err(),
        "second motion client is not served"
    );
    drop(m1);
    thread::sleep(Duration::from_millis(20));
    m2.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
    assert_eq!(read_n(&mut m2, 60), expected_reply(0, 1));
}

#[test]
fn a_foreign_message_desynchronises_like_karel() {
    // A 16-byte PING is read with the fixed 60-byte shape: it swallows 44 bytes of the next
    // packet, so the point after it is answered with the wrong sequence (what the notes warn of).
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let mut m = connect(sim.motion_addr());
    let mut bytes = words(&[0x0C, 1, 2, 0]);
    bytes.extend(traj_pt(7, [0.0; 6]));
    bytes.extend(traj_pt(8, [0.0; 6]));
    m.write_all(&bytes).unwrap();
    let reply = read_n(&mut m, 60);
    assert_eq!(word(&reply, 1), 10);
    assert_ne!(word(&reply, 4), 7, "the PING shifted the stream");
    assert!(sim.counters().foreign_packets >= 1);
}

#[test]
fn little_endian_option_swaps_every_word() {
    let mut config = SimConfig::ephemeral();
    config.byte_order = serocs_bridge::fanuc::codec::ByteOrder::LittleEndian;
    let sim = SimController::spawn(config).unwrap();
    let mut s = connect(sim.state_addr());
    let head = read_n(&mut s, 16);
    assert_eq!(&head[..8], &[0x38, 0, 0, 0, 10, 0, 0, 0]);
}
