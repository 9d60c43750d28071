//! The motion port, as `ros_relay` serves it (KAREL `ros_relay.kl`, `libind_pkt.kl`).
//!
//! The request is read the way KAREL reads it, not with the project's decoder: a fixed
//! 60-byte shape (length, msg_type, comm_type, reply_code, sequence, 10 joints), plus velocity
//! and duration only when `msg_type = 11` and `length ≥ 64`. The length field is never used
//! to skip bytes, so a foreign message desynchronises the stream exactly as on the real
//! controller.

use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread;
use std::time::{Duration, Instant};

use serocs_control::motion::TrajectoryPoint;

use super::{SimShared, accept_loop};
use crate::fanuc::codec::{encode, read_i32};
use crate::fanuc::health::Port;
use crate::fanuc::message::{MAX_JOINTS, Message, ReplyCode, msg_type, special_seq};

/// Polling period while waiting for the motion's ready flag.
const READY_POLL: Duration = Duration::from_millis(1);

pub(super) fn serve(listener: std::net::TcpListener, shared: Arc<SimShared>) {
    accept_loop(listener, &shared, Port::Motion, |stream, generation| {
        let _ = session(stream, &shared, generation);
    });
}

/// Why a session ends early.
fn gone() -> io::Error {
    io::Error::new(io::ErrorKind::ConnectionAborted, "session ended")
}

fn alive(shared: &SimShared, generation: u64) -> io::Result<()> {
    if shared.stopping() || shared.drops.load(Ordering::Acquire) != generation {
        Err(gone())
    } else {
        Ok(())
    }
}

/// Reads exactly `buf.len()` bytes, checking for shutdown and dropped connections.
fn read_exact(
    stream: &mut TcpStream,
    buf: &mut [u8],
    shared: &SimShared,
    generation: u64,
) -> io::Result<()> {
    let mut got = 0;
    while got < buf.len() {
        alive(shared, generation)?;
        match stream.read(&mut buf[got..]) {
            Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => got += n,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

fn reply(
    stream: &mut TcpStream,
    shared: &SimShared,
    generation: u64,
    sequence: i32,
    code: ReplyCode,
) -> io::Result<()> {
    if code == ReplyCode::Success {
        let lost = shared
            .acks_to_lose
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| n.checked_sub(1))
            .is_ok();
        if lost {
            return Ok(());
        }
        let delay = Duration::from_micros(shared.ack_delay_us.load(Ordering::Acquire));
        let until = Instant::now() + delay;
        while Instant::now() < until {
            alive(shared, generation)?;
            thread::sleep((until - Instant::now()).min(Duration::from_millis(5)));
        }
    }
    let mut out = [0u8; 60];
    let n = encode(
        &Message::relay_reply(sequence, code),
        shared.config.byte_order,
        &mut out,
    )
    .expect("a reply is 60 bytes");
    stream.write_all(&out[..n])
}

fn session(mut stream: TcpStream, shared: &SimShared, generation: u64) -> io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_millis(20)))?;
    let order = shared.config.byte_order;
    let mut buf = [0u8; 68];
    loop {
        read_exact(&mut stream, &mut buf[..60], shared, generation)?;
        let length = read_i32(&buf, 0, order);
        let kind = read_i32(&buf, 4, order);
        let sequence = read_i32(&buf, 16, order);
        if kind == msg_type::JOINT_TRAJ_PT && length >= 64 {
            read_exact(&mut stream, &mut buf[60..68], shared, generation)?;
        } else if kind != msg_type::JOINT_TRAJ_PT {
            shared.counters().foreign_packets += 1;
        }
        if sequence < 0 {
            if sequence == special_seq::STOP_TRAJECTORY {
                shared.counters().stops += 1;
                shared.world().motion.stop();
                reply(
                    &mut stream,
                    shared,
                    generation,
                    sequence,
                    ReplyCode::Success,
                )?;
            } else {
                shared.counters().ignored += 1;
            }
            continue;
        }
        {
            let mut c = shared.counters();
            c.points += 1;
            c.last_sequence = sequence.into();
        }
        // Ack first, then check and execute (the TP program latches the point later).
        reply(
            &mut stream,
            shared,
            generation,
            sequence,
            ReplyCode::Success,
        )?;
        let mut joints = [0.0f32; MAX_JOINTS];
        for (i, j) in joints.iter_mut().enumerate() {
            *j = f32::from_bits(read_i32(&buf, 20 + 4 * i, order) as u32);
        }
        let Ok(q) = shared.config.check_range(&joints) else {
            shared.counters().failures += 1;
            reply(
                &mut stream,
                shared,
                generation,
                sequence,
                ReplyCode::Failure,
            )?;
            return Ok(()); // and disconnect
        };
        // WAIT FOR F[rdy]; write PR[1]; raise F[drdy]; the TP program latches it.
        loop {
            alive(shared, generation)?;
            {
                let mut w = shared.world();
                w.advance(Instant::now());
                if w.ready_for_next() {
                    w.motion
                        .set_target(TrajectoryPoint::at(q))
                        .expect("checked against the same limits");
                    break;
                }
            }
            thread::sleep(READY_POLL);
        }
        shared.counters().points_executed += 1;
    }
}
