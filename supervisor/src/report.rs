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

/// A latency distribution (us), from one HdrHistogram.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Hist {
    /// Median (us).
    pub p50: f64,
    /// 90th percentile (us).
    pub p90: f64,
    /// 99th percentile (us).
    pub p99: f64,
    /// 99.9th percentile (us).
    pub p999: f64,
    /// Largest value (us).
    pub max: f64,
    /// Number of values.
    pub count: u64,
}

impl From<fjstack_contract::messages::HistSummary> for Hist {
    fn from(h: fjstack_contract::messages::HistSummary) -> Self {
        let us = |ns: u64| ns as f64 * 1e-3;
        Self {
            p50: us(h.p50),
            p90: us(h.p90),
            p99: us(h.p99),
            p999: us(h.p999),
            max: us(h.max),
            count: h.count,
        }
    }
}

/// Timing of a multi-process run (docs/REPORT.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Per role, by process name.
    pub roles: std::collections::BTreeMap<String, RoleTiming>,
    /// Hop latency per service, `<producer>-><consumer>`: the consumer's take time minus the
    /// producer's publish stamp.
    pub hops_us: std::collections::BTreeMap<String, Hist>,
    /// Age of information at actuation.
    pub cascade_latency_us: Cascade,
    /// Inverter watchdog trips in the plant.
    pub watchdog_trips: u64,
    /// Phase offsets of the roles' deadlines (us).
    pub phase_us: std::collections::BTreeMap<String, f64>,
    /// The machine's floor, measured for 0.5 s before the stack started and 0.5 s after it ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<Floor>,
    /// The stack id the run used.
    pub stack_id: String,
}

/// The machine's floor (DESIGN.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Floor {
    /// Wake lateness of a bare periodic waker with each role's period and settings (us).
    pub waker_lateness_us: std::collections::BTreeMap<String, Hist>,
    /// One-way cross-core shared-memory handoff (ns).
    pub handoff_ns: Hist,
}

/// Cascade latency: from a sensor sample to the first actuation that used it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Cascade {
    /// First actuation behind a position-loop sample - that sample's stamp (once per sample
    /// the position loop used).
    pub position_to_actuation: Hist,
    /// First actuation behind an innermost-loop sample - that sample's stamp.
    pub inner_to_actuation: Hist,
}

/// One role's counters and distributions.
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
    /// Actual wake - scheduled deadline.
    pub wake_lateness_us: Hist,
    /// Publish - wake.
    pub compute_us: Hist,
    /// Wake - previous wake.
    pub period_us: Hist,
}
