//! Lock helpers shared by every thread of the bridge.

use std::sync::{Mutex, MutexGuard, PoisonError};

/// Locks `m`, taking the value even if another thread panicked while holding it: a panic on
/// one thread (a publisher, a solve) must not take the control loop down with it, and every
/// value behind these mutexes is a plain snapshot that stays consistent.
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}
