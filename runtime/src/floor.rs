//! The machine's floor, measured in the same run as the stack: a bare periodic waker per role
//! (its period, priority, CPU and wait strategy) and the cross-core shared-memory handoff.
//! Stack figures are read as ratios to these.

use crate::stats::LatencyHist;
use crate::{monotonic_ns, Periodic};
use fjstack_contract::realtime::RoleRealtime;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// What a bare waker achieved: its wake lateness and its deadlines, counted as a role counts
/// its own, so that a role's misses read as a multiple of what the machine forces.
#[derive(Debug, Clone, Default)]
pub struct WakerFloor {
    /// Actual wake - scheduled deadline (ns).
    pub lateness: LatencyHist,
    /// Wake-ups.
    pub cycles: u64,
    /// Deadlines passed while the waker was late (it skips them, as a role does).
    pub skipped: u64,
    /// Wake-ups after the next deadline: a role doing no work would have missed them.
    pub misses: u64,
}

impl WakerFloor {
    /// Adds `other`'s counts and values.
    pub fn add(&mut self, other: &WakerFloor) {
        self.lateness.add(&other.lateness);
        self.cycles += other.cycles;
        self.skipped += other.skipped;
        self.misses += other.misses;
    }
}

/// Bare wakers, one thread per `(name, settings, period_ns)`, all running at once for
/// `duration` (as the roles do). mlockall is left out: it is process-wide.
pub fn wakers(
    specs: &[(String, RoleRealtime, u64)],
    duration: Duration,
) -> Vec<(String, WakerFloor)> {
    let start = monotonic_ns() + 20_000_000;
    let end = start + duration.as_nanos() as u64;
    std::thread::scope(|s| {
        let handles: Vec<_> = specs
            .iter()
            .map(|(name, rt, period)| {
                s.spawn(move || {
                    let _ = crate::rt::apply(rt, false);
                    let mut f = WakerFloor::default();
                    let margin = (rt.margin_us * 1e3) as u64;
                    let mut p =
                        Periodic::new(start, (rt.phase_us * 1e3) as u64, *period, rt.wait, margin);
                    loop {
                        let w = p.wait();
                        f.lateness.record(w.woke_ns - w.deadline_ns);
                        f.cycles += 1;
                        f.skipped += w.skipped;
                        if monotonic_ns() > w.deadline_ns + period {
                            f.misses += 1;
                        }
                        if w.woke_ns >= end {
                            break;
                        }
                    }
                    (name.clone(), f)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("waker thread"))
            .collect()
    })
}

/// One-way cross-core handoff through a shared atomic (ns): two threads pinned to `cpus`
/// bounce a counter `trips` times; each round trip counts as two one-way hops of half its time.
pub fn atomic_handoff(cpus: (usize, usize), trips: u64) -> LatencyHist {
    let flag = Arc::new(AtomicU64::new(0));
    let other = Arc::clone(&flag);
    let pong = std::thread::spawn(move || {
        core_affinity::set_for_current(core_affinity::CoreId { id: cpus.1 });
        for i in 0..trips {
            while other.load(Ordering::Acquire) != 2 * i + 1 {
                std::hint::spin_loop();
            }
            other.store(2 * i + 2, Ordering::Release);
        }
    });
    let h = std::thread::scope(|s| {
        s.spawn(|| {
            core_affinity::set_for_current(core_affinity::CoreId { id: cpus.0 });
            let mut h = LatencyHist::new();
            for i in 0..trips {
                let t0 = monotonic_ns();
                flag.store(2 * i + 1, Ordering::Release);
                while flag.load(Ordering::Acquire) != 2 * i + 2 {
                    std::hint::spin_loop();
                }
                h.record((monotonic_ns() - t0) / 2);
            }
            h
        })
        .join()
        .expect("ping thread")
    });
    pong.join().expect("pong thread");
    h
}
