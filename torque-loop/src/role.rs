//! The torque role: sensor sample and torque setpoint in; a current setpoint (SPA, SME) or,
//! for the ERF, a switch command out.

use crate::{Erf, SetpointTracker, Shaped, ShapingFilter, Sme, Spa, TorqueMeasurement};
use fjstack_contract::messages::{
    CurrentSetpoint, Header, RoleId, SensorSample, SwitchCommand, TorqueSetpoint,
};
use fjstack_contract::{Config, Controller};

/// What the torque role publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TorqueOutput {
    /// To the current loop (SPA, SME).
    Current(CurrentSetpoint),
    /// Straight to the inverters (ERF).
    Switch(SwitchCommand),
}

#[derive(Debug, Clone)]
enum Law {
    Spa(Spa),
    Erf(Erf, [ShapingFilter; 2]),
    Sme([Sme; 2], [ShapingFilter; 2]),
}

/// One of the three torque laws with its setpoint tracking and shaping.
#[derive(Debug, Clone)]
pub struct TorqueRole {
    law: Law,
    tracker: SetpointTracker,
    started: bool,
    seq: u64,
}

impl TorqueRole {
    /// The role for `controller` under a checked configuration.
    pub fn new(config: &Config, controller: Controller) -> Self {
        let plant = &config.plant;
        let kt = [plant.torque_per_amp(0), plant.torque_per_amp(1)];
        let law = match controller {
            Controller::Spa => Law::Spa(Spa::new(config.spa.clone(), kt)),
            Controller::Erf => {
                let ts = 1.0 / f64::from(config.rates.switching);
                let w = config.erf.shaping.omega;
                Law::Erf(
                    Erf::new(config.erf.clone()),
                    [0, 1].map(|_| ShapingFilter::new(w, ts)),
                )
            }
            Controller::Sme => {
                let ts = 1.0 / f64::from(config.rates.torque);
                let n = config.sme.nominal(plant);
                let w = config.sme.shaping.omega;
                Law::Sme(
                    [0, 1].map(|j| Sme::new(&config.sme, &n, j, kt[j], ts)),
                    [0, 1].map(|_| ShapingFilter::new(w, ts)),
                )
            }
        };
        let horizon = config.setpoint.horizon_periods / f64::from(config.rates.position);
        Self {
            law,
            tracker: SetpointTracker::new(
                config.setpoint.extrapolate,
                horizon,
                1.0 / f64::from(config.rates.position),
                config.outer.tau_max,
            ),
            started: false,
            seq: 0,
        }
    }

    /// One period of the torque loop. Until the first setpoint arrives tau_d is taken as 0.
    pub fn step(&mut self, s: &SensorSample, sp: Option<&TorqueSetpoint>) -> TorqueOutput {
        if let Some(sp) = sp {
            self.tracker.observe(sp.header.seq, sp.sample_t, sp.tau_d);
        }
        let tau_d = self.tracker.value_at(s.t).unwrap_or([0.0; 2]);
        let tau_d_in = self.tracker.received().unwrap_or([0.0; 2]);
        if sp.is_some() && !self.started {
            self.started = true;
            if let Law::Erf(_, f) | Law::Sme(_, f) = &mut self.law {
                f[0].reset(tau_d[0]);
                f[1].reset(tau_d[1]);
            }
        }
        let m = [0, 1].map(|j| TorqueMeasurement {
            tau: s.tau[j],
            dtau: s.dtau[j],
            ddtau: s.ddtau[j],
        });
        self.seq += 1;
        let input = s.header.as_sample();
        let origin = sp.map_or(input, |x| x.header.origin);
        let header = Header::new(RoleId::Torque, self.seq, s.header.tick, input, origin);
        match &mut self.law {
            Law::Spa(spa) => TorqueOutput::Current(CurrentSetpoint {
                header,
                i_q_ref: [0, 1].map(|j| spa.step(j, tau_d[j], m[j].dtau)),
                i_d_ref: [0.0; 2],
                tau_d_in,
                tau_ref: tau_d,
            }),
            Law::Erf(erf, f) => {
                let r: [Shaped; 2] = [f[0].step(tau_d[0]), f[1].step(tau_d[1])];
                let legs = [0, 1].map(|j| erf.step(&m[j], s.i_d[j], s.theta_e[j], &r[j]).to_wire());
                TorqueOutput::Switch(SwitchCommand {
                    header,
                    legs,
                    modulation: fjstack_contract::messages::modulation::LEGS,
                    _pad: 0,
                    tau_d_in,
                    tau_ref: r.map(|x| x.r),
                    i_q_ref: [0.0; 2],
                    duty: [[0.0; 3]; 2],
                })
            }
            Law::Sme(sme, f) => {
                let r: [Shaped; 2] = [f[0].step(tau_d[0]), f[1].step(tau_d[1])];
                let y = [sme[0].step(&m[0], &r[0]), sme[1].step(&m[1], &r[1])];
                TorqueOutput::Current(CurrentSetpoint {
                    header,
                    i_q_ref: y.map(|y| y.i_q_ref),
                    i_d_ref: [0.0; 2],
                    tau_d_in,
                    tau_ref: r.map(|x| x.r),
                })
            }
        }
    }
}
