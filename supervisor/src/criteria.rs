//! The acceptance criteria A1-A8 of MODEL.md section 8, judged on the cases of one report.
//!
//! A criterion applies when the cases it compares were run (stiffness exactly 1e4 or 1e3)
//! over the whole 4-s trajectory.
//! A6 is required by the `paper` profile only: with the 1 kHz deadbeat outer loop the SME is
//! well damped and tracks torque better than the ERF (MODEL.md 10, 13), so Fig 8 does not occur.

use crate::report::CaseReport;
use fjstack_contract::Profile;
use serde::{Deserialize, Serialize};

/// Outcome of one criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Held.
    Pass,
    /// Violated.
    Fail,
    /// Judged but not required by this profile; reported for information.
    NotRequired,
    /// The cases it needs were not run.
    NotApplicable,
}

/// The verdict of one criterion, with the figures it rests on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// `A1` .. `A8`.
    pub id: String,
    /// What it checks.
    pub claim: String,
    /// The outcome.
    pub outcome: Outcome,
    /// Figures and limits, on one line.
    pub detail: String,
    /// The worst figure over its limit, oriented so that below 1 holds (a lower bound is
    /// inverted: limit / value); null where it was not judged or is not a ratio (a
    /// divergence, a saturation, a run that never reached the window).
    #[serde(default)]
    pub margin: Option<f64>,
}

const K_HIGH: f64 = 1e4;
const K_LOW: f64 = 1e3;

/// The case of `ctrl` at `k`, if it ran the whole trajectory (or diverged trying): a shorter
/// run does not cover the windows the criteria are defined on.
fn find<'a>(cases: &'a [CaseReport], ctrl: &str, k: f64) -> Option<&'a CaseReport> {
    cases.iter().find(|c| {
        c.controller == ctrl
            && c.stiffness == k
            && (c.tracking.diverged || c.tracking.t_end_s >= 3.99)
    })
}

/// One check: holds, its figures on one line, its margin (value / limit, below 1 holds).
type Part = (bool, String, f64);

struct Judge {
    out: Vec<Verdict>,
}

impl Judge {
    fn push(&mut self, id: &str, claim: &str, result: Option<Part>, required: bool) {
        let margin = result.as_ref().map(|p| p.2).filter(|m| m.is_finite());
        let result = result.map(|(ok, d, _)| (ok, d));
        let (outcome, detail) = match result {
            None => (
                Outcome::NotApplicable,
                "needs cases not run (over the whole 4-s trajectory)".to_owned(),
            ),
            Some((ok, d)) if !required => (
                Outcome::NotRequired,
                format!("{} ({d})", if ok { "holds" } else { "does not hold" }),
            ),
            Some((true, d)) => (Outcome::Pass, d),
            Some((false, d)) => (Outcome::Fail, d),
        };
        self.out.push(Verdict {
            id: id.into(),
            claim: claim.into(),
            outcome,
            detail,
            margin,
        });
    }
}

/// A7's limit on the ERF's torque error: 3 Nm below 40 kHz switching, 1.5 Nm at or above it
/// (MODEL.md 8: 3 Nm at 20 kHz, 1.5 Nm at 50 kHz; the bias scales with Ts / L).
pub fn a7_limit(switching_hz: f64) -> f64 {
    if switching_hz >= 40_000.0 {
        1.5
    } else {
        3.0
    }
}

/// Judges A1-A8 on `cases` for `profile`.
pub fn judge(profile: Profile, cases: &[CaseReport]) -> Vec<Verdict> {
    let mut j = Judge { out: Vec::new() };
    let fmt2 = |v: [f64; 2]| format!("{:.2e}/{:.2e}", v[0], v[1]);

    // A1: no divergence, no saturation after 0.5 s, max |q_e| on W1 < 5e-3 (SPA at 1e4:
    // divergence and saturation only, MODEL.md 10 A1 note).
    let a1: Vec<_> = [
        ("erf", K_HIGH),
        ("erf", K_LOW),
        ("sme", K_HIGH),
        ("sme", K_LOW),
        ("spa", K_HIGH),
    ]
    .iter()
    .filter_map(|(c, k)| find(cases, c, *k))
    .map(|c| {
        let t = &c.tracking;
        let max = or_nan(t.max_qe_w1_rad);
        let bounded = c.controller == "spa" || max.iter().all(|e| *e < 5e-3);
        let ok = !t.diverged && t.tau_d_saturated_s == 0.0 && bounded;
        let margin = if t.diverged || t.tau_d_saturated_s > 0.0 {
            f64::INFINITY
        } else if c.controller == "spa" {
            0.0
        } else {
            max[0].max(max[1]) / 5e-3
        };
        (
            ok,
            format!(
                "{}@{}: max {} sat {:.3}s",
                c.controller,
                c.stiffness,
                fmt2(max),
                t.tau_d_saturated_s
            ),
            margin,
        )
    })
    .collect();
    let a1 = combine(a1);
    j.push("A1", "no divergence; no tau_d saturation after 0.5 s; max|q_e| on W1 < 5e-3 rad (ERF, SME; SPA at 1e4: no divergence or saturation)", a1, true);

    // A2: RMS q_e on W1 <= 2e-3 for ERF and SME at 1e4.
    let a2: Vec<_> = ["erf", "sme"]
        .iter()
        .filter_map(|c| find(cases, c, K_HIGH))
        .map(|c| {
            let r = or_nan(c.tracking.rms_qe_w1_rad);
            (
                r.iter().all(|e| *e <= 2e-3),
                format!("{} {} <= 2e-3", c.controller, fmt2(r)),
                r[0].max(r[1]) / 2e-3,
            )
        })
        .collect();
    let a2 = combine(a2);
    j.push(
        "A2",
        "k = 1e4: RMS q_e on W1 <= 2e-3 rad per joint (ERF, SME)",
        a2,
        true,
    );

    let ratio = |a: &CaseReport, b: &CaseReport| {
        let (x, y) = (
            or_nan(a.tracking.rms_qe_w1_rad),
            or_nan(b.tracking.rms_qe_w1_rad),
        );
        [x[0] / y[0], x[1] / y[1]]
    };
    // A3: SPA / ERF <= 4 at 1e4.
    let a3 = find(cases, "spa", K_HIGH)
        .zip(find(cases, "erf", K_HIGH))
        .map(|(s, e)| {
            let r = ratio(s, e);
            (
                r.iter().all(|v| *v <= 4.0),
                format!("SPA/ERF {:.2}/{:.2} <= 4", r[0], r[1]),
                r[0].max(r[1]) / 4.0,
            )
        });
    j.push(
        "A3",
        "C1: RMS_SPA / RMS_ERF on W1 at k = 1e4 <= 4 per joint",
        a3,
        true,
    );

    // A4: SPA / ERF >= 10 at 1e3, and the SPA saturates tau_d repeatedly.
    let a4 = find(cases, "spa", K_LOW)
        .zip(find(cases, "erf", K_LOW))
        .map(|(s, e)| {
            let r = ratio(s, e);
            let n = s.tracking.tau_d_saturation_episodes;
            (
                r.iter().all(|v| *v >= 10.0) && n >= 2,
                format!(
                    "SPA/ERF {:.1}/{:.1} >= 10; SPA saturation episodes {n} >= 2",
                    r[0], r[1]
                ),
                (10.0 / r[0].min(r[1])).max(2.0 / n as f64),
            )
        });
    j.push(
        "A4",
        "C2: RMS_SPA / RMS_ERF on W1 at k = 1e3 >= 10 per joint, SPA saturates tau_d repeatedly",
        a4,
        true,
    );

    // A5: RMS(1e3) / RMS(1e4) <= 2 for ERF and SME.
    let a5: Vec<_> = ["erf", "sme"]
        .iter()
        .filter_map(|c| find(cases, c, K_LOW).zip(find(cases, c, K_HIGH)))
        .map(|(lo, hi)| {
            let r = ratio(lo, hi);
            (
                r.iter().all(|v| *v <= 2.0),
                format!("{} {:.2}/{:.2} <= 2", lo.controller, r[0], r[1]),
                r[0].max(r[1]) / 2.0,
            )
        })
        .collect();
    let a5 = combine(a5);
    j.push(
        "A5",
        "C3: RMS(k = 1e3) / RMS(k = 1e4) on W1 <= 2 per joint (ERF, SME)",
        a5,
        true,
    );

    // A6: SME / ERF torque error, joint 1, W2, k = 1e3 >= 2.
    let a6 = find(cases, "sme", K_LOW)
        .zip(find(cases, "erf", K_LOW))
        .map(|(s, e)| {
            let r =
                or_nan(s.tracking.rms_tau_err_w2_nm)[0] / or_nan(e.tracking.rms_tau_err_w2_nm)[0];
            (r >= 2.0, format!("SME/ERF {r:.2} >= 2"), 2.0 / r)
        });
    j.push(
        "A6",
        "C4: RMS(tau_1 - tau_d1) on W2 at k = 1e3, SME / ERF >= 2",
        a6,
        profile == Profile::Paper,
    );

    // A7: ERF at 1e3 torque error on W2.
    let a7 = find(cases, "erf", K_LOW).map(|e| {
        let lim = a7_limit(e.rates_hz.switching);
        let r = or_nan(e.tracking.rms_tau_err_w2_nm);
        (
            r.iter().all(|v| *v <= lim),
            format!("{:.2}/{:.2} Nm <= {lim} Nm", r[0], r[1]),
            r[0].max(r[1]) / lim,
        )
    });
    j.push(
        "A7",
        "ERF at k = 1e3: RMS(tau - tau_d) on W2 <= 3 Nm (20 kHz) or 1.5 Nm (>= 40 kHz)",
        a7,
        true,
    );

    // A8: start-up max |q_e1| on [0, 0.5] in [3e-3, 1.5e-2] for ERF and SME at both k.
    let a8: Vec<_> = [
        ("erf", K_HIGH),
        ("erf", K_LOW),
        ("sme", K_HIGH),
        ("sme", K_LOW),
    ]
    .iter()
    .filter_map(|(c, k)| find(cases, c, *k))
    .map(|c| {
        let v = c.tracking.startup_max_qe1_rad.unwrap_or(f64::NAN);
        (
            (3e-3..=1.5e-2).contains(&v),
            format!("{}@{} {v:.2e}", c.controller, c.stiffness),
            (v / 1.5e-2).max(3e-3 / v),
        )
    })
    .collect();
    let a8 = combine(a8);
    j.push(
        "A8",
        "start-up max|q_e1| on [0, 0.5] s in [3e-3, 1.5e-2] rad (ERF, SME, both k)",
        a8,
        true,
    );
    j.out
}

/// A figure of a case that diverged before its window has none: it fails every bound.
fn or_nan(v: Option<[f64; 2]>) -> [f64; 2] {
    v.unwrap_or([f64::NAN; 2])
}

/// Joins per-case checks: all must hold, the worst margin counts; `None` if no case applied.
fn combine(parts: Vec<Part>) -> Option<Part> {
    (!parts.is_empty()).then(|| {
        let ok = parts.iter().all(|p| p.0);
        // NaN (a figure the run never reached) is the worst of all.
        let margin = parts
            .iter()
            .map(|p| if p.2.is_nan() { f64::INFINITY } else { p.2 })
            .fold(f64::NEG_INFINITY, f64::max);
        (
            ok,
            parts
                .into_iter()
                .map(|p| p.1)
                .collect::<Vec<_>>()
                .join("; "),
            margin,
        )
    })
}

/// True if no required criterion failed.
pub fn all_hold(verdicts: &[Verdict]) -> bool {
    verdicts.iter().all(|v| v.outcome != Outcome::Fail)
}
