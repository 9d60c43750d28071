//! The sliding window of filtered positions the online predictors read `x*(k)` and the realised
//! future from.

use super::{MAX_HORIZON, MAX_PAST};
use nalgebra::Vector3;

const CAPACITY: usize = MAX_PAST + MAX_HORIZON;

/// Ring buffer of the last `N + M` filtered positions and their action labels (fixed capacity
/// `MAX_PAST + MAX_HORIZON`, no allocation).
///
/// Index 0 of the accessors is the newest sample (step `k`), index `j` is step `k - j`.
#[derive(Debug, Clone)]
pub struct History {
    past: usize,
    future: usize,
    positions: [Vector3<f64>; CAPACITY],
    actions: [u32; CAPACITY],
    head: usize,
    len: usize,
}

impl History {
    /// Empty history for `N = past`, `M = future` (both already validated).
    pub fn new(past: usize, future: usize) -> Self {
        assert!(past <= MAX_PAST && future <= MAX_HORIZON && past > 0 && future > 0);
        History {
            past,
            future,
            positions: [Vector3::zeros(); CAPACITY],
            actions: [0; CAPACITY],
            head: 0,
            len: 0,
        }
    }

    /// Appends step `k`.
    pub fn push(&mut self, p: Vector3<f64>, action: u32) {
        let cap = self.past + self.future;
        self.head = (self.head + 1) % cap;
        self.positions[self.head] = p;
        self.actions[self.head] = action;
        self.len = (self.len + 1).min(cap);
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Samples held (≤ N + M).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Position `j` steps back (0 = newest). `j < len()`.
    pub fn position(&self, j: usize) -> Vector3<f64> {
        debug_assert!(j < self.len);
        let cap = self.past + self.future;
        self.positions[(self.head + cap - j) % cap]
    }

    /// Action label `j` steps back.
    pub fn action(&self, j: usize) -> u32 {
        let cap = self.past + self.future;
        self.actions[(self.head + cap - j) % cap]
    }

    /// True when `x*(k)` can be formed (N samples).
    pub fn has_past(&self) -> bool {
        self.len >= self.past
    }

    /// True when the window that ended `M` steps ago and its realised future are both held.
    pub fn has_training_pair(&self) -> bool {
        self.len >= self.past + self.future
    }

    /// Writes the raw regressor `[x*(k-lag); a(k-lag)]` (length `3N+1`, oldest position first).
    pub fn regressor(&self, lag: usize, out: &mut [f64]) {
        let n = self.past;
        debug_assert!(out.len() == 3 * n + 1 && self.len >= n + lag);
        for i in 0..n {
            // i = 0 is the oldest of the window: lag + n - 1 steps back.
            let p = self.position(lag + n - 1 - i);
            out[3 * i..3 * i + 3].copy_from_slice(p.as_slice());
        }
        out[3 * n] = f64::from(self.action(lag));
    }

    /// Writes the realised future of the window that ended `M` steps ago:
    /// `[p(k-M+1); …; p(k)]` (length `3M`).
    pub fn realised_future(&self, out: &mut [f64]) {
        let m = self.future;
        debug_assert!(out.len() == 3 * m && self.len >= m);
        for i in 0..m {
            let p = self.position(m - 1 - i);
            out[3 * i..3 * i + 3].copy_from_slice(p.as_slice());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regressor_and_future_layout() {
        let mut h = History::new(3, 2);
        for k in 0..7 {
            h.push(Vector3::new(k as f64, 10.0 + k as f64, 0.0), k);
        }
        assert_eq!(h.len(), 5);
        let mut x = [0.0; 10];
        h.regressor(0, &mut x);
        // newest k = 6: window [4, 5, 6], action 6
        assert_eq!(
            &x[..],
            &[4.0, 14.0, 0.0, 5.0, 15.0, 0.0, 6.0, 16.0, 0.0, 6.0]
        );
        h.regressor(2, &mut x);
        assert_eq!(
            &x[..],
            &[2.0, 12.0, 0.0, 3.0, 13.0, 0.0, 4.0, 14.0, 0.0, 4.0]
        );
        let mut y = [0.0; 6];
        h.realised_future(&mut y);
        assert_eq!(&y[..], &[5.0, 15.0, 0.0, 6.0, 16.0, 0.0]);
        h.clear();
        assert!(!h.has_past());
    }
}
