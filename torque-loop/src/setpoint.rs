//! The consumer side of the sampled torque setpoint: hold the newest value, or extrapolate
//! from the two newest time-stamped ones (MODEL.md 13). Extrapolation compensates the
//! transport delay of a slow outer loop: at 1 kHz the held setpoint is 1-2 ms old.

/// Tracks the newest setpoints of one producer and evaluates tau_d at a consumer's tick.
#[derive(Debug, Clone)]
pub struct SetpointTracker {
    extrapolate: bool,
    /// Longest extrapolation (s), 2 Tp.
    horizon: f64,
    /// The producer's period Tp (s): two setpoints closer than half of it (a late cycle
    /// followed by a punctual one, real time only) are taken as Tp apart, so that their
    /// difference does not become a slope many times too steep.
    period: f64,
    /// The producer's limit |tau_d| <= limit (Nm): the extrapolation does not go past it.
    limit: f64,
    newest: Option<(u64, f64, [f64; 2])>,
    previous: Option<(f64, [f64; 2])>,
}

impl SetpointTracker {
    /// A tracker with no setpoint yet, for a producer of period `period` (s) whose output is
    /// limited to `limit` (Nm).
    pub fn new(extrapolate: bool, horizon: f64, period: f64, limit: f64) -> Self {
        Self {
            extrapolate,
            horizon,
            period,
            limit,
            newest: None,
            previous: None,
        }
    }

    /// Takes note of the newest visible setpoint (sequence `seq`, computed from the sample at
    /// `t` seconds); returns true if it is new.
    pub fn observe(&mut self, seq: u64, t: f64, tau_d: [f64; 2]) -> bool {
        match self.newest {
            Some((s, _, _)) if s == seq => false,
            _ => {
                self.previous = self.newest.map(|(_, t, y)| (t, y));
                self.newest = Some((seq, t, tau_d));
                true
            }
        }
    }

    /// The newest setpoint as received, if any.
    pub fn received(&self) -> Option<[f64; 2]> {
        self.newest.map(|(_, _, y)| y)
    }

    /// tau_d at time `t`: y_a + (y_a - y_b) min(t - t_a, horizon) / (t_a - t_b), within the
    /// producer's limit, or the held y_a when extrapolation is off or only one setpoint has
    /// arrived.
    pub fn value_at(&self, t: f64) -> Option<[f64; 2]> {
        let (_, ta, ya) = self.newest?;
        match self.previous {
            Some((tb, yb)) if self.extrapolate && ta > tb => {
                let spacing = if ta - tb < 0.5 * self.period {
                    self.period
                } else {
                    ta - tb
                };
                let f = (t - ta).min(self.horizon) / spacing;
                let v = |j: usize| (ya[j] + (ya[j] - yb[j]) * f).clamp(-self.limit, self.limit);
                Some([v(0), v(1)])
            }
            _ => Some(ya),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_then_extrapolates_with_a_bounded_horizon() {
        let mut s = SetpointTracker::new(true, 2e-3, 1e-3, 200.0);
        assert_eq!(s.value_at(0.0), None);
        assert!(s.observe(1, 0.0, [1.0, 2.0]));
        assert!(!s.observe(1, 0.0, [1.0, 2.0]));
        assert_eq!(s.value_at(1.5e-3), Some([1.0, 2.0]));
        s.observe(2, 1e-3, [2.0, 0.0]);
        // 1.5 ms after t_a = 1 ms: slope (1, -2) per ms.
        let v = s.value_at(2.5e-3).unwrap();
        assert!((v[0] - 3.5).abs() < 1e-12 && (v[1] + 3.0).abs() < 1e-12);
        // Beyond the horizon the extrapolation stops growing.
        assert_eq!(s.value_at(10e-3), s.value_at(3e-3));
        assert_eq!(s.received(), Some([2.0, 0.0]));
        let mut hold = SetpointTracker::new(false, 2e-3, 1e-3, 200.0);
        hold.observe(1, 0.0, [1.0, 1.0]);
        hold.observe(2, 1e-3, [2.0, 2.0]);
        assert_eq!(hold.value_at(2e-3), Some([2.0, 2.0]));
    }

    /// After a late position cycle two setpoints can come 0.1 ms apart: their difference is
    /// taken over the producer's period, and the result stays within its limit.
    #[test]
    fn close_setpoints_and_the_limit_bound_the_extrapolation() {
        let mut s = SetpointTracker::new(true, 2e-3, 1e-3, 200.0);
        s.observe(1, 1.0e-3, [10.0, 0.0]);
        s.observe(2, 1.1e-3, [12.0, 0.0]);
        // Slope 2 Nm per 1 ms (not per 0.1 ms): 1 ms later, 14 Nm.
        let v = s.value_at(2.1e-3).unwrap();
        assert!((v[0] - 14.0).abs() < 1e-9, "{v:?}");
        s.observe(3, 2.1e-3, [190.0, -190.0]);
        let v = s.value_at(4.1e-3).unwrap();
        assert_eq!(v, [200.0, -200.0]);
    }
}
