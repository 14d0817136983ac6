//! The plant: a rigid two-link arm on elastic joints, each driven through a gear by a
//! surface-magnet PMSM fed by a two-level inverter (MODEL.md section 2), integrated with
//! fixed-step RK4 while the switch states are held.
//!
//! Pure: no clocks, no I/O. The process adapter decides how far to integrate.

pub mod adapter;
pub mod drive;
pub mod dynamics;
pub mod plant;
mod pwm;
pub mod role;

pub use drive::DriveRole;
pub use dynamics::{Dynamics, State};
pub use plant::{Plant, SensorReadings};
pub use role::{sensor_sample, PlantRole};
