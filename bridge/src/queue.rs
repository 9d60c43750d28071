//! A bounded, drop-oldest queue between the real-time control thread and slower consumers
//! (telemetry, ROS subscribers, the recorder).
//!
//! Why drop-oldest: the control tick must never wait on a slow subscriber, and for telemetry
//! the newest sample is the one worth delivering. The capacity is fixed at construction, the
//! storage is allocated once, and every dropped item is counted so telemetry can show it.
//!
//! [`DropOldest::push`] never blocks on the consumer and never allocates: it takes a mutex held
//! only for a `VecDeque` push/pop by either side (no I/O, no allocation under the lock).

use crate::sync::lock;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

struct Shared<T> {
    items: Mutex<State<T>>,
    ready: Condvar,
    pushed: AtomicU64,
    dropped: AtomicU64,
}

struct State<T> {
    queue: VecDeque<T>,
    closed: bool,
}

/// The producing (or consuming) handle of a bounded drop-oldest queue. Cloning gives another
/// handle to the same queue.
pub struct DropOldest<T> {
    shared: Arc<Shared<T>>,
    capacity: usize,
}

impl<T> Clone for DropOldest<T> {
    fn clone(&self) -> Self {
        Self {
            shared: Arc::clone(&self.shared),
            capacity: self.capacity,
        }
    }
}

/// Counters of one queue, for telemetry.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QueueStats {
    /// Items offered to the queue since it was made.
    pub pushed: u64,
    /// Items discarded because the queue was full (the oldest went).
    pub dropped: u64,
    /// Items waiting now.
    pub len: usize,
    /// The fixed capacity.
    pub capacity: usize,
}

impl<T> DropOldest<T> {
    /// A queue holding at most `capacity` items (at least 1). The storage is allocated here.
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            shared: Arc::new(Shared {
                items: Mutex::new(State {
                    queue: VecDeque::with_capacity(capacity),
                    closed: false,
                }),
                ready: Condvar::new(),
                pushed: AtomicU64::new(0),
                dropped: AtomicU64::new(0),
            }),
            capacity,
        }
    }

    /// Offers an item; when full, the oldest item is discarded (and returned) and counted.
    /// Never blocks on the consumer. After [`close`](Self::close) the item is returned as dropped.
    pub fn push(&self, item: T) -> Option<T> {
        self.shared.pushed.fetch_add(1, Ordering::Relaxed);
        let mut state = lock(&self.shared.items);
        if state.closed {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return Some(item);
        }
        let evicted = if state.queue.len() >= self.capacity {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            state.queue.pop_front()
        } else {
            None
        };
        state.queue.push_back(item);
        drop(state);
        self.shared.ready.notify_one();
        evicted
    }

    /// Takes the oldest item without waiting.
    pub fn try_pop(&self) -> Option<T> {
        lock(&self.shared.items).queue.pop_front()
    }

    /// Takes the oldest item, waiting at most `timeout`. Returns `None` on timeout, or when the
    /// queue is closed and empty.
    pub fn pop_timeout(&self, timeout: Duration) -> Option<T> {
        let state = lock(&self.shared.items);
        let (mut state, _) = self
            .shared
            .ready
            .wait_timeout_while(state, timeout, |s| s.queue.is_empty() && !s.closed)
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        state.queue.pop_front()
    }

    /// Closes the queue: later pushes are dropped, waiting consumers wake up, and what is
    /// already queued can still be drained.
    pub fn close(&self) {
        lock(&self.shared.items).closed = true;
        self.shared.ready.notify_all();
    }

    /// Whether [`close`](Self::close) was called.
    pub fn is_closed(&self) -> bool {
        lock(&self.shared.items).closed
    }

    /// The counters.
    pub fn stats(&self) -> QueueStats {
        QueueStats {
            pushed: self.shared.pushed.load(Ordering::Relaxed),
            dropped: self.shared.dropped.load(Ordering::Relaxed),
            len: lock(&self.shared.items).queue.len(),
            capacity: self.capacity,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_oldest_and_counts() {
        let q = DropOldest::new(3);
        for i in 0..5 {
            q.push(i);
        }
        let s = q.stats();
        assert_eq!((s.pushed, s.dropped, s.len, s.capacity), (5, 2, 3, 3));
        assert_eq!(q.try_pop(), Some(2));
        assert_eq!(q.try_pop(), Some(3));
        assert_eq!(q.try_pop(), Some(4));
        assert_eq!(q.try_pop(), None);
    }

    #[test]
    fn push_returns_the_evicted_item() {
        let q = DropOldest::new(1);
        assert_eq!(q.push("a"), None);
        assert_eq!(q.push("b"), Some("a"));
    }

    #[test]
    fn close_wakes_consumer_and_drains() {
        let q = DropOldest::new(4);
        q.push(1);
        let consumer = q.clone();
        let h = std::thread::spawn(move || {
            let mut got = Vec::new();
            while let Some(x) = consumer.pop_timeout(Duration::from_secs(5)) {
                got.push(x);
            }
            got
        });
        q.push(2);
        q.close();
        assert_eq!(q.push(3), Some(3));
        assert_eq!(h.join().unwrap(), vec![1, 2]);
        assert_eq!(q.stats().dropped, 1);
    }

    #[test]
    fn pop_timeout_returns_none_when_empty() {
        let q: DropOldest<u8> = DropOldest::new(2);
        assert_eq!(q.pop_timeout(Duration::from_millis(5)), None);
    }
}
