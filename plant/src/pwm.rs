//! Centre-aligned pulse-width modulation of the two-level inverters: over one switching
//! period each leg's upper switch is closed for its duty cycle, centred on the period's middle,
//! and the lower switch the rest of the time. The plant integrates the period piece by piece
//! between the switching edges, so the current ripple of the PWM is in the physics, not an
//! average of it.

use crate::Plant;
use fjstack_contract::params::PwmModel;
use fjstack_contract::{JointLegs, LegState};

/// Edges per period: two per leg, six legs, and the period's ends.
const EDGES: usize = 14;

impl Plant {
    /// Integrates one switching period `ts` (s) with leg duty cycles `duty` (per joint, legs
    /// a, b, c; the fraction of the period each upper switch is closed, 0..1), in RK4 steps of
    /// at most `ts / n` and never across a switching edge.
    pub fn advance_pwm(&mut self, duty: &[[f64; 3]; 2], ts: f64, n: u32) {
        self.advance_pwm_span(duty, ts, 0.0, 1.0, n);
    }

    /// Integrates the part [`from`, `to`] (fractions of the period, 0..1) of one switching
    /// period `ts` (s) of centre-aligned PWM with `duty`, in RK4 steps of at most `ts / n`,
    /// never across a switching edge.
    /// With `plant.pwm-model = "averaged"` the span is integrated with the period-average
    /// voltages instead, in `n` steps per period.
    pub fn advance_pwm_span(&mut self, duty: &[[f64; 3]; 2], ts: f64, from: f64, to: f64, n: u32) {
        if self.dynamics().params().pwm_model == PwmModel::Averaged {
            let span = (to - from).max(0.0);
            let steps = (span * f64::from(n.max(1))).ceil().max(1.0) as u32;
            self.advance_average(duty, span * ts, steps);
            return;
        }
        let mut edges = [0.0f64; EDGES];
        let mut m = 0;
        for d in duty.iter().flatten() {
            let d = d.clamp(0.0, 1.0);
            edges[m] = 0.5 * (1.0 - d);
            edges[m + 1] = 0.5 * (1.0 + d);
            m += 2;
        }
        edges[12] = 0.0;
        edges[13] = 1.0;
        // Insertion sort: fourteen values, no allocation.
        for i in 1..EDGES {
            let mut k = i;
            while k > 0 && edges[k - 1] > edges[k] {
                edges.swap(k - 1, k);
                k -= 1;
            }
        }
        let h_max = ts / f64::from(n.max(1));
        for w in edges.windows(2) {
            let (a, b) = (w[0].max(from), w[1].min(to));
            if b <= a {
                continue;
            }
            let len = (b - a) * ts;
            if len <= ts * 1e-9 {
                continue;
            }
            let mid = 0.5 * (a + b);
            let legs = duty.map(|dj| {
                JointLegs(dj.map(|d| {
                    if (mid - 0.5).abs() < 0.5 * d.clamp(0.0, 1.0) {
                        LegState::High
                    } else {
                        LegState::Low
                    }
                }))
            });
            self.advance(&legs, len, (len / h_max).ceil() as u32);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::Plant;
    use fjstack_contract::config::{Config, Profile};
    use fjstack_contract::JointLegs;

    fn plant() -> Plant {
        let mut p = Config::preset(Profile::Default).plant;
        p.pwm_model = fjstack_contract::params::PwmModel::Switched;
        Plant::new(p, [0.3, 0.6])
    }

    /// Duty 1 on every leg is the upper switches closed all period; 0.5 everywhere a zero
    /// voltage on average: the same as the held switch states they stand for.
    #[test]
    fn full_and_equal_duties_are_the_switch_states_they_stand_for() {
        let ts = 50e-6;
        let (mut a, mut b) = (plant(), plant());
        let high = JointLegs::from_wire([1, -1, -1]).unwrap();
        a.advance_pwm(&[[1.0, 0.0, 0.0]; 2], ts, 4);
        b.advance(&[high; 2], ts, 4);
        for j in 0..2 {
            assert!((a.state().i_q[j] - b.state().i_q[j]).abs() < 1e-9);
            assert!(a.state().i_q[j].abs() > 0.1, "a voltage was applied");
        }
        let mut c = plant();
        c.advance_pwm(&[[0.5; 3]; 2], ts, 4);
        assert!(
            c.state().i_d[0].hypot(c.state().i_q[0]) < 1e-6,
            "no voltage, no current"
        );
    }

    /// A duty-cycle command modulates period after period until the next command, whatever
    /// the pieces the time comes in; an out-of-range duty opens every switch.
    #[test]
    fn a_pwm_command_modulates_until_the_next_and_bad_duties_open_the_inverters() {
        use crate::PlantRole;
        use fjstack_contract::messages::{modulation, Header, RoleId, SwitchCommand};
        let ts = 50e-6;
        let mut c = SwitchCommand {
            header: Header::new(
                RoleId::Current,
                1,
                0,
                Default::default(),
                Default::default(),
            ),
            legs: [[0; 3]; 2],
            modulation: modulation::PWM,
            _pad: 0,
            tau_d_in: [0.0; 2],
            tau_ref: [0.0; 2],
            i_q_ref: [0.0; 2],
            duty: [[0.8, 0.2, 0.5]; 2],
        };
        let (mut whole, mut pieces) = (PlantRole::new(plant(), ts), PlantRole::new(plant(), ts));
        whole.command(&c);
        pieces.command(&c);
        whole.advance(3.0 * ts, 4);
        // The same three periods in uneven pieces, as a plant on wall-clock time takes them.
        for dt in [13e-6, 40e-6, 7e-6, 61e-6, 29e-6] {
            pieces.advance_by(dt, ts / 4.0);
        }
        for j in 0..2 {
            let (a, b) = (whole.plant().state().i_q[j], pieces.plant().state().i_q[j]);
            assert!((a - b).abs() < 1e-6 * a.abs().max(1.0), "{a} {b}");
            assert!(a.abs() > 0.01, "a voltage acted");
        }
        c.duty[1][2] = 1.5;
        whole.command(&c);
        assert_eq!(whole.rejected(), 1);
        assert!(whole.legs().iter().all(|l| l.is_open()));
    }
}
