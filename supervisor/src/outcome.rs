//! How a run ended, as report.json tells it: the ending with its times, the faults with
//! their outcomes, and the figures of the supervision.

use crate::child::Exit;
use crate::ending::{Ending, FaultRecord};
use crate::report::{EndingReport, FaultReport, Silence, SupervisionReport};
use crate::run::PlantEvents;
use crate::stack::RunResult;
use fjstack_contract::Config;

/// The fault behind a failure of `role`: the first one aimed at it that took effect.
fn fault_of<'a>(result: &'a RunResult, role: &str) -> Option<&'a FaultRecord> {
    result
        .faults
        .iter()
        .filter(|f| f.role == role && f.injected_t_s.is_some())
        .min_by(|a, b| a.injected_t_s.partial_cmp(&b.injected_t_s).expect("finite"))
}

/// The report's `ending`.
pub fn ending_report(result: &RunResult, events: Option<&PlantEvents>) -> EndingReport {
    let f = match &result.ending {
        Ending::Completed => return EndingReport::completed(),
        Ending::Interrupted { signal } => {
            return EndingReport {
                state: "interrupted".into(),
                cause: Some("signal".into()),
                detail: Some(format!(
                    "{}: the stack was stopped cleanly",
                    crate::signals::name(*signal)
                )),
                signal: Some(*signal),
                ..EndingReport::default()
            }
        }
        Ending::Failed(f) => f,
    };
    let fault_t = fault_of(result, &f.role).and_then(|r| r.injected_t_s);
    let safe_state_t = events.and_then(|e| e.safe_state_t_s);
    let safe_ns = result.stats.get("plant").map_or(0, |p| p.safe_state_ns);
    // The inverters opened at the first watchdog trip after the fault (or after the role's
    // last sign of life), or at the safe state, whichever came first.
    // The role's last valid output bounds the fault from below (a signal is dated when it
    // was sent, the output by its publish stamp).
    let from = match (fault_t, f.last_progress_t_s) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    let trip = from
        .and_then(|t0| events.and_then(|e| e.watchdog_trip_t_s.iter().copied().find(|t| *t >= t0)));
    let open = match (trip, safe_state_t) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    EndingReport {
        state: "failed".into(),
        role: Some(f.role.clone()),
        cause: Some(f.cause.name().into()),
        detail: Some(f.detail.clone()),
        exit_code: match f.exit {
            Some(Exit::Code(c)) => Some(c),
            _ => None,
        },
        signal: match f.exit {
            Some(Exit::Signal(s)) => Some(s),
            _ => None,
        },
        fault_t_s: fault_t,
        detected_t_s: f.detected_t_s,
        last_progress_t_s: f.last_progress_t_s,
        detection_latency_ms: fault_t
            .zip(f.detected_t_s)
            .map(|(a, b)| ((b - a) * 1e3).max(0.0)),
        safe_state_t_s: safe_state_t,
        safe_state_latency_ms: (safe_ns > 0)
            .then_some((safe_ns as i64 - f.detected_ns as i64) as f64 * 1e-6),
        switches_open_t_s: open,
    }
}

/// The report's `faults`, each with what became of it.
pub fn fault_reports(result: &RunResult, events: Option<&PlantEvents>) -> Vec<FaultReport> {
    let ending = ending_report(result, events);
    result
        .faults
        .iter()
        .map(|r| {
            let outcome = match (r.injected_t_s, &result.ending) {
                (None, _) => "never took effect: the run ended first".to_owned(),
                (Some(_), Ending::Failed(f)) if f.role == r.role => format!(
                    "detected: {} {}",
                    f.cause.name(),
                    ending
                        .detection_latency_ms
                        .map_or(String::new(), |ms| format!("{ms:.1} ms after the fault"))
                ),
                (Some(_), Ending::Failed(f)) => {
                    format!("the run failed on {} ({})", f.role, f.cause.name())
                }
                (Some(_), Ending::Completed) => "not detected: the run completed".to_owned(),
                (Some(_), Ending::Interrupted { .. }) => "the run was interrupted".to_owned(),
            };
            FaultReport {
                role: r.role.clone(),
                kind: r.spec.kind.name().into(),
                at_s: r.spec.at_s,
                for_s: r.spec.for_s,
                injected_t_s: r.injected_t_s,
                outcome: outcome.trim_end().to_owned(),
            }
        })
        .collect()
}

/// The report's `supervision`.
pub fn supervision_report(config: &Config, result: &RunResult) -> SupervisionReport {
    let sv = &config.supervision;
    let s = &result.supervision;
    SupervisionReport {
        hang_ms: sv.hang_ms,
        lockstep_stall_ms: sv.lockstep_stall_ms,
        poll_ms: sv.poll_ms,
        monitor: s.scheduling.clone(),
        silence_ms: s
            .silence_ms
            .iter()
            .map(|(name, max, counted, starved)| {
                (
                    name.clone(),
                    Silence {
                        max: *max,
                        counted: *counted,
                        starved: *starved,
                    },
                )
            })
            .collect(),
        rss_kb: s
            .rss_kb
            .iter()
            .map(|(name, start, end)| {
                (
                    name.clone(),
                    crate::report::Rss {
                        start: *start,
                        end: *end,
                    },
                )
            })
            .collect(),
        supervisor_pauses: s.pauses,
        max_poll_gap_ms: s.max_pause_ms,
        epoch_ns: result.epoch_ns,
    }
}
