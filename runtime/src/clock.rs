//! Time is injected: the same loop code runs on simulated and on wall-clock time.

use std::cell::Cell;
use std::time::Instant;

/// A monotonic time source in nanoseconds from an arbitrary origin.
pub trait Clock {
    /// Current time (ns).
    fn now_ns(&self) -> u64;
}

/// Wall-clock time (CLOCK_MONOTONIC through `Instant`), from the moment of construction.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    /// A clock whose zero is now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        self.origin.elapsed().as_nanos() as u64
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_is_monotonic() {
        let c = SimClock::new();
        c.set(10);
        c.set(5);
        assert_eq!(c.now_ns(), 10);
        let m = MonotonicClock::new();
        let a = m.now_ns();
        assert!(m.now_ns() >= a);
    }
}
