//! Faults a role injects into itself (`--fault KIND@SECONDS[+FOR]`): hang, exit, silence and
//! garbage. Checked once per cycle with no allocation; the supervisor performs `kill` and
//! `stop` from outside.

use fjstack_contract::fault::{FaultKind, FaultSpec};

/// Most faults one role takes at once.
pub const MAX_FAULTS: usize = 8;

/// What the cycle must do about the faults in force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultStep {
    /// A fault took effect in this cycle: publish statistics carrying its instant first.
    pub started: bool,
    /// Block the cycle until this CLOCK_MONOTONIC instant (ns); `u64::MAX` for good.
    pub hang_until_ns: Option<u64>,
    /// End the role cleanly now.
    pub exit: bool,
    /// Publish no output.
    pub silence: bool,
    /// Publish invalid outputs.
    pub garbage: bool,
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    spec: FaultSpec,
    /// Trajectory time and CLOCK_MONOTONIC instant it started at.
    started: Option<(f64, u64)>,
}

/// The faults of one role, in a fixed-size table.
#[derive(Debug, Clone)]
pub struct Faults {
    slots: [Option<Slot>; MAX_FAULTS],
    /// CLOCK_MONOTONIC when the first fault took effect (ns), 0 before.
    pub first_ns: u64,
}

impl Faults {
    /// The faults among `specs` that a role performs itself (the supervisor's are dropped).
    pub fn new(specs: &[FaultSpec]) -> Self {
        let mut slots = [None; MAX_FAULTS];
        for (slot, spec) in slots
            .iter_mut()
            .zip(specs.iter().filter(|s| !s.kind.by_supervisor()))
        {
            *slot = Some(Slot {
                spec: *spec,
                started: None,
            });
        }
        Self { slots, first_ns: 0 }
    }

    /// Whether there is any fault to check.
    #[inline]
    pub fn any(&self) -> bool {
        self.slots[0].is_some()
    }

    /// The faults in force at trajectory time `t_s` and CLOCK_MONOTONIC `now_ns`. Hang
    /// durations run on wall time (a hung role stops simulated time), silence and garbage on
    /// trajectory time.
    pub fn at(&mut self, t_s: f64, now_ns: u64) -> FaultStep {
        let mut step = FaultStep::default();
        for slot in self.slots.iter_mut().flatten() {
            if slot.started.is_none() && t_s >= slot.spec.at_s {
                slot.started = Some((t_s, now_ns));
                step.started = true;
                if self.first_ns == 0 {
                    self.first_ns = now_ns;
                }
            }
            let Some((t0, n0)) = slot.started else {
                continue;
            };
            match slot.spec.kind {
                FaultKind::Hang => {
                    let until = slot.spec.for_s.map_or(u64::MAX, |d| n0 + (d * 1e9) as u64);
                    if now_ns < until {
                        step.hang_until_ns = Some(until);
                    }
                }
                FaultKind::Exit => step.exit = true,
                FaultKind::Silence => step.silence |= slot.spec.lasts(t0, t_s),
                FaultKind::Garbage => step.garbage |= slot.spec.lasts(t0, t_s),
                FaultKind::Kill | FaultKind::Stop => {}
            }
        }
        step
    }
}

/// Blocks the calling thread until `until_ns` (CLOCK_MONOTONIC), for good if `u64::MAX`: a
/// cycle stuck in a wait, as a dead-locked role would be (state S, no CPU).
pub fn hang(until_ns: u64) {
    loop {
        let now = crate::clock::monotonic_ns();
        if now >= until_ns {
            return;
        }
        crate::periodic::sleep_until(until_ns.min(now + 1_000_000_000));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(s: &str) -> FaultSpec {
        s.parse().unwrap()
    }

    #[test]
    fn faults_start_at_their_time_and_last_their_duration() {
        let mut f = Faults::new(&[spec("silence@1+0.5"), spec("kill@0.1"), spec("hang@2+0.25")]);
        assert!(f.any());
        assert_eq!(f.at(0.9, 10), FaultStep::default());
        let s = f.at(1.0, 20);
        assert!(s.started && s.silence && !s.garbage && s.hang_until_ns.is_none());
        assert_eq!(f.first_ns, 20);
        assert!(!f.at(1.2, 30).started, "starts once");
        assert!(!f.at(1.5, 40).silence, "ends after its duration");
        let s = f.at(2.0, 1_000);
        assert_eq!(s.hang_until_ns, Some(1_000 + 250_000_000));
        assert_eq!(f.at(2.1, 250_001_000).hang_until_ns, None);
        assert_eq!(f.first_ns, 20);
        let mut g = Faults::new(&[spec("kill@0.1"), spec("stop@0.2")]);
        assert!(!g.any(), "the supervisor's faults are not the role's");
        assert_eq!(g.at(5.0, 1), FaultStep::default());
        let mut e = Faults::new(&[spec("garbage@0"), spec("exit@3")]);
        assert!(e.at(0.0, 1).garbage);
        assert!(e.at(3.0, 2).exit && e.at(3.0, 2).garbage);
    }
}
