//! The state port, as `ros_state` serves it (KAREL `ros_state.kl`, `libind_rs.kl`): a
//! JOINT_POSITION topic every cycle (sequence 0, slots 7–10 zero) and a STATUS topic every
//! 11th cycle. The socket is never read; a failed write ends the session.

use std::io::Write;
use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread;
use std::time::Instant;

use super::{SimShared, accept_loop};
use crate::fanuc::codec::encode;
use crate::fanuc::health::Port;
use crate::fanuc::message::{Body, CommType, JointPosition, Message};

pub(super) fn serve(listener: std::net::TcpListener, shared: Arc<SimShared>) {
    accept_loop(listener, &shared, Port::State, |stream, generation| {
        session(stream, &shared, generation);
    });
}

fn session(mut stream: TcpStream, shared: &SimShared, generation: u64) {
    let config = &shared.config;
    let mut out = [0u8; 60];
    let mut next = Instant::now();
    let mut count = 0u32;
    while !shared.stopping() && shared.drops.load(Ordering::Acquire) == generation {
        let now = Instant::now();
        let (q, status) = {
            let mut w = shared.world();
            w.advance(now);
            (w.motion.sample().positions, w.status())
        };
        let position = Message {
            comm: CommType::Topic,
            body: Body::JointPosition(JointPosition {
                sequence: 0,
                joints: config.conversion.to_wire(&q),
            }),
        };
        let n = encode(&position, config.byte_order, &mut out).expect("60 bytes");
        if stream.write_all(&out[..n]).is_err() {
            return;
        }
        // stat_count runs until it reaches sloop_div (10), then resets: every 11th cycle.
        count += 1;
        if count >= config.status_every.max(1) {
            count = 0;
            let msg = Message {
                comm: CommType::Topic,
                body: Body::Status(status),
            };
            let n = encode(&msg, config.byte_order, &mut out).expect("44 bytes");
            if stream.write_all(&out[..n]).is_err() {
                return;
            }
        }
        next += config.state_period;
        let now = Instant::now();
        if next > now {
            thread::sleep(next - now);
        } else {
            next = now;
        }
    }
}
