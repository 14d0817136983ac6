//! `supervisor report DIR [DIR_B]`: a finished run seen again. One directory: its summary and
//! timing table printed as the run printed them, and its plots drawn again from its files
//! (telemetry.csv, the HdrHistogram logs). Two: both summaries, then every numeric tracking
//! and timing figure of each case both runs have, side by side with the ratio B / A, and the
//! configuration keys in which the runs differ.

use crate::report::{CaseReport, Report};
use anyhow::{Context, Result};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// Reads `dir/report.json`.
pub fn load(dir: &Path) -> Result<Report> {
    let path = dir.join("report.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a fjstack report", path.display()))
}

/// The summary of the run in `dir`, with its plots drawn again; returns the text to print.
pub fn single(dir: &Path) -> Result<String> {
    let report = load(dir)?;
    let mut out = crate::summary::render(&report);
    let drawn = redraw(dir, &report)?;
    let _ = writeln!(out, "plots drawn again: {drawn}");
    Ok(out)
}

/// Draws every case's plots again from its telemetry and histogram logs; returns how many.
fn redraw(dir: &Path, report: &Report) -> Result<usize> {
    let mut n = 0;
    for c in &report.cases {
        let tele = dir.join(&c.telemetry);
        let Ok(text) = std::fs::read_to_string(&tele) else {
            continue;
        };
        let rows = fjstack_recorder::telemetry::from_csv(&text)
            .map_err(|e| anyhow::anyhow!("{}: {e}", tele.display()))?;
        let title = format!(
            "{} k = {} Nm/rad ({}, {})",
            c.controller.to_uppercase(),
            c.stiffness,
            report.profile,
            report.clock
        );
        for plot in &c.plots {
            let path = dir.join(plot);
            match Path::new(plot).file_name().and_then(|f| f.to_str()) {
                Some("tracking.svg") => crate::plots::tracking(&path, &title, &rows)?,
                Some("torque.svg") => {
                    crate::plots::torque(&path, &format!("{title}: joint-1 torque, 1-2 s"), &rows)?
                }
                Some("latency.svg") => match path.parent() {
                    Some(case_dir) => crate::run::latency_plots(case_dir, &path, &title)?,
                    None => continue,
                },
                _ => continue,
            }
            n += 1;
        }
    }
    Ok(n)
}

/// Both runs' summaries, then the figures side by side with their ratios and the
/// configuration keys that differ.
pub fn compare(dir_a: &Path, dir_b: &Path) -> Result<String> {
    let (a, b) = (load(dir_a)?, load(dir_b)?);
    let mut out = String::new();
    for (name, dir, r) in [("A", dir_a, &a), ("B", dir_b, &b)] {
        let _ = writeln!(out, "== {name}: {}", dir.display());
        out += &crate::summary::render(r);
        out += "\n";
    }
    let _ = writeln!(out, "== configuration: where B differs from A");
    let mut differ = differences(&run_settings(&a), &run_settings(&b));
    if differ.is_empty() {
        differ.push("  (none)".into());
    }
    for d in differ {
        let _ = writeln!(out, "{d}");
    }
    for ca in &a.cases {
        let Some(cb) = b
            .cases
            .iter()
            .find(|c| c.controller == ca.controller && c.stiffness == ca.stiffness)
        else {
            let _ = writeln!(out, "\n{} k = {}: only in A", ca.controller, ca.stiffness);
            continue;
        };
        let _ = writeln!(
            out,
            "\n== {} k = {}: figures of A and B, ratio B / A",
            ca.controller, ca.stiffness
        );
        let _ = writeln!(
            out,
            "  {:<58} {:>12} {:>12} {:>8}",
            "figure", "A", "B", "B / A"
        );
        let fb: BTreeMap<String, f64> = figures(cb).into_iter().collect();
        for (key, va) in &figures(ca) {
            let Some(vb) = fb.get(key) else { continue };
            let _ = writeln!(
                out,
                "  {key:<58} {:>12} {:>12} {:>8}",
                num(*va),
                num(*vb),
                ratio(*va, *vb)
            );
        }
    }
    for cb in &b.cases {
        if !a
            .cases
            .iter()
            .any(|c| c.controller == cb.controller && c.stiffness == cb.stiffness)
        {
            let _ = writeln!(out, "\n{} k = {}: only in B", cb.controller, cb.stiffness);
        }
    }
    Ok(out)
}

/// The settings a run was made with: profile, clock and the effective configuration.
fn run_settings(r: &Report) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("profile".into(), r.profile.clone());
    m.insert("clock".into(), r.clock.clone());
    flatten("config", &r.config, &mut |k, v| {
        m.insert(k, v.to_string());
    });
    m
}

/// Keys whose values differ, or that only one side has, as printable lines.
fn differences(a: &BTreeMap<String, String>, b: &BTreeMap<String, String>) -> Vec<String> {
    let none = "(absent)".to_string();
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    keys.into_iter()
        .filter_map(|k| {
            let (va, vb) = (a.get(k).unwrap_or(&none), b.get(k).unwrap_or(&none));
            (va != vb).then(|| format!("  {k}: {va} -> {vb}"))
        })
        .collect()
}

/// Every numeric tracking and timing figure of a case by dotted path, tracking first. Lists
/// longer than two (the watchdog trip times) and the stack id are left out: they are not
/// figures to compare.
fn figures(c: &CaseReport) -> Vec<(String, f64)> {
    let mut m = Vec::new();
    let mut put = |k: String, v: &Value| {
        if let Some(x) = v.as_f64() {
            m.push((k, x));
        }
    };
    let tracking = serde_json::to_value(&c.tracking).unwrap_or(Value::Null);
    flatten("tracking", &tracking, &mut put);
    if let Some(t) = &c.timing {
        let timing = serde_json::to_value(t).unwrap_or(Value::Null);
        flatten("timing", &timing, &mut put);
    }
    m.push(("wall_s".into(), c.wall_s));
    m
}

/// Calls `f` for every leaf of `v` with its dotted path; arrays of two are joints `[1]`, `[2]`.
fn flatten(prefix: &str, v: &Value, f: &mut impl FnMut(String, &Value)) {
    match v {
        Value::Object(o) => {
            for (k, x) in o {
                flatten(&format!("{prefix}.{k}"), x, f);
            }
        }
        Value::Array(a) if a.len() <= 2 => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}[{}]", i + 1), x, f);
            }
        }
        Value::Array(_) => {}
        leaf => f(prefix.to_owned(), leaf),
    }
}

fn num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e12 {
        format!("{v:.0}")
    } else if (1.0..1e6).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.4e}")
    }
}

fn ratio(a: f64, b: f64) -> String {
    if a == b {
        "1".into()
    } else if a == 0.0 {
        "-".into()
    } else {
        format!("{:.3}", b / a)
    }
}
