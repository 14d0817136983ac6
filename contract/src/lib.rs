//! The fjstack contract: the types every role and every bridge agrees on.
//!
//! - [`frames`]: phase order, the Park transform and inverter leg states (MODEL.md 2.3-2.4).
//! - [`params`]: physical and controller parameters, with the paper's values as resolved in
//!   MODEL.md section 1.
//! - [`config`]: the checked run configuration and the two shipped profiles.
//! - [`messages`]: the fixed-size samples the roles exchange.
//! - [`fault`]: injected faults; [`supervision`]: how the supervisor watches the roles.
//!
//! No I/O happens here: a bridge to a real drive depends on this crate and nothing else of ours.

pub mod config;
pub mod drive;
pub mod fault;
pub mod frames;
pub mod messages;
pub mod params;
pub mod realtime;
pub mod supervision;
pub mod trajectory;

pub use config::{Config, ConfigError, Controller, OuterLaw, Profile};
pub use frames::{Abc, Dq, JointLegs, LegState};
pub use params::{PlantParams, Rates};
