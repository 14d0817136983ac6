//! The human summary printed after a run.

use crate::criteria::Outcome;
use crate::report::Report;
use std::fmt::Write;

/// The summary table and the criteria verdicts, as text.
pub fn render(report: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "fjstack {} run, profile {}",
        report.clock, report.profile
    );
    let _ = writeln!(
        s,
        "{:<5} {:>8}  {:>19}  {:>19}  {:>15}  {:>7}  {:>5}  {:>7}",
        "ctrl",
        "k",
        "RMS q_e W1 [rad]",
        "max q_e W1 [rad]",
        "tau err W2 [Nm]",
        "sat [s]",
        "div",
        "wall [s]"
    );
    for c in &report.cases {
        let t = &c.tracking;
        let _ = writeln!(
            s,
            "{:<5} {:>8}  {}  {}  {}  {:>7.3}  {:>5}  {:>7.3}",
            c.controller,
            c.stiffness,
            pair(t.rms_qe_w1_rad, |v| format!("{v:>9.2e}")),
            pair(t.max_qe_w1_rad, |v| format!("{v:>9.2e}")),
            pair(t.rms_tau_err_w2_nm, |v| format!("{v:>7.3}")),
            t.tau_d_saturated_s,
            if t.diverged { "yes" } else { "no" },
            c.wall_s
        );
    }
    for c in &report.cases {
        if let Some(t) = &c.timing {
            render_timing(&mut s, t, c.wall_s);
            if let Some(v) = &t.verdict {
                let _ = writeln!(s, "{v}");
            }
        }
    }
    render_ending(&mut s, report);
    let _ = writeln!(s, "criteria (MODEL.md section 8):");
    for v in &report.criteria {
        let tag = match v.outcome {
            Outcome::Pass => "PASS",
            Outcome::Fail => "FAIL",
            Outcome::NotRequired => "info",
            Outcome::NotApplicable => "n/a ",
        };
        let _ = writeln!(s, "  {} {tag}  {}", v.id, v.detail);
    }
    s
}

/// How the run ended, its faults, and how closely it was watched.
fn render_ending(s: &mut String, report: &Report) {
    let e = &report.ending;
    let ms = |v: Option<f64>| v.map_or("n/a".to_owned(), |v| format!("{v:.1} ms"));
    match e.state.as_str() {
        "failed" => {
            let _ = writeln!(
                s,
                "ending: failed: {} {} at t = {}: {}",
                e.role.as_deref().unwrap_or("?"),
                e.cause.as_deref().unwrap_or("?"),
                e.detected_t_s.map_or("?".into(), |t| format!("{t:.3} s")),
                e.detail.as_deref().unwrap_or("")
            );
            let _ = writeln!(
                s,
                "  detection latency {}, switches open at t = {}, safe state {} after detection",
                ms(e.detection_latency_ms),
                e.switches_open_t_s
                    .map_or("n/a".into(), |t| format!("{t:.4} s")),
                ms(e.safe_state_latency_ms)
            );
        }
        state => {
            let _ = writeln!(
                s,
                "ending: {state}{}",
                e.detail
                    .as_deref()
                    .map_or(String::new(), |d| format!(" ({d})"))
            );
        }
    }
    for f in report.faults.iter().flatten() {
        let _ = writeln!(
            s,
            "  fault {}:{}@{}{}: {}",
            f.role,
            f.kind,
            f.at_s,
            f.for_s.map_or(String::new(), |d| format!("+{d}")),
            f.outcome
        );
    }
    if let Some(sv) = &report.supervision {
        if let Some(stack) = sv.silence_ms.get("stack") {
            let _ = writeln!(
                s,
                "supervision (lockstep): hang bound {} ms of simulated time; the stack stood still at most {:.1} ms of wall time (stall bound {} ms)",
                sv.hang_ms, stack.max, sv.lockstep_stall_ms
            );
            return;
        }
        let worst = sv
            .silence_ms
            .iter()
            .filter(|(name, _)| e.role.as_deref() != Some(name.as_str()))
            .map(|(_, v)| v.counted)
            .fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "supervision: hang bound {} ms, monitor {} every {} ms; longest counted silence of a healthy role {worst:.1} ms; {} supervisor pauses (longest poll gap {:.1} ms)",
            sv.hang_ms, sv.monitor, sv.poll_ms, sv.supervisor_pauses, sv.max_poll_gap_ms
        );
    }
}

fn render_timing(s: &mut String, t: &crate::report::Timing, wall_s: f64) {
    let _ = writeln!(
        s,
        "timing (us; p50 / p99 / max), stack {}, {} watchdog trips ({} of them the plant's own lateness):",
        t.stack_id, t.watchdog_trips, t.watchdog_trips_plant_late
    );
    let _ = writeln!(
        s,
        "  {:<14} {:>7} {:>7} {:>6}  {:>24}  {:>16}  {:>5}  {:>14}",
        "role", "cycles", "skipped", "missed", "wake lateness", "compute", "CPU", "p99 / floor p99"
    );

    for (name, r) in &t.roles {
        // The stack's lateness next to the bare waker's with the same settings.
        let floor = t
            .floor
            .as_ref()
            .and_then(|f| f.waker_lateness_us.get(name))
            .map_or("-".to_owned(), |f| {
                format!(
                    "{:.1} / {:.1} = {:.2}x",
                    r.wake_lateness_us.p99,
                    f.p99,
                    r.wake_lateness_us.p99 / f.p99.max(1e-3)
                )
            });
        let _ = writeln!(
            s,
            "  {:<14} {:>7} {:>7} {:>6}  {:>7.1} {:>7.1} {:>8.1}  {:>7.1} {:>8.1}  {:>4.0}%  {floor}",
            name,
            r.cycles,
            r.skipped_deadlines,
            r.deadline_misses,
            r.wake_lateness_us.p50,
            r.wake_lateness_us.p99,
            r.wake_lateness_us.max,
            r.compute_us.p50,
            r.compute_us.p99,
            100.0 * r.cpu_s / wall_s.max(1e-9)
        );
    }
    // Deadlines against the bare waker's with the same settings, in the same run.
    if let Some(f) = &t.floor {
        for (name, r) in &t.roles {
            let Some(d) = f.waker_deadlines.get(name) else {
                continue;
            };
            let own = crate::report::Deadlines {
                cycles: r.cycles,
                skipped: r.skipped_deadlines,
                misses: r.deadline_misses,
            };
            let ratio = |a: f64, b: f64| {
                if b > 0.0 {
                    format!("{:.1}x", a / b)
                } else if a > 0.0 {
                    "inf".to_owned()
                } else {
                    "1x".to_owned()
                }
            };
            let skip_rate = |d: &crate::report::Deadlines| {
                d.skipped as f64 / ((d.cycles + d.skipped) as f64).max(1.0)
            };
            let _ = writeln!(
                s,
                "  {name:<14} missed {:.2}% of deadlines, skipped {:.2}%; bare waker {:.2}% / {:.2}%: misses {} the floor's, skips {}",
                100.0 * own.miss_rate(),
                100.0 * skip_rate(&own),
                100.0 * d.miss_rate(),
                100.0 * skip_rate(d),
                ratio(own.miss_rate(), d.miss_rate()),
                ratio(skip_rate(&own), skip_rate(d)),
            );
        }
    }
    let handoff_us = t.floor.as_ref().map(|f| f.handoff_ns.p50 * 1e-3);
    for (name, h) in &t.hops_us {
        let ratio = handoff_us.map_or(String::new(), |f| {
            format!("  p50 = {:.0}x handoff floor", h.p50 / f.max(1e-6))
        });
        let _ = writeln!(
            s,
            "  hop {name:<28} {:>7.1} {:>7.1} {:>8.1}{ratio}",
            h.p50, h.p99, h.max
        );
    }
    let c = &t.cascade_latency_us;
    for (name, h) in [
        ("position sample -> actuation", c.position_to_actuation),
        ("inner sample -> actuation", c.inner_to_actuation),
    ] {
        let _ = writeln!(
            s,
            "  {name:<32} {:>7.1} {:>7.1} {:>8.1}",
            h.p50, h.p99, h.max
        );
    }
}

/// Both joints of a figure, or n/a (right-aligned to the same width) for a window the run did
/// not reach.
fn pair(v: Option<[f64; 2]>, f: impl Fn(f64) -> String) -> String {
    match v {
        Some([a, b]) => format!("{} {}", f(a), f(b)),
        None => {
            let w = f(0.0).len();
            format!("{:>w$} {:>w$}", "n/a", "n/a")
        }
    }
}
