//! The `sim` command: checks every case's configuration first, runs the cases (in parallel,
//! one per core), then writes the report, telemetry and plots.

use crate::cli::{SimArgs, UsageError};
use crate::report::{CaseReport, EndingReport, RatesHz, Report, SCHEMA};
use crate::sim::{run_case, CaseRun};
use crate::{criteria, plots};
use anyhow::Context;
use fjstack_contract::{Config, Controller};
use fjstack_recorder::telemetry;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// A checked request: every case's configuration has been validated.
#[derive(Debug, Clone)]
pub struct SimPlan {
    /// The configuration before the per-case stiffness.
    pub config: Config,
    /// The cases: controller and its configuration (with the case's stiffness).
    pub cases: Vec<(Controller, Config)>,
    /// Output directory.
    pub out: PathBuf,
    /// How progress over the cases is shown.
    pub progress: crate::progress::ProgressMode,
}

/// Turns the command line into a plan, or a usage error; nothing is written.
pub fn plan(args: &SimArgs) -> Result<SimPlan, UsageError> {
    let mut config = crate::cli::load_config(args.config.as_deref(), args.profile)?;
    if let Some(d) = args.drive {
        config.drive.kind = d;
    }
    let mut controllers = args.controller.0.clone();
    if controllers.len() > 1 {
        // `all` behind a drive: the ERF, which needs the inverters, is left out, and said so.
        let (kept, refused): (Vec<Controller>, Vec<Controller>) = controllers
            .iter()
            .partition(|c| config.refuses(**c).is_none());
        for c in &refused {
            eprintln!(
                "sim: {} left out: {}",
                c.name(),
                config.refuses(*c).unwrap_or_default()
            );
        }
        controllers = kept;
    }
    if let Some(why) = controllers.iter().find_map(|c| config.refuses(*c)) {
        return Err(UsageError::Option(format!("--controller: {why}")));
    }
    let mut cases = Vec::new();
    for &c in &controllers {
        for &k in &args.stiffness.0 {
            cases.push((c, config.with_stiffness(k)?));
        }
    }
    Ok(SimPlan {
        config,
        cases,
        out: args.out.clone(),
        progress: args.progress,
    })
}

/// Runs the cases of a plan, each on its own worker, in plan order in the result.
pub fn run_cases(plan: &SimPlan) -> Vec<(CaseRun, f64)> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(plan.cases.len());
    let next = AtomicUsize::new(0);
    let cases_done = crate::progress::Cases::start(plan.progress, plan.cases.len());
    let results: Mutex<Vec<Option<(CaseRun, f64)>>> = Mutex::new(vec![None; plan.cases.len()]);
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some((ctrl, cfg)) = plan.cases.get(i) else {
                    break;
                };
                let start = Instant::now();
                let run = run_case(cfg, *ctrl);
                let wall = start.elapsed().as_secs_f64();
                cases_done.case_done(&format!("{} k = {}", ctrl.name(), cfg.plant.stiffness[0]));
                results
                    .lock()
                    .expect("no worker panics while holding the lock")[i] = Some((run, wall));
            });
        }
    });
    results
        .into_inner()
        .expect("workers joined")
        .into_iter()
        .flatten()
        .collect()
}

/// Directory name of a case, relative to the output directory.
pub fn case_dir(ctrl: Controller, k: f64) -> String {
    format!("{}-k{}", ctrl.name(), k)
}

/// Writes a case's telemetry and plots; returns its report entry.
pub fn write_case(
    out: &Path,
    ctrl: Controller,
    cfg: &Config,
    run: &CaseRun,
    wall_s: f64,
) -> anyhow::Result<CaseReport> {
    let k = cfg.plant.stiffness[0];
    let dir = case_dir(ctrl, k);
    std::fs::create_dir_all(out.join(&dir))
        .with_context(|| format!("creating {}", out.join(&dir).display()))?;
    let tele = format!("{dir}/telemetry.csv");
    std::fs::write(out.join(&tele), telemetry::to_csv(&run.telemetry))
        .with_context(|| format!("writing {tele}"))?;
    let mcap = format!("{dir}/telemetry.mcap");
    std::fs::write(out.join(&mcap), telemetry::to_mcap(&run.telemetry)?)
        .with_context(|| format!("writing {mcap}"))?;
    let title = format!(
        "{} k = {k} Nm/rad ({} profile)",
        ctrl.name().to_uppercase(),
        cfg.profile.name()
    );
    let track = format!("{dir}/tracking.svg");
    plots::tracking(&out.join(&track), &title, &run.telemetry)?;
    let torque = format!("{dir}/torque.svg");
    plots::torque(
        &out.join(&torque),
        &format!("{title}: joint-1 torque, 1-2 s"),
        &run.telemetry,
    )?;
    let s = &run.schedule;
    Ok(CaseReport {
        controller: ctrl.name().into(),
        stiffness: k,
        rates_hz: RatesHz {
            position: s.position_hz(),
            torque: s.torque_hz(),
            switching: f64::from(s.base_hz),
        },
        tracking: run.tracking.clone(),
        telemetry: tele,
        plots: plots::with_png(vec![track, torque]),
        wall_s,
        timing: None,
        recording: None,
    })
}

/// Assembles and writes `report.json`.
pub fn write_report(
    out: &Path,
    config: &Config,
    clock: &str,
    cases: Vec<CaseReport>,
) -> anyhow::Result<Report> {
    let report = assemble_report(config, clock, cases)?;
    write_report_value(out, &report)?;
    Ok(report)
}

/// The report of a completed run of `cases`.
pub fn assemble_report(
    config: &Config,
    clock: &str,
    cases: Vec<CaseReport>,
) -> anyhow::Result<Report> {
    Ok(Report {
        schema: SCHEMA.into(),
        profile: config.profile.name().into(),
        clock: clock.into(),
        criteria: criteria::judge(config.profile, &cases),
        cases,
        config: serde_json::to_value(config).context("serialising the configuration")?,
        ending: EndingReport::completed(),
        faults: None,
        supervision: None,
    })
}

/// Writes `report` as `out/report.json`.
pub fn write_report_value(out: &Path, report: &Report) -> anyhow::Result<()> {
    let path = out.join("report.json");
    let text = serde_json::to_string_pretty(report).context("serialising the report")?;
    std::fs::write(&path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Runs a plan and writes everything into its output directory.
pub fn execute(plan: &SimPlan) -> anyhow::Result<Report> {
    std::fs::create_dir_all(&plan.out)
        .with_context(|| format!("creating {}", plan.out.display()))?;
    let runs = run_cases(plan);
    let mut cases = Vec::new();
    for ((ctrl, cfg), (run, wall)) in plan.cases.iter().zip(&runs) {
        cases.push(write_case(&plan.out, *ctrl, cfg, run, *wall)?);
    }
    write_report(&plan.out, &plan.config, "offline", cases)
}
