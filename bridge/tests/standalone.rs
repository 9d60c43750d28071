//! The `serocs` binary stands alone: copied out of the repository, run from an unrelated
//! directory with an empty `HOME` and no cargo environment, it finds everything it needs
//! compiled in (the URDF, the pre-trained model) and runs a session. And when a lab points it at
//! its own files, the errors name the key and the file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A copy of the binary under test in a fresh directory outside the repository, and an
/// empty working directory and home.
struct Outside {
    _bin_dir: tempfile::TempDir,
    bin: PathBuf,
    cwd: tempfile::TempDir,
    home: tempfile::TempDir,
}

impl Outside {
    fn new() -> Self {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .canonicalize()
            .unwrap();
        let bin_dir = tempfile::tempdir().unwrap();
        let bin = bin_dir.path().join("serocs");
        std::fs::copy(env!("CARGO_BIN_EXE_serocs"), &bin).unwrap();
        let (cwd, home) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        for d in [bin_dir.path(), cwd.path(), home.path()] {
            assert!(
                !d.canonicalize().unwrap().starts_with(&repo),
                "{} is inside the repository",
                d.display()
            );
        }
        Outside {
            _bin_dir: bin_dir,
            bin,
            cwd,
            home,
        }
    }

    /// Runs the copy with `args` in the empty working directory; the environment is this
    /// one's without any `CARGO*` variable, and `HOME` is the empty home.
    fn run(&self, args: &[&str]) -> Output {
        let mut cmd = Command::new(&self.bin);
        cmd.args(args)
            .current_dir(self.cwd.path())
            .env("HOME", self.home.path());
        for (k, _) in std::env::vars_os() {
            if k.to_string_lossy().starts_with("CARGO") {
                cmd.env_remove(k);
            }
        }
        // ETXTBSY: another test thread of this binary may fork while the copy's write handle
        // is still open (a child inherits it until it execs), so the first exec of a freshly
        // written file can fail; that race is the test harness's, not serocs'. Bounded retry.
        let mut attempts = 0;
        loop {
            match cmd.output() {
                Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && attempts < 50 => {
                    attempts += 1;
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
                r => return r.expect("the copied binary starts"),
            }
        }
    }

    /// A 2 s session with ROS and LCM off and `extra` arguments, which must exit 0; returns
    /// its stdout.
    fn session(&self, extra: &[&str]) -> String {
        let mut args = vec![
            "run",
            "--duration",
            "2",
            "--quiet",
            "--set",
            "ros.enabled=false",
            "--set",
            "lcm.enabled=false",
        ];
        args.extend_from_slice(extra);
        let out = self.run(&args);
        let (stdout, stderr) = text(&out);
        assert!(
            out.status.success(),
            "exit {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}",
            out.status
        );
        assert!(stdout.contains("session: "), "no summary:\n{stdout}");
        stdout
    }
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_copied_binary_runs_a_session_on_its_embedded_assets() {
    let o = Outside::new();
    let stdout = o.session(&[]);
    assert!(stdout.contains("safety (eq. 11"), "no summary:\n{stdout}");
    assert!(stdout.contains("prediction error"), "no summary:\n{stdout}");
}

/// The start-up errors a lab meets first, each from the copied binary: one copy serves all
/// (each run fails before it opens a socket).
#[test]
fn start_up_errors_name_the_key_and_the_file() {
    let o = Outside::new();

    let out = o.run(&["run", "--set", "robot.urdf=/nonexistent.urdf"]);
    let (_, stderr) = text(&out);
    assert!(!out.status.success(), "started without its URDF:\n{stderr}");
    assert!(
        stderr.contains("robot.urdf") && stderr.contains("/nonexistent.urdf"),
        "{stderr}"
    );

    // A relative path is the working directory's; an unexpanded xacro parses as an empty robot.
    std::fs::write(
        o.cwd.path().join("arm.urdf"),
        "<robot name=\"arm\"></robot>",
    )
    .unwrap();
    let out = o.run(&["run", "--set", "robot.urdf=arm.urdf"]);
    let (_, stderr) = text(&out);
    assert!(
        !out.status.success(),
        "started on an empty robot:\n{stderr}"
    );
    assert!(
        stderr.contains("robot.urdf: `arm.urdf` is not a usable URDF"),
        "{stderr}"
    );

    let out = o.run(&["run", "--duration", "1", "--set", "predictor.past=4"]);
    let (_, stderr) = text(&out);
    assert!(
        !out.status.success(),
        "ran N = 4 on an N = 3 model:\n{stderr}"
    );
    assert!(stderr.contains("predictor.past = 4"), "{stderr}");
    assert!(
        stderr.contains("predictor.train_at_start = true"),
        "{stderr}"
    );
}

/// A lab's own task file drives the session (`task.file`), and a goal out of the arm's reach
/// stops start-up with the key, the file and the goal named.
#[test]
fn a_lab_task_file_is_run_and_an_unreachable_goal_is_named() {
    let o = Outside::new();
    std::fs::write(
        o.cwd.path().join("pick.toml"),
        "name = \"pick\"\nrepeat = false\n\n[[goal]]\nname = \"home\"\njoints = [0.0, 0.0, 0.0, 0.0, -1.2, 0.0]\ndwell_s = 0.1\n\n[[goal]]\nname = \"above_bin\"\nposition = [0.45, 0.10, 0.30]\norientation = \"down\"\ndwell_s = 0.1\n",
    )
    .unwrap();
    o.session(&["--set", "task.file=pick.toml"]);

    std::fs::write(
        o.cwd.path().join("far.toml"),
        "name = \"far\"\n\n[[goal]]\nname = \"out_of_reach\"\nposition = [3.0, 0.0, 0.5]\norientation = \"free\"\ndwell_s = 0.1\n",
    )
    .unwrap();
    let out = o.run(&["run", "--duration", "1", "--set", "task.file=far.toml"]);
    let (_, stderr) = text(&out);
    assert!(!out.status.success(), "started with an unreachable goal");
    assert!(
        stderr.contains("task.file")
            && stderr.contains("far.toml")
            && stderr.contains("out_of_reach"),
        "{stderr}"
    );
}
