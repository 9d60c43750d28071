//! What `serocs run` prints: the live status line, the session summary at the end, and the
//! `--bench` timing report.

use serocs_bridge::drill::Drill;
use serocs_bridge::fanuc::client::FanucClient;
use serocs_bridge::human_feed::HumanFeed;
use serocs_bridge::planner_thread::PlannerThread;
use serocs_bridge::rt::cpu::{self, ThreadCpu};
use serocs_control::predict::PredictorKind;
use serocs_control::session::{ResumePhase, Session};
use serocs_control::telemetry::{HumanTelemetry, LinkFaultKind, RejectReason, Telemetry, fault};

use super::LoopStats;

/// One status line on stderr, rewritten in place.
pub(super) fn status_line(t: f64, tel: &Telemetry) {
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

/// The session's safety, efficiency and prediction figures, on stdout.
pub(super) fn summary(
    session: &Session,
    kind: PredictorKind,
    wall: f64,
    misses: u64,
    drill: &Drill,
    human_feed: &HumanFeed,
) {
    let s = session.summary();
    let m = &s.metrics;
    println!(
        "session: {wall:.1} s, {} ticks, {} deadline misses",
        session.telemetry().tick,
        misses
    );
    if m.frames == 0 {
        println!(
            "  safety (eq. 11): not scored (no frame with a tracked human while the session controlled the arm)"
        );
    } else {
        // Against the measured human only, holds included, finite values only (docs/faults.md,
        // "The session summary: what its distances are"); the margin is reported apart.
        println!(
            "  safety (eq. 11, mean min distance to the measured human): {:.4} m; minimum {:.4} m; below d_min {:.2} %",
            m.safety,
            m.min_distance,
            100.0 * m.share_below_dmin
        );
        if m.max_margin > 0.0 {
            println!(
                "  safety controller's margin (stale tracking, distrusted prediction): up to {:.4} m; minimum distance less the margin {:.4} m (the worst case assumed, not contact)",
                m.max_margin, m.min_distance_with_margin
            );
        }
        if m.distance_frames < m.frames {
            println!(
                "  ({} frames without a measured distance are not in the safety figures)",
                m.frames - m.distance_frames
            );
        }
        if m.min_distance < 0.0
            && let Some(who) = &m.at_min_distance
        {
            // Contact: say who moved, so a negative minimum is read as what it was.
            println!("  contact (minimum below zero): {}", who.explanation());
        }
        if m.share_protective_stop > 0.0 {
            println!(
                "  protective stop: {:.2} % of the scored time",
                100.0 * m.share_protective_stop
            );
        }
    }
    match m.efficiency {
        Some(e) => println!("  efficiency (eq. 12, against the simulated human-free run): {e:.4}"),
        None => {
            println!("  efficiency (eq. 12): not scored (no frame with its human-free reference)")
        }
    }
    if s.frames_without_reference > 0 {
        println!(
            "  ({} frames before the human-free reference was ready are not in the efficiency)",
            s.frames_without_reference
        );
    }
    match m.prediction_error {
        Some(e) => println!("  prediction error ({}): {e:.4} m", kind.name()),
        None => println!("  prediction error: no prediction was scored"),
    }
    println!(
        "  task passes {}, replans {}, SSA interventions {:.1} %, faults raised {:?}",
        s.task_cycles,
        s.replans,
        100.0 * m.intervention_rate,
        fault::NAMES
            .iter()
            .zip(s.faults_raised)
            .filter(|(_, n)| *n > 0)
            .map(|(name, n)| format!("{name}×{n}"))
            .collect::<Vec<_>>()
    );
    let mut human = session.telemetry().human;
    human.source = human_feed.name();
    human.add_rejections(&human_feed.transport_rejections());
    println!("  {}", human_line(&human));
    let link_faults: Vec<String> = LinkFaultKind::ALL
        .iter()
        .zip(s.link_faults)
        .filter(|(_, n)| *n > 0)
        .map(|(kind, n)| format!("{}×{n}", kind.name()))
        .collect();
    let resumption = session.link_view().resumption();
    println!(
        "  link faults by kind [{}]; resume {}, now {}",
        link_faults.join(", "),
        resumption.policy().mode.name(),
        match resumption.phase() {
            ResumePhase::Running { .. } => "running".to_string(),
            ResumePhase::Backoff { .. } | ResumePhase::Resync { .. } => "resuming".to_string(),
            ResumePhase::Latched => format!(
                "LATCHED ({}): reset_fault to resume",
                session
                    .telemetry()
                    .link
                    .fault
                    .map_or("unknown", |k| k.name())
            ),
        }
    );
    for line in drill.summary() {
        println!("  fault drill {line}");
    }
}

/// The human input's counters: what an operator checks when the robot holds for a human it
/// should see (`human (lcm): 2500 observations, 3 rejected (fingerprint×2, too_fast×1)`).
fn human_line(h: &HumanTelemetry) -> String {
    let reasons: Vec<String> = RejectReason::ALL
        .iter()
        .filter(|r| h.rejected_by_reason[r.index()] > 0)
        .map(|r| format!("{}×{}", r.name(), h.rejected_by_reason[r.index()]))
        .collect();
    let source = if h.source.is_empty() { "-" } else { h.source };
    if reasons.is_empty() {
        format!(
            "human ({source}): {} observations, none rejected",
            h.observations
        )
    } else {
        format!(
            "human ({source}): {} observations, {} rejected ({})",
            h.observations,
            h.rejected,
            reasons.join(", ")
        )
    }
}

/// The `--bench` report: start-up, tick jitter, latencies, CPU per thread, planner thread.
pub(super) fn bench(
    stats: &LoopStats,
    client: &FanucClient,
    planner: &PlannerThread,
    session: &Session,
    wall: f64,
    cpu_before: &[ThreadCpu],
) {
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |s| format!("{:.1} ms", s * 1e3));
    println!(
        "  start-up: first tick {} after process start, models ready {}",
        ms(stats.first_tick_after),
        ms(stats.models_after)
    );
    let wire = client.state_to_wire();
    println!(
        "  tick jitter p50 {:.3} ms p99 {:.3} ms max {:.3} ms ({} deadline ticks); tick compute p50 {:.3} ms p99 {:.3} ms; {} event ticks on fresh states",
        stats.jitter.quantile(0.5) * 1e3,
        stats.jitter.quantile(0.99) * 1e3,
        stats.jitter.max() * 1e3,
        stats.jitter.count(),
        stats.compute.quantile(0.5) * 1e3,
        stats.compute.quantile(0.99) * 1e3,
        stats.event_ticks,
    );
    println!(
        "  state in → command handed to the motion link ({} states): p50 {:.3} ms p99 {:.3} ms max {:.3} ms",
        stats.handed.count(),
        stats.handed.quantile(0.5) * 1e3,
        stats.handed.quantile(0.99) * 1e3,
        stats.handed.max() * 1e3,
    );
    println!(
        "  state in → command on the wire (incl. waiting for the controller's ack of the previous point, {} states): p50 {:.3} ms p99 {:.3} ms max {:.3} ms",
        wire.count(),
        wire.quantile(0.5) * 1e3,
        wire.quantile(0.99) * 1e3,
        wire.max() * 1e3,
    );
    println!("  CPU per thread over the {wall:.1} s control loop (start-up excluded):");
    for th in &cpu::threads() {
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
    let p = planner.stats();
    println!(
        "  replans on the planner thread: {} solved, {} superseded before a solve, {} stale replies dropped; solve p50 {:.1} ms p99 {:.1} ms max {:.1} ms",
        p.solved,
        p.replaced,
        session.summary().stale_plan_replies,
        p.solve_time.quantile(0.5) * 1e3,
        p.solve_time.quantile(0.99) * 1e3,
        p.solve_time.max() * 1e3,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_human_line_names_the_source_and_every_reason_seen() {
        let mut t = Telemetry::empty("none");
        t.human.observations = 2500;
        t.human.source = "lcm";
        assert_eq!(
            human_line(&t.human),
            "human (lcm): 2500 observations, none rejected"
        );
        t.human.count_rejection(RejectReason::Fingerprint);
        t.human.count_rejection(RejectReason::Fingerprint);
        t.human.count_rejection(RejectReason::TooFast);
        assert_eq!(
            human_line(&t.human),
            "human (lcm): 2500 observations, 3 rejected (fingerprint×2, too_fast×1)"
        );
    }
}
