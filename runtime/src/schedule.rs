//! The multi-rate semantics shared by the offline and lockstep clocks (DESIGN.md section 2).
//!
//! The base tick is the switching period. A role with period `p` base ticks is due at every
//! tick `k` with `k % p == 0`; an output it computes at tick `j` becomes visible to its
//! consumers at `j + p` (a one-sample transport delay of the slower loop). The innermost law's
//! output computed at `k` is applied by the plant over `[t_k, t_k+1)`.

use fjstack_contract::{Controller, Rates};

/// Periods of the roles in base ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// Base tick rate (Hz), the switching rate.
    pub base_hz: u32,
    /// Position-loop period (base ticks).
    pub position: u64,
    /// Torque-loop period (base ticks); 1 for the ERF, which switches the inverter itself.
    pub torque: u64,
}

impl Schedule {
    /// The schedule of `controller` at `rates` (rates are checked to divide each other).
    pub fn new(rates: &Rates, controller: Controller) -> Self {
        let sw = u64::from(rates.switching);
        let torque = if controller.uses_current_loop() {
            sw / u64::from(rates.torque)
        } else {
            1
        };
        Self {
            base_hz: rates.switching,
            position: sw / u64::from(rates.position),
            torque,
        }
    }

    /// Base tick length (s).
    pub fn tick_s(&self) -> f64 {
        1.0 / f64::from(self.base_hz)
    }

    /// Time of base tick `k` (s).
    pub fn time_of(&self, k: u64) -> f64 {
        k as f64 / f64::from(self.base_hz)
    }

    /// Number of base ticks in `duration` seconds (rounded to the nearest tick).
    pub fn ticks_in(&self, duration: f64) -> u64 {
        (duration * f64::from(self.base_hz)).round() as u64
    }

    /// Whether a role of period `p` is due at tick `k`.
    pub fn due(k: u64, p: u64) -> bool {
        k.is_multiple_of(p)
    }

    /// Position-loop rate (Hz).
    pub fn position_hz(&self) -> f64 {
        f64::from(self.base_hz) / self.position as f64
    }

    /// Torque-loop rate (Hz).
    pub fn torque_hz(&self) -> f64 {
        f64::from(self.base_hz) / self.torque as f64
    }
}

/// One producer-to-consumer interface under the schedule's visibility rule: holds the newest
/// visible output and up to two still in transit. Two, because in lockstep a producer's next
/// output can arrive while the consumer is still at the tick where the previous one becomes
/// visible.
#[derive(Debug, Clone, Copy)]
pub struct Mailbox<T: Copy> {
    visible: Option<T>,
    in_transit: [Option<(u64, T)>; 2],
}

impl<T: Copy> Default for Mailbox<T> {
    fn default() -> Self {
        Self {
            visible: None,
            in_transit: [None, None],
        }
    }
}

impl<T: Copy> Mailbox<T> {
    /// An empty mailbox.
    pub fn new() -> Self {
        Self::default()
    }

    /// Posts an output computed at tick `k` by a producer of period `p`; it becomes visible at
    /// `k + p`. Outputs are posted in tick order.
    pub fn post(&mut self, k: u64, p: u64, value: T) {
        match &mut self.in_transit {
            [None, _] => self.in_transit[0] = Some((k + p, value)),
            [Some(_), None] => self.in_transit[1] = Some((k + p, value)),
            [first, second] => {
                // A third output in transit breaks the schedule; keep the newest two.
                *first = second.take();
                *second = Some((k + p, value));
            }
        }
    }

    /// Makes outputs due by tick `k` visible; returns the newest visible one.
    pub fn at(&mut self, k: u64) -> Option<&T> {
        while let Some((when, v)) = self.in_transit[0] {
            if when > k {
                break;
            }
            self.visible = Some(v);
            self.in_transit = [self.in_transit[1], None];
        }
        self.visible.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_follow_rates_and_controller() {
        let r = Rates {
            position: 1000,
            torque: 10_000,
            switching: 20_000,
        };
        let s = Schedule::new(&r, Controller::Sme);
        assert_eq!((s.position, s.torque), (20, 2));
        assert_eq!(Schedule::new(&r, Controller::Erf).torque, 1);
        assert_eq!(s.time_of(20_000), 1.0);
        assert_eq!(s.ticks_in(4.0), 80_000);
    }

    #[test]
    fn output_becomes_visible_one_period_later() {
        let mut m = Mailbox::new();
        assert_eq!(m.at(0), None);
        m.post(0, 20, 7);
        for k in 1..20 {
            assert_eq!(m.at(k), None);
        }
        assert_eq!(m.at(20), Some(&7));
        m.post(20, 20, 8);
        assert_eq!(m.at(39), Some(&7));
        assert_eq!(m.at(40), Some(&8));
    }

    #[test]
    fn an_early_next_output_waits_its_turn() {
        let mut m = Mailbox::new();
        m.post(0, 20, 1);
        m.post(20, 20, 2);
        assert_eq!(m.at(20), Some(&1));
        assert_eq!(m.at(39), Some(&1));
        assert_eq!(m.at(40), Some(&2));
    }
}
