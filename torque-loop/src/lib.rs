//! The joint-torque loop: reference shaping (MODEL.md 4.2), the setpoint tracker that turns
//! sampled tau_d into a value at this loop's tick (MODEL.md 13), the three laws SPA (4.4),
//! ERF (4.5) and SME (4.6), and [`TorqueRole`], the pure step every clock drives.

pub mod erf;
pub mod role;
pub mod setpoint;
pub mod shaping;
pub mod sme;
pub mod spa;

pub use erf::Erf;
pub use role::{TorqueOutput, TorqueRole};
pub use setpoint::SetpointTracker;
pub use shaping::{Shaped, ShapingFilter};
pub use sme::Sme;
pub use spa::Spa;

/// Measured joint-torque signals of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TorqueMeasurement {
    /// tau (Nm).
    pub tau: f64,
    /// tau' (Nm/s).
    pub dtau: f64,
    /// tau'' (Nm/s2); used by the ERF only.
    pub ddtau: f64,
}

/// Symmetric saturation.
pub(crate) fn sat(x: f64, limit: f64) -> f64 {
    x.clamp(-limit, limit)
}
