//! `serocs run`: the whole system in one command, as a thin driver around the session core
//! (`serocs_control::session::Session`): this module moves data between sockets, threads and
//! the clock and [`Session::tick`], and makes no control decision of its own.
//!
//! With no arguments: the simulated FANUC controller in-process on loopback, a simulated
//! human performing the four motions, the semi-adaptable predictor (the pre-trained model
//! shipped in the binary unless a model file or a training at start-up is configured, see
//! `serocs_bridge::assets`), the session at the
//! configured rate, LCM telemetry, the ROS 1 node (joins a master when one is reachable),
//! MCAP recording when asked, a live status line, and the session's safety, efficiency and
//! prediction error at the end.
//!
//! Start-up does not wait for slow work: the predictor models and the human-free efficiency
//! reference are prepared on a start-up thread ([`setup::start_background`]) while the loop
//! already runs — publishing the measured robot and holding it (fault `starting`) until the
//! models arrive.
//!
//! Threads (see docs/architecture.md): this thread runs the control tick at absolute deadlines
//! (under SCHED_FIFO when permitted), plus an extra tick as soon as a fresh controller state
//! arrives, and touches only non-blocking handles — the FANUC client's latest-state/
//! latest-command slots, the planner thread's request/reply slots, and drop-oldest queues to
//! the LCM publisher, the ROS bridge and the recorder.

mod report;
mod setup;

use std::path::PathBuf;
use std::sync::mpsc::TryRecvError;
use std::time::Instant;

use anyhow::Context as _;
use serocs_bridge::assets::RobotAsset;
use serocs_bridge::config::RunConfig;
use serocs_bridge::drill::{Capabilities, Drill, DrillTargets, Injection};
use serocs_bridge::fanuc::motion_link::JointCommand;
use serocs_bridge::fanuc::session_view::session_view;
use serocs_bridge::operator::OperatorDesk;
use serocs_bridge::planner_thread::PlannerThread;
use serocs_bridge::ros1::action_server::TrajectoryCommand;
use serocs_bridge::rt::cpu;
use serocs_bridge::rt::stats::Histogram;
use serocs_bridge::rt::{Ticker, Trigger};
use serocs_bridge::shutdown::{Shutdown, ShutdownReason, StartupGuard};
use serocs_control::cell::HumanObservation;
use serocs_control::cfs::CfsPlanner;
use serocs_control::predict::PredictorKind;
use serocs_control::session::{MotionCommand, Session, SessionInput, TickTrigger};
use serocs_control::task::Task;
use serocs_control::telemetry::{TimingTelemetry, fault};
use serocs_control::workcell::Workcell;

use self::setup::Background;

/// Human samples taken from the feed in one tick; more wait for the next tick (the feeds'
/// own queues are bounded and drop the oldest).
const HUMAN_SAMPLES_PER_TICK: usize = 16;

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
    #[arg(value_name = "ROS_ARG", value_parser = super::arg::ros_arg)]
    ros_args: Vec<String>,
}

fn predictor_kind(cfg: &RunConfig, flag: Option<&str>) -> anyhow::Result<PredictorKind> {
    match flag {
        Some(f) => f
            .parse::<PredictorKind>()
            .map_err(|e| anyhow::anyhow!("--predictor: {e}")),
        None => Ok(cfg.predictor.kind),
    }
}

/// Wall-clock measurements of the loop, for `--bench` and the summary.
#[derive(Debug, Default)]
struct LoopStats {
    compute: Histogram,
    jitter: Histogram,
    /// State received → its first command handed to the motion thread (the part serocs sets).
    handed: Histogram,
    event_ticks: u64,
    /// Process start → first tick, and → models ready, s.
    first_tick_after: Option<f64>,
    models_after: Option<f64>,
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let process_start = Instant::now();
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
    let mut cfg = RunConfig::from_sources(args.config.as_deref(), &set)?;
    // The node's `~` parameters (roslaunch's `<param>` in the `<node>`) come between the file
    // and `--set` (docs/ros1.md, "roslaunch").
    let param_server = setup::param_server(&cfg, &args.ros_args);
    if let Some(server) = &param_server {
        let params = setup::private_params(server, &args.ros_args)?;
        if !params.is_empty() {
            cfg = serocs_bridge::ros1::params::configure(args.config.as_deref(), &params, &set)?;
            let values = serocs_bridge::ros1::params::effective(&cfg, &params);
            eprintln!("serocs run: ROS parameters: {}", values.join(" "));
        }
    }
    let kind = predictor_kind(&cfg, args.predictor.as_deref())?;
    let shutdown = Shutdown::new();
    let _signals = shutdown
        .install_signal_handlers()
        .context("installing SIGINT/SIGTERM handlers")?;
    // A signal during the synchronous start-up below ends the process at once (issue #17);
    // from the loop on, the loop sees the flag.
    let startup = StartupGuard::arm(&shutdown, "run", "loading the robot model")
        .context("starting the start-up signal watcher")?;

    // The robot, the workcell and the models.
    let robot = if cfg.robot_urdf_from_param() {
        setup::robot_from_param(param_server.as_ref())?
    } else {
        RobotAsset::load(cfg.robot_urdf(), "robot.urdf")?
    };
    let model = robot.model.clone();
    let mut workcell = Workcell::experiment(&model)?;
    if let Some(path) = cfg.task_file() {
        let task = Task::load(path).map_err(|e| anyhow::anyhow!("task.file: {e}"))?;
        workcell.resolved_task = task
            .resolve(&model)
            .map_err(|e| anyhow::anyhow!("task.file: {}: {e}", path.display()))?;
    }
    let cell_cfg = cfg.cell_config(kind);
    startup.phase("loading the predictor models");
    // The session checks its configuration now. The models are at hand (shipped or from a
    // file) unless a training was asked; it and the efficiency reference follow in the
    // background.
    let trained = setup::ready_models(&cfg, &cell_cfg)?;
    let mut session = match &trained {
        Some(m) => Session::new(model.clone(), &workcell, m, cell_cfg.clone(), None)?,
        None => Session::waiting_for_models(model.clone(), &workcell, cell_cfg.clone(), None)?,
    };
    session.set_resume_policy(cfg.resume_policy());
    if let Some(params) = cfg.trajectory_following() {
        session.follow_external(params);
    }
    let background =
        setup::start_background(&model, &workcell, &cell_cfg, &cfg, trained, args.quiet)?;

    startup.phase("starting the controller link, LCM, ROS, the recorder and the human feed");
    let (sim, client) = setup::controller(&cfg, &workcell)?;
    let lcm = setup::lcm(&cfg, &model)?;
    // Operator commands (ROS services, LCM command channel) reach the loop through the desk.
    let desk = OperatorDesk::new();
    let ros = setup::ros(&cfg, &args.ros_args, &model, &robot.urdf, &desk);
    // task.source = "ros": the lab's trajectories, from the ROS bridge thread.
    let trajectory_commands = ros
        .as_ref()
        .filter(|_| cfg.trajectory_following().is_some())
        .map(|r| r.trajectory_receiver());
    let mut pending_trajectory: Option<TrajectoryCommand> = None;
    let lcm_commands = setup::lcm_commands(&cfg, &desk)?;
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
    let planner = PlannerThread::spawn(CfsPlanner::new(
        &model,
        &workcell.obstacles,
        cell_cfg.cfs.clone(),
    )?)
    .context("starting the planner thread")?;
    let mut human_feed = setup::human_feed(&cfg, ros.as_ref())?;

    let loop_settings = cfg.loop_settings();
    let period = loop_settings.period;
    let realtime = match loop_settings.realtime_priority {
        None => "time-shared".to_string(),
        Some(p) => match serocs_bridge::rt::realtime::promote_current_thread(p) {
            Ok(()) => format!("SCHED_FIFO {p}"),
            Err(e) => {
                tracing::warn!("run.realtime_priority: control thread stays time-shared: {e}");
                "time-shared (no permission)".to_string()
            }
        },
    };
    eprintln!(
        "serocs run: predictor {}, control {:.0} Hz ({realtime}), controller {}, LCM {}, ROS {}, record {}",
        kind.name(),
        1.0 / period.as_secs_f64(),
        if sim.is_some() {
            "simulated (loopback)".to_string()
        } else {
            cfg.controller.address.clone()
        },
        match (&lcm, cfg.lcm_url()) {
            (Some(_), Ok(url)) => url.to_string(),
            _ => "off".to_string(),
        },
        ros.as_ref().map_or("off", |r| r.node().master_uri()),
        if recorder.is_some() {
            cfg.record.path.display().to_string()
        } else {
            "off".into()
        },
    );

    startup.disarm();
    let cpu_before = cpu::threads();
    let mut ticker = Ticker::new(period);
    let started = ticker.start();
    human_feed.set_origin(started);
    // LCM `utime` and ROS stamps are Unix time: the session converts its clock with this.
    session.set_unix_origin_ns(setup::unix_ns_of(started));
    let duration = loop_settings.duration.map_or(0.0, |d| d.as_secs_f64());
    let mut stats = LoopStats::default();
    // A new controller state starts a tick at once (between deadlines), so its command does
    // not wait up to a period for the next deadline: the client's state thread unparks us.
    client.wake_on_state(std::thread::current());
    let mut seen_seq = client.state_seq();
    let mut last_timing = TimingTelemetry {
        period: period.as_secs_f64(),
        ..TimingTelemetry::default()
    };
    let mut last_status = f64::NEG_INFINITY;
    let mut human = [HumanObservation {
        t_capture: 0.0,
        wrist: nalgebra::Vector3::zeros(),
        elbow: None,
        action: 0,
    }; HUMAN_SAMPLES_PER_TICK];
    let mut polled = human;
    let mut background = Some(background);
    let mut failure: Option<anyhow::Error> = None;

    loop {
        let tick = ticker.wait_next_or(|| client.state_seq() != seen_seq);
        let t = tick.scheduled + tick.jitter;
        // `rosnode kill` / the master's `shutdown` end the run like Ctrl-C.
        if !shutdown.is_requested()
            && let Some(request) = ros
                .as_ref()
                .filter(|r| r.node().shutdown_requested())
                .and_then(|r| r.node().shutdown_request())
        {
            tracing::warn!(
                caller = %request.caller,
                "ROS shutdown requested ({}): stopping the robot and ending the run",
                request.reason
            );
            shutdown.trigger(ShutdownReason::Requested);
        }
        if shutdown.is_requested() || (duration > 0.0 && t >= duration) {
            break;
        }
        stats
            .first_tick_after
            .get_or_insert_with(|| process_start.elapsed().as_secs_f64());
        // The start-up thread's results, when they come (non-blocking).
        if let Some(rx) = &background {
            match rx.try_recv() {
                Ok(Background::Models(m)) => {
                    session.install_models(&m)?;
                    stats.models_after = Some(process_start.elapsed().as_secs_f64());
                    tracing::info!("predictor models ready: the robot starts its task");
                }
                Ok(Background::Reference(r)) => session.set_reference(r),
                Ok(Background::Failed(e)) => {
                    failure = Some(anyhow::anyhow!(e));
                    break;
                }
                Err(TryRecvError::Empty) => {}
                Err(TryRecvError::Disconnected) => background = None,
            }
        }
        drill.tick(t, &DrillTargets::new(sim.as_ref(), &client, lcm.as_ref()));
        let t0 = Instant::now();
        let trigger = if tick.trigger == Trigger::Deadline {
            stats.jitter.record(tick.jitter);
            TickTrigger::Deadline
        } else {
            stats.event_ticks += 1;
            TickTrigger::StateEvent
        };

        // Robot state and link health (non-blocking snapshots). The sequence is read first: a
        // state arriving in between starts the next tick.
        seen_seq = client.state_seq();
        let state = client.state();
        let health = client.health();
        let (controller, link) = session_view(started, seen_seq, state.as_ref(), &health);

        // The human samples since the last tick, through the drills.
        let mut n_human = 0;
        let n_polled = human_feed.poll_into(t, &mut polled);
        for &sample in &polled[..n_polled] {
            if let Some(obs) = drill.filter_human(t, Some(sample)) {
                human[n_human] = obs;
                n_human += 1;
            }
        }

        let mut external = 0;
        if ros.as_ref().is_some_and(|r| !r.node().master_connected()) {
            external |= fault::ROS_DOWN;
        }
        if cfg.lcm.enabled && lcm.as_ref().is_none_or(|l| l.is_down()) {
            external |= fault::LCM_DOWN;
        }
        if recorder.as_ref().is_some_and(|r| r.failed()) {
            external |= fault::RECORD_FAILED;
        }
        // The lab's trajectory commands, in order; one the session cannot take yet (models
        // still loading) waits for a later tick.
        while let Some(cmd) = pending_trajectory
            .take()
            .or_else(|| trajectory_commands.as_ref().and_then(|q| q.try_pop()))
        {
            let taken = match &cmd {
                TrajectoryCommand::Follow { id, trajectory } => {
                    session.start_trajectory(*id, trajectory)
                }
                TrajectoryCommand::Cancel => session.cancel_trajectory(),
            };
            if !taken {
                pending_trajectory = Some(cmd);
                break;
            }
        }
        // At most one operator command per tick; its answer goes back below.
        let operator = desk.take();
        let out = session.tick(&SessionInput {
            now: t,
            trigger,
            controller,
            link,
            human: &human[..n_human],
            plan_reply: planner.try_reply(),
            timing: TimingTelemetry {
                deadline_misses: ticker.misses(),
                ..last_timing
            },
            external_faults: external,
            truth_min_distance: None,
            operator: operator.map(|o| o.command),
        });
        if let (Some(taken), Some(reply)) = (operator, out.operator_reply) {
            desk.answer(taken, reply);
        }

        // The session's decisions, carried out (a resync's fault clear is part of HoldAt).
        if out.clear_link_fault && !matches!(out.motion, MotionCommand::HoldAt { .. }) {
            client.clear_fault();
        }
        if let Some(request) = out.plan_request {
            planner.submit(request);
        }
        match out.motion {
            MotionCommand::Stop => client.stop(),
            MotionCommand::Hold => {}
            MotionCommand::HoldAt { q, id } => client.resync(q, id),
            MotionCommand::Move { q, qd } => {
                let command = JointCommand {
                    positions: q,
                    velocities: Some(qd),
                };
                match state {
                    Some(s) if out.answers_state.is_some() => {
                        client.command_for_state(command, s.stamp);
                        stats.handed.record(s.stamp.elapsed().as_secs_f64());
                    }
                    _ => client.command(command),
                }
            }
        }
        let compute_s = t0.elapsed().as_secs_f64();
        stats.compute.record(compute_s);
        last_timing = TimingTelemetry {
            period: period.as_secs_f64(),
            compute: compute_s,
            jitter: tick.jitter,
            deadline_misses: ticker.misses(),
        };
        if !out.publish {
            continue;
        }

        // Telemetry fan-out: non-blocking pushes into bounded queues. The feed completes the
        // human record (its source, the transport's rejections) on a copy (fixed size).
        let mut published = session.telemetry().clone();
        human_feed.annotate(&mut published.human);
        let tel = &published;
        if let Some(l) = &lcm {
            l.offer(tel);
        }
        if ros.is_some() || recorder.is_some() {
            let frame =
                serocs_bridge::ros1::robot_frames::telemetry_frame(tel, session.link_poses());
            if let Some(r) = &ros {
                r.telemetry_sender().push(frame.clone());
            }
            if let Some(rec) = &recorder {
                rec.offer(frame);
            }
        }
        if loop_settings.status_line && !args.quiet && t - last_status >= 1.0 {
            last_status = t;
            report::status_line(t, tel);
        }
    }
    if !args.quiet {
        eprintln!();
    }
    let reason = shutdown.reason().unwrap_or(ShutdownReason::Requested);
    if let ShutdownReason::Signal(sig) = reason
        && session.cell().is_none()
    {
        // The background start-up (a training, `predictor.train_at_start`) had not finished:
        // say so plainly; the arm was held throughout (fault `starting`).
        eprintln!(
            "serocs run: stopped by signal {sig} during start-up (the predictor models were not ready); the arm was held"
        );
    }
    tracing::info!("stopping ({reason:?}): robot stop, draining queues");
    client.stop();
    let wall = started.elapsed().as_secs_f64();
    report::summary(&session, kind, wall, ticker.misses(), &drill, &human_feed);
    if args.bench {
        report::bench(&stats, &client, &planner, &session, wall, &cpu_before);
    }
    planner.shutdown();
    if let Some(l) = lcm {
        let s = l.shutdown()?;
        tracing::info!("LCM: {s:?}");
    }
    if let Some(c) = lcm_commands {
        let s = c.stats();
        if s.malformed + s.unknown + s.send_failed > 0 {
            tracing::warn!("LCM command channel: {s:?}");
        }
    }
    if let Some(r) = ros {
        r.shutdown();
    }
    if let Some(rec) = recorder {
        let report = rec.finish()?;
        match &report.failed {
            // Not an error of the run (docs/faults.md): the fault is in the summary above.
            Some(e) => println!("  recording FAILED: {} ({e})", report.path.display()),
            None => println!(
                "  recorded {} ({} messages, {} dropped by the queue)",
                report.path.display(),
                report.writer.messages,
                report.queue.dropped
            ),
        }
    }
    client.shutdown();
    if let Some(s) = sim {
        s.shutdown();
    }
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_configuration_starts_on_the_shipped_model() {
        // Without this, `serocs run` with no configuration would refuse to start (or, before
        // the model was shipped, train for 13–19 s).
        let c = RunConfig::default().cell_config(PredictorKind::SemiAdaptive);
        let shipped = serocs_bridge::assets::shipped_models().unwrap();
        assert_eq!(
            serocs_bridge::assets::training_differences(&shipped.config, &c.predict),
            vec![]
        );
    }
}
