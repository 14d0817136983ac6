//! The current loop: the sliding-mode current law of eq 5 (MODEL.md 4.3) and the switch
//! decision it shares with the ERF torque law, plus [`CurrentRole`], the pure step from a
//! sensor sample and a current setpoint to a switch command; and [`FocRole`], the classical
//! alternative (dq PI and space-vector PWM) that sends duty cycles instead.

pub mod foc_role;
pub mod role;
pub mod smc;

pub use foc_role::FocRole;
pub use role::CurrentRole;
pub use smc::{sliding_switch, SlidingModeCurrent};

use fjstack_contract::messages::{CurrentSetpoint, Header, RoleId, SensorSample, SwitchCommand};
use fjstack_contract::Config;

/// The header of a current law's `seq`-th command, computed from sample `s` behind setpoint
/// `sp`: its chain origin is the setpoint's (the position loop's sample), or `s` before any.
pub fn command_header(seq: u64, s: &SensorSample, sp: Option<&CurrentSetpoint>) -> Header {
    let origin = sp.map_or(s.header.as_sample(), |c| c.header.origin);
    Header::new(
        RoleId::Current,
        seq,
        s.header.tick,
        s.header.as_sample(),
        origin,
    )
}

/// A current law as the current-loop process runs it, once per switching period.
pub trait CurrentLaw {
    /// The law for `config`, at rest.
    fn new(config: &Config) -> Self;
    /// One period: the sample and the current setpoint in force (none before the first).
    fn step(&mut self, s: &SensorSample, sp: Option<&CurrentSetpoint>) -> SwitchCommand;
    /// Whether the law has state that must cover the periods a late cycle missed.
    fn stateful() -> bool;
}

impl CurrentLaw for CurrentRole {
    fn new(_: &Config) -> Self {
        CurrentRole::new()
    }
    fn step(&mut self, s: &SensorSample, sp: Option<&CurrentSetpoint>) -> SwitchCommand {
        CurrentRole::step(self, s, sp)
    }
    fn stateful() -> bool {
        false
    }
}
