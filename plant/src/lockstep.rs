//! The plant on simulated time. At base tick k it publishes the sensor sample, wakes every
//! role due at k, waits until each has notified `done` and the switch command for k is in,
//! applies it over [t_k, t_k+1) and integrates. A role that never delivers stops simulated
//! time: the supervisor sees the stall and names the role it waits for. Every
//! `RECORDER_SYNC_TICKS` ticks the recorder is one of the roles waited for, so that it never
//! falls so far behind that its queues overflow.

use crate::run::{note_refusals, PlantRun, Ports};
use fjstack_contract::messages::{services, ControlCommand, EndReason, SwitchCommand};
use fjstack_plant::adapter::{finite, Wakers};
use fjstack_runtime::ports;
use fjstack_runtime::process::{RoleError, RoleProcess};
use fjstack_runtime::{monotonic_ns, Schedule};
use std::time::Duration;

/// What ended the wait for a tick's outputs.
enum Waited {
    /// The switch command for the tick.
    Command(SwitchCommand),
    /// The supervisor said stop or safe state.
    Told(ControlCommand),
}

pub fn run(p: &mut RoleProcess, ports: &Ports, run: &mut PlantRun) -> Result<EndReason, RoleError> {
    let config = p.config.clone();
    let controller = p.args.controller;
    let schedule = Schedule::new(&config.rates, controller);
    let wakers = Wakers::open(p, config.runs_current_loop(controller))?;
    let done = &ports.recorder.done;
    if p.wait_for_run()?.is_none() {
        return Ok(EndReason::Stopped);
    }
    let (dt, nsub) = (schedule.tick_s(), config.sim.rk4_substeps);
    for k in 0..schedule.ticks_in(config.sim.duration) {
        let t = schedule.time_of(k);
        let faults = p.fault_step(t)?;
        if faults.exit {
            return Ok(EndReason::InjectedExit);
        }
        let s = run.plant.sample(k, t);
        p.cycle_io(faults).publish(&ports.sensors, s)?;
        let expected = wakers.wake_due(k, &schedule, &ports.recorder)?;
        let cmd = match wait_for_tick(p, ports, done, k, expected)? {
            Waited::Command(c) => c,
            Waited::Told(c) => return Ok(told(p, run, c, t)),
        };
        run.plant.command(&cmd);
        p.stats.cycles += 1;
        p.hot_path_cycle();
        note_refusals(&mut p.stats.rejected_inputs, run.plant.rejected());
        if !finite(&s) {
            ports
                .recorder
                .sync(p, services::RECORDER_FINAL, Duration::from_secs(5))?;
            return Ok(EndReason::Diverged);
        }
        run.plant.advance(dt, nsub);
    }
    // Before the ports drop (iceoryx2 allocates while it takes them down).
    p.end_hot_path();
    // The recorder has every sample and command before the plant says it is done.
    ports
        .recorder
        .sync(p, services::RECORDER_FINAL, Duration::from_secs(5))?;
    Ok(EndReason::Finished)
}

/// Waits until every role in `expected` has notified `done` for tick `k` and the switch
/// command for `k` has arrived, polling control and the supervisor's heartbeat meanwhile.
fn wait_for_tick(
    p: &RoleProcess,
    ports: &Ports,
    done: &ports::EventListener,
    k: u64,
    expected: u8,
) -> Result<Waited, RoleError> {
    let mut got = 0u8;
    let mut newest: Option<SwitchCommand> = None;
    loop {
        if got & expected == expected {
            if let Some(c) = ports::latest(&ports.commands)? {
                newest = Some(c);
            }
            match newest {
                Some(c) if c.header.tick == k => return Ok(Waited::Command(c)),
                Some(c) if c.header.tick > k => {
                    return Err(RoleError::Protocol(format!(
                        "switch command for tick {} at tick {k}",
                        c.header.tick
                    )))
                }
                // Notified without publishing (yet): keep waiting; if it never comes, the
                // supervisor names the role that holds simulated time up.
                _ => {}
            }
        }
        got |= ports::wait_events(
            done,
            Duration::from_millis(if got & expected == expected { 1 } else { 20 }),
        )?;
        if let Some(c) = p.told_to_stop()? {
            return Ok(Waited::Told(c));
        }
        p.check_supervisor(monotonic_ns())?;
    }
}

/// Obeys a stop or safe-state command at trajectory time `t_s`.
pub fn told(p: &mut RoleProcess, run: &mut PlantRun, c: ControlCommand, t_s: f64) -> EndReason {
    if c == ControlCommand::SafeState {
        run.plant.open_all();
        p.stats.safe_state_ns = monotonic_ns();
        run.events.safe_state_t_s = Some(t_s);
        EndReason::SafeState
    } else {
        EndReason::Stopped
    }
}
