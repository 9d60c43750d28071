//! Real-time scheduling of the control thread.
//!
//! Under the default time-sharing scheduler a busy machine delays the tick by milliseconds
//! (measured: tick jitter p99 2.2 ms at load 10 on 2 cores, docs/performance.md). SCHED_FIFO
//! lets the control thread preempt every time-shared thread the moment its deadline comes.
//! It needs CAP_SYS_NICE (root, or an `rtprio` limit in /etc/security/limits.conf); without
//! it the run goes on time-shared and says so. The kernel's RT throttling
//! (`sched_rt_runtime_us`, 95 % by default) keeps a runaway FIFO thread from locking the
//! machine, and the control thread parks between ticks anyway.

use thread_priority::ThreadPriority;
use thread_priority::unix::{
    RealtimeThreadSchedulePolicy, ScheduleParams, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

/// Highest SCHED_FIFO priority on Linux.
pub const MAX_PRIORITY: u8 = 99;

/// Puts the calling thread under SCHED_FIFO at `priority` (1–99). On failure (usually no
/// permission) the thread keeps its scheduling and the error says why.
pub fn promote_current_thread(priority: u8) -> Result<(), String> {
    if !(1..=MAX_PRIORITY).contains(&priority) {
        return Err(format!(
            "priority must be in [1, {MAX_PRIORITY}], got {priority}"
        ));
    }
    let value = ThreadPriority::from_posix(ScheduleParams {
        sched_priority: i32::from(priority),
    });
    set_thread_priority_and_policy(
        thread_native_id(),
        value,
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("SCHED_FIFO {priority}: {e:?} (needs CAP_SYS_NICE or an rtprio limit)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_priorities_are_refused_before_the_kernel_is_asked() {
        assert!(promote_current_thread(0).unwrap_err().contains("[1, 99]"));
        assert!(promote_current_thread(100).is_err());
    }

    #[test]
    fn a_promoted_thread_reports_fifo_or_a_named_permission_error() {
        // On its own thread, so the test runner's threads keep their scheduling.
        std::thread::spawn(|| match promote_current_thread(10) {
            Ok(()) => {
                let policy = thread_priority::unix::thread_schedule_policy().unwrap();
                assert_eq!(
                    policy,
                    ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo)
                );
            }
            Err(e) => assert!(e.contains("CAP_SYS_NICE"), "{e}"),
        })
        .join()
        .unwrap();
    }
}
