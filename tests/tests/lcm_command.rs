//! The LCM command channel of `serocs run` (issue #12) against real python lcm (PyPI lcm,
//! lcm-gen's Python types): a `serocs.command_t` "stop" on SEROCS_COMMAND holds the robot
//! (fault `operator_stop` on SEROCS_FAULTS) and is answered on SEROCS_COMMAND_REPLY with its
//! request id; "reset_fault" with nothing latched is refused with a message; "resume" ends the
//! stop; a garbage datagram and an unknown command are counted and do not disturb the run.

mod lcm_support;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serocs_tests::{drain, serocs_binary, workspace_root};

/// The operator: waits until serocs publishes, then sends its requests one at a time and
/// prints each reply and whether `operator_stop` is active afterwards.
const OPERATOR: &str = r#"
import sys, time, lcm
from serocs import command_t, command_reply_t, faults_t
lc = lcm.LCM(sys.argv[1])
replies, state = {}, {"active": None, "names": None}
def on_reply(ch, data):
    m = command_reply_t.decode(data)
    replies[m.request_id] = m
def on_faults(ch, data):
    m = faults_t.decode(data)
    state["active"], state["names"] = m.active, list(m.names)
lc.subscribe("SEROCS_COMMAND_REPLY", on_reply)
lc.subscribe("SEROCS_FAULTS", on_faults)
def pump(s):
    end = time.time() + s
    while time.time() < end:
        lc.handle_timeout(20)
def operator_stop():
    pump(0.5)
    return bool(state["active"] >> state["names"].index("operator_stop") & 1)
def send(rid, command):
    m = command_t()
    m.utime, m.request_id, m.command, m.sender = int(time.time() * 1e6), rid, command, "lcm-test"
    lc.publish("SEROCS_COMMAND", m.encode())
    end = time.time() + 5
    while rid not in replies and time.time() < end:
        lc.handle_timeout(20)
    r = replies.get(rid)
    if r is None:
        print("reply", rid, command, "NONE")
    else:
        print("reply", rid, r.command, r.accepted, r.message, flush=True)
end = time.time() + 120
while state["active"] is None and time.time() < end:
    lc.handle_timeout(100)
print("live", state["active"] is not None)
lc.publish("SEROCS_COMMAND", b"not a command_t at all")
send(1, "explode")
send(2, "stop")
print("operator_stop", operator_stop())
send(3, "reset_fault")
send(4, "resume")
print("operator_stop", operator_stop())
pump(0.5)
print("replies", sorted(replies))
"#;

#[test]
fn python_lcm_stops_and_resumes_serocs_run() {
    let Some(python) = lcm_support::python() else {
        return;
    };
    let serocs = serocs_binary();
    let dir = tempfile::tempdir().unwrap();
    let pydir = lcm_support::gen_python(dir.path());
    // A port of this run's own (TTL 0 multicast is shared by every process on the host).
    let url = lcm_support::url(20_000 + ((std::process::id() + 7) % 20_000) as u16);
    let mut child = lcm_support::Reaper(
        Command::new(&serocs)
            .current_dir(workspace_root())
            .args(["run", "--duration", "90", "--quiet"])
            .args(["--set", &format!("lcm.url={url}")])
            .args(["--set", "ros.enabled=false"])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serocs starts"),
    );
    let (stdout, stderr) = (drain(child.0.stdout.take()), drain(child.0.stderr.take()));
    let operator = lcm_support::spawn_python(&python, &pydir, OPERATOR, &[&url]);
    let out = operator.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&out.stdout).to_string();
    let lines: Vec<&str> = said.lines().collect();
    let complaint = format!("{said}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(lines.contains(&"live True"), "{complaint}");
    assert!(
        lines.contains(
            &"reply 1 explode False unknown command \"explode\": stop, resume or reset_fault"
        ),
        "{complaint}"
    );
    // The session's own words come back (their exact text is the session's to choose).
    let reply = |id: &str| {
        lines
            .iter()
            .find(|l| l.starts_with(&format!("reply {id} ")))
            .copied()
            .unwrap_or_else(|| panic!("no reply {id}: {complaint}"))
    };
    assert!(
        reply("2").starts_with("reply 2 stop True stopped"),
        "{complaint}"
    );
    let reset = reply("3");
    assert!(
        reset.starts_with("reply 3 reset_fault False ")
            && reset.len() > "reply 3 reset_fault False ".len(),
        "nothing latched: refused with a message: {complaint}"
    );
    assert!(
        reply("4").starts_with("reply 4 resume True resum"),
        "{complaint}"
    );
    let stops: Vec<&&str> = lines
        .iter()
        .filter(|l| l.starts_with("operator_stop"))
        .collect();
    assert_eq!(
        stops,
        [&"operator_stop True", &"operator_stop False"],
        "{complaint}"
    );
    // The garbage got no reply (it has no request id) and did not end the run.
    assert!(lines.contains(&"replies [1, 2, 3, 4]"), "{complaint}");
    assert!(child.0.try_wait().unwrap().is_none(), "serocs ended early");

    // Ctrl-C: the summary counts the stop, the channel's counters name the bad input.
    let _ = Command::new("kill")
        .args(["-INT", &child.0.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "serocs did not stop on SIGINT");
        std::thread::sleep(Duration::from_millis(50));
    };
    let stdout = stdout.join().unwrap();
    let stderr = stderr.join().unwrap();
    assert!(status.success(), "{status}: {stderr}");
    assert!(stdout.contains("operator_stop×1"), "{stdout}");
    assert!(
        stderr.contains("not a serocs.command_t")
            && stderr.contains("malformed: 1")
            && stderr.contains("unknown: 1"),
        "{stderr}"
    );
}
