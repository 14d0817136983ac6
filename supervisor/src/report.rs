//! `report.json`: schema `fjstack.report.v1` (documented in docs/REPORT.md).

use crate::criteria::Verdict;
use serde::{Deserialize, Serialize};

pub use fjstack_plant::Tracking;

/// Schema identifier written into every report.
pub const SCHEMA: &str = "fjstack.report.v1";

/// The whole report of one `sim` or `run`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Profile the configuration was laid over.
    pub profile: String,
    /// `offline`, `lockstep` or `realtime`.
    pub clock: String,
    /// One entry per case run.
    pub cases: Vec<CaseReport>,
    /// Verdicts of the MODEL.md section 8 criteria.
    pub criteria: Vec<Verdict>,
    /// The effective configuration (before the per-case stiffness).
    pub config: serde_json::Value,
}

/// Loop rates a case ran at (Hz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RatesHz {
    /// Position loop.
    pub position: f64,
    /// Torque loop (the switching rate for the ERF, which switches the inverter itself).
    pub torque: f64,
    /// Switch-decision rate, the base tick.
    pub switching: f64,
}

/// One case: a controller at a stiffness.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseReport {
    /// `spa`, `erf` or `sme`.
    pub controller: String,
    /// Joint stiffness k (Nm/rad).
    pub stiffness: f64,
    /// Rates.
    pub rates_hz: RatesHz,
    /// Tracking quality.
    pub tracking: Tracking,
    /// Telemetry file, relative to the report's directory.
    pub telemetry: String,
    /// Plot files, relative to the report's directory.
    pub plots: Vec<String>,
    /// Wall time of the case (s); not deterministic.
    pub wall_s: f64,
    /// Timing of the roles (multi-process runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
}

/// Timing of a multi-process run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Per role, by process name.
    pub roles: std::collections::BTreeMap<String, RoleTiming>,
    /// Inverter watchdog trips in the plant.
    pub watchdog_trips: u64,
    /// The stack id the run used.
    pub stack_id: String,
}

/// One role's counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoleTiming {
    /// Cycles run.
    pub cycles: u64,
    /// Deadlines skipped because a cycle overran them.
    pub skipped_deadlines: u64,
    /// Cycles whose output came after the next deadline.
    pub deadline_misses: u64,
    /// Inputs refused.
    pub rejected_inputs: u64,
    /// CPU time of the process (s).
    pub cpu_s: f64,
    /// Whether the role's final statistics arrived (false: it was killed).
    pub final_sample: bool,
}
