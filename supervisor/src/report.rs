//! `report.json`: schema `fjstack.report.v1` (documented in docs/REPORT.md).

use crate::criteria::Verdict;
use serde::{Deserialize, Serialize};

pub use fjstack_recorder::Tracking;

/// Schema identifier written into every report.
pub const SCHEMA: &str = "fjstack.report.v2";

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
    /// How the run ended.
    pub ending: EndingReport,
    /// Faults injected with `run --fault` (multi-process runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<Vec<FaultReport>>,
    /// How closely the supervisor watched the roles (multi-process runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supervision: Option<SupervisionReport>,
}

/// How a run ended (docs/REPORT.md).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EndingReport {
    /// `completed`, `interrupted` or `failed`.
    pub state: String,
    /// The role that failed.
    pub role: Option<String>,
    /// Why: `exited`, `killed`, `hung`, `invalid-output`, `not-ready`, `refused-inputs`,
    /// `supervisor-lost`, `no-stop`, `timed-out`; `signal` for an interrupted run.
    pub cause: Option<String>,
    /// What happened, in words.
    pub detail: Option<String>,
    /// The failed role's exit code.
    pub exit_code: Option<i32>,
    /// The signal that killed the role, or that interrupted the run.
    pub signal: Option<i32>,
    /// Trajectory time of the injected fault behind the failure (s).
    pub fault_t_s: Option<f64>,
    /// Trajectory time the supervisor became aware (s).
    pub detected_t_s: Option<f64>,
    /// Trajectory time of the failed role's last progress the supervisor saw (s).
    pub last_progress_t_s: Option<f64>,
    /// Fault to detection (ms of trajectory time).
    pub detection_latency_ms: Option<f64>,
    /// Trajectory time at which the plant opened every switch on the safe-state command (s).
    pub safe_state_t_s: Option<f64>,
    /// Detection to the plant's switches opening on command (ms of wall time).
    pub safe_state_latency_ms: Option<f64>,
    /// First instant after the fault with every switch open: the inverter watchdog's trip or
    /// the safe state, whichever came first (s).
    pub switches_open_t_s: Option<f64>,
}

impl EndingReport {
    /// A run that completed.
    pub fn completed() -> Self {
        Self {
            state: "completed".into(),
            ..Self::default()
        }
    }
}

/// One injected fault and its outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    /// The role it was aimed at.
    pub role: String,
    /// `kill`, `stop`, `hang`, `exit`, `silence` or `garbage`.
    pub kind: String,
    /// Requested start, trajectory time (s).
    pub at_s: f64,
    /// Requested duration (s), null: until the end.
    pub for_s: Option<f64>,
    /// When it took effect, trajectory time (s); null if it never did.
    pub injected_t_s: Option<f64>,
    /// What became of it, in words.
    pub outcome: String,
}

/// The supervisor's watch over a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SupervisionReport {
    /// The hang bound (ms): real time, or lockstep in simulated time.
    pub hang_ms: f64,
    /// Lockstep: how long the stack may stand still (ms of wall time).
    pub lockstep_stall_ms: f64,
    /// Monitor period (ms).
    pub poll_ms: f64,
    /// The monitor's scheduling.
    pub monitor: String,
    /// Per role (lockstep: `stack`): longest silence seen and longest that counted against
    /// it, the rest being host stalls of its CPU or pauses of the supervisor (ms).
    pub silence_ms: std::collections::BTreeMap<String, Silence>,
    /// Per role: resident set size at the start of the run and at its end (kB), read once a
    /// second from /proc.
    pub rss_kb: std::collections::BTreeMap<String, Rss>,
    /// Monitor polls that came late enough to count as a pause of the supervisor.
    pub supervisor_pauses: u64,
    /// Longest gap between two monitor polls (ms).
    pub max_poll_gap_ms: f64,
    /// Trajectory time zero on CLOCK_MONOTONIC (ns), once the run began: lets a script that
    /// sends a signal itself date it on the run's time line.
    pub epoch_ns: Option<u64>,
}

/// Resident set size of a role (kB).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rss {
    /// At the start of the run.
    pub start: u64,
    /// At its end.
    pub end: u64,
}

/// Longest silences of one role (ms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Silence {
    /// Longest silence seen, stalls included.
    pub max: f64,
    /// Longest silence that counted against the role.
    pub counted: f64,
    /// Longest time within a silence that the role was runnable but not running (starved
    /// by another task on its CPU), not counted against it.
    pub starved: f64,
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
    /// What the recorder took from the services (multi-process runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingReport>,
}

/// What the supervisor's recorder took from the services: whatever it missed is counted here,
/// never guessed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingReport {
    /// Sensor samples.
    pub sensors: Received,
    /// Torque setpoints.
    pub torque_setpoints: Received,
    /// Commands that act on the plant (switch commands).
    pub commands: Received,
    /// Telemetry rows lost with missed sensor samples (at the telemetry rate).
    pub missed_telemetry_rows: u64,
    /// Gaps between consecutive commands longer than the inverter watchdog's window, as the
    /// wire shows them: the trips the controller caused (a plant that is late causes others,
    /// which only it can count).
    pub command_silences: u64,
    /// Trajectory times at which those watchdogs ran out (s; the first 100,000).
    pub command_silence_t_s: Vec<f64>,
    /// Longest wall time between two drains of the recorder's queues (ms); its queues hold
    /// about 100 ms of 20-kHz samples.
    pub longest_gap_ms: f64,
}

/// What the recorder received of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Received {
    /// Valid samples taken.
    pub received: u64,
    /// Samples published that never reached the recorder (sequence gaps).
    pub missed: u64,
    /// Samples refused (protocol version or values).
    pub invalid: u64,
}

impl From<fjstack_recorder::ServiceCounts> for Received {
    fn from(c: fjstack_recorder::ServiceCounts) -> Self {
        Self {
            received: c.received,
            missed: c.missed,
            invalid: c.invalid,
        }
    }
}

impl From<&fjstack_recorder::Recording> for RecordingReport {
    fn from(r: &fjstack_recorder::Recording) -> Self {
        Self {
            sensors: r.sensors.into(),
            torque_setpoints: r.setpoints.into(),
            commands: r.commands.into(),
            missed_telemetry_rows: r.missed_rows,
            command_silences: r.silences,
            command_silence_t_s: r.silence_t_s.clone(),
            longest_gap_ms: r.longest_gap_ms,
        }
    }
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
    /// Trajectory times of the trips (s; the first 100,000).
    #[serde(default)]
    pub watchdog_trip_t_s: Vec<f64>,
    /// Trips the plant caused itself: the command that ended the trip had been published
    /// before the trip instant (the plant was late, not the controller silent).
    #[serde(default)]
    pub watchdog_trips_plant_late: u64,
    /// Emulated time the plant dropped after stalls longer than its catch-up bound (s).
    #[serde(default)]
    pub plant_lost_s: f64,
    /// Phase offsets of the roles' deadlines (us).
    pub phase_us: std::collections::BTreeMap<String, f64>,
    /// The machine's floor, measured for 0.5 s before the stack started and 0.5 s after it ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<Floor>,
    /// The stack id the run used.
    pub stack_id: String,
    /// Held or degraded: the innermost loop's deadline misses against its bare waker's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<String>,
}

/// The machine's floor (DESIGN.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Floor {
    /// Wake lateness of a bare periodic waker with each role's period and settings (us).
    pub waker_lateness_us: std::collections::BTreeMap<String, Hist>,
    /// The same wakers' deadlines: what a role that does no work would miss.
    pub waker_deadlines: std::collections::BTreeMap<String, Deadlines>,
    /// One-way cross-core shared-memory handoff (ns).
    pub handoff_ns: Hist,
}

/// A bare waker's deadlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Deadlines {
    /// Wake-ups.
    pub cycles: u64,
    /// Deadlines passed while it was late.
    pub skipped: u64,
    /// Wake-ups after the next deadline.
    pub misses: u64,
}

impl Deadlines {
    /// Misses per deadline of the run (wake-ups plus skipped deadlines).
    pub fn miss_rate(&self) -> f64 {
        self.misses as f64 / ((self.cycles + self.skipped) as f64).max(1.0)
    }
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
