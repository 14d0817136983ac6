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
    /// Commands refused (bad protocol or leg value); the inverter went to its safe state.
    rejected: u64,
}

impl PlantRole {
    /// A role around `plant` with all inverters open.
    pub fn new(plant: Plant) -> Self {
        Self {
            plant,
            seq: 0,
            legs: [JointLegs::OPEN; 2],
            rejected: 0,
        }
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The switch states in force.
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

    /// Takes a switch command into force. A command with another protocol version or an
    /// invalid leg value is refused and the inverters go to their safe state (all open).
    pub fn command(&mut self, c: &SwitchCommand) {
        let decoded = (c.header.protocol == fjstack_contract::messages::PROTOCOL_VERSION)
            .then(|| {
                Some([
                    JointLegs::from_wire(c.legs[0])?,
                    JointLegs::from_wire(c.legs[1])?,
                ])
            })
            .flatten();
        match decoded {
            Some(l) => self.legs = l,
            None => {
                self.rejected += 1;
                self.legs = [JointLegs::OPEN; 2];
            }
        }
    }

    /// Opens every switch (the inverters' safe state) until the next valid command.
    pub fn open_all(&mut self) {
        self.legs = [JointLegs::OPEN; 2];
    }

    /// Integrates `dt` seconds in steps of at most `h_max` with the switch states in force.
    pub fn advance_by(&mut self, dt: f64, h_max: f64) {
        self.plant.advance_by(&self.legs, dt, h_max);
    }

    /// Integrates `dt` seconds in `n` RK4 steps with the switch states in force.
    pub fn advance(&mut self, dt: f64, n: u32) {
        self.plant.advance(&self.legs, dt, n);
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
