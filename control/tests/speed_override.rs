//! The controller's real speed is honoured (issue #12, defect 5): at FANUC's fixed 20 % and
//! at 100 %, the setpoint never leads the arm by more than the documented bound
//! (`CellConfig::setpoint_lead`, plus what the arm moves during the age of the state the
//! session saw), and the streamed velocity never asks for more than the controller's speed.
//!
//! The session drives the task on synthetic time against the simulated link as `serocs run`
//! has it, with the arm moving at the given override; the human stays far away.

mod fixture;

use nalgebra::Vector3;
use serocs_control::cell::{CellConfig, HumanObservation};
use serocs_control::motion::MotionLimits;
use serocs_control::predict::PredictorKind;
use serocs_control::session::{MotionCommand, Session, SessionInput};
use serocs_control::sim::controller_link::{LinkModel, SimulatedLink};

use fixture::fixture;

/// Largest lead of the setpoint over the true arm, as a fraction of each joint's bound, and
/// the largest velocity fraction streamed.
fn run(arm_speed: f64, cell_speed: f64) -> (f64, f64) {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        speed_override: cell_speed,
        ..CellConfig::default()
    };
    let dt = cfg.period;
    let limits = MotionLimits::lrmate200id7l();
    let model = LinkModel {
        speed_override: arm_speed,
        ..LinkModel::as_run()
    };
    // The arm moves on during the age of the state the session acted on.
    let slack = model.state_period + model.state_latency + dt;
    let real = CellConfig {
        speed_override: arm_speed,
        ..cfg.clone()
    };
    let bound = |j: usize| {
        real.setpoint_lead(limits.max_velocity[j]) + arm_speed * limits.max_velocity[j] * slack
    };
    let mut s = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
    let mut link = SimulatedLink::new(model, limits, f.workcell.task.idle.q);
    let (mut worst_lead, mut worst_velocity) = (0.0f64, 0.0f64);
    for k in 0..(8.0 / dt) as u64 {
        let t = k as f64 * dt;
        link.poll(t);
        let (state, status) = link.report(t);
        let obs = [HumanObservation {
            t_capture: t,
            wrist: Vector3::new(1.0, -0.4, 0.3),
            elbow: None,
            action: 0,
        }];
        let out = s.tick(&SessionInput {
            link: status,
            ..SessionInput::at(t, state, &obs)
        });
        if let MotionCommand::Move { q, qd } = out.motion {
            let arm = link.arm().positions;
            for j in 0..6 {
                worst_lead = worst_lead.max((q[j] - arm[j]).abs() / bound(j));
                worst_velocity = worst_velocity.max(qd[j].abs() / limits.max_velocity[j]);
            }
        }
        link.command(t, &out.motion, out.clear_link_fault);
        link.step(dt);
    }
    (worst_lead, worst_velocity)
}

#[test]
fn the_setpoint_stays_within_its_bound_at_20_and_100_percent() {
    for speed in [0.2, 1.0] {
        let (lead, velocity) = run(speed, speed);
        eprintln!("override {speed}: lead {lead:.3} of the bound, velocity field {velocity:.3}");
        assert!(
            lead <= 1.0,
            "at {speed}: the setpoint led the arm by {lead:.3} × its bound"
        );
        assert!(
            velocity <= speed * (1.0 + 1e-6),
            "at {speed}: a streamed velocity of {velocity:.9} of the limits"
        );
        assert!(velocity > 0.25 * speed, "at {speed}: the arm was driven");
    }
}

#[test]
fn a_cell_that_assumes_full_speed_runs_ahead_of_a_20_percent_arm() {
    // The defect: commanding for 100 % while the controller moves at 20 %.
    // The velocity field asks for twice what the arm does, and the setpoint runs further ahead
    // (held back only by max_setpoint_lead) than with the cell told the real speed.
    let (lead, velocity) = run(0.2, 1.0);
    let (fixed_lead, _) = run(0.2, 0.2);
    assert!(
        velocity > 0.3 && lead > fixed_lead * 1.2,
        "lead {lead:.3} (fixed: {fixed_lead:.3}) × bound, velocity {velocity:.3}"
    );
}
