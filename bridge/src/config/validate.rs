//! The bridge's own checks of a parsed [`RunConfig`]: its addresses, ports, URLs, names,
//! paths and rates, and the rules between sections. The control parameters (`[ssa]`, `[cfs]`,
//! the predictor's window and λ, `[replan]`, the fault thresholds) are not checked here: they
//! are checked once, by the control crate, on the cell configuration they become
//! ([`RunConfig::validate`]). Every rule names the key it is about, so the message can point
//! at the line in the file.

use std::fmt;

use serocs_control::params::{Bound, ParamErrors, Range};

use super::{
    CHUNK_SIZE_KIB, CONTROL_HZ, ControllerMode, DURATION_S, FLUSH_INTERVAL_S, HumanSource,
    J23_COUPLING, JOINT_RANGE_SCALE, RECORD_QUEUE, RunConfig,
};

/// One problem with one key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Issue {
    /// The key path, e.g. `ssa.d_min` (or `ssa.q_weights[2]`).
    pub key: String,
    /// What is wrong, with the offending value.
    pub message: String,
    /// Where the key was set: `file:line`, or `--set` for a command-line override.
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

/// The rules that are the bridge's alone, on top of the control crate's range checks.
struct Checks(ParamErrors);

impl Checks {
    fn fail(&mut self, key: impl Into<String>, message: impl Into<String>) {
        self.0.push(key, message);
    }

    fn non_empty(&mut self, key: &str, v: &str, why: &str) {
        if v.trim().is_empty() {
            self.fail(
                key,
                format!("must not be empty {why}").trim_end().to_string(),
            );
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

/// Every problem of the bridge's own keys of `c`, in file order.
pub(super) fn issues(c: &RunConfig) -> Vec<Issue> {
    let mut k = Checks(ParamErrors::new());

    let ctl = &c.controller;
    k.non_empty("controller.address", &ctl.address, "");
    if ctl.mode == ControllerMode::Fanuc
        && !ctl.address.trim().is_empty()
        && ctl.address.parse::<std::net::IpAddr>().is_err()
    {
        k.fail(
            "controller.address",
            format!("`{}` is not an IP address", ctl.address),
        );
    }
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
    k.0.check("controller.j23_coupling", ctl.j23_coupling, J23_COUPLING);
    k.0.check(
        "controller.speed_override",
        ctl.speed_override,
        Range::FRACTION,
    );
    k.0.check(
        "sim.joint_range_scale",
        c.sim.joint_range_scale,
        JOINT_RANGE_SCALE,
    );
    k.0.check("sim.speed_override", c.sim.speed_override, Range::FRACTION);

    // Empty is the embedded URDF; a named file must exist (its contents are checked when the
    // model is built, by `assets::RobotAsset::load`, naming this key too).
    if !c.task.file.as_os_str().is_empty() && !c.task.file.is_file() {
        k.fail(
            "task.file",
            format!("no task file at `{}`", c.task.file.display()),
        );
    }
    let follow = serocs_control::trajectory::FollowParams {
        goal_tolerance: c.task.goal_tolerance_rad,
        path_tolerance: c.task.path_tolerance_rad,
        path_timeout: c.task.path_timeout_s,
        goal_time_tolerance: c.task.goal_time_tolerance_s,
        ..serocs_control::trajectory::FollowParams::default()
    };
    k.0.nest("task", follow.validate(""));
    if c.task.source == crate::config::TaskSource::Ros && !c.ros.enabled {
        k.fail(
            "task.source",
            "\"ros\" follows trajectories from ROS: set ros.enabled = true",
        );
    }
    if !c.robot.urdf.as_os_str().is_empty() && !c.robot_urdf_from_param() && !c.robot.urdf.is_file()
    {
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
    // Checked whatever the source, so a file is valid or not on its own.
    for (i, a) in h.anchor.iter().enumerate() {
        if !(a.is_finite() && a.abs() <= 3.0) {
            k.fail(
                format!("human.anchor[{i}]"),
                format!("must be a coordinate in [-3, 3] m, got {a}"),
            );
        }
    }
    k.0.check("human.frame_rate_hz", h.frame_rate_hz, super::RATE_HZ);
    k.non_empty("human.frame", &h.frame, "");
    k.0.check(
        "human.max_clock_lead_s",
        h.max_clock_lead_s,
        Range::new(Bound::Inclusive(0.0), Bound::Inclusive(1.0)),
    );
    if h.motions.len() > super::MAX_MOTIONS {
        k.fail(
            "human.motions",
            format!(
                "must list at most {} motions, got {}",
                super::MAX_MOTIONS,
                h.motions.len()
            ),
        );
    }
    for (i, m) in h.motions.iter().enumerate().take(super::MAX_MOTIONS) {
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

    // The rates are Hz here; the cell's periods are their inverses, checked by the control
    // crate (a rate faulted here is not reported again as a period).
    let r = &c.rates;
    k.0.check("rates.control_hz", r.control_hz, CONTROL_HZ);
    k.0.check("rates.human_hz", r.human_hz, super::RATE_HZ);
    if r.control_hz.is_finite() && r.human_hz.is_finite() && r.human_hz > r.control_hz {
        k.fail(
            "rates.human_hz",
            format!(
                "must be ≤ rates.control_hz ({}), got {}",
                r.control_hz, r.human_hz
            ),
        );
    }

    // `serocs run` parses the URL whether or not it publishes: the LCM human source uses it.
    // Empty defers to `LCM_DEFAULT_URL` (checked when it is read).
    if !c.lcm.url.is_empty()
        && let Err(e) = crate::lcm::LcmUrl::parse(&c.lcm.url)
    {
        k.fail("lcm.url", e.to_string());
    }
    let prefix = &c.lcm.channel_prefix;
    if !prefix
        .chars()
        .all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
    {
        k.fail(
            "lcm.channel_prefix",
            format!("only letters, digits and `_`, got `{prefix}`"),
        );
    }

    let ros = &c.ros;
    if !(1.0..=10.0).contains(&ros.diagnostics_hz) {
        k.fail(
            "ros.diagnostics_hz",
            format!("must be in [1, 10], got {}", ros.diagnostics_hz),
        );
    }
    if ros.enabled {
        // Empty defers to `ROS_MASTER_URI`, else the default.
        let uri = &ros.master_uri;
        let well_formed = uri.starts_with("http://") && uri.len() > "http://".len();
        if !uri.is_empty() && !well_formed {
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
    k.0.check_count("record.chunk_size_kib", rec.chunk_size_kib, CHUNK_SIZE_KIB);
    k.0.check(
        "record.flush_interval_s",
        rec.flush_interval_s,
        FLUSH_INTERVAL_S,
    );
    k.0.check_count(
        "record.queue_capacity",
        rec.queue_capacity as u64,
        RECORD_QUEUE,
    );

    if c.faults.inject.len() > super::MAX_INJECTIONS {
        k.fail(
            "faults.inject",
            format!(
                "must list at most {} drills, got {}",
                super::MAX_INJECTIONS,
                c.faults.inject.len()
            ),
        );
    }
    for (i, spec) in c
        .faults
        .inject
        .iter()
        .enumerate()
        .take(super::MAX_INJECTIONS)
    {
        if let Err(e) = spec.parse::<crate::drill::Injection>() {
            k.fail(format!("faults.inject[{i}]"), e.to_string());
        }
    }

    k.0.check("run.duration_s", c.run.duration_s, DURATION_S);
    if c.run.realtime_priority > crate::rt::realtime::MAX_PRIORITY {
        k.fail(
            "run.realtime_priority",
            format!(
                "must be in [0, {}], got {}",
                crate::rt::realtime::MAX_PRIORITY,
                c.run.realtime_priority
            ),
        );
    }
    k.0.into_iter()
        .map(|e| Issue {
            key: e.key,
            message: e.message,
            location: None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(c: &RunConfig) -> Vec<String> {
        issues(c).into_iter().map(|i| i.key).collect()
    }

    #[test]
    fn drills_name_their_index() {
        let mut c = RunConfig::default();
        c.faults.inject = vec!["estop@1+1".into(), "meteor@2".into()];
        let found = issues(&c);
        assert_eq!(
            found.iter().map(|i| i.key.as_str()).collect::<Vec<_>>(),
            vec!["faults.inject[1]"]
        );
        assert!(
            found[0].message.contains("unknown fault kind `meteor`"),
            "{:?}",
            found[0]
        );
    }

    #[test]
    fn defaults_are_valid() {
        assert_eq!(issues(&RunConfig::default()), vec![]);
    }

    #[test]
    fn each_rule_names_its_key() {
        let mut c = RunConfig::default();
        c.rates.control_hz = f64::NAN;
        c.controller.motion_port = 0;
        c.controller.j23_coupling = 11.0;
        c.predictor.model = "/nonexistent/serocs-models.json".into();
        c.human.motions = vec![0, 7];
        c.record.chunk_size_kib = 0;
        c.record.flush_interval_s = 7200.0;
        c.run.duration_s = -1.0;
        c.run.realtime_priority = 100;
        assert_eq!(
            keys(&c),
            [
                "controller.motion_port",
                "controller.j23_coupling",
                "human.motions[1]",
                "predictor.model",
                "rates.control_hz",
                "record.chunk_size_kib",
                "record.flush_interval_s",
                "run.duration_s",
                "run.realtime_priority",
            ]
        );
        assert_eq!(
            issues(&c)[4].to_string(),
            "rates.control_hz: must be in [1, 1000], got NaN"
        );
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
    fn ports_addresses_rates_and_urls() {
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
        c.ros.enabled = false;
        assert_eq!(
            keys(&c),
            ["controller.state_port", "rates.human_hz", "lcm.url"]
        );
        // `serocs run` speaks udpm:// only: what it cannot open is refused here, not after
        // the models are trained.
        c.lcm.url = "memq://".into();
        assert!(issues(&c)[2].message.contains("only udpm://"), "{c:?}");
        // A real controller is reached by IP address.
        let mut c = RunConfig::default();
        c.controller.address = "robot.lab".into();
        assert_eq!(keys(&c), Vec::<String>::new(), "not read in mode sim");
        c.controller.mode = ControllerMode::Fanuc;
        assert_eq!(keys(&c), ["controller.address"]);
        c.controller.address = "192.168.0.10".into();
        assert_eq!(keys(&c), Vec::<String>::new());
    }
}
