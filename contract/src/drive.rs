//! Which device closes the current loop (the `[drive]` table): the stack's own current loop
//! switching the plant's inverters, or a servo drive that takes current setpoints and closes
//! its current loop itself (DESIGN.md section 7a), here emulated.

use serde::{Deserialize, Serialize};

/// What sits below the torque loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DriveKind {
    /// No drive: the stack's current loop (or the ERF) switches the plant's inverters.
    #[default]
    None,
    /// An emulated servo drive in the plant's place: the plant's physics with a field-oriented
    /// current loop (dq PI, SVPWM at the switching rate) inside, taking `current-setpoint` and
    /// publishing `sensors`; no current-loop process runs.
    Emulated,
}

impl DriveKind {
    /// Its name on the command line and in the configuration.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Emulated => "emulated",
        }
    }
}

impl std::str::FromStr for DriveKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Self::None),
            "emulated" => Ok(Self::Emulated),
            _ => Err(format!("unknown drive '{s}' (expected none or emulated)")),
        }
    }
}

/// The drive settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct DriveParams {
    /// What closes the current loop.
    pub kind: DriveKind,
    /// Closed-loop bandwidth of the emulated drive's dq current PI (Hz); at most a tenth of
    /// the switching rate (the `foc` crate's tuning: a twentieth gives 2.3 % overshoot).
    pub current_bandwidth_hz: f64,
    /// Real time: the emulated drive holds the newest setpoint this long (ms) and then opens
    /// its inverters until the next one; 0 = never. A drive in a cyclic mode rides over a few
    /// missed cycles (CiA 402 drives interpolate or hold); the stack's torque loop misses a
    /// deadline in a few percent of its 100-us periods on a noisy host (README, real time).
    pub watchdog_ms: f64,
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            kind: DriveKind::None,
            current_bandwidth_hz: 1000.0,
            watchdog_ms: 1.0,
        }
    }
}
