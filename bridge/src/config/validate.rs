//! Range and consistency checks of a parsed [`RunConfig`]. Every rule names the key it is
//! about, so the message can point at the line in the file.

use std::fmt;

use serocs_control::telemetry::{MAX_PLAN_POINTS, MAX_PREDICTION_STEPS};

use super::{HumanSource, RunConfig};

/// One problem with one key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Issue {
    /// The key path, e.g. `ssa.d_min` (or `ssa.q_weights[2]`).
    pub key: String,
    /// What is wrong, with the offending value.
    pub message: String,
    /// `file:line` when the key is set in a file.
    pub location: Option<String>,
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(loc) = &self.location {
            write!(f, "{loc}: ")?;
        }
        write!(f, "{}: {}", self.key, self.message)
    }
}

struct Checks(Vec<Issue>);

impl Checks {
    fn fail(&mut self, key: impl Into<String>, message: impl Into<String>) {
        self.0.push(Issue {
            key: key.into(),
            message: message.into(),
            location: None,
        });
    }

    fn positive(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(key, format!("must be > 0, got {v}"));
        }
    }

    fn non_negative(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(key, format!("must be ≥ 0, got {v}"));
        }
    }

    fn in_range(&mut self, key: &str, v: f64, lo_open: f64, hi_closed: f64) {
        if !(v.is_finite() && v > lo_open && v <= hi_closed) {
            self.fail(key, format!("must be in ({lo_open}, {hi_closed}], got {v}"));
        }
    }

    fn count(&mut self, key: &str, v: usize, lo: usize, hi: usize) {
        if v < lo || v > hi {
            self.fail(key, format!("must be in [{lo}, {hi}], got {v}"));
        }
    }

    fn non_empty(&mut self, key: &str, v: &str, why: &str) {
        if v.trim().is_empty() {
            self.fail(key, format!("must not be empty {why}"));
        }
    }

    fn ros_name(&mut self, key: &str, v: &str) {
        let ok = !v.is_empty()
            && v.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/' || c == '~')
            && !v.contains("//")
            && !v.starts_with(|c: char| c.is_ascii_digit());
        if !ok {
            self.fail(key, format!("`{v}` is not a valid ROS name"));
        }
    }
}

/// Every problem of `c`, in file order.
pub(super) fn issues(c: &RunConfig) -> Vec<Issue> {
    let mut k = Checks(Vec::new());

    let ctl = &c.controller;
    k.non_empty("controller.address", &ctl.address, "");
    for (key, port) in [
        ("controller.motion_port", ctl.motion_port),
        ("controller.state_port", ctl.state_port),
    ] {
        if port == 0 {
            k.fail(key, "must be a TCP port in [1, 65535], got 0");
        }
    }
    if ctl.motion_port == ctl.state_port && ctl.motion_port != 0 {
        k.fail(
            "controller.state_port",
            format!(
                "must differ from controller.motion_port ({})",
                ctl.motion_port
            ),
        );
    }
    if !ctl.j23_coupling.is_finite() || ctl.j23_coupling.abs() > 10.0 {
        k.fail(
            "controller.j23_coupling",
            format!(
                "must be a finite factor in [-10, 10], got {}",
                ctl.j23_coupling
            ),
        );
    }
    k.in_range("controller.speed_override", ctl.speed_override, 0.0, 1.0);

    // Empty is the embedded URDF; a named file must exist (its contents are checked when the
    // model is built, by `assets::RobotAsset::load`, naming this key too).
    if !c.robot.urdf.as_os_str().is_empty() && !c.robot.urdf.is_file() {
        k.fail(
            "robot.urdf",
            format!("no URDF file at `{}`", c.robot.urdf.display()),
        );
    }

    let h = &c.human;
    match h.source {
        HumanSource::Ros => {
            k.ros_name("human.topic", &h.topic);
            if !c.ros.enabled {
                k.fail(
                    "human.source",
                    "\"ros\" needs the ROS node: set ros.enabled = true",
                );
            }
        }
        HumanSource::Lcm => k.non_empty("human.channel", &h.channel, "when human.source = \"lcm\""),
        HumanSource::Csv => {
            if h.csv.as_os_str().is_empty() {
                k.fail("human.csv", "must not be empty when human.source = \"csv\"");
            } else if !h.csv.exists() {
                k.fail(
                    "human.csv",
                    format!(
                        "no CSV file or human_assembly directory at `{}`",
                        h.csv.display()
                    ),
                );
            }
            for (i, a) in h.anchor.iter().enumerate() {
                if !(a.is_finite() && a.abs() <= 3.0) {
                    k.fail(
                        format!("human.anchor[{i}]"),
                        format!("must be a coordinate in [-3, 3] m, got {a}"),
                    );
                }
            }
            k.positive("human.frame_rate_hz", h.frame_rate_hz);
        }
        HumanSource::Sim => {
            if h.motions.is_empty() {
                k.fail(
                    "human.motions",
                    "must list at least one motion when human.source = \"sim\"",
                );
            }
        }
    }
    k.non_empty("human.frame", &h.frame, "");
    for (i, m) in h.motions.iter().enumerate() {
        if *m > 3 {
            k.fail(
                format!("human.motions[{i}]"),
                format!("must be an action label 0–3, got {m}"),
            );
        }
    }

    let p = &c.predictor;
    // An empty `predictor.model` is valid for every kind: `serocs run` then uses the shipped
    // model (or trains at start-up, `predictor.train_at_start`). A named file must exist.
    if !p.model.as_os_str().is_empty() && !p.model.is_file() {
        k.fail(
            "predictor.model",
            format!(
                "no model file at `{}` (write one with `serocs train`)",
                p.model.display()
            ),
        );
    }
    k.count("predictor.past", p.past, 1, 1000);
    k.count("predictor.future", p.future, 1, MAX_PREDICTION_STEPS);
    k.in_range("predictor.lambda1", p.lambda1, 0.0, 1.0);
    k.positive("predictor.lambda2", p.lambda2);

    let s = &c.ssa;
    k.positive("ssa.d_min", s.d_min);
    k.non_negative("ssa.k_phi", s.k_phi);
    k.positive("ssa.eta", s.eta);
    for (i, w) in s.q_weights.iter().enumerate() {
        k.positive(&format!("ssa.q_weights[{i}]"), *w);
    }
    k.non_negative("ssa.wrist_radius", s.wrist_radius);
    k.non_negative("ssa.forearm_radius", s.forearm_radius);
    k.in_range("ssa.velocity_scale", s.velocity_scale, 0.0, 1.0);
    k.in_range("ssa.retreat_scale", s.retreat_scale, 0.0, 1.0);

    let f = &c.cfs;
    k.count("cfs.horizon", f.horizon, 2, MAX_PLAN_POINTS);
    k.positive("cfs.dt", f.dt);
    k.count("cfs.max_iterations", f.max_iterations, 1, 1000);
    k.positive("cfs.tolerance", f.tolerance);
    k.positive("cfs.replan_distance", f.replan_distance);
    k.positive("cfs.replan_interval", f.replan_interval);

    let r = &c.rates;
    k.positive("rates.control_hz", r.control_hz);
    k.positive("rates.human_hz", r.human_hz);
    if r.control_hz.is_finite()
        && r.human_hz.is_finite()
        && r.human_hz > r.control_hz
        && r.control_hz > 0.0
    {
        k.fail(
            "rates.human_hz",
            format!(
                "must be ≤ rates.control_hz ({}), got {}",
                r.control_hz, r.human_hz
            ),
        );
    }

    if c.lcm.enabled {
        let u = &c.lcm.url;
        if !(u.starts_with("udpm://") || u.starts_with("memq://") || u.starts_with("file://")) {
            k.fail(
                "lcm.url",
                format!("must be an LCM URL (udpm://host:port?ttl=N), got `{u}`"),
            );
        }
    }

    let ros = &c.ros;
    if ros.enabled {
        if !(ros.master_uri.starts_with("http://") && ros.master_uri.len() > "http://".len()) {
            k.fail(
                "ros.master_uri",
                format!("must be http://host:port, got `{}`", ros.master_uri),
            );
        }
        let bare = ros.node_name.trim_start_matches('/');
        if bare.is_empty() || bare.contains('/') {
            k.fail(
                "ros.node_name",
                format!("must be a base name like `serocs`, got `{}`", ros.node_name),
            );
        } else {
            k.ros_name("ros.node_name", bare);
        }
        k.ros_name("ros.namespace", &ros.namespace);
    }

    let rec = &c.record;
    if rec.enabled {
        k.non_empty(
            "record.path",
            &rec.path.to_string_lossy(),
            "when record.enabled = true",
        );
    }
    if !(1..=65536).contains(&rec.chunk_size_kib) {
        k.fail(
            "record.chunk_size_kib",
            format!("must be in [1, 65536], got {}", rec.chunk_size_kib),
        );
    }
    k.positive("record.flush_interval_s", rec.flush_interval_s);
    k.count("record.queue_capacity", rec.queue_capacity, 1, 1 << 20);

    let fl = &c.faults;
    k.positive("faults.human_stale_after_s", fl.human_stale_after_s);
    k.positive("faults.human_lost_after_s", fl.human_lost_after_s);
    if fl.human_lost_after_s < fl.human_stale_after_s {
        k.fail(
            "faults.human_lost_after_s",
            format!(
                "must be ≥ faults.human_stale_after_s ({}), got {}",
                fl.human_stale_after_s, fl.human_lost_after_s
            ),
        );
    }
    k.positive("faults.state_stale_after_s", fl.state_stale_after_s);
    for (i, spec) in fl.inject.iter().enumerate() {
        if let Err(e) = spec.parse::<crate::drill::Injection>() {
            k.fail(format!("faults.inject[{i}]"), e.to_string());
        }
    }

    k.non_negative("run.duration_s", c.run.duration_s);
    k.count(
        "run.realtime_priority",
        usize::from(c.run.realtime_priority),
        0,
        usize::from(crate::rt::realtime::MAX_PRIORITY),
    );
    k.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(c: &RunConfig) -> Vec<String> {
        issues(c).into_iter().map(|i| i.key).collect()
    }

    #[test]
    fn fault_settings_and_drills_name_their_key() {
        let mut c = RunConfig::default();
        c.faults.human_lost_after_s = 0.1;
        c.faults.inject = vec!["estop@1+1".into(), "meteor@2".into()];
        let found = issues(&c);
        assert_eq!(
            found.iter().map(|i| i.key.as_str()).collect::<Vec<_>>(),
            vec!["faults.human_lost_after_s", "faults.inject[1]"]
        );
        assert!(
            found[1].message.contains("unknown fault kind `meteor`"),
            "{:?}",
            found[1]
        );
    }

    #[test]
    fn defaults_are_valid() {
        assert_eq!(issues(&RunConfig::default()), vec![]);
    }

    #[test]
    fn each_rule_names_its_key() {
        let mut c = RunConfig::default();
        c.ssa.d_min = -0.1;
        c.ssa.wrist_radius = -1.0;
        c.ssa.q_weights[2] = 0.0;
        c.rates.control_hz = f64::NAN;
        c.controller.motion_port = 0;
        c.controller.speed_override = 1.5;
        c.predictor.model = "/nonexistent/serocs-models.json".into();
        c.predictor.lambda1 = 1.01;
        c.human.motions = vec![0, 7];
        c.cfs.horizon = 65;
        c.record.chunk_size_kib = 0;
        c.run.duration_s = -1.0;
        assert_eq!(
            keys(&c),
            [
                "controller.motion_port",
                "controller.speed_override",
                "human.motions[1]",
                "predictor.model",
                "predictor.lambda1",
                "ssa.d_min",
                "ssa.q_weights[2]",
                "ssa.wrist_radius",
                "cfs.horizon",
                "rates.control_hz",
                "record.chunk_size_kib",
                "run.duration_s",
            ]
        );
        let first = &issues(&c)[5];
        assert_eq!(first.to_string(), "ssa.d_min: must be > 0, got -0.1");
    }

    #[test]
    fn robot_urdf_is_the_embedded_model_or_an_existing_file() {
        let mut c = RunConfig::default();
        assert!(c.robot.urdf.as_os_str().is_empty(), "default: embedded");
        c.robot.urdf = "/nonexistent/arm.urdf".into();
        assert_eq!(
            issues(&c)[0].to_string(),
            "robot.urdf: no URDF file at `/nonexistent/arm.urdf`"
        );
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("arm.urdf");
        std::fs::write(&p, "<robot name=\"x\"/>").unwrap();
        c.robot.urdf = p;
        assert_eq!(
            keys(&c),
            Vec::<String>::new(),
            "contents are checked on load"
        );
    }

    #[test]
    fn source_specific_fields_are_required() {
        let mut c = RunConfig::default();
        c.human.source = HumanSource::Csv;
        assert_eq!(keys(&c), ["human.csv"]);
        c.human.csv = "/nonexistent/walk.csv".into();
        assert_eq!(
            issues(&c)[0].to_string(),
            "human.csv: no CSV file or human_assembly directory at `/nonexistent/walk.csv`"
        );
        c.human.csv = std::env::temp_dir();
        c.human.anchor[1] = f64::NAN;
        c.human.frame_rate_hz = 0.0;
        assert_eq!(keys(&c), ["human.anchor[1]", "human.frame_rate_hz"]);
        c.human.anchor[1] = 0.0;
        c.human.frame_rate_hz = 20.0;
        c.human.source = HumanSource::Ros;
        c.human.topic = "bad topic".into();
        assert_eq!(keys(&c), ["human.topic"]);
        c.ros.enabled = false;
        assert_eq!(keys(&c), ["human.topic", "human.source"]);
        c.ros.enabled = true;
        c.human.source = HumanSource::Lcm;
        c.human.channel = String::new();
        assert_eq!(keys(&c), ["human.channel"]);
    }

    #[test]
    fn ports_rates_and_urls() {
        let mut c = RunConfig::default();
        c.controller.state_port = c.controller.motion_port;
        c.rates.human_hz = 200.0;
        c.lcm.url = "239.255.76.67:7667".into();
        c.ros.master_uri = "localhost:11311".into();
        c.ros.node_name = "a/b".into();
        assert_eq!(
            keys(&c),
            [
                "controller.state_port",
                "rates.human_hz",
                "lcm.url",
                "ros.master_uri",
                "ros.node_name"
            ]
        );
        c.lcm.enabled = false;
        c.ros.enabled = false;
        assert_eq!(keys(&c), ["controller.state_port", "rates.human_hz"]);
    }
}
