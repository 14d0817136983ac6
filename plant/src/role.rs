//! The plant role: samples the sensors with a header, and applies switch commands.

use crate::Plant;
use fjstack_contract::messages::{Header, RoleId, SampleRef, SensorSample, SwitchCommand};
use fjstack_contract::JointLegs;

/// The plant as the plant process runs it.
#[derive(Debug, Clone)]
pub struct PlantRole {
    plant: Plant,
    seq: u64,
    /// Switch states in force (held until the next valid command).
    legs: [JointLegs; 2],
    /// Duty cycles in force instead, with the time into the PWM period (s).
    pwm: Option<([[f64; 3]; 2], f64)>,
    /// Switching period (s): the PWM period.
    ts: f64,
    /// Commands refused (bad protocol or leg value); the inverter went to its safe state.
    rejected: u64,
}

impl PlantRole {
    /// A role around `plant` with all inverters open, switching at period `ts` (s).
    pub fn new(plant: Plant, ts: f64) -> Self {
        Self {
            plant,
            seq: 0,
            legs: [JointLegs::OPEN; 2],
            pwm: None,
            ts,
            rejected: 0,
        }
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The switch states in force (all open while duty cycles are).
    pub fn legs(&self) -> &[JointLegs; 2] {
        &self.legs
    }

    /// Commands refused so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The sensor sample at base tick `tick`, trajectory time `t` (s).
    pub fn sample(&mut self, tick: u64, t: f64) -> SensorSample {
        self.seq += 1;
        sensor_sample(&self.plant, self.seq, tick, t)
    }

    /// Takes a switch command into force: its switch states, or its duty cycles from a new
    /// PWM period on. A refused command (another protocol version, a leg, duty or modulation
    /// out of range) opens every switch: the inverters' safe state.
    pub fn command(&mut self, c: &SwitchCommand) {
        use fjstack_contract::messages::{modulation, Validate};
        let legs = [
            JointLegs::from_wire(c.legs[0]),
            JointLegs::from_wire(c.legs[1]),
        ];
        match (c.check(), c.modulation, legs) {
            (Ok(()), modulation::PWM, _) => {
                self.pwm = Some((c.duty, 0.0));
                self.legs = [JointLegs::OPEN; 2];
            }
            (Ok(()), _, [Some(a), Some(b)]) => {
                self.pwm = None;
                self.legs = [a, b];
            }
            _ => {
                self.rejected += 1;
                self.open_all();
            }
        }
    }

    /// Opens every switch (the inverters' safe state) until the next valid command.
    pub fn open_all(&mut self) {
        self.legs = [JointLegs::OPEN; 2];
        self.pwm = None;
    }

    /// Integrates `dt` seconds in steps of at most `h_max` with what is in force.
    pub fn advance_by(&mut self, dt: f64, h_max: f64) {
        match self.pwm {
            None => self.plant.advance_by(&self.legs, dt, h_max),
            Some(_) => self.advance_pwm(dt, (self.ts / h_max).ceil() as u32),
        }
    }

    /// Integrates `dt` seconds in `n` RK4 steps (per PWM period) with what is in force.
    pub fn advance(&mut self, dt: f64, n: u32) {
        match self.pwm {
            None => self.plant.advance(&self.legs, dt, n),
            Some(_) => self.advance_pwm(dt, n),
        }
    }

    /// `dt` seconds of PWM from the phase it is at, period after period.
    fn advance_pwm(&mut self, mut dt: f64, n: u32) {
        let Some((duty, mut phase)) = self.pwm else {
            return;
        };
        while dt > self.ts * 1e-9 {
            let step = dt.min(self.ts - phase);
            self.plant.advance_pwm_span(
                &duty,
                self.ts,
                phase / self.ts,
                (phase + step) / self.ts,
                n,
            );
            phase += step;
            dt -= step;
            if phase >= self.ts * (1.0 - 1e-9) {
                phase = 0.0;
            }
        }
        self.pwm = Some((duty, phase));
    }
}

/// What ideal sensors read of `plant`, as sample `seq` at base tick `tick`, trajectory time
/// `t` (s).
pub fn sensor_sample(plant: &Plant, seq: u64, tick: u64, t: f64) -> SensorSample {
    let r = plant.sense();
    let me = SampleRef { tick, stamp_ns: 0 };
    let x = r.state;
    SensorSample {
        header: Header::new(RoleId::Plant, seq, tick, me, me),
        t,
        q: x.q,
        dq: x.dq,
        theta: x.theta,
        dtheta: x.dtheta,
        tau: r.tau,
        dtau: r.dtau,
        ddtau: r.ddtau,
        i_d: x.i_d,
        i_q: x.i_q,
        theta_e: r.theta_e,
    }
}
