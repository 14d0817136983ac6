//! The position role: sensor sample in, torque setpoint out. Pure; every clock drives it.

use crate::{Circle, DeadbeatIsm, OuterInput, OuterOutput, RelayIsm};
use fjstack_contract::messages::{Header, RoleId, SensorSample, TorqueSetpoint};
use fjstack_contract::{Config, OuterLaw};

/// The outer law in the configured discrete form.
#[derive(Debug, Clone)]
pub enum OuterLoop {
    /// The paper's relay (MODEL.md 4.1).
    Relay(RelayIsm),
    /// Deadbeat discrete ISM (MODEL.md 13).
    Deadbeat(DeadbeatIsm),
}

impl OuterLoop {
    /// One sample.
    pub fn step(&mut self, x: &OuterInput) -> OuterOutput {
        match self {
            Self::Relay(l) => l.step(x),
            Self::Deadbeat(l) => l.step(x),
        }
    }
}

/// Trajectory plus outer law, as the position-loop process runs them.
#[derive(Debug, Clone)]
pub struct PositionRole {
    trajectory: Circle,
    law: OuterLoop,
    seq: u64,
}

impl PositionRole {
    /// The role for a checked configuration.
    pub fn new(config: &Config) -> Self {
        let ts = 1.0 / f64::from(config.rates.position);
        let law = match config.outer.law {
            OuterLaw::Relay => OuterLoop::Relay(RelayIsm::new(config.outer.clone(), ts)),
            OuterLaw::Deadbeat => OuterLoop::Deadbeat(DeadbeatIsm::new(config.outer.clone(), ts)),
        };
        Self {
            trajectory: Circle::new(config.trajectory.clone(), config.plant.link_length),
            law,
            seq: 0,
        }
    }

    /// The reference trajectory.
    pub fn trajectory(&self) -> &Circle {
        &self.trajectory
    }

    /// One period: the setpoint computed from `s`.
    pub fn step(&mut self, s: &SensorSample) -> TorqueSetpoint {
        let reference = self.trajectory.at(s.t);
        let y = self.law.step(&OuterInput {
            t: s.t,
            q: s.q,
            dq: s.dq,
            reference,
        });
        self.seq += 1;
        let input = s.header.as_sample();
        TorqueSetpoint {
            header: Header::new(RoleId::Position, self.seq, s.header.tick, input, input),
            sample_t: s.t,
            tau_d: y.tau_d,
            saturated: y.saturated.map(u8::from),
            _pad: [0; 6],
        }
    }
}
