//! The emulated servo drive: the plant's physics with a field-oriented current loop inside
//! (the `foc` crate: dq PI with decoupling and anti-windup, space-vector PWM with the voltage
//! hexagon as its limit), as a real drive in cyclic current mode is. It takes current
//! setpoints, closes its current loop once per switching period and modulates its inverters
//! at that rate; the stack runs no current loop. Pure: the process adapter decides when a
//! period runs and which setpoint is in force.
//!
//! Timing inside a period, as a drive with one period of computation delay does it: at the
//! period's start it samples the currents and the rotor angle, computes the duty cycles for
//! the next period, and modulates this period with those computed at the previous start.

use crate::role::sensor_sample;
use crate::Plant;
use fjstack_contract::frames::Dq;
use fjstack_contract::messages::{CurrentSetpoint, SensorSample, Validate};
use fjstack_contract::{Config, JointLegs};
use fjstack_foc::{FocCurrent, FocParams};

/// The emulated drive as the drive process (and the offline simulator) runs it.
#[derive(Debug, Clone)]
pub struct DriveRole {
    plant: Plant,
    foc: [FocCurrent; 2],
    /// Duty cycles modulated this period (per joint, legs a, b, c).
    duty: [[f64; 3]; 2],
    /// Current references in force (A).
    i_ref: [Dq; 2],
    /// The inverters are open: no setpoint yet is fine (the PI holds zero current), but a
    /// refused one or the safe state opens them until the next valid setpoint.
    open: bool,
    /// Electrical angle per link-side motor angle, P gamma.
    electrical: [f64; 2],
    ts: f64,
    substeps: u32,
    seq: u64,
    rejected: u64,
}

impl DriveRole {
    /// A drive around `plant` for `config`, at rest, its PWM at 50 % (zero voltage).
    pub fn new(config: &Config, plant: Plant) -> Self {
        let p = plant.dynamics().params().clone();
        let ts = 1.0 / f64::from(config.rates.switching);
        let foc = FocCurrent::new(&FocParams {
            resistance: p.resistance,
            inductance: p.inductance,
            flux_linkage: p.flux_linkage,
            u_pole: p.u0(),
            ts,
            bandwidth_hz: config.drive.current_bandwidth_hz,
            // It samples at the period's start and modulates the next period.
            delay_periods: 1.0,
        });
        Self {
            plant,
            foc: [foc.clone(), foc],
            duty: [[0.5; 3]; 2],
            i_ref: [Dq::default(); 2],
            open: false,
            electrical: [0, 1].map(|j| p.pole_pairs * p.gear_ratio[j]),
            ts,
            substeps: config.sim.rk4_substeps,
            seq: 0,
            rejected: 0,
        }
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Setpoints refused so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The sensor sample at base tick `tick`, trajectory time `t` (s).
    pub fn sample(&mut self, tick: u64, t: f64) -> SensorSample {
        self.seq += 1;
        sensor_sample(&self.plant, self.seq, tick, t)
    }

    /// Takes a current setpoint into force. A refused one (another protocol, a non-finite
    /// value) opens the inverters until the next valid one: a drive's fault reaction.
    pub fn setpoint(&mut self, c: &CurrentSetpoint) {
        if c.check().is_err() {
            self.rejected += 1;
            self.open_all();
            return;
        }
        self.i_ref = [0, 1].map(|j| Dq {
            d: c.i_d_ref[j],
            q: c.i_q_ref[j],
        });
        self.open = false;
    }

    /// Opens every switch (the safe state) until the next valid setpoint; the current PIs
    /// start again from rest.
    pub fn open_all(&mut self) {
        if !self.open {
            self.open = true;
            self.foc.iter_mut().for_each(FocCurrent::reset);
            self.duty = [[0.5; 3]; 2];
        }
    }

    /// One switching period: the current loop's step at the period's start, then the
    /// integration of the period with the duty cycles in force.
    pub fn period(&mut self) {
        if self.open {
            self.plant
                .advance(&[JointLegs::OPEN; 2], self.ts, self.substeps);
            return;
        }
        let x = *self.plant.state();
        let next = [0, 1].map(|j| {
            let i = Dq {
                d: x.i_d[j],
                q: x.i_q[j],
            };
            let (w, th) = (
                self.electrical[j] * x.dtheta[j],
                self.electrical[j] * x.theta[j],
            );
            self.foc[j].step(i, self.i_ref[j], w, th).duty
        });
        self.plant.advance_pwm(&self.duty, self.ts, self.substeps);
        self.duty = next;
    }
}
