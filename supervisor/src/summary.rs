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
            "{:<5} {:>8}  {:>9.2e} {:>9.2e}  {:>9.2e} {:>9.2e}  {:>7.3} {:>7.3}  {:>7.3}  {:>5}  {:>7.3}",
            c.controller,
            c.stiffness,
            t.rms_qe_w1_rad[0],
            t.rms_qe_w1_rad[1],
            t.max_qe_w1_rad[0],
            t.max_qe_w1_rad[1],
            t.rms_tau_err_w2_nm[0],
            t.rms_tau_err_w2_nm[1],
            t.tau_d_saturated_s,
            if t.diverged { "yes" } else { "no" },
            c.wall_s
        );
    }
    for c in &report.cases {
        if let Some(t) = &c.timing {
            render_timing(&mut s, t, c.wall_s);
        }
    }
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

fn render_timing(s: &mut String, t: &crate::report::Timing, wall_s: f64) {
    let _ = writeln!(
        s,
        "timing (us; p50 / p99 / max), stack {}, {} watchdog trips:",
        t.stack_id, t.watchdog_trips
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
