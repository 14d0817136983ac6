//! How the supervisor watches the roles and how the roles watch the supervisor (the
//! `[supervision]` table). The defaults come from measurements on the 2-vCPU development VM
//! (README, "Supervision").

use serde::{Deserialize, Serialize};

/// Liveness bounds and the supervisor's monitor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SupervisionParams {
    /// A role whose output service shows no new valid sample for this long is hung (ms).
    /// Real time: wall time during which the supervisor and the role's CPU were both seen
    /// running (a host stall of either is not the role's fault). Lockstep: simulated time.
    pub hang_ms: f64,
    /// Lockstep: wall time the whole stack may stand still (the plant waiting for a role)
    /// before the role it waits for is declared hung (ms). Also the roles' supervisor timeout
    /// in lockstep.
    pub lockstep_stall_ms: f64,
    /// Period of the supervisor's monitor (ms).
    pub poll_ms: f64,
    /// Period of the supervisor's control heartbeat to the roles (ms).
    pub heartbeat_ms: f64,
    /// Real time: a role that receives no control sample for this long takes the supervisor
    /// for gone, goes to its safe state and exits (ms).
    pub supervisor_timeout_ms: f64,
    /// SCHED_FIFO priority of the monitor during a real-time run, above every role so that a
    /// role spinning at its own priority cannot starve it; 0 = the default policy.
    pub priority: u8,
    /// CPU of the monitor during a real-time run; -1 = every CPU but those of the roles
    /// that spin (their `wait` is `spin`).
    pub cpu: i32,
    /// SCHED_FIFO priority of the recorder thread during a real-time run (0 = the default
    /// policy). Above the plant's, below the monitor's: it drains a millisecond of samples in
    /// a few microseconds, and below the plant it was measured starved for up to 190 ms
    /// (FIFO 70; thousands of samples lost past its 100-ms queues), above it never past 13 ms.
    pub recorder_priority: u8,
}

impl Default for SupervisionParams {
    fn default() -> Self {
        Self {
            hang_ms: 200.0,
            lockstep_stall_ms: 2000.0,
            poll_ms: 5.0,
            heartbeat_ms: 50.0,
            supervisor_timeout_ms: 500.0,
            priority: 80,
            cpu: -1,
            recorder_priority: 79,
        }
    }
}
