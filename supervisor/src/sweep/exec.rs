//! Running a sweep's combinations on all cores, and what it writes: `sweep.json`, `sweep.csv`,
//! a summary, a plot of one criterion's margin over two axes. Shards write the same files for
//! their share; `--merge` joins them into exactly what one run writes.

use super::plan::{describe, SweepPlan};
use crate::criteria::{self, Outcome};
use crate::report::{CaseReport, RatesHz};
use crate::sim::run_case;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// One case of a combination: its tracking figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepCase {
    /// `spa`, `erf` or `sme`.
    pub controller: String,
    /// Joint stiffness (Nm/rad).
    pub stiffness: f64,
    /// Tracking figures.
    pub tracking: crate::report::Tracking,
}

/// One criterion of a combination.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepVerdict {
    /// `A1` .. `A8`.
    pub id: String,
    /// The outcome.
    pub outcome: Outcome,
    /// Worst value / limit, below 1 holds; null where not a ratio or not judged.
    pub margin: Option<f64>,
}

/// One combination's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepCombination {
    /// Index in the full cross product.
    pub index: usize,
    /// The varied values, by key.
    pub values: serde_json::Map<String, serde_json::Value>,
    /// No required criterion failed.
    pub pass: bool,
    /// The criteria.
    pub criteria: Vec<SweepVerdict>,
    /// The cases.
    pub cases: Vec<SweepCase>,
}

/// `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepReport {
    /// [`super::SCHEMA`].
    pub schema: String,
    /// The sweep file's name.
    pub file: String,
    /// The profile it was laid over.
    pub profile: String,
    /// The varied keys.
    pub keys: Vec<String>,
    /// Size of the full cross product.
    pub combinations_total: usize,
    /// The share this file holds (absent for a whole sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    /// The combinations, by index.
    pub combinations: Vec<SweepCombination>,
}

fn to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// Runs every case of the plan's combinations on `jobs` workers; the results do not depend on
/// `jobs` (each case is deterministic, the results are put back in plan order).
pub fn execute(
    plan: &SweepPlan,
    jobs: usize,
    progress: crate::progress::ProgressMode,
) -> SweepReport {
    let work: Vec<(usize, usize)> = plan
        .combinations
        .iter()
        .enumerate()
        .flat_map(|(c, comb)| (0..comb.cases.len()).map(move |k| (c, k)))
        .collect();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<crate::sim::CaseRun>>> = Mutex::new(vec![None; work.len()]);
    let shown = crate::progress::Cases::start(progress, work.len());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, work.len().max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(c, k)) = work.get(i) else { break };
                let (ctrl, cfg) = &plan.combinations[c].cases[k];
                let run = run_case(cfg, *ctrl);
                shown.case_done(&format!(
                    "combination {} {} k = {}",
                    plan.combinations[c].index,
                    ctrl.name(),
                    cfg.plant.stiffness[0]
                ));
                results.lock().expect("no worker panics holding the lock")[i] = Some(run);
            });
        }
    });
    let mut runs = results
        .into_inner()
        .expect("workers joined")
        .into_iter()
        .map(|r| r.expect("every case ran"));
    let combinations = plan
        .combinations
        .iter()
        .map(|comb| {
            let reports: Vec<CaseReport> = comb
                .cases
                .iter()
                .map(|(ctrl, cfg)| {
                    let run = runs.next().expect("one run per case");
                    let s = &run.schedule;
                    CaseReport {
                        controller: ctrl.name().into(),
                        stiffness: cfg.plant.stiffness[0],
                        rates_hz: RatesHz {
                            position: s.position_hz(),
                            torque: s.torque_hz(),
                            switching: f64::from(s.base_hz),
                        },
                        tracking: run.tracking,
                        telemetry: String::new(),
                        plots: Vec::new(),
                        wall_s: 0.0,
                        timing: None,
                        recording: None,
                    }
                })
                .collect();
            let verdicts = criteria::judge(plan.profile, &reports);
            SweepCombination {
                index: comb.index,
                values: plan
                    .keys
                    .iter()
                    .zip(&comb.values)
                    .map(|(k, v)| (k.clone(), to_json(v)))
                    .collect(),
                pass: criteria::all_hold(&verdicts),
                criteria: verdicts
                    .into_iter()
                    .map(|v| SweepVerdict {
                        id: v.id,
                        outcome: v.outcome,
                        margin: v.margin,
                    })
                    .collect(),
                cases: reports
                    .into_iter()
                    .map(|c| SweepCase {
                        controller: c.controller,
                        stiffness: c.stiffness,
                        tracking: c.tracking,
                    })
                    .collect(),
            }
        })
        .collect();
    SweepReport {
        schema: super::SCHEMA.into(),
        file: plan.file.clone(),
        profile: plan.profile.name().into(),
        keys: plan.keys.clone(),
        combinations_total: plan.total,
        shard: plan.shard.map(|s| format!("{}/{}", s.index, s.count)),
        combinations,
    }
}

/// Joins shard reports into the report of the whole sweep; refuses shards of different
/// sweeps, overlapping shards and missing combinations.
pub fn merge(parts: Vec<SweepReport>) -> anyhow::Result<SweepReport> {
    let first = parts.first().context("no shard to merge")?.clone();
    let mut all: Vec<SweepCombination> = Vec::new();
    for p in parts {
        if (
            &p.schema,
            &p.file,
            &p.profile,
            &p.keys,
            p.combinations_total,
        ) != (
            &first.schema,
            &first.file,
            &first.profile,
            &first.keys,
            first.combinations_total,
        ) {
            anyhow::bail!(
                "shard {:?} is of another sweep than {:?}",
                p.shard,
                first.shard
            );
        }
        all.extend(p.combinations);
    }
    all.sort_by_key(|c| c.index);
    for (i, c) in all.iter().enumerate() {
        if c.index != i {
            anyhow::bail!(
                "combination {i} is {} (shards overlap or one is missing)",
                if c.index > i { "missing" } else { "twice" }
            );
        }
    }
    if all.len() != first.combinations_total {
        anyhow::bail!(
            "{} of {} combinations: a shard is missing",
            all.len(),
            first.combinations_total
        );
    }
    Ok(SweepReport {
        shard: None,
        combinations: all,
        ..first
    })
}

/// The CSV of a report: one row per combination and case.
pub fn to_csv(r: &SweepReport) -> String {
    let mut s = String::from("combination");
    for k in &r.keys {
        s += &format!(",{k}");
    }
    s += ",controller,stiffness,rms_qe_w1_1_rad,rms_qe_w1_2_rad,max_qe_w1_1_rad,max_qe_w1_2_rad,\
rms_tau_err_w2_1_nm,rms_tau_err_w2_2_nm,tau_d_saturated_s,diverged,combination_pass\n";
    let pair = |v: Option<[f64; 2]>| v.map_or(",".to_owned(), |v| format!("{:e},{:e}", v[0], v[1]));
    for c in &r.combinations {
        for case in &c.cases {
            let t = &case.tracking;
            s += &c.index.to_string();
            for k in &r.keys {
                s += &format!(",{}", c.values[k]);
            }
            s += &format!(
                ",{},{},{},{},{},{:e},{},{}\n",
                case.controller,
                case.stiffness,
                pair(t.rms_qe_w1_rad),
                pair(t.max_qe_w1_rad),
                pair(t.rms_tau_err_w2_nm),
                t.tau_d_saturated_s,
                t.diverged,
                c.pass
            );
        }
    }
    s
}

/// The summary: combinations passing, and per criterion the worst margin and where.
pub fn summary(r: &SweepReport) -> String {
    let passing = r.combinations.iter().filter(|c| c.pass).count();
    let mut s = format!(
        "sweep {}: {} of {} combinations pass{}\n",
        r.file,
        passing,
        r.combinations.len(),
        r.shard
            .as_ref()
            .map_or(String::new(), |s| format!(" (shard {s})"))
    );
    s += "criterion  worst value/limit  failing  at\n";
    let ids: Vec<String> = r
        .combinations
        .first()
        .map(|c| c.criteria.iter().map(|v| v.id.clone()).collect())
        .unwrap_or_default();
    for id in ids {
        let of = |c: &SweepCombination| c.criteria.iter().find(|v| v.id == id).cloned();
        let judged: Vec<_> = r
            .combinations
            .iter()
            .filter_map(|c| of(c).map(|v| (c, v)))
            .filter(|(_, v)| v.outcome != Outcome::NotApplicable)
            .collect();
        if judged.is_empty() {
            s += &format!("{id:<10} n/a\n");
            continue;
        }
        let failing = judged
            .iter()
            .filter(|(_, v)| v.outcome == Outcome::Fail)
            .count();
        // No margin (a divergence) is the worst.
        let worst = judged
            .iter()
            .max_by(|a, b| {
                let m = |v: &SweepVerdict| v.margin.unwrap_or(f64::INFINITY);
                m(&a.1).total_cmp(&m(&b.1))
            })
            .expect("judged is not empty");
        let values: Vec<toml::Value> = r
            .keys
            .iter()
            .map(|k| {
                toml::Value::try_from(&worst.0.values[k]).unwrap_or(toml::Value::Boolean(false))
            })
            .collect();
        let note = if worst.1.outcome == Outcome::NotRequired {
            " (not required)"
        } else {
            ""
        };
        s += &format!(
            "{id:<10} {:<18} {failing:<8} combination {} ({}){note}\n",
            worst
                .1
                .margin
                .map_or("none".to_owned(), |m| format!("{m:.2}")),
            worst.0.index,
            describe(&r.keys, &values)
        );
    }
    s
}

/// The margins of criterion `id` over keys `x` and `y`: the worst over the other keys.
pub fn grid(
    r: &SweepReport,
    id: &str,
    x: &str,
    y: &str,
) -> (Vec<String>, Vec<String>, Vec<Vec<Option<f64>>>) {
    let axis = |k: &str| {
        let mut v: Vec<serde_json::Value> = Vec::new();
        for c in &r.combinations {
            if !v.contains(&c.values[k]) {
                v.push(c.values[k].clone());
            }
        }
        v
    };
    let (xs, ys) = (axis(x), axis(y));
    let mut cells = vec![vec![None::<f64>; xs.len()]; ys.len()];
    for c in &r.combinations {
        let xi = xs
            .iter()
            .position(|v| *v == c.values[x])
            .expect("on the axis");
        let yi = ys
            .iter()
            .position(|v| *v == c.values[y])
            .expect("on the axis");
        if let Some(m) = c
            .criteria
            .iter()
            .find(|v| v.id == id)
            .and_then(|v| v.margin)
        {
            let cell = &mut cells[yi][xi];
            *cell = Some(cell.map_or(m, |old: f64| old.max(m)));
        }
    }
    let names = |v: Vec<serde_json::Value>| v.iter().map(|x| x.to_string()).collect();
    (names(xs), names(ys), cells)
}

/// Writes `sweep.json`, `sweep.csv` and the margin plot of `plot` (criterion, x key, y key)
/// into `out`; returns the plot's files.
pub fn write(
    out: &Path,
    r: &SweepReport,
    plot: Option<(&str, &str, &str)>,
) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json = serde_json::to_string_pretty(r).context("serialising sweep.json")? + "\n";
    std::fs::write(out.join("sweep.json"), json).context("writing sweep.json")?;
    std::fs::write(out.join("sweep.csv"), to_csv(r)).context("writing sweep.csv")?;
    let mut files = Vec::new();
    if let Some((id, x, y)) = plot {
        let (xs, ys, cells) = grid(r, id, x, y);
        let path = out.join(format!("margin-{id}.svg"));
        crate::plots::margin_grid(
            &path,
            &format!(
                "{id} over {} combinations of {}",
                r.combinations.len(),
                r.file
            ),
            (x, &xs),
            (y, &ys),
            &cells,
        )?;
        files = crate::plots::with_png(vec![path.display().to_string()]);
    }
    Ok(files)
}
