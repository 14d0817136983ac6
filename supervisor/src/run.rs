//! The `run` command: one case on the multi-process stack, reported in the same schema as
//! `sim` plus the roles' timing.

use crate::cli::{RunArgs, UsageError};
use crate::ending::Ending;
use crate::plots;
use crate::report::{Cascade, CaseReport, Hist, RatesHz, RoleTiming, Timing};
use crate::simulate::{case_dir, write_report_value};
use crate::stack::{Launch, RoleSpec, StackRun};
use anyhow::Context;
use fjstack_contract::drive::DriveKind;
use fjstack_contract::fault::RoleFault;
use fjstack_contract::messages::RoleId;
use fjstack_contract::messages::{hist, RoleStats};
use fjstack_contract::{Config, Controller};
use fjstack_recorder::telemetry;
use fjstack_runtime::process::ClockKind;
use fjstack_runtime::Schedule;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A checked `run` request.
#[derive(Debug, Clone)]
pub struct RunPlan {
    /// Configuration of the case (stiffness and duration applied).
    pub config: Config,
    /// Controller.
    pub controller: Controller,
    /// Clock.
    pub clock: ClockKind,
    /// Output directory.
    pub out: PathBuf,
    /// Stack id.
    pub stack_id: String,
    /// Roles an outside process provides.
    pub external: Vec<String>,
    /// How long to wait for them to attach.
    pub attach_timeout: Duration,
    /// Faults to inject.
    pub faults: Vec<RoleFault>,
    /// How progress is shown while the stack runs.
    pub progress: crate::progress::ProgressMode,
    /// Live view address (`--live`).
    pub live: Option<String>,
}

/// Turns the command line into a plan, or a usage error; nothing is written.
pub fn plan(args: &RunArgs) -> Result<RunPlan, UsageError> {
    let mut config = crate::cli::load_config(args.config.as_deref(), args.profile)?
        .with_stiffness(args.stiffness)?;
    if let Some(d) = args.drive {
        config.drive.kind = d;
    }
    if let Some(d) = args.duration {
        config.sim.duration = d;
        config.validate()?;
    }
    let stack_id = args.stack_id.clone().unwrap_or_else(|| {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis());
        format!("s{}-{}", std::process::id(), t % 100_000_000)
    });
    if let Some(why) = config.refuses(args.controller) {
        return Err(UsageError::Option(format!(
            "--controller {}: {why}",
            args.controller.name()
        )));
    }
    let runs_current = config.runs_current_loop(args.controller);
    for role in &args.external {
        if role == "current-loop" && !runs_current {
            return Err(UsageError::Option(format!(
                "--external current-loop: the {} runs no current loop{}",
                args.controller.name().to_uppercase(),
                if config.drive.kind == DriveKind::None {
                    ""
                } else {
                    " behind a drive"
                }
            )));
        }
    }
    for f in &args.fault {
        if !crate::cli::ROLES.contains(&f.role.as_str()) {
            return Err(UsageError::Option(format!(
                "--fault {f}: role '{}' must be one of {}",
                f.role,
                crate::cli::ROLES.join(", ")
            )));
        }
        if f.role == "current-loop" && !runs_current {
            return Err(UsageError::Option(format!(
                "--fault {f}: the {} runs no current loop{}",
                args.controller.name().to_uppercase(),
                if config.drive.kind == DriveKind::None {
                    ""
                } else {
                    " behind a drive"
                }
            )));
        }
        if f.spec.at_s >= config.sim.duration {
            return Err(UsageError::Option(format!(
                "--fault {f}: {} s is not before the end of the run ({} s)",
                f.spec.at_s, config.sim.duration
            )));
        }
        let external = args.external.contains(&f.role);
        if external && !f.spec.kind.by_supervisor() {
            eprintln!(
                "supervisor: --fault {f}: external {} gets `--fault {}` among its arguments; it injects the fault only if it implements it",
                f.role, f.spec
            );
        }
    }
    // A stack id in use is refused before anything is written.
    if let Ok(info) = crate::stacks::inspect(&stack_id) {
        if info.live() {
            let who = info
                .pid_of("supervisor")
                .map_or(String::new(), |p| format!(" (supervisor pid {p})"));
            return Err(UsageError::Option(format!(
                "stack id {stack_id} is in use by a live stack{who}; choose another --stack-id"
            )));
        }
    }
    Ok(RunPlan {
        config,
        controller: args.controller,
        clock: args.clock,
        out: args.out.clone(),
        stack_id,
        external: args.external.clone(),
        attach_timeout: Duration::from_secs_f64(args.attach_timeout),
        faults: args.fault.clone(),
        progress: args.progress,
        live: args.live.clone(),
    })
}

/// Exit code of a run whose role failed.
pub const EXIT_ROLE_FAILED: u8 = 3;
/// Exit code of a run interrupted by signal `sig` (130 for Ctrl-C).
pub fn exit_interrupted(sig: i32) -> u8 {
    (128 + sig).clamp(0, 255) as u8
}

/// Runs the plan; returns the report's path and the process exit code.
pub fn execute(plan: &RunPlan) -> anyhow::Result<(crate::report::Report, u8)> {
    let k = plan.config.plant.stiffness[0];
    let dir = case_dir(plan.controller, k);
    let case_out = plan.out.join(&dir);
    std::fs::create_dir_all(&case_out)
        .with_context(|| format!("creating {}", case_out.display()))?;
    let config_path = case_out.join("config.toml");
    std::fs::write(&config_path, plan.config.to_toml())
        .with_context(|| format!("writing {}", config_path.display()))?;
    // Outputs of an earlier run in the same directory must not pass for this run's.
    for f in [
        "events.json",
        "telemetry.csv",
        "telemetry.mcap",
        "plant.hlog",
        "position-loop.hlog",
        "torque-loop.hlog",
        "current-loop.hlog",
        "recorder.hlog",
    ] {
        let _ = std::fs::remove_file(case_out.join(f));
    }
    let mut roles = vec![
        ("plant", RoleId::Plant),
        ("position-loop", RoleId::Position),
        ("torque-loop", RoleId::Torque),
    ];
    if plan.config.runs_current_loop(plan.controller) {
        roles.push(("current-loop", RoleId::Current));
    }
    let roles = roles
        .into_iter()
        .map(|(name, role)| {
            let launch = if plan.external.iter().any(|e| e == name) {
                Launch::External
            } else if let Some(cmd) = plan.config.command.for_role(name) {
                Launch::Command(cmd.to_vec())
            } else if name == "plant" && plan.config.drive.kind == DriveKind::Emulated {
                Launch::Builtin("drive")
            } else {
                Launch::Builtin(name)
            };
            let faults = plan
                .faults
                .iter()
                .filter(|f| f.role == name)
                .map(|f| f.spec)
                .collect();
            RoleSpec {
                name,
                role,
                launch,
                faults,
            }
        })
        .collect();
    let common_args = vec![
        "--stack-id".into(),
        plan.stack_id.clone(),
        "--config".into(),
        config_path.display().to_string(),
        "--controller".into(),
        plan.controller.name().into(),
        "--clock".into(),
        plan.clock.name().into(),
    ];
    let wall_limit = match plan.clock {
        // Lockstep speed depends on the machine; a generous bound only catches a hang.
        ClockKind::Lockstep => Duration::from_secs_f64(60.0 + plan.config.sim.duration * 300.0),
        ClockKind::Realtime => Duration::from_secs_f64(10.0 + plan.config.sim.duration * 2.0),
    };
    // A refused setting is said once, not passed over.
    let _dma = match (plan.clock == ClockKind::Realtime && plan.config.realtime.cpu_dma_latency)
        .then(fjstack_runtime::rt::hold_cpu_dma_latency)
    {
        Some(Ok(f)) => Some(f),
        Some(Err(e)) => {
            eprintln!(
                "supervisor: cannot hold /dev/cpu_dma_latency at 0 ({e}); going on without it"
            );
            None
        }
        None => None,
    };
    // The handoff floor between the CPUs the hops cross: the plant's and the innermost loop's.
    let handoff_cpus = {
        let rt = &plan.config.realtime;
        let (a, b) = (rt.plant.cpu, rt.current.cpu);
        if a >= 0 && b >= 0 && a != b {
            (a as usize, b as usize)
        } else {
            (0, 1)
        }
    };
    // The floor, in the same run: bare wakers with the roles' settings, then the handoff;
    // half before the stack starts and half after it ends, merged, so that it samples the
    // host's noise around the run rather than in one window.
    let measure_floor = || {
        (
            crate::bench::waker_floor(
                &plan.config,
                plan.controller,
                Duration::from_secs_f64(plan.config.realtime.floor_s / 2.0),
            ),
            fjstack_runtime::floor::atomic_handoff(handoff_cpus, 5_000),
        )
    };
    let floor_before = (plan.clock == ClockKind::Realtime).then(measure_floor);
    // Judge from the floor whether each role's rate can be held here with its settings,
    // before the stack starts; `realtime.required` turns a warning into a refusal.
    if let Some((wakers, _)) = &floor_before {
        let infeasible = crate::feasibility::judge(&plan.config, plan.controller, wakers);
        for w in &infeasible {
            eprintln!("supervisor: warning: {w}");
        }
        if plan.config.realtime.required && !infeasible.is_empty() {
            anyhow::bail!(UsageError::Option(format!(
                "realtime.required: {} role(s) cannot hold their rate on this machine (see the warnings)",
                infeasible.len()
            )));
        }
    }
    // The supervisor's own wake-ups (monitoring every 5 ms) and threads must not land on a
    // CPU where a role spins (by default the innermost loop's); the roles it starts inherit
    // the mask and then pin themselves.
    if plan.clock == ClockKind::Realtime {
        for cpu in spinning_cpus(&plan.config.realtime) {
            if let Err(e) = fjstack_runtime::rt::keep_off_cpu(cpu) {
                eprintln!("supervisor: cannot keep off CPU {cpu}, where a role spins: {e}");
            }
        }
    }
    // Stale stacks of crashed runs go first; a live stack is never touched.
    let cleaned = crate::stacks::clean_dead();
    if !cleaned.is_empty() {
        let files: usize = cleaned.iter().map(|(_, n)| n).sum();
        let ids: Vec<&str> = cleaned.iter().map(|(id, _)| id.as_str()).collect();
        eprintln!(
            "supervisor: removed {files} files of {} dead stack(s): {}",
            ids.len(),
            ids.join(", ")
        );
    }
    let started = Instant::now();
    let display = crate::progress::Display::start(
        plan.progress,
        &format!("{} {}", plan.clock.name(), plan.controller.name()),
        plan.config.sim.duration,
    );
    let result = StackRun {
        id: &plan.stack_id,
        clock: plan.clock,
        config: &plan.config,
        controller: plan.controller,
        roles,
        common_args,
        plant_out: &case_out,
        wall_limit,
        attach_timeout: plan.attach_timeout,
        progress: Some(display.live()),
        live: plan.live.clone(),
    }
    .run()?;
    drop(display);
    let wall = started.elapsed().as_secs_f64();
    let floor = floor_before.map(|(mut wakers, mut handoff)| {
        if result.ending == Ending::Completed {
            let (w, h) = measure_floor();
            for (name, after) in &w {
                if let Some(before) = wakers.get_mut(name) {
                    before.add(after);
                }
            }
            handoff.add(&h);
        }
        crate::bench::floor_report(&wakers, &handoff)
    });
    if !result.leftover_files.is_empty() {
        eprintln!(
            "warning: iceoryx2 files of stack {} remain: {:?}",
            plan.stack_id, result.leftover_files
        );
    }
    let code = match &result.ending {
        Ending::Completed => 0,
        Ending::Interrupted { signal } => {
            eprintln!(
                "supervisor: {}: the stack was stopped cleanly",
                crate::signals::name(*signal)
            );
            exit_interrupted(*signal)
        }
        Ending::Failed(f) => {
            let when = f
                .detected_t_s
                .map_or(String::new(), |t| format!(" at t = {t:.3} s"));
            eprintln!(
                "error: {} {}{when}: {}; the plant was put in its safe state",
                f.role,
                f.cause.name(),
                f.detail
            );
            EXIT_ROLE_FAILED
        }
    };
    let events: Option<PlantEvents> = std::fs::read_to_string(case_out.join("events.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let mut cases = Vec::new();
    // The recorder's figures: whatever roles ran, the plant included, and however the run
    // ended (a run that ended before the first sample has none).
    let recording = result.recording.as_ref().filter(|r| r.sensors.received > 0);
    if let Some(rec) = recording {
        let tele = format!("{dir}/telemetry.csv");
        std::fs::write(plan.out.join(&tele), telemetry::to_csv(&rec.rows))
            .with_context(|| format!("writing {tele}"))?;
        std::fs::write(
            case_out.join("telemetry.mcap"),
            telemetry::to_mcap(&rec.rows)?,
        )
        .context("writing telemetry.mcap")?;
        if plan.clock == ClockKind::Realtime {
            fjstack_runtime::stats::write_hlog(
                &case_out.join("recorder.hlog"),
                "recorder",
                &rec.timers,
                rec.tracking.t_end_s,
            )
            .context("writing recorder.hlog")?;
        }
        let title = format!(
            "{} k = {k} Nm/rad ({}, {})",
            plan.controller.name().to_uppercase(),
            plan.config.profile.name(),
            plan.clock.name()
        );
        let track = format!("{dir}/tracking.svg");
        plots::tracking(&plan.out.join(&track), &title, &rec.rows)?;
        let torque = format!("{dir}/torque.svg");
        plots::torque(
            &plan.out.join(&torque),
            &format!("{title}: joint-1 torque, 1-2 s"),
            &rec.rows,
        )?;
        let s = Schedule::new(&plan.config.rates, plan.controller);
        let latency_plot = format!("{dir}/latency.svg");
        if plan.clock == ClockKind::Realtime {
            latency_plots(&case_out, &plan.out.join(&latency_plot), &title)?;
        }
        let mut timing = timing(plan, &result.stats);
        timing.cascade_latency_us = Cascade {
            position_to_actuation: rec.timers.h[hist::CASCADE_POSITION].summary().into(),
            inner_to_actuation: rec.timers.h[hist::CASCADE_INNER].summary().into(),
        };
        timing.floor = floor.clone();
        if timing.floor.is_some() {
            timing.verdict = Some(crate::feasibility::verdict(
                &timing,
                plan.config.innermost_loop(plan.controller),
            ));
        }
        if let Some(ev) = &events {
            timing.watchdog_trip_t_s = ev.watchdog_trip_t_s.clone();
            timing.plant_lost_s = ev.lost_s;
            timing.watchdog_trips_plant_late = ev.own_trips;
        }
        cases.push(CaseReport {
            controller: plan.controller.name().into(),
            stiffness: k,
            rates_hz: RatesHz {
                position: s.position_hz(),
                torque: s.torque_hz(),
                switching: f64::from(s.base_hz),
            },
            tracking: rec.tracking.clone(),
            telemetry: tele,
            plots: plots::with_png(if plan.clock == ClockKind::Realtime {
                vec![track, torque, latency_plot]
            } else {
                vec![track, torque]
            }),
            wall_s: wall,
            timing: Some(timing),
            recording: Some(rec.into()),
        });
    } else if code == 0 {
        anyhow::bail!("the recorder took no sensor sample from the stack");
    }
    let mut report = crate::simulate::assemble_report(&plan.config, plan.clock.name(), cases)?;
    report.ending = crate::outcome::ending_report(&result, events.as_ref());
    report.faults = Some(crate::outcome::fault_reports(&result, events.as_ref()));
    report.supervision = Some(crate::outcome::supervision_report(&plan.config, &result));
    write_report_value(&plan.out, &report)?;
    Ok((report, code))
}

/// What the plant recorded of its inverters (`<case>/events.json`).
#[derive(Debug, Clone, Default, serde::Deserialize)]
pub struct PlantEvents {
    /// Trajectory times of the watchdog trips (s).
    pub watchdog_trip_t_s: Vec<f64>,
    /// When the plant opened every switch on command (s).
    pub safe_state_t_s: Option<f64>,
    /// Emulated time dropped after long stalls (s).
    pub lost_s: f64,
    /// Trips the plant caused itself.
    #[serde(default)]
    pub own_trips: u64,
}

/// The report's timing object from the roles' final statistics.
fn timing(plan: &RunPlan, stats: &BTreeMap<String, RoleStats>) -> Timing {
    let roles = stats
        .iter()
        .map(|(name, st)| {
            (
                name.clone(),
                RoleTiming {
                    cycles: st.cycles,
                    skipped_deadlines: st.skipped,
                    deadline_misses: st.deadline_misses,
                    rejected_inputs: st.rejected_inputs,
                    cpu_s: st.cpu_ns as f64 * 1e-9,
                    final_sample: st.last == 1,
                    wake_lateness_us: st.hists[hist::WAKE_LATENESS].into(),
                    compute_us: st.hists[hist::COMPUTE].into(),
                    period_us: st.hists[hist::PERIOD].into(),
                },
            )
        })
        .collect();
    let mut hops_us = BTreeMap::new();
    let innermost = plan.config.innermost_loop(plan.controller);
    for (name, st) in stats {
        if name == "plant" {
            hops_us.insert(
                format!("{innermost}->plant"),
                Hist::from(st.hists[hist::HOP_UPSTREAM]),
            );
            continue;
        }
        hops_us.insert(format!("plant->{name}"), st.hists[hist::HOP_SENSORS].into());
        let upstream = match name.as_str() {
            "torque-loop" => Some("position-loop"),
            "current-loop" => Some("torque-loop"),
            _ => None,
        };
        if let Some(u) = upstream {
            hops_us.insert(format!("{u}->{name}"), st.hists[hist::HOP_UPSTREAM].into());
        }
    }
    // The recorder's, filled in by the caller.
    let cascade_latency_us = Cascade::default();
    let rt = &plan.config.realtime;
    let inner = if plan.controller.uses_current_loop() {
        &rt.torque
    } else {
        &rt.current
    };
    let mut phase_us = BTreeMap::from([
        ("plant".to_owned(), plan.config.plant_realtime().phase_us),
        ("position-loop".to_owned(), rt.position.phase_us),
        ("torque-loop".to_owned(), inner.phase_us),
    ]);
    if plan.config.runs_current_loop(plan.controller) {
        phase_us.insert("current-loop".to_owned(), rt.current.phase_us);
    }
    Timing {
        roles,
        hops_us,
        cascade_latency_us,
        watchdog_trips: stats.get("plant").map_or(0, |p| p.watchdog_trips),
        watchdog_trip_t_s: Vec::new(),
        watchdog_trips_plant_late: 0,
        plant_lost_s: 0.0,
        phase_us,
        floor: None,
        stack_id: plan.stack_id.clone(),
        verdict: None,
    }
}

/// Percentile plots of wake lateness and compute time per role and of the cascade latency,
/// from the roles' interval logs.
pub(crate) fn latency_plots(
    case_out: &std::path::Path,
    path: &std::path::Path,
    title: &str,
) -> anyhow::Result<()> {
    let (mut wake, mut compute, mut cascade) = (Vec::new(), Vec::new(), Vec::new());
    for role in [
        "plant",
        "position-loop",
        "torque-loop",
        "current-loop",
        "recorder",
    ] {
        let Ok(bytes) = std::fs::read(case_out.join(format!("{role}.hlog"))) else {
            continue;
        };
        let hs = fjstack_runtime::stats::read_hlog(&bytes).map_err(anyhow::Error::msg)?;
        for (tag, h) in &hs {
            match tag.as_str() {
                "wake_lateness" => wake.push(plots::distribution(role, h)),
                "compute" => compute.push(plots::distribution(role, h)),
                // The recorder's: the plant keeps its own account of the same in its log.
                "cascade_position" if role == "recorder" => {
                    cascade.push(plots::distribution("position sample -> actuation", h))
                }
                "cascade_inner" if role == "recorder" => {
                    cascade.push(plots::distribution("inner sample -> actuation", h))
                }
                _ => {}
            }
        }
    }
    plots::latency(
        path,
        &format!("{title}: latency distributions"),
        &[
            ("wake lateness".to_owned(), wake),
            ("compute time".to_owned(), compute),
            ("cascade latency".to_owned(), cascade),
        ],
    )?;
    Ok(())
}

/// The CPUs a role is pinned to with the `spin` wait: nothing else of ours belongs there.
fn spinning_cpus(rt: &fjstack_contract::realtime::RealtimeParams) -> Vec<usize> {
    let mut cpus: Vec<usize> = [&rt.plant, &rt.position, &rt.torque, &rt.current]
        .into_iter()
        .filter(|r| r.wait == fjstack_contract::realtime::WaitStrategy::Spin && r.cpu >= 0)
        .map(|r| r.cpu as usize)
        .collect();
    cpus.sort_unstable();
    cpus.dedup();
    cpus
}
