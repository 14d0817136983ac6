//! The current role: sensor sample and current setpoint in, switch command out.

use crate::SlidingModeCurrent;
use fjstack_contract::frames::Dq;
use fjstack_contract::messages::{CurrentSetpoint, SensorSample, SwitchCommand};

/// The sliding-mode current law for both joints, as the current-loop process runs it.
#[derive(Debug, Clone, Default)]
pub struct CurrentRole {
    law: SlidingModeCurrent,
    seq: u64,
}

impl CurrentRole {
    /// A role that has sent nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// One switching period. Until the first setpoint arrives the references are zero.
    pub fn step(&mut self, s: &SensorSample, sp: Option<&CurrentSetpoint>) -> SwitchCommand {
        let (i_q_ref, i_d_ref) = sp.map_or(([0.0; 2], [0.0; 2]), |c| (c.i_q_ref, c.i_d_ref));
        let mut legs = [[0i8; 3]; 2];
        for j in 0..2 {
            let i = Dq {
                d: s.i_d[j],
                q: s.i_q[j],
            };
            let r = Dq {
                d: i_d_ref[j],
                q: i_q_ref[j],
            };
            legs[j] = self.law.step(i, s.theta_e[j], r).to_wire();
        }
        self.seq += 1;
        SwitchCommand {
            header: crate::command_header(self.seq, s, sp),
            legs,
            modulation: fjstack_contract::messages::modulation::LEGS,
            _pad: 0,
            tau_d_in: sp.map_or([0.0; 2], |c| c.tau_d_in),
            tau_ref: sp.map_or([0.0; 2], |c| c.tau_ref),
            i_q_ref,
            duty: [[0.0; 3]; 2],
        }
    }
}
