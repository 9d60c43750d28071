//! Fault drills for `serocs run`: inject a fault at a given session time, through the same
//! mechanism the real fault uses, to see (and test, and commission) the defined behaviour.
//!
//! A drill is written `KIND@T[+DUR]`, seconds of session time (`--inject estop@4+1`, or
//! `faults.inject = ["estop@4+1"]` in the configuration):
//!
//! | kind | mechanism | expected behaviour (see `serocs_control::cell`) |
//! |---|---|---|
//! | `link-drop` | simulator: it closes both connections (and keeps closing new ones for DUR); real controller: the client closes its own sockets and stays off for DUR (default 0: one drop) | `link_lost`: hold, reconnect, resume once the state is fresh |
//! | `estop` | simulator only: the e-stop is pressed for DUR (default 1 s); refused for a real controller (press the real one) | `estop`: hold until released |
//! | `human-lost` | the human feed yields nothing for DUR (default 1.5 s) | `human_stale` (last position, growing margin), then `human_lost` (stop) after `faults.human_lost_after_s` |
//! | `tracker-glitch` | the next wrist sample is NaN, the three after it jump 3, 6 and 9 m up (no DUR) | NaN rejected and counted; `prediction_invalid`: no prediction, wider margin |
//! | `deadline-miss` | the tick thread stalls for DUR (default 0.1 s) once | `deadline_missed` counted; the next command uses the real elapsed time |
//! | `lcm-down` | for DUR (default 1 s) the LCM publisher's datagrams go to a port the kernel refuses, so its real sends fail | `lcm_down`; control continues; clears when sends succeed |
//!
//! (`ros_down` needs no drill: stop the ROS master.)
//!
//! Every start and end is logged (`tracing` warn), the fault shows in the telemetry's fault
//! bits and counters, and [`Drill::summary`] lists what was injected when.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use nalgebra::Vector3;
use serocs_control::cell::HumanObservation;

use crate::fanuc::client::FanucClient;
use crate::fanuc::sim::SimController;
use crate::lcm::TelemetryPublisher;

/// What a drill injects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// The controller link drops.
    LinkDrop,
    /// The e-stop is pressed (simulated controller only).
    EStop,
    /// Human tracking yields nothing.
    HumanLost,
    /// A NaN sample, then wild jumps, in the wrist samples.
    TrackerGlitch,
    /// The tick thread stalls.
    DeadlineMiss,
    /// LCM sends fail.
    LcmDown,
}

impl FaultKind {
    /// Every kind, in documentation order.
    pub const ALL: [FaultKind; 6] = [
        FaultKind::LinkDrop,
        FaultKind::EStop,
        FaultKind::HumanLost,
        FaultKind::TrackerGlitch,
        FaultKind::DeadlineMiss,
        FaultKind::LcmDown,
    ];

    /// The name used in `KIND@T[+DUR]`.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::LinkDrop => "link-drop",
            FaultKind::EStop => "estop",
            FaultKind::HumanLost => "human-lost",
            FaultKind::TrackerGlitch => "tracker-glitch",
            FaultKind::DeadlineMiss => "deadline-miss",
            FaultKind::LcmDown => "lcm-down",
        }
    }

    /// Duration when none is written, s; `None` for a kind that takes none.
    pub fn default_duration(self) -> Option<f64> {
        match self {
            FaultKind::LinkDrop => Some(0.0),
            FaultKind::EStop | FaultKind::LcmDown => Some(1.0),
            FaultKind::HumanLost => Some(1.5),
            FaultKind::DeadlineMiss => Some(0.1),
            FaultKind::TrackerGlitch => None,
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Longest stall a `deadline-miss` drill may ask for, s (a drill, not a hang).
pub const MAX_STALL_S: f64 = 5.0;

/// Wrist offsets of a `tracker-glitch`: the samples after the NaN one, metres up.
const GLITCH_JUMPS_M: [f64; 3] = [3.0, 6.0, 9.0];

/// One scheduled fault: `KIND@T[+DUR]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    /// What.
    pub kind: FaultKind,
    /// When, seconds of session time.
    pub at: f64,
    /// For how long, s (0 for a single event; unused by `tracker-glitch`).
    pub duration: f64,
}

impl fmt::Display for Injection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.kind, self.at)?;
        if self.kind.default_duration().is_some() && self.duration > 0.0 {
            write!(f, "+{}", self.duration)?;
        }
        Ok(())
    }
}

/// A drill that cannot be parsed or cannot run here.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DrillError {
    /// Not `KIND@T[+DUR]` with a known kind and valid numbers.
    #[error("`{spec}`: {why}")]
    Syntax {
        /// The drill as written.
        spec: String,
        /// What is wrong.
        why: String,
    },
    /// The drill needs something this session does not have.
    #[error("`{spec}`: {why}")]
    Unsupported {
        /// The drill as written.
        spec: String,
        /// Why it cannot run.
        why: String,
    },
}

impl FromStr for Injection {
    type Err = DrillError;

    fn from_str(spec: &str) -> Result<Self, DrillError> {
        let bad = |why: String| DrillError::Syntax {
            spec: spec.to_string(),
            why,
        };
        let (name, time) = spec
            .trim()
            .split_once('@')
            .ok_or_else(|| bad("expected KIND@T[+DUR], e.g. `estop@4+1`".into()))?;
        let kind = FaultKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                let names: Vec<_> = FaultKind::ALL.iter().map(|k| k.name()).collect();
                bad(format!(
                    "unknown fault kind `{name}` (kinds: {})",
                    names.join(", ")
                ))
            })?;
        let (at, dur) = match time.split_once('+') {
            Some((a, d)) => (a, Some(d)),
            None => (time, None),
        };
        let number = |what: &str, s: &str| -> Result<f64, DrillError> {
            match s.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
                _ => Err(bad(format!("{what} must be seconds ≥ 0, got `{s}`"))),
            }
        };
        let at = number("the time T", at)?;
        let duration = match (kind.default_duration(), dur) {
            (None, Some(_)) => return Err(bad(format!("{kind} takes no duration"))),
            (None, None) => 0.0,
            (Some(d), None) => d,
            (Some(_), Some(d)) => number("the duration DUR", d)?,
        };
        let needs_positive = matches!(
            kind,
            FaultKind::EStop | FaultKind::HumanLost | FaultKind::DeadlineMiss | FaultKind::LcmDown
        );
        if needs_positive && duration <= 0.0 {
            return Err(bad(format!("{kind} needs a duration > 0")));
        }
        if kind == FaultKind::DeadlineMiss && duration > MAX_STALL_S {
            return Err(bad(format!(
                "a deadline-miss stall is at most {MAX_STALL_S} s, got {duration}"
            )));
        }
        Ok(Injection { kind, at, duration })
    }
}

/// What the session offers the drills.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capabilities {
    /// The controller is the embedded simulator.
    pub simulated_controller: bool,
    /// An LCM publisher runs.
    pub lcm: bool,
}

impl Capabilities {
    /// What a session with (or without) the simulated controller and LCM offers.
    pub fn of(simulated_controller: bool, lcm: bool) -> Self {
        Self {
            simulated_controller,
            lcm,
        }
    }
}

/// The components a drill acts on, borrowed for one tick.
pub struct DrillTargets<'a> {
    /// The embedded simulated controller, when it is the controller.
    pub sim: Option<&'a SimController>,
    /// The FANUC client.
    pub client: &'a FanucClient,
    /// The LCM telemetry publisher, when it runs.
    pub lcm: Option<&'a TelemetryPublisher>,
}

impl<'a> DrillTargets<'a> {
    /// The targets of one tick.
    pub fn new(
        sim: Option<&'a SimController>,
        client: &'a FanucClient,
        lcm: Option<&'a TelemetryPublisher>,
    ) -> Self {
        Self { sim, client, lcm }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Pending,
    Active { started: f64 },
    Done { started: f64, ended: f64 },
}

#[derive(Debug, Clone, Copy)]
struct Item {
    injection: Injection,
    phase: Phase,
    /// `tracker-glitch`: samples altered so far.
    altered: usize,
}

/// The drill schedule of one session. See the [module documentation](self).
#[derive(Debug, Clone, Default)]
pub struct Drill {
    items: Vec<Item>,
}

impl Drill {
    /// Checks every injection against what the session offers and orders them by time.
    pub fn new(injections: &[Injection], caps: Capabilities) -> Result<Self, DrillError> {
        for inj in injections {
            let unsupported = |why: &str| DrillError::Unsupported {
                spec: inj.to_string(),
                why: why.to_string(),
            };
            match inj.kind {
                FaultKind::EStop if !caps.simulated_controller => {
                    return Err(unsupported(
                        "the e-stop drill presses the simulated controller's e-stop; with a real \
                         controller press the real e-stop (serocs cannot and must not)",
                    ));
                }
                FaultKind::LcmDown if !caps.lcm => {
                    return Err(unsupported("needs the LCM publisher (lcm.enabled = true)"));
                }
                _ => {}
            }
        }
        let mut items: Vec<Item> = injections
            .iter()
            .map(|&injection| Item {
                injection,
                phase: Phase::Pending,
                altered: 0,
            })
            .collect();
        items.sort_by(|a, b| a.injection.at.total_cmp(&b.injection.at));
        Ok(Self { items })
    }

    /// Whether no drill is scheduled.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Starts and ends the drills due at session time `t`. A `deadline-miss` stalls the
    /// calling (tick) thread here. Call once per tick, before the human filter.
    pub fn tick(&mut self, t: f64, targets: &DrillTargets<'_>) {
        for item in &mut self.items {
            let inj = item.injection;
            match item.phase {
                Phase::Pending if t >= inj.at => {
                    item.phase = Phase::Active { started: t };
                    let what = start(&inj, targets);
                    tracing::warn!("fault drill {inj}: injected at t = {t:.3} s: {what}");
                    if inj.kind == FaultKind::DeadlineMiss {
                        std::thread::sleep(Duration::from_secs_f64(inj.duration));
                        end(item, t + inj.duration, targets);
                    }
                }
                Phase::Active { .. }
                    if inj.kind != FaultKind::TrackerGlitch && t >= inj.at + inj.duration =>
                {
                    end(item, t, targets);
                }
                Phase::Active { .. } => {
                    // A link-drop with a duration on the simulator: it keeps closing every
                    // connection the client makes until the drill is over.
                    if inj.kind == FaultKind::LinkDrop
                        && let Some(sim) = targets.sim
                    {
                        sim.drop_connections();
                    }
                }
                _ => {}
            }
        }
    }

    /// The human observation as the drills let it through: nothing during `human-lost`, a
    /// NaN and then jumps during `tracker-glitch`.
    pub fn filter_human(
        &mut self,
        t: f64,
        human: Option<HumanObservation>,
    ) -> Option<HumanObservation> {
        let mut human = human;
        for item in &mut self.items {
            let Phase::Active { started } = item.phase else {
                continue;
            };
            match item.injection.kind {
                FaultKind::HumanLost => human = None,
                FaultKind::TrackerGlitch => {
                    if let Some(obs) = human.as_mut() {
                        match item.altered {
                            0 => obs.wrist = Vector3::new(f64::NAN, obs.wrist.y, obs.wrist.z),
                            n => obs.wrist.z += GLITCH_JUMPS_M[n - 1],
                        }
                        item.altered += 1;
                        if item.altered > GLITCH_JUMPS_M.len() {
                            item.phase = Phase::Done { started, ended: t };
                            tracing::warn!(
                                "fault drill {}: over at t = {t:.3} s (1 NaN and {} jumped samples)",
                                item.injection,
                                GLITCH_JUMPS_M.len()
                            );
                        }
                    }
                }
                _ => {}
            }
        }
        human
    }

    /// One line per drill: when it was injected and ended, or that the session ended first.
    pub fn summary(&self) -> Vec<String> {
        self.items
            .iter()
            .map(|i| match i.phase {
                Phase::Pending => format!("{}: not reached", i.injection),
                Phase::Active { started } => {
                    format!(
                        "{}: injected at {started:.3} s, still on at the end",
                        i.injection
                    )
                }
                Phase::Done { started, ended } => format!(
                    "{}: injected at {started:.3} s, over at {ended:.3} s",
                    i.injection
                ),
            })
            .collect()
    }
}

/// Applies the start of `inj`; returns what was done, for the log.
fn start(inj: &Injection, targets: &DrillTargets<'_>) -> &'static str {
    match inj.kind {
        FaultKind::LinkDrop => match targets.sim {
            Some(sim) => {
                sim.drop_connections();
                "the simulated controller closed both connections"
            }
            None => {
                targets
                    .client
                    .drop_connections(Duration::from_secs_f64(inj.duration));
                "the client closed both connections to the controller"
            }
        },
        FaultKind::EStop => match targets.sim {
            Some(sim) => {
                sim.set_e_stop(true);
                "e-stop pressed on the simulated controller"
            }
            None => "no simulated controller (refused at start-up)",
        },
        FaultKind::HumanLost => "the human feed yields nothing",
        FaultKind::TrackerGlitch => "the next wrist sample is NaN, the three after it jump",
        FaultKind::DeadlineMiss => "the tick thread stalls",
        FaultKind::LcmDown => match targets.lcm {
            Some(l) => {
                l.refuse_sends_for(Duration::from_secs_f64(inj.duration));
                "LCM datagrams go to a port the kernel refuses"
            }
            None => "no LCM publisher (refused at start-up)",
        },
    }
}

/// Ends `item` at `t`: releases what its start took.
fn end(item: &mut Item, t: f64, targets: &DrillTargets<'_>) {
    let Phase::Active { started } = item.phase else {
        return;
    };
    if item.injection.kind == FaultKind::EStop
        && let Some(sim) = targets.sim
    {
        sim.set_e_stop(false);
    }
    item.phase = Phase::Done { started, ended: t };
    tracing::warn!("fault drill {}: over at t = {t:.3} s", item.injection);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Injection, DrillError> {
        s.parse()
    }

    #[test]
    fn parses_kind_time_and_duration_with_defaults() {
        assert_eq!(
            parse("estop@4+1.5").unwrap(),
            Injection {
                kind: FaultKind::EStop,
                at: 4.0,
                duration: 1.5
            }
        );
        assert_eq!(parse("human-lost@2").unwrap().duration, 1.5);
        assert_eq!(parse("link-drop@0.5").unwrap().duration, 0.0);
        assert_eq!(parse("deadline-miss@3").unwrap().duration, 0.1);
        assert_eq!(parse("tracker-glitch@7").unwrap().duration, 0.0);
        assert_eq!(parse("lcm-down@1+2").unwrap().to_string(), "lcm-down@1+2");
        assert_eq!(parse("link-drop@3").unwrap().to_string(), "link-drop@3");
    }

    #[test]
    fn bad_drills_say_what_is_wrong() {
        let err = |s: &str| parse(s).unwrap_err().to_string();
        assert!(
            err("estop").contains("expected KIND@T[+DUR]"),
            "{}",
            err("estop")
        );
        assert!(err("fire@1").contains("unknown fault kind `fire` (kinds: link-drop, estop"));
        assert!(err("estop@-1").contains("the time T must be seconds ≥ 0, got `-1`"));
        assert!(err("estop@1+x").contains("the duration DUR must be seconds ≥ 0, got `x`"));
        assert!(err("estop@1+0").contains("estop needs a duration > 0"));
        assert!(err("tracker-glitch@1+2").contains("tracker-glitch takes no duration"));
        assert!(err("deadline-miss@1+60").contains("at most 5 s"));
        assert!(err("estop@inf").contains("must be seconds"));
    }

    #[test]
    fn a_real_controller_refuses_the_estop_drill_and_lcm_down_needs_lcm() {
        let real = Capabilities {
            simulated_controller: false,
            lcm: false,
        };
        let e = Drill::new(&[parse("estop@1").unwrap()], real).unwrap_err();
        assert!(e.to_string().contains("press the real e-stop"), "{e}");
        let e = Drill::new(&[parse("lcm-down@1").unwrap()], real).unwrap_err();
        assert!(e.to_string().contains("lcm.enabled"), "{e}");
        assert!(Drill::new(&[parse("link-drop@1").unwrap()], real).is_ok());
    }

    fn obs(t: f64) -> Option<HumanObservation> {
        Some(HumanObservation {
            t_capture: t,
            wrist: Vector3::new(0.8, 0.1, 0.3),
            elbow: None,
            action: 1,
        })
    }

    #[test]
    fn drills_act_on_the_simulator_and_the_human_feed_only_inside_their_windows() {
        use crate::fanuc::client::FanucClientConfig;
        use crate::fanuc::message::TriState;
        use crate::fanuc::sim::SimConfig;
        let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
        let client =
            FanucClient::connect(FanucClientConfig::new(sim.motion_addr(), sim.state_addr()));
        let caps = Capabilities {
            simulated_controller: true,
            lcm: false,
        };
        let mut d = Drill::new(
            &[
                parse("tracker-glitch@5").unwrap(),
                parse("human-lost@1+0.5").unwrap(),
                parse("estop@2+1").unwrap(),
            ],
            caps,
        )
        .unwrap();
        let mut seen = Vec::new();
        let mut estop = Vec::new();
        for k in 0..160 {
            let t = f64::from(k) / 20.0;
            d.tick(
                t,
                &DrillTargets {
                    sim: Some(&sim),
                    client: &client,
                    lcm: None,
                },
            );
            seen.push((t, d.filter_human(t, obs(t))));
            estop.push((t, sim.status().e_stopped == TriState::True));
        }
        for (t, o) in &seen {
            let o = *o;
            if (1.0..1.5).contains(t) {
                assert!(o.is_none(), "t {t}");
            } else if *t == 5.0 {
                assert!(o.unwrap().wrist.x.is_nan());
            } else if *t > 5.0 && *t < 5.2 {
                let k = ((*t - 5.0) * 20.0).round() as usize;
                assert_eq!(o.unwrap().wrist.z, 0.3 + GLITCH_JUMPS_M[k - 1], "t {t}");
            } else {
                assert_eq!(o, obs(*t), "t {t}");
            }
        }
        for (t, pressed) in &estop {
            assert_eq!(*pressed, (2.0..3.0).contains(t), "e-stop at t {t}");
        }
        let lines = d.summary();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[0],
            "human-lost@1+0.5: injected at 1.000 s, over at 1.500 s"
        );
        assert_eq!(lines[1], "estop@2+1: injected at 2.000 s, over at 3.000 s");
        assert_eq!(
            lines[2],
            "tracker-glitch@5: injected at 5.000 s, over at 5.150 s"
        );
        client.shutdown();
        sim.shutdown();
    }

    #[test]
    fn link_drop_with_a_real_controller_makes_the_client_drop_its_own_sockets() {
        use crate::fanuc::client::FanucClientConfig;
        use crate::fanuc::sim::SimConfig;
        use std::time::Instant;
        // The simulator stands in for a real controller: the drill may not touch it.
        let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
        let client =
            FanucClient::connect(FanucClientConfig::new(sim.motion_addr(), sim.state_addr()));
        let wait = |what: &str, cond: &dyn Fn() -> bool| {
            let end = Instant::now() + Duration::from_secs(10);
            while !cond() {
                assert!(Instant::now() < end, "timed out: {what}");
                std::thread::sleep(Duration::from_millis(5));
            }
        };
        wait("connected", &|| {
            let h = client.health();
            h.motion_connected && h.state_connected
        });
        let mut d = Drill::new(
            &[parse("link-drop@1+1.5").unwrap()],
            Capabilities::of(false, false),
        )
        .unwrap();
        let targets = DrillTargets::new(None, &client, None);
        d.tick(0.5, &targets);
        assert!(client.health().motion_connected);
        d.tick(1.0, &targets);
        wait("dropped", &|| {
            let h = client.health();
            !h.motion_connected && !h.state_connected
        });
        assert_eq!(
            sim.counters().motion_clients,
            1,
            "reconnected inside the hold-off"
        );
        wait("reconnected", &|| {
            client.health().motion_connected && sim.counters().motion_clients == 2
        });
        d.tick(2.5, &targets);
        assert_eq!(
            d.summary(),
            vec!["link-drop@1+1.5: injected at 1.000 s, over at 2.500 s"]
        );
        client.shutdown();
        sim.shutdown();
    }
}
