//! Singular perturbation approach, "simple form" of eq 22 (MODEL.md 4.4): the slow torque
//! is tau_d itself, the fast term damps the joint torque's fast mode.

use crate::sat;
use fjstack_contract::params::SpaParams;

/// SPA for both joints.
#[derive(Debug, Clone)]
pub struct Spa {
    p: SpaParams,
    /// gamma kt per joint (Nm/A).
    torque_per_amp: [f64; 2],
}

impl Spa {
    /// The law with torque constants `torque_per_amp` = gamma kt (Nm/A).
    pub fn new(p: SpaParams, torque_per_amp: [f64; 2]) -> Self {
        Self { p, torque_per_amp }
    }

    /// i_q* = sat(tau_m / (gamma kt)) with tau_m = tau_d - D_SPB tau' (A), joint `j`.
    pub fn step(&self, j: usize, tau_d: f64, dtau: f64) -> f64 {
        sat(
            (tau_d - self.p.damping[j] * dtau) / self.torque_per_amp[j],
            self.p.iq_max,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// tau_d = 30 Nm, tau' = 100 Nm/s: tau_m = 30 - 0.02 * 100 = 28 Nm, i_q* = 28 / 57.6.
    #[test]
    fn hand_computed_pair() {
        let spa = Spa::new(SpaParams::default(), [57.6, 57.6]);
        assert!((spa.step(0, 30.0, 100.0) - 28.0 / 57.6).abs() < 1e-15);
        assert_eq!(spa.step(1, 1e6, 0.0), 60.0);
    }
}
