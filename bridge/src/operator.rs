//! The operator desk: how an operator's request (the ROS services `~stop`, `~resume`,
//! `~reset_fault`, the LCM command channel) reaches the control loop and how its answer comes
//! back to the caller that is waiting for it.
//!
//! The control loop must neither block nor allocate, and the callers (a TCPROS service
//! connection, the LCM command thread) must not wait forever for a loop that has stopped. So
//! the desk is a fixed set of [`SLOTS`] request slots: a caller puts its command into a free
//! slot and waits (bounded) on a condition variable; the loop takes at most one pending
//! command per tick ([`OperatorDesk::take`], a `try_lock` per slot: a contended slot waits for
//! the next tick), passes it to `Session::tick` and hands the session's reply back
//! ([`OperatorDesk::answer`]). A caller that gives up before the loop took its command
//! withdraws it — a `resume` that timed out is never carried out later, behind the operator's
//! back — and is told "control loop did not answer". Nothing here grows.

use serocs_control::session::{OperatorCommand, OperatorReply};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Requests that can wait for the loop at once; one more caller is refused at once ("busy").
pub const SLOTS: usize = 4;

/// How long a caller waits for the loop's answer by default (the ROS services, the LCM
/// channel): a healthy loop answers within one control period.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(1);

/// The message of a request the loop did not answer in time.
pub const NO_ANSWER: &str = "control loop did not answer";

/// The message of a request refused because [`SLOTS`] requests are already waiting.
pub const BUSY: &str = "busy: too many operator requests waiting for the control loop";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Free,
    /// Waiting for the loop; `ticket` orders the slots oldest first.
    Pending {
        command: OperatorCommand,
        ticket: u64,
    },
    /// The loop took it and has not answered yet.
    Taken,
    /// The loop answered; the caller has not read it yet.
    Answered(OperatorReply),
    /// The caller gave up after the loop took it; the answer is dropped.
    Abandoned,
}

struct Desk {
    slots: [Mutex<Slot>; SLOTS],
    changed: Condvar,
    tickets: Mutex<u64>,
}

/// A request taken by the loop: which slot to answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Taken {
    /// The command to pass in `SessionInput.operator`.
    pub command: OperatorCommand,
    slot: usize,
}

/// The answer a caller gets: the session's reply, or why there is none.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Answer {
    /// Whether the command took effect (std_srvs/Trigger `success`).
    pub accepted: bool,
    /// Why, in words an operator reads (std_srvs/Trigger `message`).
    pub message: String,
}

impl From<OperatorReply> for Answer {
    fn from(r: OperatorReply) -> Self {
        Self {
            accepted: r.accepted,
            message: r.message.to_string(),
        }
    }
}

impl Answer {
    fn refused(message: &str) -> Self {
        Self {
            accepted: false,
            message: message.to_string(),
        }
    }
}

/// The shared desk. Cheap to clone; every clone is the same desk.
#[derive(Clone)]
pub struct OperatorDesk {
    inner: Arc<Desk>,
}

impl std::fmt::Debug for OperatorDesk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("OperatorDesk")
    }
}

impl Default for OperatorDesk {
    fn default() -> Self {
        Self::new()
    }
}

fn lock(slot: &Mutex<Slot>) -> std::sync::MutexGuard<'_, Slot> {
    crate::sync::lock(slot)
}

impl OperatorDesk {
    /// An empty desk.
    pub fn new() -> Self {
        Self {
            inner: Arc::new(Desk {
                slots: std::array::from_fn(|_| Mutex::new(Slot::Free)),
                changed: Condvar::new(),
                tickets: Mutex::new(0),
            }),
        }
    }

    /// Puts `command` before the loop and waits up to `timeout` for its answer (called from a
    /// service or LCM thread, never from the loop).
    pub fn call(&self, command: OperatorCommand, timeout: Duration) -> Answer {
        let ticket = {
            let mut t = crate::sync::lock(&self.inner.tickets);
            *t += 1;
            *t
        };
        let Some(index) = self.inner.slots.iter().position(|s| {
            let mut s = lock(s);
            if *s == Slot::Free {
                *s = Slot::Pending { command, ticket };
                true
            } else {
                false
            }
        }) else {
            return Answer::refused(BUSY);
        };
        let slot = &self.inner.slots[index];
        let deadline = Instant::now() + timeout;
        let mut guard = lock(slot);
        loop {
            if let Slot::Answered(reply) = *guard {
                *guard = Slot::Free;
                return reply.into();
            }
            let now = Instant::now();
            if now >= deadline {
                // Withdrawn when the loop has not taken it: it will never be carried out.
                *guard = match *guard {
                    Slot::Taken => Slot::Abandoned,
                    _ => Slot::Free,
                };
                return Answer::refused(NO_ANSWER);
            }
            guard = self
                .inner
                .changed
                .wait_timeout(guard, deadline - now)
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .0;
        }
    }

    /// The oldest pending command, taken (control loop: at most one per tick). Never blocks:
    /// a slot a caller holds locked right now is looked at again next tick.
    pub fn take(&self) -> Option<Taken> {
        let mut oldest: Option<(usize, u64)> = None;
        for (i, s) in self.inner.slots.iter().enumerate() {
            if let Ok(s) = s.try_lock()
                && let Slot::Pending { ticket, .. } = *s
                && oldest.is_none_or(|(_, t)| ticket < t)
            {
                oldest = Some((i, ticket));
            }
        }
        let (slot, ticket) = oldest?;
        let mut s = self.inner.slots[slot].try_lock().ok()?;
        match *s {
            Slot::Pending { command, ticket: t } if t == ticket => {
                *s = Slot::Taken;
                Some(Taken { command, slot })
            }
            _ => None,
        }
    }

    /// Hands the session's reply to the caller waiting for `taken` (control loop). A caller
    /// that gave up meanwhile frees its slot here.
    pub fn answer(&self, taken: Taken, reply: OperatorReply) {
        let mut s = lock(&self.inner.slots[taken.slot]);
        *s = match *s {
            Slot::Taken => Slot::Answered(reply),
            _ => Slot::Free,
        };
        drop(s);
        self.inner.changed.notify_all();
    }
}

/// Logs an answered request, once per request (operator requests are rare and each matters):
/// an accepted stop at WARN (it stops the robot: visible on `/rosout` and in `rqt_console`),
/// anything else at INFO. `via` names the transport ("ROS service", "LCM").
pub fn log_answer(via: &str, command: OperatorCommand, answer: &Answer) {
    if answer.accepted && command == OperatorCommand::Stop {
        tracing::warn!(
            via,
            command = command.name(),
            "operator stop: {}",
            answer.message
        );
    } else if answer.accepted {
        tracing::info!(
            via,
            command = command.name(),
            "operator {}: {}",
            command.name(),
            answer.message
        );
    } else {
        tracing::info!(
            via,
            command = command.name(),
            "operator {} refused: {}",
            command.name(),
            answer.message
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(command: OperatorCommand) -> OperatorReply {
        OperatorReply {
            command,
            accepted: true,
            message: "ok",
        }
    }

    /// A loop on another thread answering every command it takes.
    fn answering_loop(desk: &OperatorDesk, stop: Arc<std::sync::atomic::AtomicBool>) {
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            if let Some(t) = desk.take() {
                desk.answer(t, reply(t.command));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    #[test]
    fn a_call_gets_the_loops_answer() {
        let desk = OperatorDesk::new();
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (d, s) = (desk.clone(), stop.clone());
        let looper = std::thread::spawn(move || answering_loop(&d, s));
        let a = desk.call(OperatorCommand::Stop, Duration::from_secs(5));
        assert_eq!(
            a,
            Answer {
                accepted: true,
                message: "ok".into()
            }
        );
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        looper.join().unwrap();
    }

    #[test]
    fn a_loop_that_never_takes_it_times_out_and_the_command_is_withdrawn() {
        let desk = OperatorDesk::new();
        let t0 = Instant::now();
        let a = desk.call(OperatorCommand::Resume, Duration::from_millis(50));
        assert!(t0.elapsed() >= Duration::from_millis(50));
        assert!(!a.accepted);
        assert_eq!(a.message, NO_ANSWER);
        assert_eq!(
            desk.take(),
            None,
            "a withdrawn resume must never be carried out"
        );
    }

    #[test]
    fn a_late_answer_after_the_caller_gave_up_frees_the_slot() {
        let desk = OperatorDesk::new();
        let d = desk.clone();
        let caller =
            std::thread::spawn(move || d.call(OperatorCommand::Stop, Duration::from_millis(200)));
        let taken = loop {
            if let Some(t) = desk.take() {
                break t;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        assert_eq!(taken.command, OperatorCommand::Stop);
        let a = caller.join().unwrap();
        assert_eq!(a.message, NO_ANSWER);
        desk.answer(taken, reply(OperatorCommand::Stop));
        // Every slot is free again: SLOTS calls can wait at once.
        let callers: Vec<_> = (0..SLOTS)
            .map(|_| {
                let d = desk.clone();
                std::thread::spawn(move || d.call(OperatorCommand::Stop, Duration::from_secs(5)))
            })
            .collect();
        let mut answered = 0;
        while answered < SLOTS {
            if let Some(t) = desk.take() {
                desk.answer(t, reply(t.command));
                answered += 1;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        for c in callers {
            assert!(c.join().unwrap().accepted);
        }
    }

    #[test]
    fn more_callers_than_slots_are_refused_at_once_and_oldest_goes_first() {
        let desk = OperatorDesk::new();
        let commands = [
            OperatorCommand::Stop,
            OperatorCommand::Resume,
            OperatorCommand::ResetFault,
            OperatorCommand::Stop,
        ];
        let mut callers = Vec::new();
        for c in commands {
            let d = desk.clone();
            callers.push(std::thread::spawn(move || {
                d.call(c, Duration::from_secs(5))
            }));
            // Tickets in this order.
            while !desk
                .inner
                .slots
                .iter()
                .any(|s| matches!(*lock(s), Slot::Pending { command, .. } if command == c))
                || desk
                    .inner
                    .slots
                    .iter()
                    .filter(|s| *lock(s) != Slot::Free)
                    .count()
                    < callers.len()
            {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        let t0 = Instant::now();
        let refused = desk.call(OperatorCommand::Stop, Duration::from_secs(5));
        assert_eq!(refused.message, BUSY);
        assert!(t0.elapsed() < Duration::from_secs(1));
        for want in commands {
            let t = desk.take().expect("a pending command");
            assert_eq!(t.command, want, "oldest first");
            desk.answer(t, reply(t.command));
        }
        for c in callers {
            assert!(c.join().unwrap().accepted);
        }
    }
}
