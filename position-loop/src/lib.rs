//! The outer loop: the reference trajectory (MODEL.md 3) and the integral-sliding-mode
//! position law in its two discrete forms (MODEL.md 4.1 and 13), plus [`PositionRole`], the
//! pure step from a sensor sample to a torque setpoint that every clock drives.

pub mod deadbeat;
pub mod relay;
pub mod role;

pub use deadbeat::DeadbeatIsm;
pub use fjstack_contract::trajectory::{Circle, JointReference};
pub use relay::RelayIsm;
pub use role::{OuterLoop, PositionRole};

/// One sample of the outer law's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuterInput {
    /// Sample time t_k (s).
    pub t: f64,
    /// Link angle q (rad).
    pub q: [f64; 2],
    /// Link rate q' (rad/s).
    pub dq: [f64; 2],
    /// Reference at t_k.
    pub reference: JointReference,
}

/// The outer law's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuterOutput {
    /// Joint-torque command tau_d (Nm), limited to +-tau_max.
    pub tau_d: [f64; 2],
    /// Whether each joint's command is at its limit.
    pub saturated: [bool; 2],
}

/// Componentwise saturation to +-limit, with the flags.
pub(crate) fn saturate(v: [f64; 2], limit: f64) -> ([f64; 2], [bool; 2]) {
    let sat = |x: f64| x.clamp(-limit, limit);
    (
        [sat(v[0]), sat(v[1])],
        [v[0].abs() >= limit, v[1].abs() >= limit],
    )
}
