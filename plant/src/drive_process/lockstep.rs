//! The drive on simulated time, as the plant runs it (`plant/src/lockstep.rs`): at base tick
//! k it publishes the sensor sample, wakes the loops due at k and waits for their `done`; then
//! it takes the current setpoint visible at k and runs one switching period.

use crate::run::{told, DriveRun, Ports};
use fjstack_contract::messages::{services, ControlCommand, CurrentSetpoint, EndReason};
use fjstack_plant::adapter::{finite, Wakers};
use fjstack_runtime::ports::{self, EventListener};
use fjstack_runtime::process::{RoleError, RoleProcess};
use fjstack_runtime::{monotonic_ns, Mailbox, Schedule};
use std::time::Duration;

pub fn run(
    p: &mut RoleProcess,
    ports: &mut Ports,
    run: &mut DriveRun,
) -> Result<EndReason, RoleError> {
    let config = p.config.clone();
    let schedule = Schedule::new(&config.rates, p.args.controller);
    let wakers = Wakers::open(p, false)?;
    if p.wait_for_run()?.is_none() {
        return Ok(EndReason::Stopped);
    }
    // The schedule's visibility rule: a setpoint computed at j acts from j + p on.
    let mut visible: Mailbox<CurrentSetpoint> = Mailbox::new();
    for k in 0..schedule.ticks_in(config.sim.duration) {
        let t = schedule.time_of(k);
        let faults = p.fault_step(t)?;
        if faults.exit {
            return Ok(EndReason::InjectedExit);
        }
        let s = run.drive.sample(k, t);
        p.cycle_io(faults).publish(&ports.sensors, s)?;
        let expected = wakers.wake_due(k, &schedule, &ports.recorder)?;
        if let Some(c) = wait_done(p, &ports.recorder.done, expected)? {
            return Ok(told(p, run, c, t));
        }
        let mut io = p.cycle_io(faults);
        ports::drain(&ports.setpoints, |c| {
            if io.accept(services::CURRENT_SETPOINT, c) {
                visible.post(c.header.tick, schedule.torque, *c);
            }
        })?;
        if let Some(c) = visible.at(k) {
            run.drive.setpoint(c);
        }
        p.stats.cycles += 1;
        p.hot_path_cycle();
        if !finite(&s) {
            ports
                .recorder
                .sync(p, services::RECORDER_FINAL, Duration::from_secs(5))?;
            return Ok(EndReason::Diverged);
        }
        run.drive.period();
    }
    p.end_hot_path();
    ports
        .recorder
        .sync(p, services::RECORDER_FINAL, Duration::from_secs(5))?;
    Ok(EndReason::Finished)
}

/// Waits until every role in `expected` has notified `done`, polling control and the
/// supervisor's heartbeat meanwhile; a stop or safe state ends the wait.
fn wait_done(
    p: &RoleProcess,
    done: &EventListener,
    expected: u8,
) -> Result<Option<ControlCommand>, RoleError> {
    let mut got = 0u8;
    while got & expected != expected {
        got |= ports::wait_events(done, Duration::from_millis(20))?;
        if let Some(c) = p.told_to_stop()? {
            return Ok(Some(c));
        }
        p.check_supervisor(monotonic_ns())?;
    }
    Ok(None)
}
