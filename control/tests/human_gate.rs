//! The human input as the session consumes it: capture times and age, the plausibility gate
//! and its counters by reason, the predictor's recovery after a bad sample, the tracker
//! latency compensation and the start grace of `human_lost`.

mod fixture;

use nalgebra::Vector3;
use serocs_control::cell::{CellConfig, HumanObservation};
use serocs_control::predict::PredictorKind;
use serocs_control::session::{MotionCommand, Session, SessionInput};
use serocs_control::telemetry::{RejectReason, fault};

use fixture::{fixture, state};

const PERIOD: f64 = 1.0 / 125.0;

fn session(kind: PredictorKind, cfg: CellConfig) -> Session {
    let f = fixture();
    let cfg = CellConfig {
        predictor: kind,
        ..cfg
    };
    Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap()
}

/// A wrist far from the arm, moving slowly on a small circle (so the predictor has something
/// to predict and a fast check has something to compare with).
fn wrist(t: f64) -> Vector3<f64> {
    Vector3::new(1.0 + 0.05 * t.cos(), -0.4 + 0.05 * t.sin(), 0.3)
}

fn sample(t: f64, w: Vector3<f64>) -> HumanObservation {
    HumanObservation {
        t_capture: t,
        wrist: w,
        elbow: None,
        action: 0,
    }
}

/// Runs `seconds` of 125 Hz ticks on a tracker of `rate_hz` whose samples arrive `latency`
/// after capture; `corrupt(k)` may replace sample `k`. Calls `each` after every tick.
fn drive(
    s: &mut Session,
    rate_hz: f64,
    latency: f64,
    seconds: f64,
    corrupt: impl Fn(u64) -> Option<Vector3<f64>>,
    mut each: impl FnMut(&Session, f64),
) {
    let q0 = fixture().workcell.task.idle.q;
    let mut next = 0u64;
    let ticks = (seconds / PERIOD) as u64;
    for k in 0..ticks {
        let now = k as f64 * PERIOD;
        let mut batch = Vec::new();
        while (next as f64) / rate_hz + latency <= now + 1e-12 {
            let tc = next as f64 / rate_hz;
            batch.push(sample(tc, corrupt(next).unwrap_or_else(|| wrist(tc))));
            next += 1;
        }
        s.tick(&SessionInput::at(now, Some(state(k, now, q0)), &batch));
        each(s, now);
    }
}

#[test]
fn age_is_the_time_since_capture_of_the_newest_sample() {
    // A 250 Hz tracker 10 ms behind, fed to a 125 Hz loop: two samples per tick; the newest
    // is at most one tracker period plus the latency old.
    let mut s = session(PredictorKind::SemiAdaptive, CellConfig::default());
    let mut worst: f64 = 0.0;
    drive(
        &mut s,
        250.0,
        0.010,
        3.0,
        |_| None,
        |s, now| {
            let h = &s.telemetry().human;
            if now > 0.1 {
                worst = worst.max(h.age);
                assert!((now - h.capture_t - h.age).abs() < 1e-12);
            }
        },
    );
    assert!(worst <= 0.010 + 0.004 + 1e-9, "age {worst}");
    let h = &s.telemetry().human;
    assert_eq!(h.rejected, 0);
    assert!(h.observations >= 745, "{} observations", h.observations);
    assert!(
        s.telemetry().prediction.valid,
        "resampled onto the model period"
    );
}

#[test]
fn samples_from_the_future_stale_or_repeated_are_rejected_by_reason() {
    let mut s = session(PredictorKind::NoPrediction, CellConfig::default());
    let q0 = fixture().workcell.task.idle.q;
    let w = wrist(0.0);
    let now = 1.0;
    let batch = [
        sample(0.7, w),        // older than human_stale_after (0.25 s)
        sample(0.95, w),       // fine
        sample(0.95, w),       // the same stamp again
        sample(1.05, w),       // 50 ms in the future
        sample(f64::NAN, w),   // no time
        sample(0.97, w * 1e6), // absurd
        sample(0.98, w),       // fine
    ];
    s.tick(&SessionInput::at(now, Some(state(0, now, q0)), &batch));
    let h = &s.telemetry().human;
    let by = |r: RejectReason| h.rejected_by_reason[r.index()];
    assert_eq!(by(RejectReason::Stale), 1);
    assert_eq!(by(RejectReason::OutOfOrder), 1);
    assert_eq!(by(RejectReason::Future), 1);
    assert_eq!(by(RejectReason::NonFinite), 1);
    assert_eq!(by(RejectReason::OutOfBounds), 1);
    assert_eq!(h.rejected, 5);
    assert_eq!(h.observations, 2);
    assert_eq!(h.capture_t, 0.98, "the newest accepted");
    assert!((h.age - 0.02).abs() < 1e-12);
}

/// Defect: one absurd sample used to disable prediction for the rest of the session.
#[test]
fn prediction_is_valid_again_one_window_after_an_implausible_sample() {
    let wide = CellConfig {
        human_workspace_min: [-50.0; 3],
        human_workspace_max: [50.0; 3],
        ..CellConfig::default()
    };
    let nine_m_jump = wrist(2.0) + Vector3::new(9.0, 0.0, 0.0);
    let cases: [(&str, Vector3<f64>, RejectReason, &CellConfig); 6] = [
        (
            "1e6",
            Vector3::repeat(1e6),
            RejectReason::OutOfBounds,
            &CellConfig::default(),
        ),
        (
            "1e300",
            Vector3::new(1e300, 0.0, 0.0),
            RejectReason::OutOfBounds,
            &CellConfig::default(),
        ),
        (
            "9 m jump",
            nine_m_jump,
            RejectReason::OutOfBounds,
            &CellConfig::default(),
        ),
        (
            "9 m jump, wide box",
            nine_m_jump,
            RejectReason::TooFast,
            &wide,
        ),
        (
            "NaN",
            Vector3::new(f64::NAN, 0.0, 0.0),
            RejectReason::NonFinite,
            &CellConfig::default(),
        ),
        (
            "inf",
            Vector3::new(0.0, f64::INFINITY, 0.0),
            RejectReason::NonFinite,
            &CellConfig::default(),
        ),
    ];
    for (name, bad, reason, cfg) in cases {
        let mut s = session(PredictorKind::SemiAdaptive, cfg.clone());
        let period = cfg.predict.sample_period;
        // One window: `past` samples at the model period, then the tick that sees the last.
        let window = cfg.predict.past as f64 * period + PERIOD;
        let bad_at = 2.0; // the 40th sample of a 20 Hz tracker
        let mut invalid_after = None;
        drive(
            &mut s,
            20.0,
            0.03,
            6.0,
            |k| (k == 40).then_some(bad),
            |s, now| {
                let tel = s.telemetry();
                let ok = tel.prediction.valid && !tel.faults.is_active(fault::PREDICTION_INVALID);
                if now > 1.0 && !ok {
                    invalid_after = Some(now);
                }
            },
        );
        let tel = s.telemetry();
        assert_eq!(tel.human.rejected_by_reason[reason.index()], 1, "{name}");
        assert_eq!(tel.human.rejected, 1, "{name}");
        let last_invalid = invalid_after.unwrap_or(0.0);
        assert!(
            last_invalid >= bad_at,
            "{name}: the window restarted at the bad sample"
        );
        assert!(
            last_invalid <= bad_at + 0.03 + window + 1e-9,
            "{name}: prediction invalid until {last_invalid} s (sample at {bad_at} s, window {window} s)"
        );
        assert!(tel.prediction.valid, "{name}: valid at the end");
        assert!(
            tel.prediction.points[..tel.prediction.horizon]
                .iter()
                .all(|p| (p - wrist(6.0)).norm() < 0.5),
            "{name}: a sane prediction"
        );
    }
}

#[test]
fn the_current_human_is_moved_on_by_the_tracker_latency() {
    // A wrist passing the arm at 0.5 m/s, tracked at 20 Hz with 60 ms latency: without
    // compensation the safety controller's human would trail the true one by 60–110 ms, 3–5 cm.
    let mut s = session(PredictorKind::NoPrediction, CellConfig::default());
    let q0 = fixture().workcell.task.idle.q;
    let truth = |t: f64| Vector3::new(0.9, -0.6 + 0.5 * t, 0.3);
    let (rate, latency) = (20.0, 0.06);
    let mut next = 0u64;
    for k in 0..(1.6 / PERIOD) as u64 {
        let now = k as f64 * PERIOD;
        let mut batch = Vec::new();
        while next as f64 / rate + latency <= now + 1e-12 {
            let tc = next as f64 / rate;
            batch.push(sample(tc, truth(tc)));
            next += 1;
        }
        s.tick(&SessionInput::at(now, Some(state(k, now, q0)), &batch));
        if now > 0.5 {
            let tel = s.telemetry();
            let lag = (truth(now) - tel.human.wrist_raw).norm();
            assert!(lag > 0.029, "the raw sample lags by {lag} m");
            let seen = s.cell().unwrap().wrist_at(now).unwrap();
            let err = (seen - truth(now)).norm();
            assert!(
                err < 0.005,
                "at {now}: compensated {seen} is {err} m from the truth"
            );
        }
    }
}

#[test]
fn human_lost_waits_for_the_start_grace() {
    let cfg = CellConfig::default();
    let q0 = fixture().workcell.task.idle.q;
    // A tracker whose first sample arrives 0.5 s after the start: no human_lost, the arm
    // holds until then and moves after.
    let mut s = session(PredictorKind::NoPrediction, cfg.clone());
    let mut moved = false;
    for k in 0..(1.5 / PERIOD) as u64 {
        let now = k as f64 * PERIOD;
        let human: Vec<_> = if now >= 0.5 {
            vec![sample(now - 0.01, wrist(now))]
        } else {
            Vec::new()
        };
        let out = s.tick(&SessionInput::at(now, Some(state(k, now, q0)), &human));
        if now < 0.5 {
            assert!(
                matches!(out.motion, MotionCommand::Stop | MotionCommand::Hold),
                "holds before the first sample"
            );
        } else {
            moved |= matches!(out.motion, MotionCommand::Move { .. });
        }
    }
    let raised = s.summary().faults_raised;
    assert_eq!(raised[3], 0, "human_lost raised: {raised:?}");
    assert!(moved, "moves once the human is seen");
    // No tracker at all: human_lost once the grace (human_lost_after) has passed.
    let mut s = session(PredictorKind::NoPrediction, cfg.clone());
    for k in 0..(1.5 / PERIOD) as u64 {
        let now = k as f64 * PERIOD;
        s.tick(&SessionInput::at(now, Some(state(k, now, q0)), &[]));
        let lost = s.telemetry().faults.is_active(fault::HUMAN_LOST);
        assert_eq!(lost, now > cfg.human_lost_after, "at {now}");
    }
}
