//! The current loop: the sliding-mode current law of eq 5 (MODEL.md 4.3) and the switch
//! decision it shares with the ERF torque law, plus [`CurrentRole`], the pure step from a
//! sensor sample and a current setpoint to a switch command.

pub mod role;
pub mod smc;

pub use role::CurrentRole;
pub use smc::{sliding_switch, SlidingModeCurrent};
