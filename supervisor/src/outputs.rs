//! The supervisor's view of the roles' outputs: a subscriber on each data service, drained at
//! every monitor poll. A new valid sample is the role's progress; the contract makes every
//! role publish one, so built-in and swapped-in roles are watched alike.

use fjstack_contract::messages::{
    services, CurrentSetpoint, Reject, SensorSample, SwitchCommand, TorqueSetpoint, Validate,
    WithHeader,
};
use fjstack_runtime::ports::{self, PortError, Stack, Sub};

/// The data services, by index into [`Outputs::views`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Service {
    /// `sensors` (the plant).
    Sensors = 0,
    /// `torque-setpoint` (the position loop).
    TorqueSetpoint = 1,
    /// `current-setpoint` (the torque loop with SPA or SME).
    CurrentSetpoint = 2,
    /// `switch-command` (the current loop, or the torque loop with the ERF).
    SwitchCommand = 3,
}

impl Service {
    /// Its service name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sensors => services::SENSORS,
            Self::TorqueSetpoint => services::TORQUE_SETPOINT,
            Self::CurrentSetpoint => services::CURRENT_SETPOINT,
            Self::SwitchCommand => services::SWITCH_COMMAND,
        }
    }
}

/// What the supervisor has seen on one service.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct View {
    /// Valid samples seen.
    pub valid: u64,
    /// Sequence number of the newest valid sample.
    pub seq: u64,
    /// Base tick of the newest valid sample.
    pub tick: u64,
    /// CLOCK_MONOTONIC publish stamp of the newest valid sample (ns; 0 in lockstep).
    pub stamp_ns: u64,
    /// Trajectory time of the newest valid sensor sample (s; sensors only).
    pub t_s: f64,
    /// Invalid samples seen since the newest valid one.
    pub invalid_since: u64,
    /// Why the newest invalid sample was refused.
    pub reject: Option<Reject>,
}

impl View {
    fn take<T: Validate + WithHeader>(&mut self, s: &T) -> bool {
        match s.check() {
            Ok(()) => {
                let new = self.valid == 0 || s.header().seq != self.seq;
                self.valid += 1;
                self.seq = s.header().seq;
                self.tick = s.header().tick;
                self.stamp_ns = s.header().stamp_ns;
                self.invalid_since = 0;
                new
            }
            Err(why) => {
                self.invalid_since += 1;
                self.reject = Some(why);
                false
            }
        }
    }
}

/// Subscribers on the data services.
pub struct Outputs {
    sensors: Sub<SensorSample>,
    torque: Sub<TorqueSetpoint>,
    current: Sub<CurrentSetpoint>,
    switch: Sub<SwitchCommand>,
    /// By [`Service`].
    pub views: [View; 4],
}

impl Outputs {
    /// Subscribes to every data service of `stack` (before the roles start, so that the
    /// publishers connect to these subscribers at start-up, not mid-run).
    pub fn open(stack: &Stack) -> Result<Self, PortError> {
        Ok(Self {
            sensors: stack.subscriber(services::SENSORS)?,
            torque: stack.subscriber(services::TORQUE_SETPOINT)?,
            current: stack.subscriber(services::CURRENT_SETPOINT)?,
            switch: stack.subscriber(services::SWITCH_COMMAND)?,
            views: [View::default(); 4],
        })
    }

    /// Drains every service; returns, by [`Service`], whether a new valid sample came.
    pub fn poll(&mut self) -> Result<[bool; 4], PortError> {
        let mut fresh = [false; 4];
        let [vs, vt, vc, vw] = &mut self.views;
        ports::drain(&self.sensors, |s| {
            if vs.take(s) {
                vs.t_s = s.t;
                fresh[0] = true;
            }
        })?;
        ports::drain(&self.torque, |s| fresh[1] |= vt.take(s))?;
        ports::drain(&self.current, |s| fresh[2] |= vc.take(s))?;
        ports::drain(&self.switch, |s| fresh[3] |= vw.take(s))?;
        Ok(fresh)
    }

    /// The view of `s`.
    pub fn view(&self, s: Service) -> &View {
        &self.views[s as usize]
    }
}
