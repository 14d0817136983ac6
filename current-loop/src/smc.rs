//! Sliding-mode switching on a (d, q) sliding vector.

pub use fjstack_contract::frames::sliding_switch;
use fjstack_contract::frames::Dq;
#[cfg(test)]
use fjstack_contract::frames::{inverse_park, LegState, PhaseAngles};
use fjstack_contract::JointLegs;

/// The current law of eq 5 for one joint: stateless and parameter-free.
#[derive(Debug, Clone, Copy, Default)]
pub struct SlidingModeCurrent;

impl SlidingModeCurrent {
    /// Switch state for measured currents `i` (A) at electrical angle `theta_e` (rad),
    /// tracking `i_ref` (A).
    #[inline]
    pub fn step(&self, i: Dq, theta_e: f64, i_ref: Dq) -> JointLegs {
        sliding_switch(
            Dq {
                d: i.d - i_ref.d,
                q: i.q - i_ref.q,
            },
            theta_e,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-computed at theta_e = 0: s = (0, -1) (i_q below its reference) gives
    /// Omega = (0 cos - (-1) sin) = (sin 0, sin -120, sin 120) = (0, -0.866, 0.866), so legs
    /// (Low, High, Low), u_q = -(2/3) u0 (-1 * 0 + 1 * (-0.866) - 1 * 0.866) = 69.3 V > 0
    /// (the voltage pushes i_q up) and u_d = (2/3) u0 (-1 - 0.5 + 0.5) = -40 V.
    #[test]
    fn hand_computed_pair() {
        let legs = SlidingModeCurrent.step(Dq { d: 0.0, q: 0.0 }, 0.0, Dq { d: 0.0, q: 1.0 });
        assert_eq!(
            legs,
            JointLegs([LegState::Low, LegState::High, LegState::Low])
        );
        let u = legs.voltage(60.0, &PhaseAngles::new(0.0));
        assert!((u.q - 80.0 * 0.866_025_403_784_438_6).abs() < 1e-9 && (u.d + 40.0).abs() < 1e-9);
    }

    /// The Lyapunov argument of MODEL.md 4.3: s . u_dq = -(2/3) u0 sum |Omega_m| < 0 for any
    /// nonzero s and angle.
    #[test]
    fn switch_always_decreases_the_sliding_norm() {
        let u0 = 60.0;
        for i in 0..360 {
            let th = i as f64 * 0.0731;
            let s = Dq {
                d: (0.37 * i as f64).sin(),
                q: (0.11 * i as f64).cos(),
            };
            let legs = sliding_switch(s, th);
            let ang = PhaseAngles::new(th);
            let u = legs.voltage(u0, &ang);
            let om = inverse_park(s, &ang).0;
            let want = -(2.0 / 3.0) * u0 * om.iter().map(|o| o.abs()).sum::<f64>();
            assert!((s.d * u.d + s.q * u.q - want).abs() < 1e-9);
        }
    }
}
