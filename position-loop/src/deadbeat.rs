//! Deadbeat discrete integral sliding mode for slow outer loops (MODEL.md section 13).
//!
//! Why: sampled at 1 kHz, the paper's relay chatters at half the sample rate and, through the
//! low-pass, puts a +-Gamma0 Tp / T = 7.7 Nm ripple on tau_d that the inner loops amplify
//! (MODEL.md 10). Replacing the relay by its discrete equivalent control, the value that
//! brings s to zero in one sample, removes the chatter while keeping the ISM structure: while
//! the Gamma0 bound is inactive the law is a sampled PID with the published gains
//! (tau_1av = -(M0/T) sigma), and the bound keeps the relay's authority limit. The design
//! study of MODEL.md 13 found it held every criterion over 144 variations of L, u0, delays,
//! rates and RK4 steps, where the boundary-layer alternative of section 10 failed 10 and the
//! ISM at the torque rate failed 18.

use crate::{saturate, OuterInput, OuterOutput};
use fjstack_contract::params::OuterParams;

/// Deadbeat DISM, sampled at period `ts`.
#[derive(Debug, Clone)]
pub struct DeadbeatIsm {
    p: OuterParams,
    ts: f64,
    /// Low-pass coefficient alpha = Ts / (T + Ts).
    alpha: f64,
    /// Deadbeat gain Kdb = M0 / ((1 - alpha) Ts) (Nm s/rad).
    kdb: [f64; 2],
    iq: [f64; 2],
    itau: [f64; 2],
    tau_1av: [f64; 2],
    initial: Option<([f64; 2], [f64; 2])>,
}

impl DeadbeatIsm {
    /// A law at rest, sampled every `ts` seconds.
    pub fn new(p: OuterParams, ts: f64) -> Self {
        let alpha = ts / (p.lowpass + ts);
        let kdb = p.m0.map(|m| m / ((1.0 - alpha) * ts));
        Self {
            p,
            ts,
            alpha,
            kdb,
            iq: [0.0; 2],
            itau: [0.0; 2],
            tau_1av: [0.0; 2],
            initial: None,
        }
    }

    /// The deadbeat gain (for tests and reports).
    pub fn gain(&self) -> [f64; 2] {
        self.kdb
    }

    /// One sample.
    pub fn step(&mut self, x: &OuterInput) -> OuterOutput {
        let p = &self.p;
        let r = &x.reference;
        let qe = [x.q[0] - r.q[0], x.q[1] - r.q[1]];
        let dqe = [x.dq[0] - r.dq[0], x.dq[1] - r.dq[1]];
        let (qe0, dqe0) = *self.initial.get_or_insert((qe, dqe));
        let mut u = [0.0; 2];
        for j in 0..2 {
            let sigma =
                dqe[j] + p.kd[j] * qe[j] + p.kp[j] * self.iq[j] - dqe0[j] - p.kd[j] * qe0[j];
            let s = sigma + self.itau[j];
            u[j] = self.tau_1av[j] - self.kdb[j] * s;
        }
        let norm = u[0].hypot(u[1]);
        let tau_1 = if norm <= p.gamma0 {
            u
        } else {
            u.map(|v| p.gamma0 * v / norm)
        };
        let mut cmd = [0.0; 2];
        for j in 0..2 {
            self.tau_1av[j] += self.alpha * (tau_1[j] - self.tau_1av[j]);
            cmd[j] = p.m0[j] * (r.ddq[j] - p.kd[j] * dqe[j] - p.kp[j] * qe[j]) + self.tau_1av[j];
        }
        let (tau_d, saturated) = saturate(cmd, p.tau_max);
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

    fn input(t: f64, q: [f64; 2], dq: [f64; 2]) -> OuterInput {
        OuterInput {
            t,
            q,
            dq,
            reference: JointReference::default(),
        }
    }

    /// Hand-computed: Tp = 1 ms, T = 25 ms, alpha = 1/26, Kdb = diag(2080, 1040).
    /// Sample 0 at q_e = 0 gives s = 0 and tau_d = 0. Sample 1 at q_e = (1e-3, 0),
    /// q_e' = (0, 0): sigma = KD q_e + KP Iq = 50e-3 + 0 = 0.05 (Iq is still 0 because
    /// q_e(0) was 0), u = -2080 * 0.05 = -104, |u| < 200, tau_1av = -104/26 = -4,
    /// tau_0 = M0 (-KP q_e) = -2 * 0.12 = -0.24, tau_d = (-4.24, 0).
    #[test]
    fn hand_computed_pair() {
        let mut law = DeadbeatIsm::new(OuterParams::default(), 1e-3);
        assert!((law.gain()[0] - 2080.0).abs() < 1e-9 && (law.gain()[1] - 1040.0).abs() < 1e-9);
        let y0 = law.step(&input(0.0, [0.0; 2], [0.0; 2]));
        assert_eq!(y0.tau_d, [0.0, 0.0]);
        let y1 = law.step(&input(1e-3, [1e-3, 0.0], [0.0; 2]));
        assert!((y1.tau_d[0] + 4.24).abs() < 1e-9, "{:?}", y1);
        assert!(y1.tau_d[1].abs() < 1e-12);
    }

    /// While the bound is inactive the law is tau_1av = -(M0/T) sigma (MODEL.md 13).
    #[test]
    fn equals_sampled_pid_while_unbounded() {
        let p = OuterParams::default();
        let mut law = DeadbeatIsm::new(p.clone(), 1e-3);
        let mut iq = [0.0; 2];
        for k in 0..200 {
            let t = k as f64 * 1e-3;
            let q = [1e-3 * (7.0 * t).sin(), -2e-3 * (3.0 * t).cos() + 2e-3];
            let dq = [7e-3 * (7.0 * t).cos(), 6e-3 * (3.0 * t).sin()];
            let y = law.step(&input(t, q, dq));
            for j in 0..2 {
                // q(0) = 0 here, q'(0) = (7e-3, 0).
                let sigma = dq[j] - [7e-3, 0.0][j] + p.kd[j] * q[j] + p.kp[j] * iq[j];
                let pid =
                    p.m0[j] * (-p.kd[j] * dq[j] - p.kp[j] * q[j]) - p.m0[j] / p.lowpass * sigma;
                assert!(
                    (y.tau_d[j] - pid).abs() < 1e-9 * (1.0 + pid.abs()),
                    "k {k} j {j}"
                );
                iq[j] += 1e-3 * q[j];
            }
        }
    }
}
