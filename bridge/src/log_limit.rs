//! Rate-limited log lines: at most one line per kind per interval (one second by default),
//! carrying the count of the lines held back since the last one.
//!
//! Bad input arrives at the rate of its source (a 1 kHz tracker sending the wrong type, a peer
//! flooding malformed headers); one log line per message would flood the terminal, `/rosout`
//! and the disk, and hide everything else. Every per-message warning in the bridge goes
//! through a [`Throttle`]: owned by the code that sees the message when it has a place for
//! state ([`Throttles`] for a fixed set of kinds), or a per-call-site static through the
//! [`throttled!`](crate::throttled) macro when it has none.
//!
//! Memory: a throttle is two words; nothing grows.

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The default interval between two lines of one kind.
pub const DEFAULT_INTERVAL: Duration = Duration::from_secs(1);

/// One kind of log line: lets a line through at most once per interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Throttle {
    interval: Duration,
    last: Option<Instant>,
    held_back: u64,
}

impl Throttle {
    /// A throttle letting one line through per `interval`.
    pub const fn new(interval: Duration) -> Self {
        Self {
            interval,
            last: None,
            held_back: 0,
        }
    }

    /// One line per second.
    pub const fn per_second() -> Self {
        Self::new(DEFAULT_INTERVAL)
    }

    /// Whether a line may go out at `now`: `Some(n)` with the number of lines held back since
    /// the last one that went out, or `None` (the line is counted as held back).
    pub fn check(&mut self, now: Instant) -> Option<u64> {
        let due = self
            .last
            .is_none_or(|last| now.saturating_duration_since(last) >= self.interval);
        if due {
            self.last = Some(now);
            Some(std::mem::take(&mut self.held_back))
        } else {
            self.held_back += 1;
            None
        }
    }

    /// Lines held back since the last one that went out.
    pub fn held_back(&self) -> u64 {
        self.held_back
    }
}

impl Default for Throttle {
    fn default() -> Self {
        Self::per_second()
    }
}

/// One [`Throttle`] per kind, for a source with `N` kinds of line (e.g. rejection reasons).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Throttles<const N: usize> {
    kinds: [Throttle; N],
}

impl<const N: usize> Throttles<N> {
    /// `N` throttles letting one line of each kind through per `interval`.
    pub const fn new(interval: Duration) -> Self {
        Self {
            kinds: [Throttle::new(interval); N],
        }
    }

    /// [`Throttle::check`] for kind `kind` (`kind < N`; a larger index shares the last kind's
    /// throttle rather than panicking).
    pub fn check(&mut self, kind: usize, now: Instant) -> Option<u64> {
        let i = kind.min(N.saturating_sub(1));
        self.kinds.get_mut(i).and_then(|t| t.check(now))
    }
}

impl<const N: usize> Default for Throttles<N> {
    fn default() -> Self {
        Self::new(DEFAULT_INTERVAL)
    }
}

/// A [`Throttle`] shared by the threads that reach one call site (see
/// [`throttled!`](crate::throttled)). The lock is held for a comparison; a poisoned lock is
/// taken over.
#[derive(Debug)]
pub struct SharedThrottle {
    inner: Mutex<Throttle>,
}

impl SharedThrottle {
    /// One line per second.
    pub const fn per_second() -> Self {
        Self {
            inner: Mutex::new(Throttle::per_second()),
        }
    }

    /// [`Throttle::check`] under the lock.
    pub fn check(&self, now: Instant) -> Option<u64> {
        crate::sync::lock(&self.inner).check(now)
    }
}

/// Logs through `tracing` at `$level` (`ERROR`, `WARN`, `INFO`, …) at most once per second
/// for this call site, with a `held_back` field counting the lines suppressed since the last
/// one:
///
/// ```
/// # let reason = "bad fingerprint";
/// serocs_bridge::throttled!(WARN, "human input rejected: {reason}");
/// ```
#[macro_export]
macro_rules! throttled {
    ($level:ident, $($arg:tt)+) => {{
        static THROTTLE: $crate::log_limit::SharedThrottle =
            $crate::log_limit::SharedThrottle::per_second();
        if let Some(held_back) = THROTTLE.check(::std::time::Instant::now()) {
            ::tracing::event!(::tracing::Level::$level, held_back, $($arg)+);
        }
    }};
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_per_interval_with_the_held_back_count() {
        let t0 = Instant::now();
        let mut t = Throttle::per_second();
        assert_eq!(t.check(t0), Some(0));
        for k in 1..=9 {
            assert_eq!(t.check(t0 + Duration::from_millis(100 * k)), None);
        }
        assert_eq!(t.held_back(), 9);
        assert_eq!(t.check(t0 + Duration::from_millis(1000)), Some(9));
        assert_eq!(t.held_back(), 0);
        assert_eq!(t.check(t0 + Duration::from_millis(1500)), None);
        assert_eq!(t.check(t0 + Duration::from_millis(2000)), Some(1));
    }

    #[test]
    fn kinds_are_throttled_apart_and_a_bad_index_does_not_panic() {
        let t0 = Instant::now();
        let mut t = Throttles::<3>::default();
        assert_eq!(t.check(0, t0), Some(0));
        assert_eq!(t.check(1, t0), Some(0));
        assert_eq!(t.check(0, t0), None);
        assert_eq!(t.check(2, t0), Some(0));
        assert_eq!(t.check(99, t0), None, "shares the last kind's throttle");
        let mut none = Throttles::<0>::default();
        assert_eq!(none.check(0, t0), None);
    }
}
