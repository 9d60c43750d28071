//! Orderly shutdown on SIGINT / SIGTERM.
//!
//! `serocs run` must not die in the middle of a motion or leave a half-written recording: on
//! the first SIGINT (Ctrl-C) or SIGTERM the [`Shutdown`] flag is raised and every waiter wakes,
//! so the run loop can stop the robot, drain its queues and finish the MCAP file. A **second**
//! SIGINT or SIGTERM exits the process at once with status 1 (the operator insists; the
//! recording is then readable up to its last complete chunk, see `record`).
//!
//! The flag is an [`AtomicBool`] that the control loop can poll for free every tick; slower
//! threads block in [`Shutdown::wait_timeout`] instead of sleeping, so they react at once.
//! Signals reach the flag through a dedicated listener thread ([`SignalListener`]); nothing
//! but the signal-hook registry runs in signal context.

use std::io;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::{Handle, Signals};

/// Why a shutdown was requested.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShutdownReason {
    /// A signal arrived (its number, e.g. `libc` SIGINT = 2, SIGTERM = 15).
    Signal(i32),
    /// The program asked for it (duration elapsed, fatal fault, end of a replay…).
    Requested,
}

struct Inner {
    requested: AtomicBool,
    /// 0 = not by a signal / not yet; otherwise the signal number.
    signal: AtomicI32,
    lock: Mutex<()>,
    wake: Condvar,
}

/// A process-wide "please stop" flag with a way to wait for it. Cloning gives another handle to
/// the same flag.
#[derive(Clone)]
pub struct Shutdown {
    inner: Arc<Inner>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for Shutdown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shutdown")
            .field("reason", &self.reason())
            .finish()
    }
}

impl Shutdown {
    /// A flag that is not raised and not connected to any signal (see
    /// [`install_signal_handlers`](Self::install_signal_handlers)).
    pub fn new() -> Self {
        Self {
            inner: Arc::new(Inner {
                requested: AtomicBool::new(false),
                signal: AtomicI32::new(0),
                lock: Mutex::new(()),
                wake: Condvar::new(),
            }),
        }
    }

    /// Raises the flag and wakes every waiter. Idempotent: the first reason is kept.
    pub fn trigger(&self, reason: ShutdownReason) {
        if let ShutdownReason::Signal(sig) = reason {
            // Only the first cause is recorded.
            let _ = self
                .inner
                .signal
                .compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst);
        }
        // Set under the lock so a waiter between its check and its wait cannot miss it.
        let guard = self.inner.lock.lock().unwrap_or_else(|p| p.into_inner());
        self.inner.requested.store(true, Ordering::SeqCst);
        drop(guard);
        self.inner.wake.notify_all();
    }

    /// Whether a shutdown was requested. Lock-free: cheap enough for every control tick.
    pub fn is_requested(&self) -> bool {
        self.inner.requested.load(Ordering::SeqCst)
    }

    /// The reason, once requested.
    pub fn reason(&self) -> Option<ShutdownReason> {
        if !self.is_requested() {
            return None;
        }
        match self.inner.signal.load(Ordering::SeqCst) {
            0 => Some(ShutdownReason::Requested),
            sig => Some(ShutdownReason::Signal(sig)),
        }
    }

    /// Blocks until a shutdown is requested or `timeout` passes; returns whether it was
    /// requested. Use it instead of `thread::sleep` in loops that must stop promptly.
    pub fn wait_timeout(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        let mut guard = self.inner.lock.lock().unwrap_or_else(|p| p.into_inner());
        while !self.is_requested() {
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            guard = self
                .inner
                .wake
                .wait_timeout(guard, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        true
    }

    /// Blocks until a shutdown is requested.
    pub fn wait(&self) {
        while !self.wait_timeout(Duration::from_secs(3600)) {}
    }

    /// Connects SIGINT and SIGTERM to this flag. The first such signal raises the flag; a
    /// second one exits the process with status 1 without any cleanup. Keep the returned
    /// listener alive for as long as the signals should be handled (normally all of `main`).
    pub fn install_signal_handlers(&self) -> io::Result<SignalListener> {
        let hard_exit = Arc::new(AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it runs before the flag below is set: on the first signal it
            // sees `false` and does nothing; on the second it exits.
            signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&hard_exit))?;
            signal_hook::flag::register(sig, Arc::clone(&hard_exit))?;
        }
        let mut signals = Signals::new([SIGINT, SIGTERM])?;
        let handle = signals.handle();
        let flag = self.clone();
        let thread = std::thread::Builder::new()
            .name("serocs-signals".into())
            .spawn(move || {
                for sig in signals.forever() {
                    tracing::warn!(signal = sig, "shutdown requested by signal");
                    flag.trigger(ShutdownReason::Signal(sig));
                }
            })?;
        Ok(SignalListener {
            handle,
            thread: Some(thread),
        })
    }
}

/// The thread that turns SIGINT / SIGTERM into [`Shutdown::trigger`]. Dropping it stops the
/// thread (the second-signal hard exit stays registered for the life of the process).
pub struct SignalListener {
    handle: Handle,
    thread: Option<JoinHandle<()>>,
}

impl Drop for SignalListener {
    fn drop(&mut self) {
        self.handle.close();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Ends the process promptly when a SIGINT or SIGTERM arrives while start-up still runs
/// synchronously (loading the URDF, the model file or the task, opening the recording): the
/// loop that would see the [`Shutdown`] flag has not started, so without this the first signal
/// would wait for the whole start-up. Until [`disarm`](Self::disarm), a raised flag prints
/// `serocs <command>: stopped by signal N during start-up (<phase>)` on stderr and exits with
/// status 128 + N; nothing has been commanded to the arm before the loop starts.
pub struct StartupGuard {
    state: Arc<Mutex<GuardState>>,
    thread: Option<JoinHandle<()>>,
}

struct GuardState {
    armed: bool,
    phase: &'static str,
}

impl StartupGuard {
    /// Starts watching `shutdown` for `command` (named in the message), in `phase`.
    pub fn arm(
        shutdown: &Shutdown,
        command: &'static str,
        phase: &'static str,
    ) -> io::Result<Self> {
        let state = Arc::new(Mutex::new(GuardState { armed: true, phase }));
        let (flag, watched) = (shutdown.clone(), Arc::clone(&state));
        let thread = std::thread::Builder::new()
            .name("serocs-startup".into())
            .spawn(move || {
                loop {
                    // Polls `armed` every 100 ms, so the thread ends soon after a disarm.
                    let raised = flag.wait_timeout(Duration::from_millis(100));
                    // Under the lock: a disarm either came first (the caller handles the
                    // signal) or waits for this exit.
                    let s = watched.lock().unwrap_or_else(|p| p.into_inner());
                    if !s.armed {
                        return;
                    }
                    match flag.reason() {
                        Some(ShutdownReason::Signal(sig)) => {
                            eprintln!(
                                "serocs {command}: stopped by signal {sig} during start-up ({}); nothing was commanded",
                                s.phase
                            );
                            std::process::exit(128 + sig);
                        }
                        Some(ShutdownReason::Requested) => return,
                        None => debug_assert!(!raised),
                    }
                }
            })?;
        Ok(Self {
            state,
            thread: Some(thread),
        })
    }

    /// Names what start-up is doing now (for the message).
    pub fn phase(&self, phase: &'static str) {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).phase = phase;
    }

    /// Start-up is over: from now on the caller handles the flag (a signal after this is
    /// seen by the caller's own checks: the flag stays raised).
    pub fn disarm(self) {}
}

impl Drop for StartupGuard {
    fn drop(&mut self) {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).armed = false;
        // The watcher ends within its poll interval; it is not joined, so the loop starts
        // without waiting for it.
        drop(self.thread.take());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trigger_wakes_a_waiter_on_another_thread() {
        let s = Shutdown::new();
        assert!(!s.is_requested());
        assert_eq!(s.reason(), None);
        let waiter = s.clone();
        let h = std::thread::spawn(move || waiter.wait_timeout(Duration::from_secs(10)));
        std::thread::sleep(Duration::from_millis(20));
        s.trigger(ShutdownReason::Requested);
        assert!(h.join().unwrap());
        assert_eq!(s.reason(), Some(ShutdownReason::Requested));
    }

    #[test]
    fn wait_timeout_returns_false_when_nobody_asks() {
        let s = Shutdown::new();
        assert!(!s.wait_timeout(Duration::from_millis(10)));
    }

    #[test]
    fn first_signal_reason_is_kept() {
        let s = Shutdown::new();
        s.trigger(ShutdownReason::Signal(15));
        s.trigger(ShutdownReason::Signal(2));
        s.trigger(ShutdownReason::Requested);
        assert_eq!(s.reason(), Some(ShutdownReason::Signal(15)));
    }

    /// A real SIGTERM delivered to this process raises the flag instead of killing it. Only
    /// this test raises a signal (a second one would exit the test binary by design).
    #[test]
    fn sigterm_raises_the_flag() {
        let s = Shutdown::new();
        let _listener = s.install_signal_handlers().unwrap();
        signal_hook::low_level::raise(SIGTERM).unwrap();
        assert!(s.wait_timeout(Duration::from_secs(10)));
        assert_eq!(s.reason(), Some(ShutdownReason::Signal(SIGTERM)));
    }
}
