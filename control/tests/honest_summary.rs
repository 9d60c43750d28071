//! Issue #17, defect 6: the session summary scores the *measured* human only, keeps
//! measuring while the arm is held, and a glitch does not poison its mean.
//!
//! The session runs as `serocs run` drives it (no ground truth handed in) on synthetic time
//! against the simulated link; the human is observed exactly (capture time = tick time), so
//! the measured human is the true one and the true distance is the yardstick.

mod fixture;

use nalgebra::Vector3;
use serocs_control::cell::{CellConfig, HumanObservation};
use serocs_control::metrics::TrialMetrics;
use serocs_control::motion::MotionLimits;
use serocs_control::predict::PredictorKind;
use serocs_control::robot::LinkPoses;
use serocs_control::session::{Session, SessionInput};
use serocs_control::sim::controller_link::{LinkModel, SimulatedLink};
use serocs_control::study::true_distance;
use serocs_control::telemetry::fault;

use fixture::fixture;

/// One tick's human, given the tick time and the flange where the arm started.
type HumanAt = dyn Fn(f64, Vector3<f64>) -> Option<Vector3<f64>>;

/// What a run measured itself.
struct Run {
    metrics: TrialMetrics,
    /// Smallest true distance over the published ticks with a human, m.
    true_min: f64,
    /// Smallest true distance while the arm was held by the e-stop, m.
    true_min_in_estop: f64,
    /// Ticks with the e-stop fault active.
    estop_ticks: u64,
}

/// Runs `duration` s; `human` says where the wrist is seen (None: not seen this tick), and
/// the controller reports an e-stop during `estop`.
fn run(cfg: CellConfig, duration: f64, human: &HumanAt, estop: (f64, f64)) -> Run {
    let f = fixture();
    let (dt, radii) = (cfg.period, cfg.ssa.radii);
    let mut s = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
    let q0 = f.workcell.task.idle.q;
    let mut link = SimulatedLink::new(LinkModel::as_run(), MotionLimits::lrmate200id7l(), q0);
    let mut poses = LinkPoses::default();
    f.model.forward_kinematics(&q0, &mut poses);
    let (li, off) = f.model.flange();
    let start = f.model.frame_pose(&poses, li, &off).translation.vector;
    let mut out = Run {
        metrics: s.summary().metrics,
        true_min: f64::INFINITY,
        true_min_in_estop: f64::INFINITY,
        estop_ticks: 0,
    };
    let mut truth: Option<Vector3<f64>> = None;
    for k in 0..(duration / dt).round() as u64 {
        let t = k as f64 * dt;
        f.model
            .forward_kinematics(&link.arm().positions, &mut poses);
        link.poll(t);
        let (state, status) = link.report(t);
        let in_estop = t >= estop.0 && t < estop.1;
        let state = state.map(|mut st| {
            st.estop = in_estop;
            st
        });
        let seen = human(t, start);
        let obs: Vec<HumanObservation> = seen
            .into_iter()
            .map(|w| HumanObservation {
                t_capture: t,
                wrist: w,
                elbow: None,
                action: 0,
            })
            .collect();
        // The true human: where it was last placed plausibly (a glitch is not a human).
        if let Some(w) = seen.filter(|w| w.iter().all(|v| v.is_finite() && v.abs() < 5.0)) {
            truth = Some(w);
        }
        let o = s.tick(&SessionInput {
            link: status,
            ..SessionInput::at(t, state, &obs)
        });
        if let Some(w) = truth
            && s.telemetry().safety.measured_distance.is_finite()
        {
            let d = true_distance(&poses, w, None, &radii);
            out.true_min = out.true_min.min(d);
            if s.telemetry().faults.is_active(fault::ESTOP) {
                out.estop_ticks += 1;
                out.true_min_in_estop = out.true_min_in_estop.min(d);
            }
        }
        link.command(t, &o.motion, o.clear_link_fault);
        link.step(dt);
    }
    out.metrics = s.summary().metrics;
    out
}

fn cfg() -> CellConfig {
    CellConfig {
        predictor: PredictorKind::NoPrediction,
        plan_in_tick: true,
        ..CellConfig::default()
    }
}

/// "A run whose true human never came closer than 0.48 m reported −0.55 m": a human 0.6 m
/// from the tool, unseen for 0.8 s (stale, not lost), is reported at its measured distance;
/// the margin the controller assumed comes apart.
#[test]
fn the_minimum_is_the_measured_one_and_the_margin_is_apart() {
    let human = |t: f64, start: Vector3<f64>| {
        (!(2.0..2.8).contains(&t)).then_some(start + Vector3::new(0.6, 0.0, 0.0))
    };
    let r = run(cfg(), 4.0, &human, (f64::INFINITY, f64::INFINITY));
    let m = r.metrics;
    assert!(
        r.true_min > 0.3,
        "the set-up keeps the human away: {}",
        r.true_min
    );
    assert!(
        m.min_distance >= r.true_min - 0.02 && m.min_distance <= r.true_min + 0.05,
        "reported minimum {} against the true {}",
        m.min_distance,
        r.true_min
    );
    assert!(m.max_margin > 0.5, "the stale margin is reported: {m:?}");
    assert!(
        m.min_distance_with_margin < m.min_distance - 0.5,
        "the worst case assumed is apart: {m:?}"
    );
    assert!(m.safety > 0.3 && m.safety.is_finite(), "{m:?}");
}

/// "While the arm is held (e-stop, link drop) the reported distance is frozen": the human
/// walks from 1.2 m to 0.35 m of the tool during an e-stop; the minimum follows.
#[test]
fn a_hold_keeps_measuring() {
    let human = |t: f64, start: Vector3<f64>| {
        let x = if t < 1.0 {
            1.2
        } else {
            (1.2 - 0.5 * (t - 1.0)).max(0.35)
        };
        Some(start + Vector3::new(x, 0.0, 0.2))
    };
    let r = run(cfg(), 3.5, &human, (0.9, f64::INFINITY));
    let m = r.metrics;
    assert!(r.estop_ticks > 100, "held by the e-stop: {}", r.estop_ticks);
    assert!(r.true_min_in_estop < 0.5, "{}", r.true_min_in_estop);
    assert!(
        (m.min_distance - r.true_min_in_estop).abs() < 0.03,
        "reported minimum {} against the true {} during the hold",
        m.min_distance,
        r.true_min_in_estop
    );
}

/// "One glitch poisons the mean (safety 53998822 m)": tracker glitches (far away, NaN, a
/// jump) are rejected and leave the figures as a clean run's, even with the widest
/// workspace box the configuration allows.
#[test]
fn glitches_do_not_poison_the_mean() {
    let cfg = CellConfig {
        human_workspace_min: [-10.0; 3],
        human_workspace_max: [10.0; 3],
        ..cfg()
    };
    let at = Vector3::new(0.8, -0.3, 0.2);
    let clean = move |_t: f64, start: Vector3<f64>| Some(start + at);
    let glitchy = move |t: f64, start: Vector3<f64>| {
        let k = (t * 125.0).round() as u64;
        Some(match k {
            200 => Vector3::new(5.4e7, 0.0, 0.0),
            300 => Vector3::new(f64::NAN, 0.0, 0.0),
            400 => start + at + Vector3::new(8.0, 0.0, 0.0),
            _ => start + at,
        })
    };
    let a = run(cfg.clone(), 4.0, &clean, (f64::INFINITY, f64::INFINITY)).metrics;
    let b = run(cfg, 4.0, &glitchy, (f64::INFINITY, f64::INFINITY)).metrics;
    assert!(a.safety.is_finite() && a.safety < 2.0, "{a:?}");
    assert!(
        (a.safety - b.safety).abs() < 0.02,
        "clean {} against glitchy {}",
        a.safety,
        b.safety
    );
    assert!(
        (a.min_distance - b.min_distance).abs() < 0.02,
        "{a:?} {b:?}"
    );
    assert!(b.safety < 2.0 && b.min_distance < 2.0, "{b:?}");
}
