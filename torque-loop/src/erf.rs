//! Extended-regular-form direct sliding-mode torque control (eq 13 with s_tau corrected,
//! MODEL.md 4.5): the torque loop decides the switch states itself, with no current loop.

use crate::{Shaped, TorqueMeasurement};
use fjstack_contract::frames::sliding_switch;
use fjstack_contract::frames::Dq;
use fjstack_contract::params::ErfParams;
use fjstack_contract::JointLegs;

/// ERF for one or both joints (stateless).
#[derive(Debug, Clone)]
pub struct Erf {
    p: ErfParams,
}

impl Erf {
    /// The law.
    pub fn new(p: ErfParams) -> Self {
        Self { p }
    }

    /// The sliding vector (s_d, s_tau): s_tau = e'' + c1 e' + c0 e, s_d = (A^-1 L) i_d.
    pub fn sliding(&self, m: &TorqueMeasurement, i_d: f64, r: &Shaped) -> Dq {
        let e = m.tau - r.r;
        let de = m.dtau - r.dr;
        let dde = m.ddtau - r.ddr;
        Dq {
            d: self.p.a_inv_l * i_d,
            q: dde + self.p.c1 * de + self.p.c0 * e,
        }
    }

    /// Switch states for one joint at electrical angle `theta_e`.
    pub fn step(&self, m: &TorqueMeasurement, i_d: f64, theta_e: f64, r: &Shaped) -> JointLegs {
        sliding_switch(self.sliding(m, i_d, r), theta_e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fjstack_contract::frames::LegState;

    /// tau = 10, tau' = 2, tau'' = 3 against r = (9, 1, 4): e = 1, e' = 1, e'' = -1, so
    /// s_tau = -1 + 200 + 20000 = 20199; i_d = 1e-3 gives s_d = 384. At theta_e = 0,
    /// Omega = (384, 384 (-1/2) - 20199 (-0.866), 384 (-1/2) - 20199 (0.866)), signs (+, +, -):
    /// legs (Low, Low, High).
    #[test]
    fn hand_computed_pair() {
        let erf = Erf::new(ErfParams::default());
        let m = TorqueMeasurement {
            tau: 10.0,
            dtau: 2.0,
            ddtau: 3.0,
        };
        let r = Shaped {
            r: 9.0,
            dr: 1.0,
            ddr: 4.0,
        };
        let s = erf.sliding(&m, 1e-3, &r);
        assert!((s.q - 20199.0).abs() < 1e-9 && (s.d - 384.0).abs() < 1e-9);
        let legs = erf.step(&m, 1e-3, 0.0, &r);
        assert_eq!(
            legs,
            JointLegs([LegState::Low, LegState::Low, LegState::High])
        );
    }
}
