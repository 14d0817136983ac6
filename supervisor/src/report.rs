//! `report.json`: schema `fjstack.report.v1` (documented in docs/REPORT.md).

use crate::criteria::Verdict;
use serde::{Deserialize, Serialize};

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
}

/// Tracking figures of one case (MODEL.md section 8 windows W1 = [0.5, 4] s, W2 = [1, 2] s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// RMS of q - q_d on W1, per joint (rad).
    pub rms_qe_w1_rad: [f64; 2],
    /// Max |q - q_d| on W1, per joint (rad).
    pub max_qe_w1_rad: [f64; 2],
    /// Max |q_e1| on [0, 0.5] s (rad).
    pub startup_max_qe1_rad: f64,
    /// RMS of tau - tau_d (as the inner loop received it) on W2, per joint (Nm).
    pub rms_tau_err_w2_nm: [f64; 2],
    /// Joint-seconds with |tau_d| at its limit after 0.5 s.
    pub tau_d_saturated_s: f64,
    /// Whether the run left the divergence limit or produced a non-finite state.
    pub diverged: bool,
    /// RMS of q - q_d over the whole run, per joint (rad).
    pub rms_qe_all_rad: [f64; 2],
    /// Max |i_q| over the whole run, per joint (A).
    pub max_abs_iq_a: [f64; 2],
    /// Number of times tau_d entered its limit after 0.5 s (both joints).
    pub tau_d_saturation_episodes: u64,
    /// Time of the last recorded sample (s).
    pub t_end_s: f64,
}
