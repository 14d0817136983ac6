//! A simulated two-axis CiA 402 drive in cyclic synchronous torque mode, with the emulated
//! flexible-joint robot behind it: the stand-in for the EtherCAT or CANopen master and the
//! hardware. Its current loop is the emulated drive's (field-oriented PI + SVPWM); what it
//! reports is quantised as encoders quantise: 24-bit motor encoders, 26-bit link encoders.
//! Each axis has a holding brake that is engaged unless operation is enabled (as a drive's
//! brake control does): until then the robot stands still where it is.

use crate::cia402::{RxPdo, Scaling, State, TxPdo, MODE_CST};
use fjstack_contract::messages::{CurrentSetpoint, Header, RoleId, SampleRef};
use fjstack_contract::trajectory::Circle;
use fjstack_contract::Config;
use fjstack_plant::{DriveRole, Plant};

/// Longest stretch of emulated time run in one exchange (ns), as the emulated drive has it.
const MAX_CATCH_UP_NS: u64 = 250_000_000;

/// The simulated drive.
pub struct SimDevice {
    drive: DriveRole,
    state: [State; 2],
    scaling: Scaling,
    /// Motor torque constant kt (Nm/A), motor side.
    kt: f64,
    ts_ns: u64,
    /// CLOCK_MONOTONIC the emulation is at (ns); 0 until the first exchange.
    at_ns: u64,
}

impl SimDevice {
    /// A drive for the robot of `config`, the arm at rest on the trajectory's start.
    pub fn new(config: &Config) -> Self {
        let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
        let plant = Plant::new(config.plant.clone(), circle.at(0.0).q);
        let kt = config.plant.kt();
        let rated_current_a = 5.0;
        Self {
            drive: DriveRole::new(config, plant),
            state: [State::SwitchOnDisabled; 2],
            scaling: Scaling {
                rated_torque_mnm: (kt * rated_current_a * 1e3).round() as u32,
                rated_current_ma: (rated_current_a * 1e3) as u32,
                motor_increments: 1 << 24,
                link_increments: 1 << 26,
                gear_ratio: config.plant.gear_ratio[0],
            },
            kt,
            ts_ns: 1_000_000_000 / u64::from(config.rates.switching),
            at_ns: 0,
        }
    }

    /// The scaling objects (the same on both axes).
    pub fn scaling(&self) -> Scaling {
        self.scaling
    }

    /// One bus cycle at CLOCK_MONOTONIC `now_ns`: takes the outputs, runs the drive up to
    /// now, returns the inputs.
    pub fn exchange(&mut self, now_ns: u64, rx: &[RxPdo; 2]) -> [TxPdo; 2] {
        for j in 0..2 {
            self.state[j] = self.state[j].after(rx[j].controlword);
        }
        let enabled =
            (0..2).all(|j| self.state[j] == State::OperationEnabled && rx[j].mode == MODE_CST);
        if enabled {
            let amps =
                |t: i16| f64::from(t) * f64::from(self.scaling.rated_torque_mnm) * 1e-6 / self.kt;
            let me = SampleRef::default();
            self.drive.setpoint(&CurrentSetpoint {
                header: Header::new(RoleId::Torque, 0, 0, me, me),
                i_q_ref: [amps(rx[0].target_torque), amps(rx[1].target_torque)],
                i_d_ref: [0.0; 2],
                tau_d_in: [0.0; 2],
                tau_ref: [0.0; 2],
            });
        } else {
            self.drive.open_all();
        }
        // Braked (never enabled yet): the emulation does not move.
        if !enabled && self.at_ns == 0 {
            return self.actual();
        }
        if self.at_ns == 0 || now_ns > self.at_ns + MAX_CATCH_UP_NS {
            self.at_ns = now_ns;
        }
        while self.at_ns + self.ts_ns <= now_ns {
            self.drive.period();
            self.at_ns += self.ts_ns;
        }
        self.actual()
    }

    /// The actual values of both axes now.
    fn actual(&self) -> [TxPdo; 2] {
        let x = *self.drive.plant().state();
        let s = &self.scaling;
        let motor =
            |rad: f64| rad * s.gear_ratio / std::f64::consts::TAU * f64::from(s.motor_increments);
        let per_mille = |v: f64| (v * 1000.0).round().clamp(-32768.0, 32767.0) as i16;
        [0, 1].map(|j| TxPdo {
            statusword: self.state[j].statusword(),
            position: motor(x.theta[j]).round() as i32,
            velocity: motor(x.dtheta[j]).round() as i32,
            torque: per_mille(self.kt * x.i_q[j] * 1e3 / f64::from(s.rated_torque_mnm)),
            current: per_mille(x.i_q[j] * 1e3 / f64::from(s.rated_current_ma)),
            link_position: (x.q[j] / std::f64::consts::TAU * f64::from(s.link_increments)).round()
                as i32,
        })
    }
}
