//! The paper's outer integral-sliding-mode law (eqs 2, 12, 14; MODEL.md 4.1): a unit-vector
//! relay whose low-passed value tau_1av reaches the plant.

use crate::{saturate, OuterInput, OuterOutput};
use fjstack_contract::params::OuterParams;

/// Relay ISM with low-pass, sampled at period `ts`.
#[derive(Debug, Clone)]
pub struct RelayIsm {
    p: OuterParams,
    /// Sample period (s).
    ts: f64,
    /// Integral of q_e (rad s).
    iq: [f64; 2],
    /// Integral of M0^-1 (tau_1 - tau_1av) (rad/s).
    itau: [f64; 2],
    /// Low-passed relay output (Nm).
    tau_1av: [f64; 2],
    /// q_e(0) and q_e'(0), captured at the first sample so that s(0) = 0.
    initial: Option<([f64; 2], [f64; 2])>,
}

impl RelayIsm {
    /// A law at rest, sampled every `ts` seconds.
    pub fn new(p: OuterParams, ts: f64) -> Self {
        Self {
            p,
            ts,
            iq: [0.0; 2],
            itau: [0.0; 2],
            tau_1av: [0.0; 2],
            initial: None,
        }
    }

    /// One sample.
    pub fn step(&mut self, x: &OuterInput) -> OuterOutput {
        let p = &self.p;
        let r = &x.reference;
        let qe = [x.q[0] - r.q[0], x.q[1] - r.q[1]];
        let dqe = [x.dq[0] - r.dq[0], x.dq[1] - r.dq[1]];
        let (qe0, dqe0) = *self.initial.get_or_insert((qe, dqe));
        let mut s = [0.0; 2];
        for j in 0..2 {
            s[j] = dqe[j] + p.kd[j] * qe[j] + p.kp[j] * self.iq[j] - dqe0[j] - p.kd[j] * qe0[j]
                + self.itau[j];
        }
        let norm = s[0].hypot(s[1]);
        let tau_1 = if norm > 0.0 {
            s.map(|v| -p.gamma0 * v / norm)
        } else {
            [0.0; 2]
        };
        let t_lp = if p.lowpass_ramp > 0.0 {
            p.lowpass * (x.t / p.lowpass_ramp).min(1.0)
        } else {
            p.lowpass
        };
        let alpha = self.ts / (t_lp + self.ts);
        let mut tau_0 = [0.0; 2];
        for j in 0..2 {
            self.tau_1av[j] += alpha * (tau_1[j] - self.tau_1av[j]);
            tau_0[j] = p.m0[j] * (r.ddq[j] - p.kd[j] * dqe[j] - p.kp[j] * qe[j]);
        }
        let (tau_d, saturated) = saturate(
            [tau_0[0] + self.tau_1av[0], tau_0[1] + self.tau_1av[1]],
            p.tau_max,
        );
        for j in 0..2 {
            self.iq[j] += self.ts * qe[j];
            self.itau[j] += self.ts * (tau_1[j] - self.tau_1av[j]) / p.m0[j];
        }
        OuterOutput { tau_d, saturated }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::JointReference;

    /// Hand-computed: Ts = 0.1 ms, T = 25 ms, alpha = 1e-4 / 0.0251. Sample 0 at rest gives
    /// s = 0, tau_1 = 0, tau_d = 0. Sample 1 at q_e = (0, 1e-3): s = KD q_e = (0, 0.05), so
    /// tau_1 = (0, -200), tau_1av = (0, -200 alpha) = (0, -0.796813), tau_0 = (0, -1 * 120e-3),
    /// tau_d = (0, -0.916813).
    #[test]
    fn hand_computed_pair() {
        let mut law = RelayIsm::new(OuterParams::default(), 1e-4);
        let at = |q| OuterInput {
            t: 0.0,
            q,
            dq: [0.0; 2],
            reference: JointReference::default(),
        };
        assert_eq!(law.step(&at([0.0; 2])).tau_d, [0.0, 0.0]);
        let y = law.step(&at([0.0, 1e-3]));
        let alpha = 1e-4 / 0.0251;
        assert!(y.tau_d[0].abs() < 1e-12);
        assert!(
            (y.tau_d[1] - (-200.0 * alpha - 0.12)).abs() < 1e-12,
            "{y:?}"
        );
        assert!((y.tau_d[1] + 0.916813).abs() < 1e-6);
    }

    #[test]
    fn saturates_at_tau_max() {
        let mut law = RelayIsm::new(OuterParams::default(), 1e-4);
        let r = JointReference::default();
        law.step(&OuterInput {
            t: 0.0,
            q: [0.0; 2],
            dq: [0.0; 2],
            reference: r,
        });
        let y = law.step(&OuterInput {
            t: 1e-4,
            q: [10.0, -10.0],
            dq: [0.0; 2],
            reference: r,
        });
        assert_eq!(y.tau_d, [-200.0, 200.0]);
        assert_eq!(y.saturated, [true, true]);
    }
}
