//! Sliding-mode-estimator torque loop (eq 15 with the dots restored, MODEL.md 4.6).
//!
//! A nominal model tau'' = -a tau + b tau_m is inverted for the shaped reference; a sliding-mode
//! observer of tau' lumps the model error into u_eq, which is cancelled. Needs tau and tau'
//! only.

use crate::{sat, Shaped, TorqueMeasurement};
use fjstack_contract::params::{SmeNominal, SmeParams};

/// SME for one joint.
#[derive(Debug, Clone)]
pub struct Sme {
    c0: f64,
    c1: f64,
    ms: f64,
    iq_max: f64,
    ahat: f64,
    bhat: f64,
    /// gamma kt (Nm/A).
    torque_per_amp: f64,
    ts: f64,
    /// Low-pass coefficient Ts / (mu + Ts).
    beta: f64,
    /// Estimate of tau' (Nm/s); set from the first measurement.
    zhat: Option<f64>,
    /// Low-passed switching term (Nm/s2).
    u_eq: f64,
}

/// One SME output, with its internals for telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmeOutput {
    /// q-current reference (A).
    pub i_q_ref: f64,
    /// Link-side motor torque command tau_m = tau_f + tau_r (Nm).
    pub tau_m: f64,
    /// Disturbance compensation tau_r = u_eq / bhat (Nm).
    pub tau_r: f64,
}

impl Sme {
    /// The law for joint `j`, stepped every `ts` seconds.
    pub fn new(p: &SmeParams, n: &SmeNominal, j: usize, torque_per_amp: f64, ts: f64) -> Self {
        Self {
            c0: p.c0,
            c1: p.c1,
            ms: p.switching_gain,
            iq_max: p.iq_max,
            ahat: n.ahat[j],
            bhat: n.bhat[j],
            torque_per_amp,
            ts,
            beta: ts / (p.mu + ts),
            zhat: None,
            u_eq: 0.0,
        }
    }

    /// One sample.
    pub fn step(&mut self, m: &TorqueMeasurement, r: &Shaped) -> SmeOutput {
        let zhat = *self.zhat.get_or_insert(m.dtau);
        let e = m.tau - r.r;
        let de = m.dtau - r.dr;
        let v = r.ddr - self.c1 * de - self.c0 * e;
        let tau_f = (self.ahat * m.tau + v) / self.bhat;
        let w = self.ms * sign0(zhat - m.dtau);
        self.u_eq += self.beta * (w - self.u_eq);
        let tau_r = self.u_eq / self.bhat;
        self.zhat = Some(zhat + self.ts * (v + self.bhat * tau_r - w));
        let tau_m = tau_f + tau_r;
        SmeOutput {
            i_q_ref: sat(tau_m / self.torque_per_amp, self.iq_max),
            tau_m,
            tau_r,
        }
    }
}

fn sign0(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fjstack_contract::params::PlantParams;

    /// First sample, tau = 10, tau' = 5 (so zhat = 5 and w = 0), r = (9, 4, 100),
    /// bhat = 2564.10256, ahat_1 = 3675.21368: e = 1, e' = 1, v = 100 - 200 - 20000 = -20100,
    /// tau_f = (36752.1368 - 20100) / 2564.10256 = 6.494333 Nm, tau_r = 0;
    /// i_q* = 6.494333 / 57.6. Second sample with tau' = 6: zhat = 5 + Ts (-20100) = 2.99,
    /// w = -2e6, u_eq = -2e6 * Ts / (mu + Ts).
    #[test]
    fn hand_computed_pair() {
        let p = SmeParams::default();
        let n = p.nominal(&PlantParams::paper());
        let ts = 1e-4;
        let mut sme = Sme::new(&p, &n, 0, 57.6, ts);
        let r = Shaped {
            r: 9.0,
            dr: 4.0,
            ddr: 100.0,
        };
        let y = sme.step(
            &TorqueMeasurement {
                tau: 10.0,
                dtau: 5.0,
                ddtau: 0.0,
            },
            &r,
        );
        let tau_f = (n.ahat[0] * 10.0 - 20100.0) / n.bhat[0];
        assert!((tau_f - 6.494333).abs() < 1e-5);
        assert!((y.tau_m - tau_f).abs() < 1e-12 && y.tau_r == 0.0);
        assert!((y.i_q_ref - tau_f / 57.6).abs() < 1e-15);
        let y2 = sme.step(
            &TorqueMeasurement {
                tau: 10.0,
                dtau: 6.0,
                ddtau: 0.0,
            },
            &r,
        );
        let u_eq = -2e6 * ts / (1e-3 + ts);
        assert!((y2.tau_r - u_eq / n.bhat[0]).abs() < 1e-9, "{y2:?}");
    }
}
