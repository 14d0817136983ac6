//! Time is injected: the same loop code runs on simulated and on wall-clock time.

use std::cell::Cell;

/// A monotonic time source in nanoseconds.
pub trait Clock {
    /// Current time (ns).
    fn now_ns(&self) -> u64;
}

/// CLOCK_MONOTONIC, absolute, so that processes share one time base (the epoch the
/// supervisor hands out is a CLOCK_MONOTONIC instant). A vDSO read, no syscall.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl MonotonicClock {
    /// The clock.
    pub fn new() -> Self {
        Self
    }
}

#[inline]
fn clock_ns(id: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; both clocks used here exist on
    // every Linux.
    unsafe { libc::clock_gettime(id, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// CLOCK_MONOTONIC now (ns).
#[inline]
pub fn monotonic_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

impl Clock for MonotonicClock {
    #[inline]
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }
}

/// Simulated time, advanced explicitly.
#[derive(Debug, Default)]
pub struct SimClock {
    now: Cell<u64>,
}

impl SimClock {
    /// A simulated clock at zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves time to `ns`; time never runs backwards.
    pub fn set(&self, ns: u64) {
        self.now.set(self.now.get().max(ns));
    }
}

impl Clock for SimClock {
    fn now_ns(&self) -> u64 {
        self.now.get()
    }
}

/// CPU time used by this process so far (ns).
pub fn process_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_PROCESS_CPUTIME_ID)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clocks_are_monotonic() {
        let c = SimClock::new();
        c.set(10);
        c.set(5);
        assert_eq!(c.now_ns(), 10);
        let m = MonotonicClock::new();
        let a = m.now_ns();
        assert!(m.now_ns() >= a && a > 0);
    }
}
