//! The classical current role: sensor sample and current setpoint in, duty cycles out. The
//! paper's section 4 allows a classical current controller with conventional PWM in place of
//! the sliding-mode one: this is it, the `foc` crate's dq PI with decoupling and anti-windup and
//! its space-vector PWM, sending duty cycles (`modulation::PWM`) that the plant modulates at
//! the switching rate. Its command acts from its publication on, so no computation delay is
//! compensated (`delay_periods` 0).

use crate::CurrentLaw;
use fjstack_contract::frames::Dq;
use fjstack_contract::messages::{modulation, CurrentSetpoint, SensorSample, SwitchCommand};
use fjstack_contract::Config;
use fjstack_foc::{FocCurrent, FocParams};

/// Bandwidth of the current PI (Hz): a twentieth of the default 20-kHz switching rate, the
/// `foc` crate's tuning (2.3 % overshoot with one period of delay, none without).
pub const BANDWIDTH_HZ: f64 = 1000.0;

/// The field-oriented current law for both joints, as `current-loop-foc` runs it.
#[derive(Debug, Clone)]
pub struct FocRole {
    foc: [FocCurrent; 2],
    /// Electrical angle per link-side motor angle, P gamma.
    electrical: [f64; 2],
    seq: u64,
}

impl CurrentLaw for FocRole {
    fn new(config: &Config) -> Self {
        let p = &config.plant;
        let foc = FocCurrent::new(&FocParams {
            resistance: p.resistance,
            inductance: p.inductance,
            flux_linkage: p.flux_linkage,
            u_pole: p.u0(),
            ts: 1.0 / f64::from(config.rates.switching),
            bandwidth_hz: BANDWIDTH_HZ.min(f64::from(config.rates.switching) / 20.0),
            delay_periods: 0.0,
        });
        Self {
            foc: [foc.clone(), foc],
            electrical: [0, 1].map(|j| p.pole_pairs * p.gear_ratio[j]),
            seq: 0,
        }
    }

    /// One switching period. Until the first setpoint arrives the references are zero.
    fn step(&mut self, s: &SensorSample, sp: Option<&CurrentSetpoint>) -> SwitchCommand {
        let (i_q_ref, i_d_ref) = sp.map_or(([0.0; 2], [0.0; 2]), |c| (c.i_q_ref, c.i_d_ref));
        let duty = [0, 1].map(|j| {
            let i = Dq {
                d: s.i_d[j],
                q: s.i_q[j],
            };
            let r = Dq {
                d: i_d_ref[j],
                q: i_q_ref[j],
            };
            let omega_e = self.electrical[j] * s.dtheta[j];
            self.foc[j].step(i, r, omega_e, s.theta_e[j]).duty
        });
        self.seq += 1;
        SwitchCommand {
            header: crate::command_header(self.seq, s, sp),
            legs: [[0; 3]; 2],
            modulation: modulation::PWM,
            _pad: 0,
            tau_d_in: sp.map_or([0.0; 2], |c| c.tau_d_in),
            tau_ref: sp.map_or([0.0; 2], |c| c.tau_ref),
            i_q_ref,
            duty,
        }
    }

    fn stateful() -> bool {
        true
    }
}
