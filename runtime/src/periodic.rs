//! The periodic waker: deadlines at `epoch + phase + n period` on CLOCK_MONOTONIC, reached by
//! one of three wait strategies. A deadline passed by more than a period is skipped (late is
//! late: the loop does not try to catch up); one passed by less, after a cycle that overran it,
//! is served at once, late.

use crate::clock::monotonic_ns;
pub use fjstack_contract::realtime::WaitStrategy;

/// One wake-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// Index of the deadline (0 at epoch + phase).
    pub n: u64,
    /// The scheduled deadline (ns, CLOCK_MONOTONIC).
    pub deadline_ns: u64,
    /// When the loop actually woke (ns).
    pub woke_ns: u64,
    /// Deadlines skipped before this one because the previous cycle overran them.
    pub skipped: u64,
}

/// A periodic schedule on CLOCK_MONOTONIC.
#[derive(Debug, Clone)]
pub struct Periodic {
    start_ns: u64,
    period_ns: u64,
    margin_ns: u64,
    wait: WaitStrategy,
    next: u64,
}

impl Periodic {
    /// Deadlines at `epoch_ns + phase_ns + n period_ns`; `margin_ns` is the spin margin of the
    /// hybrid strategy.
    pub fn new(
        epoch_ns: u64,
        phase_ns: u64,
        period_ns: u64,
        wait: WaitStrategy,
        margin_ns: u64,
    ) -> Self {
        Self {
            start_ns: epoch_ns + phase_ns,
            period_ns: period_ns.max(1),
            margin_ns,
            wait,
            next: 0,
        }
    }

    /// The deadline of index `n` (ns).
    pub fn deadline(&self, n: u64) -> u64 {
        self.start_ns + n * self.period_ns
    }

    /// Waits for the next deadline not yet passed. No allocation; the only syscalls are the
    /// clock read (vDSO) and clock_nanosleep.
    pub fn wait(&mut self) -> Wake {
        self.wait_polling(|| {})
    }

    /// Like [`Self::wait`], calling `poll` while the wait spins (hybrid and spin strategies)
    /// and once after a sleep: a spinning loop can react to inputs between its deadlines.
    pub fn wait_polling(&mut self, mut poll: impl FnMut()) -> Wake {
        let now = monotonic_ns();
        let mut skipped = 0;
        // A deadline already behind us by more than a period was missed: skip to the newest.
        if now > self.deadline(self.next) + self.period_ns {
            let behind = (now - self.deadline(self.next)) / self.period_ns;
            skipped = behind;
            self.next += behind;
        }
        let n = self.next;
        let deadline = self.deadline(n);
        match self.wait {
            WaitStrategy::Sleep => {
                sleep_until(deadline);
                poll();
            }
            WaitStrategy::Hybrid => {
                if deadline > self.margin_ns {
                    sleep_until(deadline - self.margin_ns);
                }
                spin_until(deadline, &mut poll);
            }
            WaitStrategy::Spin => spin_until(deadline, &mut poll),
        }
        self.next += 1;
        Wake {
            n,
            deadline_ns: deadline,
            woke_ns: monotonic_ns(),
            skipped,
        }
    }
}

/// clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) to `t_ns`, resumed after signals.
pub fn sleep_until(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            break;
        }
    }
}

fn spin_until(t_ns: u64, poll: &mut impl FnMut()) {
    while monotonic_ns() < t_ns {
        poll();
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_on_the_grid_and_overruns_skip() {
        let now = monotonic_ns();
        let mut p = Periodic::new(now, 1_000_000, 1_000_000, WaitStrategy::Sleep, 0);
        let a = p.wait();
        assert_eq!((a.n, a.deadline_ns), (0, now + 1_000_000));
        assert!(a.woke_ns >= a.deadline_ns);
        // Overrun three periods: the waker skips the missed deadlines.
        sleep_until(a.deadline_ns + 3_500_000);
        let b = p.wait();
        assert!(b.skipped >= 2, "{b:?}");
        assert_eq!(b.deadline_ns, p.deadline(b.n));
        assert!(b.woke_ns >= b.deadline_ns);
        let mut h = Periodic::new(monotonic_ns(), 0, 200_000, WaitStrategy::Hybrid, 50_000);
        let w = h.wait();
        assert!(w.woke_ns >= w.deadline_ns);
    }
}
