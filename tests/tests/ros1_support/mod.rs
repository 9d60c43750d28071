//! Shared fixtures of the ROS 1 peer tests: a private rosmaster per test (own port, own
//! ROS_HOME, SIGTERM at the end) and bounded runs of the Debian ROS tools.
#![allow(dead_code, unreachable_pub)]

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

#[allow(unused_imports)]
pub use serocs_bridge::ros1::msgs;
pub use serocs_bridge::ros1::{Node, NodeOptions};

/// The Debian python that can import rospy (pyenv's cannot).
pub const PYTHON: &str = "/usr/bin/python3";

/// A free loopback TCP port (bound then released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A rosmaster on its own port with its own ROS_HOME; terminated (SIGTERM) on drop.
pub struct Master {
    child: Option<Child>,
    pub port: u16,
    pub home: tempfile::TempDir,
}

impl Master {
    /// Starts `rosmaster --core` (or `None` when the peer is absent and we may skip).
    pub fn start() -> Option<Self> {
        let exe = serocs_tests::require_peer("/usr/bin/rosmaster")?;
        Some(Self::start_with(exe, free_port()))
    }

    /// Starts a master on a given port.
    pub fn start_with(exe: PathBuf, port: u16) -> Self {
        let home = tempfile::tempdir().unwrap();
        let child = Command::new(exe)
            .args(["--core", "-p", &port.to_string()])
            .env("ROS_HOME", home.path())
            .env("ROS_IP", "127.0.0.1")
            .env_remove("ROS_HOSTNAME")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("rosmaster starts");
        let m = Self {
            child: Some(child),
            port,
            home,
        };
        let deadline = Instant::now() + Duration::from_secs(15);
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                Instant::now() < deadline,
                "rosmaster did not listen on {port}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        m
    }

    pub fn uri(&self) -> String {
        format!("http://127.0.0.1:{}/", self.port)
    }

    /// A command with the ROS environment of this master.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("ROS_MASTER_URI", self.uri())
            .env("ROS_IP", "127.0.0.1")
            .env_remove("ROS_HOSTNAME")
            .env("ROS_HOME", self.home.path())
            .env("PYTHONUNBUFFERED", "1")
            .stdin(Stdio::null());
        c
    }

    /// Runs a ROS tool with `args` for at most `timeout`; returns stdout + stderr.
    pub fn run(&self, program: &str, args: &[&str], timeout: Duration) -> String {
        let mut c = self.command(program);
        c.args(args);
        text(&run_bounded(c, timeout))
    }

    /// A node of ours on this master, waiting until its topics are registered.
    pub fn node(&self, name: &str) -> Node {
        Node::start(NodeOptions::loopback(&self.uri(), name)).expect("node starts")
    }

    /// Stops the master now (SIGTERM, bounded wait, SIGKILL).
    pub fn stop(&mut self) {
        if let Some(mut child) = self.child.take() {
            terminate(&mut child);
        }
    }
}

impl Drop for Master {
    fn drop(&mut self) {
        self.stop();
    }
}

/// SIGTERM, then SIGKILL after 5 s.
pub fn terminate(child: &mut Child) {
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Runs a command to completion within `timeout` (killed after it), capturing output.
pub fn run_bounded(mut cmd: Command, timeout: Duration) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tool starts");
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

/// Text of stdout + stderr.
pub fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Waits until `node` has registered everything (bounded).
pub fn wait_registered(node: &Node) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !node.registered() {
        assert!(
            Instant::now() < deadline,
            "node did not register with the master"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Path of a script under tests/scripts.
pub fn script(name: &str) -> String {
    serocs_tests::workspace_root()
        .join("tests/scripts")
        .join(name)
        .display()
        .to_string()
}

/// Keeps publishing with `f` every `period` on a thread until the returned guard drops.
pub struct Ticker {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Ticker {
    pub fn start(period: Duration, mut f: impl FnMut(u32) + Send + 'static) -> Self {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || {
            let mut i = 0;
            while !s.load(std::sync::atomic::Ordering::Relaxed) && i < 100_000 {
                f(i);
                i += 1;
                std::thread::sleep(period);
            }
        });
        Self {
            stop,
            handle: Some(handle),
        }
    }
}

impl Drop for Ticker {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
