//! How a supervised run ended, and the records of its faults and of its supervision.

use crate::child::Exit;
use fjstack_contract::fault::FaultSpec;
use fjstack_contract::messages::{exit, EndReason};

/// Why a role failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// It exited (any code but those below) before the end of the run.
    Exited,
    /// A signal killed it.
    Killed,
    /// It stopped making progress while alive (stopped, blocked, or running without
    /// publishing).
    Hung,
    /// It kept publishing, but only samples that fail their check.
    InvalidOutput,
    /// It did not announce itself in time.
    NotReady,
    /// It ended because it refused its inputs (in lockstep, a refused sensor sample).
    RefusedInputs,
    /// It ended because it lost the supervisor's heartbeat.
    SupervisorLost,
    /// It did not stop when told to.
    NoStop,
    /// The run took longer than its wall-clock limit.
    TimedOut,
}

impl Cause {
    /// Name in report.json.
    pub fn name(self) -> &'static str {
        match self {
            Self::Exited => "exited",
            Self::Killed => "killed",
            Self::Hung => "hung",
            Self::InvalidOutput => "invalid-output",
            Self::NotReady => "not-ready",
            Self::RefusedInputs => "refused-inputs",
            Self::SupervisorLost => "supervisor-lost",
            Self::NoStop => "no-stop",
            Self::TimedOut => "timed-out",
        }
    }

    /// The cause of a role process's exit, from its exit code or signal.
    pub fn of_exit(e: Exit) -> Self {
        match e {
            Exit::Signal(_) => Self::Killed,
            Exit::Code(c) if c == i32::from(exit::REFUSED_INPUT) => Self::RefusedInputs,
            Exit::Code(c) if c == i32::from(exit::SUPERVISOR_LOST) => Self::SupervisorLost,
            Exit::Code(_) => Self::Exited,
        }
    }
}

/// A role's failure, the first one of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// Which role (process name).
    pub role: String,
    /// Why.
    pub cause: Cause,
    /// What happened, in words.
    pub detail: String,
    /// How its process ended, where known.
    pub exit: Option<Exit>,
    /// CLOCK_MONOTONIC when the supervisor became aware (ns).
    pub detected_ns: u64,
    /// Trajectory time then (s), once the run has begun.
    pub detected_t_s: Option<f64>,
    /// Trajectory time of the role's last progress the supervisor saw (s).
    pub last_progress_t_s: Option<f64>,
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// The plant ran the whole duration (or its run diverged) and every role stopped on
    /// command.
    Completed,
    /// A signal asked the supervisor to stop.
    Interrupted {
        /// Which.
        signal: i32,
    },
    /// A role failed; the plant was put in its safe state.
    Failed(Failure),
}

/// An injected fault and when it took effect.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultRecord {
    /// Role it was aimed at.
    pub role: String,
    /// The fault.
    pub spec: FaultSpec,
    /// CLOCK_MONOTONIC when it took effect (ns), if it did.
    pub injected_ns: Option<u64>,
    /// Trajectory time then (s).
    pub injected_t_s: Option<f64>,
}

/// How closely each role was watched.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Supervision {
    /// Per role: longest silence seen, longest that counted against it, longest runqueue
    /// wait within a silence (ms).
    pub silence_ms: Vec<(String, f64, f64, f64)>,
    /// Per role: resident set size at the start of the run and at its end (kB).
    pub rss_kb: Vec<(String, u64, u64)>,
    /// Monitor polls late by more than the evidence gap (the supervisor itself paused).
    pub pauses: u64,
    /// Longest gap between two monitor polls (ms).
    pub max_pause_ms: f64,
    /// The monitor's scheduling: `SCHED_FIFO <prio>` or why not.
    pub scheduling: String,
}

/// Describes a role's exit for a failure message, using its final statistics' end reason
/// when there is one.
pub fn describe_exit(e: Exit, end: Option<EndReason>) -> String {
    match (e, end) {
        (Exit::Code(0), Some(EndReason::InjectedExit)) => {
            "exited with code 0 mid-run (injected exit fault)".into()
        }
        (Exit::Code(0), _) => "exited with code 0 before the end of the run".into(),
        (e, _) => e.describe(),
    }
}
