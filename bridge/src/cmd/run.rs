//! `serocs run`: the whole system in one command.
//!
//! With no arguments: the simulated FANUC controller in-process on loopback, a simulated
//! human performing the four motions, the semi-adaptable predictor (trained at start-up from
//! the shipped synthetic set unless a model file is given), the cell at the configured rate,
//! LCM telemetry, the ROS 1 node (joins a master when one is reachable), MCAP recording, a live
//! status line, and the session's safety, efficiency and prediction error at the end.
//!
//! Threads (see docs/architecture.md): this thread runs the control tick at absolute deadlines
//! (under SCHED_FIFO when permitted), plus an extra tick as soon as a fresh controller state
//! arrives, and touches only non-blocking handles — the FANUC client's latest-state/
//! latest-command slots, the planner thread's request/reply slots (CFS replans never run in
//! the tick), and drop-oldest queues to the LCM publisher, the ROS bridge and the recorder.
//! Every other thread belongs to one of those components.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use nalgebra::Vector3;
use serocs_bridge::config::{ControllerMode, Endianness, HumanSource, RunConfig};
use serocs_bridge::drill::{Capabilities, Drill, DrillTargets, Injection};
use serocs_bridge::fanuc::client::{FanucClient, FanucClientConfig};
use serocs_bridge::fanuc::codec::ByteOrder;
use serocs_bridge::fanuc::joints::JointConversion;
use serocs_bridge::fanuc::message::TriState;
use serocs_bridge::fanuc::motion_link::JointCommand;
use serocs_bridge::fanuc::sim::{SimConfig, SimController};
use serocs_bridge::fanuc::telemetry::link_telemetry;
use serocs_bridge::human_feed::{self, HumanFeed};
use serocs_bridge::planner_thread::PlannerThread;
use serocs_bridge::rt::cpu;
use serocs_bridge::rt::stats::Histogram;
use serocs_bridge::rt::{Ticker, Trigger};
use serocs_bridge::shutdown::{Shutdown, ShutdownReason};
use serocs_control::cell::{Cell, CellInput, MeasuredState};
use serocs_control::cfs::CfsPlanner;
use serocs_control::metrics::{Frame, TrialAccumulator};
use serocs_control::predict::PredictorKind;
use serocs_control::robot::{JointVector, RobotModel};
use serocs_control::sim::sensing::SensorParams;
use serocs_control::study::{StudyConfig, reference_run};
use serocs_control::telemetry::{TimingTelemetry, fault};
use serocs_control::workcell::Workcell;

use super::experiment::{default_urdf, models};

/// Arguments of `serocs run`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// TOML configuration (see docs/serocs.toml); every key is optional.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one configuration key, e.g. `--set ssa.d_min=0.2` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Run for this many seconds (overrides `run.duration_s`; 0 = until Ctrl-C).
    #[arg(long, allow_negative_numbers = true,
          value_parser = super::arg::real(serocs_bridge::config::DURATION_S))]
    duration: Option<f64>,
    /// Controller address: a real FANUC controller instead of the simulator.
    #[arg(long)]
    controller: Option<String>,
    /// Where to record the session (overrides `record.path`).
    #[arg(long)]
    record: Option<PathBuf>,
    /// The predictor (`none`, `lr`, `lr-rls`, `nn`, `semi-adaptive`).
    #[arg(long)]
    predictor: Option<String>,
    /// Model file from `serocs train`.
    #[arg(long)]
    model: Option<PathBuf>,
    /// No progress bar or status line.
    #[arg(long)]
    quiet: bool,
    /// Print a timing report (tick jitter, latency, CPU per thread) at the end.
    #[arg(long)]
    bench: bool,
    /// Fault drill `KIND@T[+DUR]`, seconds of session time (repeatable; kinds in
    /// docs/serocs.toml `[faults]`), e.g. `--inject estop@5+1`.
    #[arg(long = "inject", value_name = "KIND@T[+DUR]")]
    inject: Vec<Injection>,
    /// ROS arguments: remappings `from:=to`, `__name:=`, `__ns:=`, `__master:=`, `__ip:=`.
    #[arg(value_name = "ROS_ARG", value_parser = ros_arg)]
    ros_args: Vec<String>,
}

/// Accepts only `name:=value` ROS arguments as positionals.
fn ros_arg(s: &str) -> Result<String, String> {
    if s.contains(":=") {
        Ok(s.to_string())
    } else {
        Err(format!("`{s}` is not a ROS argument (name:=value)"))
    }
}

fn predictor_kind(cfg: &RunConfig, flag: Option<&str>) -> anyhow::Result<PredictorKind> {
    match flag {
        Some(f) => f
            .parse::<PredictorKind>()
            .map_err(|e| anyhow::anyhow!("--predictor: {e}")),
        None => Ok(cfg.predictor.kind),
    }
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let mut set = args.set.clone();
    if let Some(d) = args.duration {
        set.push(format!("run.duration_s={d}"));
    }
    if let Some(c) = &args.controller {
        set.push("controller.mode=fanuc".into());
        set.push(format!("controller.address={c}"));
    }
    if let Some(r) = &args.record {
        set.push("record.enabled=true".into());
        set.push(format!("record.path={}", r.display()));
    }
    if let Some(m) = &args.model {
        set.push(format!("predictor.model={}", m.display()));
    }
    let cfg = RunConfig::from_sources(args.config.as_deref(), &set)?;
    let kind = predictor_kind(&cfg, args.predictor.as_deref())?;
    let shutdown = Shutdown::new();
    let _signals = shutdown
        .install_signal_handlers()
        .context("installing SIGINT/SIGTERM handlers")?;

    // The robot, the workcell and the models.
    let urdf = default_urdf();
    let model =
        RobotModel::from_urdf_path(&urdf).with_context(|| format!("loading {}", urdf.display()))?;
    let workcell = Workcell::experiment(&model)?;
    let cell_cfg = cfg.cell_config(kind);
    let model_file =
        (!cfg.predictor.model.as_os_str().is_empty()).then(|| cfg.predictor.model.clone());
    let trained = models(model_file.as_deref(), &cell_cfg.predict, args.quiet)?;

    // Efficiency needs the human-free reference of the same task (eq. 12): simulate it.
    let mut study = StudyConfig::new(cell_cfg.clone());
    study.duration = if cfg.run.duration_s > 0.0 {
        cfg.run.duration_s
    } else {
        120.0
    };
    let reference = reference_run(&model, &workcell, &trained, &study)?;

    // The controller: the embedded simulator unless a real one is configured.
    let byte_order = match cfg.controller.endianness {
        Endianness::Big => ByteOrder::BigEndian,
        Endianness::Little => ByteOrder::LittleEndian,
    };
    let conversion = JointConversion {
        j23_factor: cfg.controller.j23_coupling,
    };
    let (sim, client_cfg) = match cfg.controller.mode {
        ControllerMode::Sim => {
            let mut sc = SimConfig::ephemeral();
            sc.initial_positions = workcell.task.idle.q;
            sc.byte_order = byte_order;
            sc.conversion = conversion;
            let sim = SimController::spawn(sc).context("starting the simulated controller")?;
            let c = FanucClientConfig::new(sim.motion_addr(), sim.state_addr());
            (Some(sim), c)
        }
        ControllerMode::Fanuc => {
            let ip: std::net::IpAddr = cfg.controller.address.parse().with_context(|| {
                format!(
                    "controller.address: `{}` is not an IP address",
                    cfg.controller.address
                )
            })?;
            let mut c = FanucClientConfig::for_controller(ip);
            c.motion_addr.set_port(cfg.controller.motion_port);
            c.state_addr.set_port(cfg.controller.state_port);
            (None, c)
        }
    };
    let mut client_cfg = client_cfg;
    client_cfg.byte_order = byte_order;
    client_cfg.motion.conversion = conversion;
    let client = FanucClient::connect(client_cfg);

    // Telemetry paths.
    let joint_names: Vec<String> = model.joint_names().to_vec();
    let lcm_url = serocs_bridge::lcm::LcmUrl::parse(&cfg.lcm.url)
        .map_err(|e| anyhow::anyhow!("lcm.url: {e}"))?;
    let lcm = if cfg.lcm.enabled {
        match serocs_bridge::lcm::TelemetryPublisher::spawn_telemetry(&lcm_url, 64, &joint_names) {
            Ok(p) => Some(p),
            Err(e) => {
                tracing::warn!("LCM disabled: {e}");
                None
            }
        }
    } else {
        None
    };
    let ros = if cfg.ros.enabled {
        start_ros(&cfg, &model)
    } else {
        None
    };
    let recorder = if cfg.record.enabled {
        Some(
            serocs_bridge::record_session::SessionRecorder::start(
                &cfg,
                &model,
                lcm.as_ref().map(|l| l.stats_handle()),
            )
            .with_context(|| format!("record.path: {}", cfg.record.path.display()))?,
        )
    } else {
        None
    };

    let injections = [cfg.faults.injections()?, args.inject.clone()].concat();
    let mut drill = Drill::new(&injections, Capabilities::of(sim.is_some(), lcm.is_some()))?;

    // The cell, its planner thread and the human.
    let mut cell = Cell::new(model.clone(), &workcell, &trained, cell_cfg.clone())?;
    let planner = PlannerThread::spawn(CfsPlanner::new(
        &model,
        &workcell.obstacles,
        cell_cfg.cfs.clone(),
    )?)
    .context("starting the planner thread")?;
    let mut human_feed = open_human_feed(&cfg, &lcm_url, ros.as_ref())?;

    let period = Duration::from_secs_f64(1.0 / cfg.rates.control_hz);
    let realtime = match cfg.run.realtime_priority {
        0 => "time-shared".to_string(),
        p => match serocs_bridge::rt::realtime::promote_current_thread(p) {
            Ok(()) => format!("SCHED_FIFO {p}"),
            Err(e) => {
                tracing::warn!("run.realtime_priority: control thread stays time-shared: {e}");
                "time-shared (no permission)".to_string()
            }
        },
    };
    let cpu_before = cpu::threads();
    let mut ticker = Ticker::new(period);
    let started = ticker.start();
    let duration = cfg.run.duration_s;
    let mut acc = TrialAccumulator::new();
    let mut compute = Histogram::new();
    let mut jitter = Histogram::new();
    let mut event_ticks = 0u64;
    // State received → its first command handed to the motion thread (the part serocs sets).
    let mut handed = Histogram::new();
    // A new controller state starts a tick at once (between deadlines), so its command does
    // not wait up to a period for the next deadline: the client's state thread unparks us.
    client.wake_on_state(std::thread::current());
    let mut seen_state = client.state_seq();
    let mut last_timing = TimingTelemetry {
        period: period.as_secs_f64(),
        ..TimingTelemetry::default()
    };
    let mut held = false;
    let mut last_status = 0.0;
    let mut last_q: Option<(Instant, JointVector)> = None;
    let mut qd_est = JointVector::zeros();
    let d_min = cell_cfg.ssa.d_min;
    let stale = cell_cfg.state_stale_after;
    eprintln!(
        "serocs run: predictor {}, control {:.0} Hz ({realtime}), controller {}, LCM {}, ROS {}, record {}",
        kind.name(),
        cfg.rates.control_hz,
        if sim.is_some() {
            "simulated (loopback)".to_string()
        } else {
            cfg.controller.address.clone()
        },
        if lcm.is_some() {
            cfg.lcm.url.as_str()
        } else {
            "off"
        },
        ros.as_ref().map_or("off", |r| r.node().master_uri()),
        if recorder.is_some() {
            cfg.record.path.display().to_string()
        } else {
            "off".into()
        },
    );

    loop {
        let tick = ticker.wait_next_or(|| client.state_seq() != seen_state);
        let t = tick.scheduled + tick.jitter;
        if shutdown.is_requested() || (duration > 0.0 && t >= duration) {
            break;
        }
        drill.tick(t, &DrillTargets::new(sim.as_ref(), &client, lcm.as_ref()));
        let t0 = Instant::now();
        let on_deadline = tick.trigger == Trigger::Deadline;
        if on_deadline {
            jitter.record(tick.jitter);
        } else {
            event_ticks += 1;
        }

        // Robot state and link health (non-blocking snapshots). The sequence is read first: a
        // state arriving in between starts the next tick.
        let state_seq = client.state_seq();
        let new_state = state_seq != seen_state;
        seen_state = state_seq;
        let state = client.state();
        let health = client.health();
        let measured = state.map(|s| {
            let qd = match s.velocities {
                Some(v) => v,
                None => {
                    if let Some((at, q)) = last_q
                        && s.stamp > at
                    {
                        qd_est = (s.positions - q) / (s.stamp - at).as_secs_f64();
                    }
                    qd_est
                }
            };
            if last_q.is_none_or(|(at, _)| s.stamp > at) {
                last_q = Some((s.stamp, s.positions));
            }
            MeasuredState {
                q: s.positions,
                qd,
                age: s.age.as_secs_f64(),
            }
        });
        let status = state.and_then(|s| s.status);
        let estop = status.is_some_and(|s| s.e_stopped == TriState::True);
        let drives_off = status.is_some_and(|s| s.drives_powered == TriState::False);
        let connected = health.motion_connected && health.state_connected;
        let fresh = measured.is_some_and(|m| m.age <= stale);
        // A latched link fault is cleared only once the link is up and the state fresh again.
        if health.fault.is_some() && connected && fresh && !estop {
            client.clear_fault();
        }
        let motion_possible = connected && fresh && health.fault.is_none() && !estop && !drives_off;

        // The human.
        let human = human_feed.poll(t);

        let human = drill.filter_human(t, human);

        let mut external = 0;
        if ros.as_ref().is_some_and(|r| !r.node().master_connected()) {
            external |= fault::ROS_DOWN;
        }
        if cfg.lcm.enabled && lcm.as_ref().is_none_or(|l| l.is_down()) {
            external |= fault::LCM_DOWN;
        }
        let input = CellInput {
            t,
            robot: measured,
            human,
            motion_possible,
            estop,
            link: link_telemetry(&health, state.as_ref()),
            timing: TimingTelemetry {
                deadline_misses: ticker.misses(),
                ..last_timing
            },
            external_faults: external,
        };
        if let Some(reply) = planner.try_reply() {
            cell.accept_plan(&reply);
        }
        let cmd = cell.step(&input);
        if let Some(request) = cell.take_plan_request() {
            planner.submit(request);
        }
        if cmd.hold {
            if !held {
                client.stop();
                held = true;
            }
        } else {
            held = false;
            let command = JointCommand {
                positions: cmd.q,
                velocities: Some(cmd.qd),
            };
            match state {
                Some(s) if new_state => {
                    client.command_for_state(command, s.stamp);
                    handed.record(s.stamp.elapsed().as_secs_f64());
                }
                _ => client.command(command),
            }
        }
        let compute_s = t0.elapsed().as_secs_f64();
        compute.record(compute_s);
        last_timing = TimingTelemetry {
            period: period.as_secs_f64(),
            compute: compute_s,
            jitter: tick.jitter,
            deadline_misses: ticker.misses(),
        };
        // Telemetry, metrics and the status line follow the deadline ticks: an event tick
        // only answers a fresh state with a command.
        if !on_deadline {
            continue;
        }

        // Telemetry fan-out: non-blocking pushes into bounded queues.
        let tel = cell.telemetry();
        if let Some(l) = &lcm {
            l.offer(tel);
        }
        if ros.is_some() || recorder.is_some() {
            let frame = serocs_bridge::ros1::robot_frames::telemetry_frame(tel, cell.link_poses());
            if let Some(r) = &ros {
                r.telemetry_sender().push(frame.clone());
            }
            if let Some(rec) = &recorder {
                rec.offer(frame);
            }
        }
        let k = tick.index as usize;
        let target = reference.targets[k.min(reference.targets.len() - 1)];
        // Frames count once the human is tracked (eq. 11 averages over frames with a human).
        if tel.safety.min_distance.is_finite() {
            acc.push(
                Frame {
                    min_distance: tel.safety.min_distance,
                    target_distance: (tel.robot.flange - target).norm(),
                    intervened: tel.safety.intervened,
                    prediction_error: tel.prediction.realised_error,
                },
                d_min,
            );
        }

        if cfg.run.status_line && !args.quiet && t - last_status >= 1.0 {
            last_status = t;
            let faults: Vec<&str> = tel.faults.active_names().collect();
            eprint!(
                "\r\x1b[2Kt {:6.1} s | phase {} cycles {} | d_min {:5.3} m | φ {:+.3} | replans {} | link {} | faults [{}]",
                t,
                tel.robot.task_phase,
                tel.robot.task_cycles,
                tel.safety.min_distance.min(9.999),
                tel.safety.phi_max.max(-9.999),
                tel.plan.replans,
                if tel.link.connected { "up" } else { "DOWN" },
                faults.join(",")
            );
        }
    }
    if !args.quiet {
        eprintln!();
    }
    let reason = shutdown.reason().unwrap_or(ShutdownReason::Requested);
    tracing::info!("stopping ({reason:?}): robot stop, draining queues");
    client.stop();
    let wall = started.elapsed().as_secs_f64();
    let threads = cpu::threads();
    let m = acc.finish(Some(reference.d_rt));
    let tel = cell.telemetry();
    println!(
        "session: {wall:.1} s, {} ticks, {} deadline misses",
        tel.tick,
        ticker.misses()
    );
    println!(
        "  safety (eq. 11, mean min distance to the tracked human): {:.4} m; minimum {:.4} m; below d_min {:.2} %",
        m.safety,
        m.min_distance,
        100.0 * m.share_below_dmin
    );
    println!(
        "  efficiency (eq. 12, against the simulated human-free run): {:.4}",
        m.efficiency.unwrap_or(f64::NAN)
    );
    match m.prediction_error {
        Some(e) => println!("  prediction error ({}): {e:.4} m", kind.name()),
        None => println!("  prediction error: no prediction was scored"),
    }
    println!(
        "  task passes {}, replans {}, SSA interventions {:.1} %, faults raised {:?}",
        tel.robot.task_cycles,
        tel.plan.replans,
        100.0 * m.intervention_rate,
        serocs_control::telemetry::fault::NAMES
            .iter()
            .zip(tel.faults.raised)
            .filter(|(_, n)| *n > 0)
            .map(|(name, n)| format!("{name}×{n}"))
            .collect::<Vec<_>>()
    );
    for line in drill.summary() {
        println!("  fault drill {line}");
    }
    if args.bench {
        let wire = client.state_to_wire();
        println!(
            "  tick jitter p50 {:.3} ms p99 {:.3} ms max {:.3} ms ({} deadline ticks); tick compute p50 {:.3} ms p99 {:.3} ms; {event_ticks} event ticks on fresh states",
            jitter.quantile(0.5) * 1e3,
            jitter.quantile(0.99) * 1e3,
            jitter.max() * 1e3,
            jitter.count(),
            compute.quantile(0.5) * 1e3,
            compute.quantile(0.99) * 1e3,
        );
        println!(
            "  state in → command handed to the motion link ({} states): p50 {:.3} ms p99 {:.3} ms max {:.3} ms",
            handed.count(),
            handed.quantile(0.5) * 1e3,
            handed.quantile(0.99) * 1e3,
            handed.max() * 1e3,
        );
        println!(
            "  state in → command on the wire (incl. waiting for the controller's ack of the previous point, {} states): p50 {:.3} ms p99 {:.3} ms max {:.3} ms",
            wire.count(),
            wire.quantile(0.5) * 1e3,
            wire.quantile(0.99) * 1e3,
            wire.max() * 1e3,
        );
        println!("  CPU per thread over the {wall:.1} s control loop (start-up excluded):");
        for th in &threads {
            let before = cpu_before
                .iter()
                .find(|b| b.tid == th.tid)
                .map_or(0.0, |b| b.cpu_seconds);
            let used = th.cpu_seconds - before;
            println!(
                "    {:<16} {:6.2} s ({:5.1} % of one core)",
                th.name,
                used,
                100.0 * used / wall.max(1e-9)
            );
        }
    }
    if args.bench {
        let p = planner.stats();
        println!(
            "  replans on the planner thread: {} solved, {} superseded before a solve, {} stale replies dropped; solve p50 {:.1} ms p99 {:.1} ms max {:.1} ms",
            p.solved,
            p.replaced,
            cell.stale_plan_replies(),
            p.solve_time.quantile(0.5) * 1e3,
            p.solve_time.quantile(0.99) * 1e3,
            p.solve_time.max() * 1e3,
        );
    }
    planner.shutdown();
    if let Some(l) = lcm {
        let s = l.shutdown()?;
        tracing::info!("LCM: {s:?}");
    }
    if let Some(r) = ros {
        r.shutdown();
    }
    if let Some(rec) = recorder {
        let report = rec.finish()?;
        println!(
            "  recorded {} ({} messages, {} dropped by the queue)",
            report.path.display(),
            report.writer.messages,
            report.queue.dropped
        );
    }
    client.shutdown();
    if let Some(s) = sim {
        s.shutdown();
    }
    Ok(())
}

/// The configured human source. Loading errors name the key (`human.csv: …`).
fn open_human_feed(
    cfg: &RunConfig,
    lcm_url: &serocs_bridge::lcm::LcmUrl,
    ros: Option<&serocs_bridge::ros1::bridge_thread::Ros1Bridge>,
) -> anyhow::Result<HumanFeed> {
    let h = &cfg.human;
    let sensor = SensorParams {
        rate_hz: cfg.rates.human_hz,
        ..SensorParams::default()
    };
    let seed = h.seed ^ 0x5e;
    Ok(match h.source {
        HumanSource::Sim => {
            let motion = human_feed::sim_human(&h.motions, h.seed)
                .context("human.motions: at least one motion")?;
            HumanFeed::sensed(Box::new(motion), sensor, seed)
        }
        HumanSource::Csv => {
            let loaded = human_feed::load_recording(
                &h.csv,
                h.frame_rate_hz,
                h.placement,
                Vector3::from(h.anchor),
            )
            .map_err(|e| anyhow::anyhow!("human.csv: {e}"))?;
            eprintln!("serocs run: human: {}", loaded.description);
            let motion = human_feed::recorded_loop(loaded.humans)
                .context("human.csv: no trajectory to replay")?;
            HumanFeed::sensed(Box::new(motion), sensor, seed)
        }
        HumanSource::Ros => {
            let ros = ros.context(
                "human.source = \"ros\" needs the ROS node (ros.enabled = true and a node that starts)",
            )?;
            HumanFeed::ros(ros.human_receiver())
        }
        HumanSource::Lcm => HumanFeed::lcm(
            serocs_bridge::lcm::HumanInputSubscriber::spawn_on(lcm_url, &h.channel, 64, 0)
                .map_err(|e| anyhow::anyhow!("human.source = \"lcm\": {e}"))?,
        ),
    })
}

fn start_ros(
    cfg: &RunConfig,
    model: &RobotModel,
) -> Option<serocs_bridge::ros1::bridge_thread::Ros1Bridge> {
    use serocs_bridge::ros1::bridge_thread::{Ros1Bridge, Ros1BridgeConfig};
    use serocs_bridge::ros1::node::NodeOptions;
    let args: Vec<String> = std::env::args().filter(|a| a.contains(":=")).collect();
    let mut node = NodeOptions::from_env(&cfg.ros.node_name, &args);
    if !cfg.ros.master_uri.is_empty() && std::env::var_os("ROS_MASTER_URI").is_none() {
        node.master_uri = cfg.ros.master_uri.clone();
    }
    if !cfg.ros.namespace.is_empty() && node.namespace == "/" {
        node.namespace = cfg.ros.namespace.clone();
    }
    let mut bc = Ros1BridgeConfig::new(node);
    bc.telemetry.joint_names = model.joint_names().to_vec();
    bc.link_frames = serocs_bridge::ros1::robot_frames::link_frames(model);
    bc.static_frames = serocs_bridge::ros1::robot_frames::fixed_frames(model);
    bc.robot_description = std::fs::read_to_string(default_urdf()).ok();
    bc.wrist_topic = cfg.human.topic.clone();
    bc.wrist_frame = cfg.human.frame.clone();
    match Ros1Bridge::start(bc) {
        Ok(b) => Some(b),
        Err(e) => {
            tracing::warn!("ROS 1 node not started: {e}");
            None
        }
    }
}
