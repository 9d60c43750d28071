//! The LCM command channel: an operator's `serocs.command_t` on [`COMMAND`] (the same
//! commands as the ROS services `~stop`, `~resume`, `~reset_fault`) goes to the control loop
//! through the [`OperatorDesk`], and the session's answer comes back as a
//! `serocs.command_reply_t` on [`COMMAND_REPLY`] with the request's `request_id`.
//!
//! ```text
//! lc.publish("SEROCS_COMMAND", command_t(utime=…, request_id=7, command="stop", sender="cell-a").encode())
//! # → SEROCS_COMMAND_REPLY: request_id=7, accepted=True, message="stopped: the robot holds until resume"
//! ```
//!
//! Hostile input is counted, never fatal: a datagram that does not decode as `command_t`
//! (wrong fingerprint, truncated, trailing bytes) is counted in
//! [`CommandStats::malformed`] with a rate-limited warning and gets no reply (there is no
//! request id to answer); a well-formed request with an unknown command is answered
//! `accepted = false` and counted in [`CommandStats::unknown`]. Requests are handled one at
//! a time on the channel's own thread, each waiting at most
//! [`ANSWER_TIMEOUT`](crate::operator::ANSWER_TIMEOUT) for the loop.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serocs_control::session::OperatorCommand;
use serocs_lcm_types::LcmType;
use serocs_lcm_types::serocs::{Command, CommandReply};

use super::transport::{LcmReceiver, LcmSender};
use super::url::LcmUrl;
use crate::operator::{ANSWER_TIMEOUT, Answer, OperatorDesk};

/// Channel of the operator's requests (`serocs.command_t`).
pub const COMMAND: &str = "SEROCS_COMMAND";
/// Channel of serocs' answers (`serocs.command_reply_t`).
pub const COMMAND_REPLY: &str = "SEROCS_COMMAND_REPLY";

/// Counters of the command channel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CommandStats {
    /// Requests answered (accepted or not).
    pub answered: u64,
    /// Datagrams on [`COMMAND`] that did not decode as `serocs.command_t`.
    pub malformed: u64,
    /// Well-formed requests naming no known command.
    pub unknown: u64,
    /// Replies that could not be sent.
    pub send_failed: u64,
}

#[derive(Default)]
struct Counters {
    answered: AtomicU64,
    malformed: AtomicU64,
    unknown: AtomicU64,
    send_failed: AtomicU64,
}

/// The command a request names, by the services' names.
pub fn parse_command(name: &str) -> Option<OperatorCommand> {
    [
        OperatorCommand::Stop,
        OperatorCommand::Resume,
        OperatorCommand::ResetFault,
    ]
    .into_iter()
    .find(|c| c.name() == name)
}

fn now_us() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX))
}

/// What to do with one datagram on [`COMMAND`] (pure): `Err` when it is not a `command_t`;
/// `Ok((request, None))` for an unknown command, `Ok((request, Some(command)))` otherwise.
pub fn classify(payload: &[u8]) -> Result<(Command, Option<OperatorCommand>), String> {
    let request = Command::decode(payload).map_err(|e| e.to_string())?;
    let command = parse_command(&request.command);
    Ok((request, command))
}

/// The reply to `request` with `answer`, stamped `utime` (pure).
pub fn reply_to(request: &Command, answer: &Answer, utime: i64) -> CommandReply {
    CommandReply {
        utime,
        request_id: request.request_id,
        command: request.command.clone(),
        accepted: answer.accepted,
        message: answer.message.clone(),
    }
}

/// The thread serving the command channel.
pub struct CommandServer {
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for CommandServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CommandServer({:?})", self.stats())
    }
}

impl CommandServer {
    /// Joins `url`'s group, listens on [`COMMAND`] and answers on [`COMMAND_REPLY`] through
    /// `desk`.
    pub fn spawn(url: &LcmUrl, desk: OperatorDesk) -> io::Result<Self> {
        Self::spawn_on(url, COMMAND, COMMAND_REPLY, desk)
    }

    /// [`spawn`](Self::spawn) on other channel names (`lcm.channel_prefix`:
    /// [`super::Channels::command`], [`super::Channels::command_reply`]).
    pub fn spawn_on(
        url: &LcmUrl,
        command_channel: &'static str,
        reply_channel: &'static str,
        desk: OperatorDesk,
    ) -> io::Result<Self> {
        let mut rx = LcmReceiver::new(url)?;
        let mut tx = LcmSender::new(url)?;
        let counters = Arc::new(Counters::default());
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (Arc::clone(&counters), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("lcm-command".into())
            .spawn(move || {
                while !s.load(Ordering::Relaxed) {
                    let Ok(Some(msg)) = rx.recv_timeout(Duration::from_millis(50)) else {
                        continue;
                    };
                    if msg.channel != command_channel {
                        continue;
                    }
                    let (request, command) = match classify(&msg.payload) {
                        Ok(r) => r,
                        Err(e) => {
                            c.malformed.fetch_add(1, Ordering::Relaxed);
                            crate::throttled!(
                                WARN,
                                from = %msg.sender,
                                "{command_channel}: not a serocs.command_t, ignored: {e}"
                            );
                            continue;
                        }
                    };
                    let answer = match command {
                        Some(command) => {
                            let answer = desk.call(command, ANSWER_TIMEOUT);
                            tracing::info!(sender = %request.sender, request_id = request.request_id, "LCM operator request");
                            crate::operator::log_answer("LCM", command, &answer);
                            answer
                        }
                        None => {
                            c.unknown.fetch_add(1, Ordering::Relaxed);
                            crate::throttled!(
                                WARN,
                                sender = %request.sender,
                                "{command_channel}: unknown command {:?}",
                                request.command
                            );
                            Answer {
                                accepted: false,
                                message: format!(
                                    "unknown command {:?}: stop, resume or reset_fault",
                                    request.command
                                ),
                            }
                        }
                    };
                    let sent = reply_to(&request, &answer, now_us())
                        .encode()
                        .map_err(|e| e.to_string())
                        .and_then(|bytes| {
                            tx.publish(reply_channel, &bytes).map_err(|e| e.to_string())
                        });
                    match sent {
                        Ok(_) => c.answered.fetch_add(1, Ordering::Relaxed),
                        Err(e) => {
                            crate::throttled!(WARN, "{reply_channel}: reply not sent: {e}");
                            c.send_failed.fetch_add(1, Ordering::Relaxed)
                        }
                    };
                }
            })?;
        Ok(Self {
            counters,
            stop,
            thread: Some(thread),
        })
    }

    /// The counters.
    pub fn stats(&self) -> CommandStats {
        CommandStats {
            answered: self.counters.answered.load(Ordering::Relaxed),
            malformed: self.counters.malformed.load(Ordering::Relaxed),
            unknown: self.counters.unknown.load(Ordering::Relaxed),
            send_failed: self.counters.send_failed.load(Ordering::Relaxed),
        }
    }
}

impl Drop for CommandServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(command: &str) -> Command {
        Command {
            utime: 1_765_000_000_000_000,
            request_id: 42,
            command: command.into(),
            sender: "test".into(),
        }
    }

    #[test]
    fn commands_are_named_like_the_services() {
        assert_eq!(parse_command("stop"), Some(OperatorCommand::Stop));
        assert_eq!(parse_command("resume"), Some(OperatorCommand::Resume));
        assert_eq!(
            parse_command("reset_fault"),
            Some(OperatorCommand::ResetFault)
        );
        assert_eq!(parse_command("STOP"), None);
        assert_eq!(parse_command(""), None);
    }

    #[test]
    fn datagrams_are_classified_and_hostile_ones_refused() {
        let bytes = request("resume").encode().unwrap();
        let (r, c) = classify(&bytes).unwrap();
        assert_eq!((r.request_id, c), (42, Some(OperatorCommand::Resume)));
        let (_, c) = classify(&request("explode").encode().unwrap()).unwrap();
        assert_eq!(c, None);
        assert!(classify(&[]).is_err());
        assert!(classify(&bytes[..bytes.len() - 1]).is_err());
        let mut wrong = bytes.clone();
        wrong[0] ^= 0xff;
        assert!(classify(&wrong).unwrap_err().contains("fingerprint"));
        let mut trailing = bytes;
        trailing.push(0);
        assert!(classify(&trailing).is_err());
        // A forged string length cannot make the decoder allocate or panic.
        let mut forged = request("stop").encode().unwrap();
        forged[24..28].copy_from_slice(&u32::MAX.to_be_bytes());
        assert!(classify(&forged).is_err());
    }

    #[test]
    fn the_reply_echoes_the_request() {
        let a = Answer {
            accepted: false,
            message: "no fault is latched".into(),
        };
        let r = reply_to(&request("reset_fault"), &a, 7);
        assert_eq!(
            r,
            CommandReply {
                utime: 7,
                request_id: 42,
                command: "reset_fault".into(),
                accepted: false,
                message: "no fault is latched".into(),
            }
        );
        assert_eq!(CommandReply::decode(&r.encode().unwrap()).unwrap(), r);
    }
}
