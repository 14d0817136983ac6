//! The plant on wall-clock time: on its own timer it integrates up to the present with the
//! switch states in force (each command taken at the instant it was published, see
//! `live.rs`), runs the inverter watchdog and publishes a sensor sample. Whatever its wait
//! (a spin sees commands as they come, a sleep collects them at the tick), the emulated
//! physics is the same.

use crate::live::LivePlant;
use crate::lockstep::told;
use crate::run::{note_refusals, PlantRun, Ports};
use fjstack_contract::messages::{hist, services, EndReason};
use fjstack_plant::adapter::{end_of_cycle, finite};
use fjstack_runtime::ports;
use fjstack_runtime::process::{RoleError, RoleProcess};
use fjstack_runtime::{monotonic_ns, Periodic};

pub fn run(p: &mut RoleProcess, ports: &Ports, run: &mut PlantRun) -> Result<EndReason, RoleError> {
    let config = p.config.clone();
    let rt = config.realtime.clone();
    p.apply_realtime(&rt.plant)?;
    let Some(go) = p.wait_for_run()? else {
        return Ok(EndReason::Stopped);
    };
    let period_ns = 1_000_000_000 / u64::from(rt.sensor_rate);
    let switching_ns = 1_000_000_000 / u64::from(config.rates.switching);
    let mut timer = Periodic::new(
        go.epoch_ns,
        (rt.plant.phase_us * 1e3) as u64,
        period_ns,
        rt.plant.wait,
        (rt.plant.margin_us * 1e3) as u64,
    );
    let mut live = LivePlant::new(
        run.plant.clone(),
        go.epoch_ns,
        1.0 / (f64::from(config.rates.switching) * f64::from(config.sim.rk4_substeps)),
        u64::from(rt.watchdog_periods) * switching_ns,
        switching_ns,
    );
    let stats_every = (1_000_000_000 / period_ns).max(1);
    // One cycle per sensor period of the run: the deadlines 0 .. duration x rate.
    let periods = (config.sim.duration * f64::from(rt.sensor_rate)).round() as u64;
    let traj_s = |ns: u64| ns.saturating_sub(go.epoch_ns) as f64 * 1e-9;
    let mut port_error = None;
    let end = loop {
        let timers = &mut p.timers;
        let wake = timer.wait_polling(|| {
            if let Err(e) =
                ports::drain(&ports.commands, |c| live.arrive(*c, monotonic_ns(), timers))
            {
                port_error = Some(e);
            }
        });
        if let Some(e) = port_error.take() {
            return Err(e.into());
        }
        if wake.n >= periods {
            // The run ends at the deadline of index `periods`; count only the deadlines before
            // it that a late last cycle passed.
            p.stats.skipped += periods.saturating_sub(wake.n - wake.skipped);
            live.apply_pending();
            break EndReason::Finished;
        }
        p.stats.skipped += wake.skipped;
        p.timers.wake(wake.deadline_ns, wake.woke_ns);
        let faults = p.fault_step(traj_s(wake.woke_ns))?;
        if faults.exit {
            break EndReason::InjectedExit;
        }
        // The receipt time is read per command: the plant may be preempted inside the drain.
        ports::drain(&ports.commands, |c| {
            live.arrive(*c, monotonic_ns(), &mut p.timers)
        })?;
        let now = monotonic_ns();
        live.apply_due(now);
        live.integrate_to(now);
        let t = traj_s(live.last_ns);
        let tick = base_tick(wake.deadline_ns - go.epoch_ns, config.rates.switching);
        let s = live.plant.sample(tick, t);
        p.cycle_io(faults).publish(&ports.sensors, s)?;
        p.timers
            .record(hist::COMPUTE, monotonic_ns() - wake.woke_ns);
        p.stats.cycles += 1;
        p.hot_path_cycle();
        p.stats.watchdog_trips = live.trips;
        note_refusals(&mut p.stats.rejected_inputs, live.plant.rejected());
        if !finite(&s) {
            break EndReason::Diverged;
        }
        if let Some(c) = p.told_to_stop()? {
            live.plant.open_all();
            run.plant = live.plant.clone();
            break told(p, run, c, traj_s(monotonic_ns()));
        }
        end_of_cycle(p, &wake, period_ns, stats_every)?;
    };
    p.end_hot_path();
    // The recorder takes what is queued before the plant says it is done.
    ports.recorder.sync(
        p,
        services::RECORDER_FINAL,
        std::time::Duration::from_secs(1),
    )?;
    p.write_hlog("plant", traj_s(live.last_ns))?;
    p.stats.watchdog_trips = live.trips;
    for &ns in &live.trip_ns {
        run.events.trip(traj_s(ns));
    }
    run.events.lost_s = live.lost_ns as f64 * 1e-9;
    run.events.own_trips = live.own_trips;
    live.plant.open_all();
    run.plant = live.plant;
    Ok(end)
}

/// The base tick (switching period) of an instant `since_epoch_ns` after the epoch, to the
/// nearest: a sensor sample's tick counts base ticks, as in lockstep, whatever the sensor
/// rate (the recorder decimates the telemetry by it).
fn base_tick(since_epoch_ns: u64, switching_hz: u32) -> u64 {
    ((u128::from(since_epoch_ns) * u128::from(switching_hz) + 500_000_000) / 1_000_000_000) as u64
}

#[cfg(test)]
mod tests {
    use super::base_tick;

    #[test]
    fn sensor_deadlines_count_base_ticks() {
        // Paper profile: sensors at 20 kHz, switching at 40 kHz: deadline n is tick 2n.
        for n in [0u64, 1, 2, 19_999, 80_000] {
            assert_eq!(base_tick(n * 50_000, 40_000), 2 * n);
        }
        // Default profile: both at 20 kHz.
        assert_eq!(base_tick(7 * 50_000, 20_000), 7);
        // An hour in, no overflow and no drift.
        assert_eq!(base_tick(3_600_000_000_000, 40_000), 144_000_000);
    }
}
