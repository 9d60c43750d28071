//! FanucClient against the simulated controller over loopback (ephemeral ports, bounded waits).

use std::net::TcpListener;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::thread;
use std::time::{Duration, Instant};

use serocs_bridge::fanuc::client::{FanucClient, FanucClientConfig};
use serocs_bridge::fanuc::codec::DecodeError;
use serocs_bridge::fanuc::health::{LinkError, LinkHealth, Port};
use serocs_bridge::fanuc::message::TriState;
use serocs_bridge::fanuc::motion_link::JointCommand;
use serocs_bridge::fanuc::sim::{SimConfig, SimController};
use serocs_control::motion::JointVector;

/// Polls `cond` every 5 ms for at most `limit`; panics with `what` on timeout.
fn wait_for(what: &str, limit: Duration, mut cond: impl FnMut() -> bool) {
    let end = Instant::now() + limit;
    while !cond() {
        assert!(Instant::now() < end, "timed out waiting for: {what}");
        thread::sleep(Duration::from_millis(5));
    }
}

fn client_for(sim: &SimController) -> FanucClientConfig {
    FanucClientConfig::new(sim.motion_addr(), sim.state_addr())
}

fn at(q: [f64; 6]) -> JointCommand {
    JointCommand {
        positions: JointVector::from(q),
        velocities: None,
    }
}

/// Shuts the client down on another thread; panics if that takes longer than 5 s.
fn shutdown_bounded(client: FanucClient) {
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        client.shutdown();
        let _ = tx.send(());
    });
    rx.recv_timeout(Duration::from_secs(5))
        .expect("FanucClient::shutdown hung");
}

#[test]
fn streams_a_50_point_trajectory_and_reaches_the_final_joints() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let client = FanucClient::connect(client_for(&sim));
    wait_for("first state", Duration::from_secs(3), || {
        client.state().is_some()
    });
    let start = JointVector::zeros();
    let goal = JointVector::from([0.6, -0.3, 0.4, 1.0, -0.5, 1.5]);
    for i in 1..=50 {
        let s = f64::from(i) / 50.0;
        let q = start + (goal - start) * s;
        client.command(JointCommand {
            positions: q,
            velocities: Some((goal - start) / 2.0),
        });
        // One point in flight: hand the next over once this one is on the wire.
        wait_for("point sent", Duration::from_secs(3), || {
            client.health().counters.points_sent == u64::from(i as u32)
        });
    }
    wait_for("final joints reached", Duration::from_secs(5), || {
        client
            .state()
            .is_some_and(|s| (s.positions - goal).amax() < 1e-4)
    });
    let h = client.health();
    assert_eq!(h.fault, None, "{h:?}");
    assert_eq!(h.counters.points_sent, 50);
    wait_for("all acked", Duration::from_secs(3), || {
        client.health().counters.acks == 50
    });
    let c = sim.counters();
    assert_eq!((c.points, c.failures, c.last_sequence), (50, 0, 49));
    // The controller's own view agrees (J2/J3 converted consistently on both sides).
    assert!((sim.joints().positions - goal).amax() < 1e-4);
    shutdown_bounded(client);
    wait_for("STOP on shutdown", Duration::from_secs(2), || {
        sim.counters().stops >= 1
    });
}

#[test]
fn e_stop_mid_motion_is_reported_and_motion_stops() {
    let mut config = SimConfig::ephemeral();
    config.speed_override = 0.1; // a slow, long move
    let sim = SimController::spawn(config).unwrap();
    let client = FanucClient::connect(client_for(&sim));
    wait_for("first state", Duration::from_secs(3), || {
        client.state().is_some()
    });
    client.command(at([1.5, 0.0, 0.0, 0.0, 0.0, 0.0]));
    wait_for("arm moving", Duration::from_secs(3), || {
        sim.joints().velocities[0] > 0.3
    });
    sim.set_e_stop(true);
    wait_for("e-stop reported", Duration::from_secs(2), || {
        client.state().and_then(|s| s.status).is_some_and(|st| {
            st.e_stopped == TriState::True
                && st.motion_possible == TriState::False
                && st.drives_powered == TriState::False
        })
    });
    let q1 = client.state().unwrap().positions;
    assert!(q1[0] > 0.0 && q1[0] < 1.4, "stopped mid-way, at {}", q1[0]);
    // Several state cycles later the arm has not moved.
    let seen = client.health().counters.state_messages;
    wait_for("more state", Duration::from_secs(2), || {
        client.health().counters.state_messages >= seen + 4
    });
    assert_eq!(client.state().unwrap().positions, q1);
    assert!(!sim.joints().in_motion);
    shutdown_bounded(client);
}

#[test]
fn killed_controller_reconnect_resends_nothing_stale_and_faults() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let (motion_addr, state_addr) = (sim.motion_addr(), sim.state_addr());
    let mut cfg = client_for(&sim);
    cfg.backoff_max = Duration::from_millis(100);
    let client = FanucClient::connect(cfg);
    wait_for("connected", Duration::from_secs(3), || {
        client.health().motion_connected
    });
    for i in 0..10 {
        client.command(at([0.01 * f64::from(i), 0.0, 0.0, 0.0, 0.0, 0.0]));
        thread::sleep(Duration::from_millis(8));
    }
    wait_for("streaming", Duration::from_secs(3), || {
        client.health().counters.acks >= 3
    });
    sim.shutdown(); // the controller dies mid-stream
    // The loop keeps handing setpoints over while the controller is gone.
    client.command(at([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]));
    wait_for("fault seen", Duration::from_secs(3), || {
        let h = client.health();
        !h.motion_connected
            && matches!(
                h.fault,
                Some(LinkError::Disconnected {
                    port: Port::Motion,
                    ..
                })
            )
    });
    client.command(at([0.6, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let mut config = SimConfig::ephemeral();
    config.motion_port = motion_addr.port();
    config.state_port = state_addr.port();
    let sim = SimController::spawn(config).unwrap();
    // (The client may also have connected into the dying controller's backlog: count the
    // new controller's clients, not the client's connects.)
    wait_for("reconnected", Duration::from_secs(3), || {
        client.health().motion_connected && sim.counters().motion_clients == 1
    });
    wait_for("STOP first", Duration::from_secs(2), || {
        sim.counters().stops == 1
    });
    // Still faulted: the setpoints from before are not replayed.
    client.command(at([0.7, 0.0, 0.0, 0.0, 0.0, 0.0]));
    thread::sleep(Duration::from_millis(150));
    assert_eq!(sim.counters().points, 0, "{:?}", sim.counters());
    assert!(client.health().fault.is_some());
    // The cell acknowledges the fault; streaming resumes from sequence 0 with the new setpoint.
    client.clear_fault();
    client.command(at([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]));
    wait_for("new point", Duration::from_secs(2), || {
        sim.counters().points == 1
    });
    assert_eq!(sim.counters().last_sequence, 0);
    wait_for("executed", Duration::from_secs(3), || {
        (sim.joints().positions[0] - 0.2).abs() < 1e-6
    });
    shutdown_bounded(client);
}

#[test]
fn out_of_limit_point_gets_failure_which_is_surfaced() {
    let mut config = SimConfig::ephemeral();
    config.limits.upper[0] = 1.0; // the controller's limit is tighter than the client's
    let sim = SimController::spawn(config).unwrap();
    let client = FanucClient::connect(client_for(&sim));
    wait_for("connected", Duration::from_secs(3), || {
        client.health().motion_connected
    });
    client.command(at([1.5, 0.0, 0.0, 0.0, 0.0, 0.0]));
    wait_for("rejection", Duration::from_secs(3), || {
        client.health().fault == Some(LinkError::Rejected { sequence: 0 })
    });
    let h = client.health();
    assert_eq!(h.counters.failures, 1);
    assert_eq!(sim.counters().failures, 1);
    assert_eq!(sim.joints().positions[0], 0.0, "not executed");
    wait_for("reconnected", Duration::from_secs(3), || {
        client.health().counters.motion_connects >= 2
    });
    shutdown_bounded(client);
}

#[test]
fn lost_ack_times_out_and_a_delayed_one_does_not() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let mut cfg = client_for(&sim);
    cfg.motion.ack_timeout = Duration::from_millis(300);
    let client = FanucClient::connect(cfg);
    wait_for("connected", Duration::from_secs(3), || {
        client.health().motion_connected
    });
    sim.set_ack_delay(Duration::from_millis(100));
    client.command(at([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]));
    wait_for("delayed ack", Duration::from_secs(2), || {
        client.health().counters.acks == 1
    });
    assert_eq!(client.health().fault, None);
    sim.set_ack_delay(Duration::ZERO);
    sim.lose_acks(1);
    client.command(at([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]));
    wait_for("ack timeout", Duration::from_secs(2), || {
        client.health().fault == Some(LinkError::AckTimeout { sequence: 1 })
    });
    wait_for("STOP sent", Duration::from_secs(2), || {
        sim.counters().stops >= 1
    });
    assert_eq!(client.health().counters.ack_timeouts, 1);
    shutdown_bounded(client);
}

fn decode_error_on(h: &LinkHealth, port: Port) -> bool {
    matches!(h.last_error, Some(LinkError::Decode { port: p, .. }) if p == port)
        || matches!(h.fault, Some(LinkError::Decode { port: p, .. }) if p == port)
}

#[test]
fn garbage_from_the_controller_is_survived() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let client = FanucClient::connect(client_for(&sim));
    wait_for("state", Duration::from_secs(3), || {
        client.health().counters.state_messages > 2
    });
    wait_for("connected", Duration::from_secs(3), || {
        client.health().motion_connected
    });
    // State port: a garbage word where a length belongs.
    sim.send_garbage(Port::State, &[0xDE, 0xAD, 0xBE, 0xEF, 1, 2, 3])
        .unwrap();
    wait_for("state reconnect", Duration::from_secs(3), || {
        client.health().counters.state_connects >= 2
    });
    assert!(client.health().counters.decode_errors >= 1);
    let n = client.health().counters.state_messages;
    wait_for("state flows again", Duration::from_secs(3), || {
        client.health().counters.state_messages > n + 2
    });
    // Motion port: a 2 GiB length field.
    sim.send_garbage(Port::Motion, &[0x7F, 0xFF, 0xFF, 0xFF, 0, 0, 0, 10])
        .unwrap();
    wait_for("motion decode fault", Duration::from_secs(3), || {
        let h = client.health();
        matches!(
            h.fault,
            Some(LinkError::Decode {
                port: Port::Motion,
                error: DecodeError::LengthOutOfRange { .. }
            })
        )
    });
    wait_for("motion reconnect", Duration::from_secs(3), || {
        client.health().counters.motion_connects >= 2
    });
    shutdown_bounded(client);
}

#[test]
fn a_hostile_peer_with_a_2_gib_length_does_not_hang_the_client() {
    let motion = TcpListener::bind("127.0.0.1:0").unwrap();
    let state = TcpListener::bind("127.0.0.1:0").unwrap();
    let cfg = FanucClientConfig::new(motion.local_addr().unwrap(), state.local_addr().unwrap());
    let done = Arc::new(AtomicBool::new(false));
    let peer = |l: TcpListener| {
        let done = Arc::clone(&done);
        thread::spawn(move || {
            use std::io::Write;
            l.set_nonblocking(true).unwrap();
            let end = Instant::now() + Duration::from_secs(5);
            let mut held = Vec::new();
            while Instant::now() < end && !done.load(Ordering::Acquire) {
                if let Ok((mut s, _)) = l.accept() {
                    // 2 GiB length, then a trickle of junk, and the socket stays open.
                    let _ = s.write_all(&[0x7F, 0xFF, 0xFF, 0xFF, 0, 0, 0, 11, 0, 0]);
                    held.push(s);
                }
                thread::sleep(Duration::from_millis(5));
            }
        })
    };
    let (pm, ps) = (peer(motion), peer(state));
    let client = FanucClient::connect(cfg);
    wait_for("both decode errors", Duration::from_secs(3), || {
        let h = client.health();
        decode_error_on(&h, Port::Motion) && h.counters.decode_errors >= 2
    });
    client.command(at([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert!(client.state().is_none());
    shutdown_bounded(client);
    done.store(true, Ordering::Release);
    pm.join().unwrap();
    ps.join().unwrap();
}

#[test]
fn drives_off_holds_the_point_until_power_returns() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let client = FanucClient::connect(client_for(&sim));
    wait_for("connected", Duration::from_secs(3), || {
        client.health().motion_connected
    });
    sim.set_drives_powered(false);
    wait_for("drives off reported", Duration::from_secs(2), || {
        client.state().and_then(|s| s.status).is_some_and(|st| {
            st.drives_powered == TriState::False && st.motion_possible == TriState::False
        })
    });
    client.command(at([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]));
    wait_for("acked", Duration::from_secs(2), || {
        client.health().counters.acks == 1
    });
    thread::sleep(Duration::from_millis(100));
    assert_eq!(
        sim.joints().positions[0],
        0.0,
        "no motion without servo power"
    );
    assert_eq!(sim.counters().points_executed, 0);
    sim.set_drives_powered(true);
    wait_for(
        "executed after power returns",
        Duration::from_secs(3),
        || {
            client
                .state()
                .is_some_and(|s| (s.positions[0] - 0.3).abs() < 1e-6)
        },
    );
    assert_eq!(client.health().fault, None);
    shutdown_bounded(client);
}

#[test]
fn client_side_drop_closes_both_sockets_holds_off_then_reconnects() {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let client = FanucClient::connect(client_for(&sim));
    wait_for("connected", Duration::from_secs(3), || {
        let h = client.health();
        h.motion_connected && h.state_connected && client.state().is_some()
    });
    assert_eq!(
        (sim.counters().motion_clients, sim.counters().state_clients),
        (1, 1)
    );
    // The drill of a cable pull: this side closes both sockets and stays off for 2 s.
    client.drop_connections(Duration::from_secs(2));
    wait_for("both down", Duration::from_secs(2), || {
        let h = client.health();
        !h.motion_connected && !h.state_connected
    });
    assert!(matches!(
        client.health().last_error,
        Some(LinkError::Disconnected {
            kind: std::io::ErrorKind::ConnectionAborted,
            ..
        })
    ));
    // Held off: the controller has seen no new client well inside the 2 s.
    thread::sleep(Duration::from_millis(200));
    assert_eq!(
        (sim.counters().motion_clients, sim.counters().state_clients),
        (1, 1)
    );
    // Then both reconnect by themselves and the state flows again.
    wait_for("reconnected", Duration::from_secs(10), || {
        let h = client.health();
        h.motion_connected
            && h.state_connected
            && sim.counters().motion_clients == 2
            && sim.counters().state_clients == 2
            && client
                .state()
                .is_some_and(|s| s.age < Duration::from_millis(100))
    });
    shutdown_bounded(client);
}
