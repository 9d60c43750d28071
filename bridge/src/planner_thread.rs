//! The CFS planner on a thread of its own, so a replan never holds up the control tick.
//!
//! The cell ([`serocs_control::cell::Cell`] with `plan_in_tick = false`) hands out a
//! [`PlanRequest`]; the control thread [`submit`](PlannerThread::submit)s it and, on later
//! ticks, [`try_reply`](PlannerThread::try_reply) gives the solved [`PlanReply`] back to the
//! cell. Both sides hold the mutex only to move one fixed-size value, and nothing allocates on
//! the control thread. Memory is bounded by design: one request slot (a newer request replaces
//! an unsolved one, which is counted) and one reply slot (a newer reply replaces an untaken
//! one).

use std::io;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::{self, JoinHandle};
use std::time::Instant;

use serocs_control::cfs::CfsPlanner;
use serocs_control::replan::{self, PlanReply, PlanRequest};

use crate::rt::stats::Histogram;
use crate::sync::lock;

/// What the planner thread did.
#[derive(Debug, Clone, Default)]
pub struct PlannerStats {
    /// Requests solved.
    pub solved: u64,
    /// Requests replaced by a newer one before the thread took them.
    pub replaced: u64,
    /// Wall time per solve.
    pub solve_time: Histogram,
}

#[derive(Default)]
struct Slots {
    request: Option<PlanRequest>,
    reply: Option<PlanReply>,
    shutdown: bool,
    stats: PlannerStats,
}

#[derive(Default)]
struct Shared {
    slots: Mutex<Slots>,
    wake: Condvar,
}

/// A CFS planner serving replans on its own thread. See the [module documentation](self).
pub struct PlannerThread {
    shared: Arc<Shared>,
    handle: Option<JoinHandle<()>>,
}

impl PlannerThread {
    /// Starts the thread (`serocs-planner`) with its own `planner`.
    pub fn spawn(mut planner: CfsPlanner) -> io::Result<Self> {
        let shared = Arc::new(Shared::default());
        let handle = {
            let shared = Arc::clone(&shared);
            thread::Builder::new()
                .name("serocs-planner".into())
                .spawn(move || {
                    loop {
                        let request = {
                            let mut slots = lock(&shared.slots);
                            loop {
                                if slots.shutdown {
                                    return;
                                }
                                if let Some(r) = slots.request.take() {
                                    break r;
                                }
                                slots = shared.wake.wait(slots).unwrap_or_else(|p| p.into_inner());
                            }
                        };
                        let started = Instant::now();
                        let reply = replan::solve(&mut planner, &request);
                        let took = started.elapsed().as_secs_f64();
                        let mut slots = lock(&shared.slots);
                        slots.reply = Some(reply);
                        slots.stats.solved += 1;
                        slots.stats.solve_time.record(took);
                    }
                })?
        };
        Ok(Self {
            shared,
            handle: Some(handle),
        })
    }

    /// Hands a request over; an unsolved older one is replaced (the cell only wants the
    /// newest). Never waits for a solve.
    pub fn submit(&self, request: PlanRequest) {
        let mut slots = lock(&self.shared.slots);
        if slots.request.replace(request).is_some() {
            slots.stats.replaced += 1;
        }
        drop(slots);
        self.shared.wake.notify_one();
    }

    /// The newest solved reply not taken yet.
    pub fn try_reply(&self) -> Option<PlanReply> {
        lock(&self.shared.slots).reply.take()
    }

    /// A copy of the counters.
    pub fn stats(&self) -> PlannerStats {
        lock(&self.shared.slots).stats.clone()
    }

    /// Stops the thread after the solve in progress, if any, and joins it.
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        lock(&self.shared.slots).shutdown = true;
        self.shared.wake.notify_one();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for PlannerThread {
    fn drop(&mut self) {
        self.stop();
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use serocs_control::cfs::CfsParams;
    use serocs_control::robot::{JointVector, RobotModel};
    use serocs_control::ssa::{HumanState, MAX_HUMAN_STATES};
    use serocs_control::workcell::Workcell;

    use super::*;

    fn planner_and_request() -> (CfsPlanner, PlanRequest) {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../control/urdf/lrmate200id7l.urdf");
        let model = RobotModel::from_urdf_path(urdf).unwrap();
        let workcell = Workcell::experiment(&model).unwrap();
        let planner = CfsPlanner::new(&model, &workcell.obstacles, CfsParams::default()).unwrap();
        let far = HumanState::wrist_at(nalgebra::Vector3::new(1.0, -0.4, 0.3));
        let mut occupancy = [(0.0, far); MAX_HUMAN_STATES];
        occupancy[0] = (0.0, far);
        let request = PlanRequest {
            id: 1,
            t: 0.0,
            q0: workcell.task.idle.q,
            qd0: JointVector::zeros(),
            goal: workcell.task.sequence()[1].q,
            occupancy,
            occupancy_len: 1,
            cold: true,
        };
        (planner, request)
    }

    fn wait_reply(thread: &PlannerThread) -> PlanReply {
        // Bounded: a solve takes milliseconds; 20 s is a hang.
        let end = Instant::now() + Duration::from_secs(20);
        loop {
            if let Some(r) = thread.try_reply() {
                return r;
            }
            assert!(Instant::now() < end, "no reply from the planner thread");
            thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn a_request_is_solved_on_the_thread_like_in_place() {
        let (mut in_place, request) = planner_and_request();
        let expected = replan::solve(&mut in_place, &request);
        let (planner, _) = planner_and_request();
        let thread = PlannerThread::spawn(planner).unwrap();
        thread.submit(request);
        let reply = wait_reply(&thread);
        assert_eq!(reply.id, 1);
        assert!(reply.outcome.converged());
        // Same planner, same request: the same plan, wherever it was solved.
        assert_eq!(reply.outcome.plan, expected.outcome.plan);
        assert!(thread.try_reply().is_none(), "one reply per solve");
        let stats = thread.stats();
        assert_eq!((stats.solved, stats.replaced), (1, 0));
        assert_eq!(stats.solve_time.count(), 1);
        thread.shutdown();
    }

    #[test]
    fn a_newer_request_replaces_an_unsolved_one_and_only_the_newest_reply_is_kept() {
        let (planner, request) = planner_and_request();
        let thread = PlannerThread::spawn(planner).unwrap();
        for id in 1..=5 {
            thread.submit(PlanRequest { id, ..request });
        }
        // Bounded: every request is either solved or replaced.
        let end = Instant::now() + Duration::from_secs(30);
        while {
            let s = thread.stats();
            s.solved + s.replaced < 5
        } {
            assert!(Instant::now() < end, "requests lost: {:?}", thread.stats());
            thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(
            wait_reply(&thread).id,
            5,
            "the newest request's reply is the one kept"
        );
        thread.shutdown();
    }

    #[test]
    fn shutdown_joins_an_idle_thread() {
        let (planner, _) = planner_and_request();
        PlannerThread::spawn(planner).unwrap().shutdown();
    }
}
