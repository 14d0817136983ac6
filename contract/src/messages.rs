//! The fixed-size samples the roles exchange (DESIGN.md section 3).
//!
//! Every payload is `#[repr(C)]`, `Copy` and starts with a [`Header`]. Units are SI and
//! link side unless a field says otherwise; arrays are per joint `[j1, j2]`.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Version of the payload layouts below; a consumer ignores any other.
pub const PROTOCOL_VERSION: u32 = 3;

/// Which role produced a payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum RoleId {
    /// The emulated robot, motors and inverters.
    Plant = 1,
    /// Outer link-position loop.
    Position = 2,
    /// Joint-torque loop.
    Torque = 3,
    /// Motor-current loop.
    Current = 4,
    /// The supervisor.
    Supervisor = 5,
}

/// A reference to the sensor sample an output was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::SampleRef.v1")]
pub struct SampleRef {
    /// Base tick of the sample (simulated clocks) or 0.
    pub tick: u64,
    /// CLOCK_MONOTONIC at the sample's publish (ns), 0 in simulated time.
    pub stamp_ns: u64,
}

/// Common header of every payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::Header.v1")]
pub struct Header {
    /// [`PROTOCOL_VERSION`] of the producer.
    pub protocol: u32,
    /// [`RoleId`] of the producer, as u32.
    pub role: u32,
    /// Per-producer sequence number, from 1.
    pub seq: u64,
    /// Base tick this output was computed at (simulated clocks).
    pub tick: u64,
    /// CLOCK_MONOTONIC at publish (ns); 0 in simulated time.
    pub stamp_ns: u64,
    /// The sensor sample the producer read.
    pub input: SampleRef,
    /// The sensor sample at the head of the chain: the one the position loop used for the
    /// torque setpoint behind this output (equal to `input` for the position loop).
    pub origin: SampleRef,
}

impl Header {
    /// A header for `role`'s `seq`-th output at `tick`, computed from `input` with chain
    /// origin `origin`.
    pub fn new(role: RoleId, seq: u64, tick: u64, input: SampleRef, origin: SampleRef) -> Self {
        Self {
            protocol: PROTOCOL_VERSION,
            role: role as u32,
            seq,
            tick,
            stamp_ns: 0,
            input,
            origin,
        }
    }

    /// This header's sample reference (for payloads that are samples themselves).
    pub fn as_sample(&self) -> SampleRef {
        SampleRef {
            tick: self.tick,
            stamp_ns: self.stamp_ns,
        }
    }
}

/// What the plant's sensors read at one sample (MODEL.md 2.5).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::SensorSample.v1")]
pub struct SensorSample {
    /// Common header; `input` and `origin` point at the sample itself.
    pub header: Header,
    /// Trajectory time of the sample (s).
    pub t: f64,
    /// Link angle q (rad).
    pub q: [f64; 2],
    /// Link rate q' (rad/s).
    pub dq: [f64; 2],
    /// Link-side motor angle theta (rad).
    pub theta: [f64; 2],
    /// Link-side motor rate theta' (rad/s).
    pub dtheta: [f64; 2],
    /// Joint torque tau = k (theta - q) (Nm).
    pub tau: [f64; 2],
    /// tau' (Nm/s).
    pub dtau: [f64; 2],
    /// tau'' (Nm/s2).
    pub ddtau: [f64; 2],
    /// d-axis stator current (A).
    pub i_d: [f64; 2],
    /// q-axis stator current (A).
    pub i_q: [f64; 2],
    /// Electrical rotor angle theta_e = P gamma theta (rad).
    pub theta_e: [f64; 2],
}

/// The outer loop's joint-torque command.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::TorqueSetpoint.v1")]
pub struct TorqueSetpoint {
    /// Common header.
    pub header: Header,
    /// Trajectory time of the sensor sample this was computed from (s).
    pub sample_t: f64,
    /// Joint-torque command tau_d (Nm).
    pub tau_d: [f64; 2],
    /// 1 where tau_d is at its limit.
    pub saturated: [u8; 2],
    /// Explicit padding, zero.
    pub _pad: [u8; 6],
}

/// The torque loop's command to the current loop (SPA, SME).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::CurrentSetpoint.v1")]
pub struct CurrentSetpoint {
    /// Common header.
    pub header: Header,
    /// q-axis current reference i_q* (A).
    pub i_q_ref: [f64; 2],
    /// d-axis current reference i_d* (A).
    pub i_d_ref: [f64; 2],
    /// Diagnostic: tau_d as the torque loop received it (Nm).
    pub tau_d_in: [f64; 2],
    /// Diagnostic: the shaped torque reference the law tracked (Nm).
    pub tau_ref: [f64; 2],
}

/// What a switch command tells the inverters: switch states held until the next command,
/// or duty cycles modulated until the next command (centre-aligned PWM at the switching
/// rate, a period starting when the command acts).
pub mod modulation {
    /// `legs` is in force.
    pub const LEGS: u8 = 0;
    /// `duty` is in force: each leg's upper switch is closed for that fraction of every
    /// switching period, centred on the period, and the lower one the rest of it.
    pub const PWM: u8 = 1;
}

/// Switch states or duty cycles for both inverters, in force until the next command.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::SwitchCommand.v2")]
pub struct SwitchCommand {
    /// Common header.
    pub header: Header,
    /// Per joint, legs [a, b, c]: +1 upper switch on, -1 lower switch on, 0 open (with
    /// [`modulation::LEGS`]).
    pub legs: [[i8; 3]; 2],
    /// [`modulation::LEGS`] or [`modulation::PWM`].
    pub modulation: u8,
    /// Explicit padding, zero.
    pub _pad: u8,
    /// Diagnostic: tau_d as the innermost law's chain received it (Nm).
    pub tau_d_in: [f64; 2],
    /// Diagnostic: the torque reference the chain tracked (Nm).
    pub tau_ref: [f64; 2],
    /// Diagnostic: the q-current reference the current loop tracked (A); 0 for the ERF.
    pub i_q_ref: [f64; 2],
    /// Per joint, legs [a, b, c]: the fraction of a switching period the upper switch is
    /// closed, 0..1 (with [`modulation::PWM`]; zero otherwise).
    pub duty: [[f64; 3]; 2],
}

/// What the supervisor tells the roles (on the wire as u32: an enum read from shared
/// memory written by another process must not be trusted to hold a valid discriminant).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlCommand {
    /// Run the trajectory from the epoch on.
    Run = 1,
    /// Finish the current cycle, publish final statistics and exit.
    Stop = 2,
    /// Plant: open every inverter switch and keep them open; others: stop.
    SafeState = 3,
}

impl ControlCommand {
    /// Decodes the wire value.
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Run),
            2 => Some(Self::Stop),
            3 => Some(Self::SafeState),
            _ => None,
        }
    }
}

/// The supervisor's control sample.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::Control.v1")]
pub struct Control {
    /// Common header.
    pub header: Header,
    /// The command in force, a [`ControlCommand`] as u32.
    pub command: u32,
    /// Explicit padding, zero.
    pub _pad: u32,
    /// Trajectory time zero on CLOCK_MONOTONIC (ns); real-time clock only.
    pub epoch_ns: u64,
    /// Trajectory time to run (s).
    pub duration_s: f64,
}

/// Percentile summary of one latency histogram (ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::HistSummary.v1")]
pub struct HistSummary {
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest value.
    pub max: u64,
    /// Number of values.
    pub count: u64,
}

/// Slots of [`RoleStats::hists`].
pub mod hist {
    /// Actual wake - scheduled deadline.
    pub const WAKE_LATENESS: usize = 0;
    /// Publish of the output - wake.
    pub const COMPUTE: usize = 1;
    /// Wake - previous wake.
    pub const PERIOD: usize = 2;
    /// Sensor sample taken - its publish stamp (the plant: unused).
    pub const HOP_SENSORS: usize = 3;
    /// Upstream output taken - its publish stamp (torque setpoint, current setpoint, or at the
    /// plant the switch command).
    pub const HOP_UPSTREAM: usize = 4;
    /// Plant: actuation - stamp of the sample the position loop used behind the command.
    pub const CASCADE_POSITION: usize = 5;
    /// Plant: actuation - stamp of the sample the innermost loop used.
    pub const CASCADE_INNER: usize = 6;
    /// Number of slots.
    pub const COUNT: usize = 7;
}

/// A role's statistics, sent periodically and once at the end.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fjstack::RoleStats.v2")]
pub struct RoleStats {
    /// Common header.
    pub header: Header,
    /// Cycles run.
    pub cycles: u64,
    /// Deadlines skipped because the cycle ran past them (real-time clock).
    pub skipped: u64,
    /// Cycles whose output was published after the next deadline.
    pub deadline_misses: u64,
    /// Inputs refused (wrong protocol, non-finite or out-of-range values).
    pub rejected_inputs: u64,
    /// CPU time the process used (ns).
    pub cpu_ns: u64,
    /// Plant only: inverter watchdog trips.
    pub watchdog_trips: u64,
    /// CLOCK_MONOTONIC when a fault injected into this role (`--fault`) took effect (ns); 0
    /// if none did.
    pub fault_ns: u64,
    /// Plant only: CLOCK_MONOTONIC when it opened every switch on the supervisor's
    /// safe-state command (ns); 0 if it was not told to.
    pub safe_state_ns: u64,
    /// 1 in the final sample of a role.
    pub last: u32,
    /// Why the role ended, an [`EndReason`] as u32 (0 while it runs).
    pub end: u32,
    /// Latency histograms (ns), by the slots of [`hist`]; empty slots have count 0.
    pub hists: [HistSummary; hist::COUNT],
}

impl RoleStats {
    /// The first statistics of `role`: all counters zero.
    pub fn new(role: RoleId) -> Self {
        Self {
            header: Header::new(role, 0, 0, SampleRef::default(), SampleRef::default()),
            cycles: 0,
            skipped: 0,
            deadline_misses: 0,
            rejected_inputs: 0,
            cpu_ns: 0,
            watchdog_trips: 0,
            fault_ns: 0,
            safe_state_ns: 0,
            last: 0,
            end: EndReason::Running as u32,
            hists: Default::default(),
        }
    }
}

/// Why a role ended, in its final [`RoleStats`] (on the wire as u32).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EndReason {
    /// Still running (every sample but the final one).
    Running = 0,
    /// Plant: ran the whole duration. Loops: stopped on the supervisor's command.
    Finished = 1,
    /// Plant: the run left the divergence limit and ended early.
    Diverged = 2,
    /// Plant: stopped on the supervisor's command before the end of the run.
    Stopped = 3,
    /// Told to go to the safe state (the plant opened every switch).
    SafeState = 4,
    /// Left mid-run on an injected `exit` fault.
    InjectedExit = 5,
    /// No control sample from the supervisor for `supervision.supervisor-timeout-ms`: it is
    /// gone or frozen, and the role went to its safe state on its own.
    SupervisorLost = 6,
}

impl EndReason {
    /// Decodes the wire value.
    pub fn from_wire(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Running,
            1 => Self::Finished,
            2 => Self::Diverged,
            3 => Self::Stopped,
            4 => Self::SafeState,
            5 => Self::InjectedExit,
            6 => Self::SupervisorLost,
            _ => return None,
        })
    }
}

/// Exit codes of a role process (sysexits.h where one fits); the supervisor names the cause
/// from them.
pub mod exit {
    /// The role ended normally (also after an injected `exit` fault).
    pub const OK: u8 = 0;
    /// Any other failure (the role prints why on stderr).
    pub const FAILURE: u8 = 1;
    /// The role refused its inputs (in lockstep a refused sensor sample ends it): EX_DATAERR.
    pub const REFUSED_INPUT: u8 = 65;
    /// The supervisor stopped sending control samples: EX_UNAVAILABLE.
    pub const SUPERVISOR_LOST: u8 = 69;
    /// The configuration or the command line was refused: EX_CONFIG.
    pub const CONFIG: u8 = 78;
}

/// Service names of a stack: `fjstack/<stack-id>/<service>`.
pub mod services {
    /// Sensor samples from the plant.
    pub const SENSORS: &str = "sensors";
    /// Torque setpoints from the position loop.
    pub const TORQUE_SETPOINT: &str = "torque-setpoint";
    /// Current setpoints from the torque loop (SPA, SME).
    pub const CURRENT_SETPOINT: &str = "current-setpoint";
    /// Switch commands to the plant.
    pub const SWITCH_COMMAND: &str = "switch-command";
    /// Supervisor control.
    pub const CONTROL: &str = "control";
    /// Lockstep: the plant wakes a role that is due (event service per role).
    pub const TICK: &str = "tick";
    /// Lockstep: a role tells the plant it has published for the current tick (event).
    pub const DONE: &str = "done";
    /// Role statistics (one service per role).
    pub const STATS: &str = "stats";

    /// iceoryx2 resource prefix of a stack's files: `fjstack_<stack-id>_`.
    pub const RESOURCE_PREFIX: &str = "fjstack_";

    // Publish-subscribe service settings: every participant opens a service with these, so
    // a bridge written against iceoryx2's C or C++ API must use the same.
    /// Samples a late subscriber receives on connecting.
    pub const HISTORY_SIZE: usize = 1;
    /// Subscriber queue depth of the control and statistics services, and of a loop's
    /// subscriber on a data service: holds the samples still in transit under the lockstep
    /// schedule.
    pub const SUBSCRIBER_MAX_BUFFER_SIZE: usize = 4;
    /// Subscriber queue depth the four data services ([`DATA`]) allow: the recorder's, about
    /// 100 ms of sensor samples at 20 kHz, so that a recorder that is descheduled for a host
    /// stall still sees every sample. Loops subscribe with [`SUBSCRIBER_MAX_BUFFER_SIZE`].
    pub const DATA_MAX_BUFFER_SIZE: usize = 2048;
    /// The data services: samples, setpoints and commands, which the recorder takes in full.
    pub const DATA: [&str; 4] = [SENSORS, TORQUE_SETPOINT, CURRENT_SETPOINT, SWITCH_COMMAND];
    /// The recorder's event service (`tick/recorder`): in lockstep the plant wakes it every
    /// [`RECORDER_SYNC_TICKS`] base ticks with id [`RECORDER_DRAIN`] and waits for its `done`
    /// ([`RECORDER_DONE_ID`]), and once at the end of any run with id [`RECORDER_FINAL`].
    pub const RECORDER: &str = "tick/recorder";
    /// Base ticks between two lockstep waits for the recorder (its queues hold 32 times more).
    pub const RECORDER_SYNC_TICKS: u64 = 64;
    /// Event id on [`RECORDER`]: take what has come.
    pub const RECORDER_DRAIN: usize = 0;
    /// Event id on [`RECORDER`]: the plant has published its last sample.
    pub const RECORDER_FINAL: usize = 1;
    /// The recorder's id on the `done` event.
    pub const RECORDER_DONE_ID: usize = 6;
    /// Publishers per service.
    pub const MAX_PUBLISHERS: usize = 2;
    /// Subscribers per service.
    pub const MAX_SUBSCRIBERS: usize = 8;
    /// Nodes per service.
    pub const MAX_NODES: usize = 16;
    // Event service settings (lockstep `tick/<role>` and `done`).
    /// Largest event id.
    pub const EVENT_ID_MAX_VALUE: usize = 7;
    /// Notifiers per event service.
    pub const MAX_NOTIFIERS: usize = 8;
    /// Listeners per event service.
    pub const MAX_LISTENERS: usize = 4;

    /// The full name of `service` in stack `stack_id`.
    pub fn name(stack_id: &str, service: &str) -> String {
        format!("fjstack/{stack_id}/{service}")
    }
}

/// A payload with the common header.
pub trait WithHeader {
    /// The header.
    fn header(&self) -> &Header;
    /// The header, to stamp it.
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! with_header {
    ($($t:ty),*) => {$(impl WithHeader for $t {
        fn header(&self) -> &Header { &self.header }
        fn header_mut(&mut self) -> &mut Header { &mut self.header }
    })*};
}
with_header!(
    SensorSample,
    TorqueSetpoint,
    CurrentSetpoint,
    SwitchCommand,
    Control,
    RoleStats
);

/// Why a consumer refused a payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Reject {
    /// Another protocol version.
    #[error("protocol version {0}, expected {PROTOCOL_VERSION}")]
    Protocol(u32),
    /// A field is NaN or infinite.
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    /// A field is outside its allowed values.
    #[error("{0} is out of range")]
    OutOfRange(&'static str),
}

/// A payload a consumer can check before using it (DESIGN.md section 3).
pub trait Validate {
    /// Ok if the payload may be used.
    fn check(&self) -> Result<(), Reject>;
}

fn protocol(h: &Header) -> Result<(), Reject> {
    if h.protocol == PROTOCOL_VERSION {
        Ok(())
    } else {
        Err(Reject::Protocol(h.protocol))
    }
}

fn finite(name: &'static str, v: &[f64]) -> Result<(), Reject> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Reject::NotFinite(name))
    }
}

impl Validate for SensorSample {
    fn check(&self) -> Result<(), Reject> {
        protocol(&self.header)?;
        finite("t", &[self.t])?;
        for (name, v) in [
            ("q", &self.q),
            ("dq", &self.dq),
            ("theta", &self.theta),
            ("dtheta", &self.dtheta),
            ("tau", &self.tau),
            ("dtau", &self.dtau),
            ("ddtau", &self.ddtau),
            ("i_d", &self.i_d),
            ("i_q", &self.i_q),
            ("theta_e", &self.theta_e),
        ] {
            finite(name, v)?;
        }
        Ok(())
    }
}

impl Validate for TorqueSetpoint {
    fn check(&self) -> Result<(), Reject> {
        protocol(&self.header)?;
        finite("sample_t", &[self.sample_t])?;
        finite("tau_d", &self.tau_d)?;
        if self.saturated.iter().any(|s| *s > 1) {
            return Err(Reject::OutOfRange("saturated"));
        }
        Ok(())
    }
}

impl Validate for CurrentSetpoint {
    fn check(&self) -> Result<(), Reject> {
        protocol(&self.header)?;
        finite("i_q_ref", &self.i_q_ref)?;
        finite("i_d_ref", &self.i_d_ref)
    }
}

impl Validate for SwitchCommand {
    fn check(&self) -> Result<(), Reject> {
        protocol(&self.header)?;
        match self.modulation {
            modulation::LEGS if self.legs.iter().flatten().any(|l| !(-1..=1).contains(l)) => {
                Err(Reject::OutOfRange("legs"))
            }
            modulation::LEGS => Ok(()),
            modulation::PWM => {
                let d = self.duty.as_flattened();
                finite("duty", d)?;
                if d.iter().any(|d| !(0.0..=1.0).contains(d)) {
                    return Err(Reject::OutOfRange("duty"));
                }
                Ok(())
            }
            _ => Err(Reject::OutOfRange("modulation")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setpoint() -> TorqueSetpoint {
        TorqueSetpoint {
            header: Header::new(
                RoleId::Position,
                1,
                0,
                SampleRef::default(),
                SampleRef::default(),
            ),
            sample_t: 0.0,
            tau_d: [1.0, -2.0],
            saturated: [0, 1],
            _pad: [0; 6],
        }
    }

    #[test]
    fn consumers_refuse_bad_payloads() {
        assert_eq!(setpoint().check(), Ok(()));
        let mut s = setpoint();
        s.header.protocol = 1;
        assert_eq!(s.check(), Err(Reject::Protocol(1)));
        let mut s = setpoint();
        s.tau_d[1] = f64::NAN;
        assert_eq!(s.check(), Err(Reject::NotFinite("tau_d")));
        let mut s = setpoint();
        s.saturated[0] = 7;
        assert_eq!(s.check(), Err(Reject::OutOfRange("saturated")));
        assert_eq!(
            Reject::NotFinite("tau_d").to_string(),
            "tau_d is not finite"
        );
    }
}
