//! The drive on wall-clock time. Its PWM runs on its own period grid from the epoch: on a
//! timer at the sensor rate it runs every switching period that has ended by now (the current
//! loop's step at each period's start, with the newest setpoint published before that start)
//! and publishes the sensor sample of the last period boundary, as a drive that samples at its
//! PWM boundary does. A setpoint silence longer than `drive.watchdog-ms` opens the inverters
//! until the next setpoint (the drive's watchdog).

use crate::run::{told, DriveRun, Ports, SETPOINT_QUEUE};
use fjstack_contract::messages::{hist, services, CurrentSetpoint, EndReason};
use fjstack_plant::adapter::{end_of_cycle, finite};
use fjstack_runtime::ports;
use fjstack_runtime::process::{RoleError, RoleProcess};
use fjstack_runtime::{monotonic_ns, Periodic};
use std::collections::VecDeque;

/// Longest stretch of emulated time run in one go (ns); beyond it (a SIGSTOP, a debugger)
/// the time is dropped and counted, as the plant does.
const MAX_CATCH_UP_NS: u64 = 250_000_000;

pub fn run(
    p: &mut RoleProcess,
    ports: &mut Ports,
    run: &mut DriveRun,
) -> Result<EndReason, RoleError> {
    let config = p.config.clone();
    let rt = config.realtime.clone();
    let settings = config.plant_realtime().clone();
    p.apply_realtime(&settings)?;
    let Some(go) = p.wait_for_run()? else {
        return Ok(EndReason::Stopped);
    };
    let period_ns = 1_000_000_000 / u64::from(rt.sensor_rate);
    let ts_ns = 1_000_000_000 / u64::from(config.rates.switching);
    let watchdog_ns = (config.drive.watchdog_ms * 1e6) as u64;
    let mut timer = Periodic::new(
        go.epoch_ns,
        (settings.phase_us * 1e3) as u64,
        period_ns,
        settings.wait,
        (settings.margin_us * 1e3) as u64,
    );
    let stats_every = (1_000_000_000 / period_ns).max(1);
    let periods = (config.sim.duration * f64::from(rt.sensor_rate)).round() as u64;
    let traj_s = |ns: u64| ns.saturating_sub(go.epoch_ns) as f64 * 1e-9;
    // The state is at PWM boundary `n` (`at_ns`); `pending` holds the setpoints not yet in
    // force, in order, `in_force_ns` is the stamp of the one in force.
    let (mut n, mut at_ns) = (0u64, go.epoch_ns);
    let mut pending: VecDeque<CurrentSetpoint> = VecDeque::with_capacity(SETPOINT_QUEUE);
    let (mut in_force_ns, mut tripped) = (0u64, false);
    let (mut trips, mut trip_ns, mut lost_ns) = (0u64, Vec::with_capacity(100_000), 0u64);
    let end = loop {
        let wake = timer.wait_polling(|| {});
        if wake.n >= periods {
            p.stats.skipped += periods.saturating_sub(wake.n - wake.skipped);
            break EndReason::Finished;
        }
        p.stats.skipped += wake.skipped;
        p.timers.wake(wake.deadline_ns, wake.woke_ns);
        let faults = p.fault_step(traj_s(wake.woke_ns))?;
        if faults.exit {
            break EndReason::InjectedExit;
        }
        let mut io = p.cycle_io(faults);
        ports::drain(&ports.setpoints, |c| {
            if io.accept(services::CURRENT_SETPOINT, c) {
                let taken = monotonic_ns();
                io.timers
                    .record(hist::HOP_UPSTREAM, taken.saturating_sub(c.header.stamp_ns));
                if pending.len() == SETPOINT_QUEUE {
                    pending.pop_front();
                }
                pending.push_back(*c);
            }
        })?;
        let now = monotonic_ns();
        if now > at_ns + MAX_CATCH_UP_NS {
            let skip = (now - MAX_CATCH_UP_NS - at_ns) / ts_ns;
            n += skip;
            at_ns += skip * ts_ns;
            lost_ns += skip * ts_ns;
        }
        while at_ns + ts_ns <= now {
            while let Some(c) = pending.front().filter(|c| c.header.stamp_ns <= at_ns) {
                run.drive.setpoint(c);
                in_force_ns = c.header.stamp_ns;
                tripped = false;
                pending.pop_front();
            }
            if watchdog_ns > 0 && in_force_ns > 0 && !tripped && at_ns > in_force_ns + watchdog_ns {
                run.drive.open_all();
                tripped = true;
                trips += 1;
                if trip_ns.len() < trip_ns.capacity() {
                    trip_ns.push(in_force_ns + watchdog_ns);
                }
            }
            run.drive.period();
            at_ns += ts_ns;
            n += 1;
        }
        let s = run.drive.sample(n, traj_s(at_ns));
        p.cycle_io(faults).publish(&ports.sensors, s)?;
        p.timers
            .record(hist::COMPUTE, monotonic_ns() - wake.woke_ns);
        p.stats.cycles += 1;
        p.hot_path_cycle();
        p.stats.watchdog_trips = trips;
        if !finite(&s) {
            break EndReason::Diverged;
        }
        if let Some(c) = p.told_to_stop()? {
            break told(p, run, c, traj_s(monotonic_ns()));
        }
        end_of_cycle(p, &wake, period_ns, stats_every)?;
    };
    p.end_hot_path();
    ports.recorder.sync(
        p,
        services::RECORDER_FINAL,
        std::time::Duration::from_secs(1),
    )?;
    p.write_hlog("plant", traj_s(at_ns))?;
    p.stats.watchdog_trips = trips;
    for &ns in &trip_ns {
        run.events.trip(traj_s(ns));
    }
    run.events.lost_s = lost_ns as f64 * 1e-9;
    Ok(end)
}
