//! Every number on the command line, and every value of the configuration, is checked before
//! any work starts: the `serocs` binary exits with code 2 (clap's usage-error code), names the
//! flag or the key (and the file line, or `--set`) with the accepted range, and does nothing
//! else: no output on stdout, no file written, no model trained.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Far below what any real work takes (training the models alone takes longer): a refusal
/// that comes later than this came after something ran.
const PROMPT: Duration = Duration::from_secs(5);

/// Runs `serocs args…` in an empty directory and checks it is refused with exit code 2, a
/// message holding every one of `expect`, and nothing done. Returns stderr.
fn refused(args: &[&str], expect: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let started = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_serocs"))
        .args(args)
        .current_dir(dir.path())
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    let took = started.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(2),
        "serocs {args:?} should be a usage error; stderr:\n{stderr}"
    );
    for e in expect {
        assert!(
            stderr.contains(e),
            "serocs {args:?}: `{e}` missing from:\n{stderr}"
        );
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        !stderr.contains("backtrace"),
        "a usage error, not a crash:\n{stderr}"
    );
    assert!(
        out.stdout.is_empty(),
        "serocs {args:?} printed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let written: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(written.is_empty(), "serocs {args:?} wrote {written:?}");
    assert!(took < PROMPT, "serocs {args:?} took {took:?} to refuse");
    stderr
}

fn config_file(dir: &Path, text: &str) -> String {
    let p = dir.join("lab.toml");
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn experiment_numbers() {
    // Issue #11: a negative tracker noise ran the whole study.
    refused(
        &["experiment", "--noise=-0.01", "--out", "exp.md"],
        &["'--noise <NOISE>'", "must be in [0, 1], got -0.01"],
    );
    refused(
        &["experiment", "--noise", "-0.01"],
        &["--noise", "got -0.01"],
    );
    refused(
        &["experiment", "--rate-hz", "0"],
        &["--rate-hz", "must be in [1, 1000], got 0"],
    );
    refused(
        &["experiment", "--rate-hz", "NaN"],
        &["--rate-hz", "got NaN"],
    );
    refused(
        &["experiment", "--trials", "0"],
        &["--trials", "must be in [1, 1000], got 0"],
    );
    refused(
        &["experiment", "--duration", "inf"],
        &["--duration", "must be in (1, 3600], got inf"],
    );
    refused(
        &["experiment", "--latency", "2"],
        &["--latency", "must be in [0, 1], got 2"],
    );
    refused(
        &["experiment", "--frame-rate", "0"],
        &["--frame-rate", "must be in (0, 1000], got 0"],
    );
    refused(
        &["experiment", "--sweep", "--sweep-trials=-1"],
        &["--sweep-trials", "not a whole number"],
    );
}

#[test]
fn sim_controller_replay_train_and_predict_eval_numbers() {
    refused(
        &["sim-controller", "--speed-override", "0"],
        &["--speed-override", "must be in [1, 100], got 0"],
    );
    // `Duration::from_secs_f64(NaN)` used to panic after the simulator had started.
    refused(
        &["sim-controller", "--duration", "NaN"],
        &["--duration", "got NaN"],
    );
    refused(
        &["sim-controller", "--j23-factor", "11"],
        &["--j23-factor", "must be in [-10, 10], got 11"],
    );
    refused(
        &["replay", "missing.mcap", "--speed", "0"],
        &["--speed", "must be > 0 (inf: no waiting), got 0"],
    );
    refused(
        &["train", "--epochs", "0"],
        &["--epochs", "must be ≥ 1, got 0"],
    );
    refused(
        &["train", "--learning-rate", "-1"],
        &["--learning-rate", "must be > 0, got -1"],
    );
    refused(
        &["train", "--lambda1", "1.5"],
        &["--lambda1", "must be in (0, 1], got 1.5"],
    );
    refused(
        &["train", "--initial-gain", "0"],
        &["--initial-gain", "must be > 0, got 0"],
    );
    refused(
        &["predict-eval", "--no-report", "--synthetic-rate", "0"],
        &["--synthetic-rate", "must be in (0, 1000], got 0"],
    );
    refused(
        &["predict-eval", "--no-report", "--frame-rate", "-5"],
        &["--frame-rate", "got -5"],
    );
}

#[test]
fn run_flags_and_overrides() {
    refused(
        &["run", "--duration", "-1"],
        &["--duration", "must be in [0, 31536000], got -1"],
    );
    // Issue #11: each of these got past the configuration and failed (or not) later, with
    // no key, no file and no line.
    refused(
        &["run", "--set", "predictor.past=17"],
        &["--set: predictor.past: must be in [1, 16], got 17"],
    );
    refused(
        &["run", "--set", "predictor.past=1001"],
        &["--set: predictor.past: must be in [1, 16], got 1001"],
    );
    refused(
        &["run", "--set", "cfs.horizon=64"],
        &["--set: cfs.horizon: must be in [2, 63], got 64"],
    );
    refused(
        &["run", "--set", "predictor.lambda2=3"],
        &["--set: predictor.lambda2: must be in [0, 2), got 3"],
    );
    refused(
        &["run", "--set", "controller.speed_override=1.5"],
        &["controller.speed_override", "got 1.5"],
    );
    refused(
        &["run", "--set", "rates.control_hz=nan"],
        &["--set: rates.control_hz: must be in [1, 1000], got NaN"],
    );
    // Issue #17, defect 5: accepted, it grew start-up to 16 GB resident.
    refused(
        &["run", "--set", "rates.control_hz=1e9"],
        &["--set: rates.control_hz: must be in [1, 1000], got 1000000000"],
    );
}

#[test]
fn run_config_file_problems_name_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = config_file(
        dir.path(),
        "[predictor]\npast = 3\n\n[ssa]\nd_min = -0.1\n\n[cfs]\nhorizon = 64\n",
    );
    let err = refused(
        &["run", "--config", &path, "--set", "predictor.future=9"],
        &[
            &format!("{path}:5: ssa.d_min: must be > 0, got -0.1"),
            &format!("{path}:8: cfs.horizon: must be in [2, 63], got 64"),
            "--set: predictor.future: must be in [1, 8], got 9",
        ],
    );
    // Every problem at once, in file order.
    let future = err.find("predictor.future").unwrap();
    let d_min = err.find("ssa.d_min").unwrap();
    let horizon = err.find("cfs.horizon").unwrap();
    assert!(future < d_min && d_min < horizon, "{err}");

    let path = config_file(dir.path(), "[ssa]\ndmin = 0.2\n");
    refused(
        &["run", "--config", &path],
        &[&format!("{path}:2:1: ssa.dmin: unknown field `dmin`")],
    );
}
