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
