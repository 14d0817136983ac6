//! The recorder: tracking figures, telemetry, cascade latency and command silences taken from
//! the stack's services, not from inside a loop or the plant. It works whichever role is
//! swapped for another executable (the plant included): it needs only what the contract puts
//! on the wire.
//!
//! Pure: [`Feed`] takes samples in arrival order and pairs them; the supervisor's recorder
//! thread owns the ports and writes the files ([`telemetry`]).

pub mod feed;
pub mod record;
pub mod telemetry;

pub use feed::{Feed, Recording, ServiceCounts, Timebase};
pub use record::{Recorder, TelemetryRow, Tracking};

use fjstack_contract::messages::{CurrentSetpoint, Header, SwitchCommand};

/// What the recorder takes from a command that acts on the plant: a switch command, or a
/// current setpoint where a drive closes the current loop itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuation {
    /// The command's header (its tick, stamp and the samples behind it).
    pub header: Header,
    /// tau_d as the torque loop received it (Nm).
    pub tau_d_in: [f64; 2],
    /// Torque reference the inner law tracked (Nm).
    pub tau_ref: [f64; 2],
    /// q-current reference (A); 0 for the ERF.
    pub i_q_ref: [f64; 2],
}

impl Actuation {
    /// Nothing has acted yet (all references zero).
    pub fn none() -> Self {
        Self {
            header: Header::new(
                fjstack_contract::messages::RoleId::Supervisor,
                0,
                0,
                Default::default(),
                Default::default(),
            ),
            tau_d_in: [0.0; 2],
            tau_ref: [0.0; 2],
            i_q_ref: [0.0; 2],
        }
    }
}

impl From<&SwitchCommand> for Actuation {
    fn from(c: &SwitchCommand) -> Self {
        Self {
            header: c.header,
            tau_d_in: c.tau_d_in,
            tau_ref: c.tau_ref,
            i_q_ref: c.i_q_ref,
        }
    }
}

impl From<&CurrentSetpoint> for Actuation {
    fn from(c: &CurrentSetpoint) -> Self {
        Self {
            header: c.header,
            tau_d_in: c.tau_d_in,
            tau_ref: c.tau_ref,
            i_q_ref: c.i_q_ref,
        }
    }
}

#[cfg(test)]
mod tests;
