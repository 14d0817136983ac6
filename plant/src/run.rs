//! Ports and timing of the plant.
//!
//! Lockstep: the plant owns simulated time. At base tick k it publishes the sensor sample,
//! wakes every role due at k, waits until each has published, applies the switch command
//! computed for k over [t_k, t_k+1) and integrates. Real time: on its own timer the plant
//! integrates up to the present with the switch states in force, takes the newest command,
//! runs the inverter watchdog and publishes a sensor sample.
//!
//! Either way it records the tracking figures and the telemetry of the run, and writes them
//! into its output directory when the run ends.

use crate::live::LivePlant;
use fjstack_contract::messages::hist;
use fjstack_contract::messages::{
    services, ControlCommand, RoleId, SensorSample, SwitchCommand, TorqueSetpoint,
};
use fjstack_contract::{Config, Controller};
use fjstack_plant::{telemetry, Plant, PlantRole, Recorder};
use fjstack_position_loop::Circle;
use fjstack_runtime::ports::{self, Pub, Sub};
use fjstack_runtime::process::{done_id, ClockKind, RoleError, RoleProcess};
use fjstack_runtime::{monotonic_ns, Periodic, Schedule};
use std::path::Path;
use std::time::Duration;

struct Ports {
    sensors: Pub<SensorSample>,
    commands: Sub<SwitchCommand>,
    setpoints: Sub<TorqueSetpoint>,
}

pub fn run() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Plant, "plant")?;
    let ports = Ports {
        sensors: p.stack.publisher::<SensorSample>(services::SENSORS)?,
        commands: p
            .stack
            .subscriber_newest::<SwitchCommand>(services::SWITCH_COMMAND)?,
        setpoints: p
            .stack
            .subscriber::<TorqueSetpoint>(services::TORQUE_SETPOINT)?,
    };
    let config = p.config.clone();
    let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
    let mut plant = PlantRole::new(Plant::new(config.plant.clone(), circle.at(0.0).q));
    let mut recorder = Recorder::new(&config);
    match p.args.clock {
        ClockKind::Lockstep => {
            lockstep(&mut p, &ports, &config, &circle, &mut plant, &mut recorder)?
        }
        ClockKind::Realtime => {
            realtime(&mut p, &ports, &config, &circle, &mut plant, &mut recorder)?
        }
    }
    if let Some(out) = p.args.out.clone() {
        write_outputs(&out, recorder)?;
    }
    p.send_stats(true)
}

fn lockstep(
    p: &mut RoleProcess,
    ports: &Ports,
    config: &Config,
    circle: &Circle,
    plant: &mut PlantRole,
    recorder: &mut Recorder,
) -> Result<(), RoleError> {
    let controller: Controller = p.args.controller;
    let schedule = Schedule::new(&config.rates, controller);
    let tick = |name: &str| p.stack.notifier(&format!("{}/{name}", services::TICK));
    let wake_position = tick("position-loop")?;
    let wake_torque = tick("torque-loop")?;
    let wake_current = tick("current-loop")?;
    let done = p.stack.listener(services::DONE)?;
    if p.wait_for_run()?.is_none() {
        return Ok(());
    }
    let (dt, nsub) = (schedule.tick_s(), config.sim.rk4_substeps);
    for k in 0..schedule.ticks_in(config.sim.duration) {
        let s = plant.sample(k, schedule.time_of(k));
        ports::publish_stamped(&ports.sensors, s)?;
        let mut expected = 0u8;
        if Schedule::due(k, schedule.position) {
            ports::notify(&wake_position, 0)?;
            expected |= 1 << done_id(RoleId::Position);
        }
        if Schedule::due(k, schedule.torque) {
            ports::notify(&wake_torque, 0)?;
            expected |= 1 << done_id(RoleId::Torque);
        }
        if controller.uses_current_loop() {
            ports::notify(&wake_current, 0)?;
            expected |= 1 << done_id(RoleId::Current);
        }
        let mut got = 0u8;
        while got & expected != expected {
            got |= ports::wait_events(&done, Duration::from_millis(20))?;
            if got & expected != expected && stop_requested(p)? {
                return Ok(());
            }
        }
        ports::drain(&ports.setpoints, |sp| recorder.on_setpoint(sp))?;
        let Some(cmd) = ports::latest(&ports.commands)? else {
            return Err(RoleError::Protocol(format!(
                "no switch command for tick {k}"
            )));
        };
        if cmd.header.tick != k {
            return Err(RoleError::Protocol(format!(
                "switch command for tick {} at tick {k}",
                cmd.header.tick
            )));
        }
        plant.command(&cmd);
        p.stats.cycles += 1;
        note_refusals(&mut p.stats.rejected_inputs, plant.rejected());
        if !recorder.on_tick(&s, &cmd, circle.angles_at(s.t)) {
            break;
        }
        plant.advance(dt, nsub);
    }
    Ok(())
}

/// Updates the count of refused commands, reporting the first on stderr (a fault path).
fn note_refusals(count: &mut u64, now: u64) {
    if *count == 0 && now > 0 {
        eprintln!("plant: refused a switch command (protocol or leg value): every switch opened");
    }
    *count = now;
}

fn stop_requested(p: &RoleProcess) -> Result<bool, RoleError> {
    Ok(matches!(
        p.poll_control()?,
        Some((ControlCommand::Stop | ControlCommand::SafeState, _))
    ))
}

fn realtime(
    p: &mut RoleProcess,
    ports: &Ports,
    config: &Config,
    circle: &Circle,
    plant: &mut PlantRole,
    recorder: &mut Recorder,
) -> Result<(), RoleError> {
    let rt = config.realtime.clone();
    p.apply_realtime(&rt.plant)?;
    let Some(go) = p.wait_for_run()? else {
        return Ok(());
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
        plant.clone(),
        go.epoch_ns,
        1.0 / (f64::from(config.rates.switching) * f64::from(config.sim.rk4_substeps)),
        u64::from(rt.watchdog_periods) * switching_ns,
    );
    let stats_every = (1_000_000_000 / period_ns).max(1);
    // One cycle per sensor period of the run: the deadlines 0 .. duration x rate.
    let periods = (config.sim.duration * f64::from(rt.sensor_rate)).round() as u64;
    let mut port_error = None;
    loop {
        let timers = &mut p.timers;
        let wake = timer.wait_polling(|| match ports::latest(&ports.commands) {
            Ok(Some(c)) => live.arrive(c, timers),
            Ok(None) => {}
            Err(e) => port_error = Some(e),
        });
        if let Some(e) = port_error.take() {
            return Err(e.into());
        }
        if wake.n >= periods {
            // The run ends at the deadline of index `periods`; count only the deadlines before
            // it that a late last cycle passed.
            p.stats.skipped += periods.saturating_sub(wake.n - wake.skipped);
            live.apply_pending();
            break;
        }
        p.stats.skipped += wake.skipped;
        p.timers.wake(wake.deadline_ns, wake.woke_ns);
        if let Some(c) = ports::latest(&ports.commands)? {
            live.arrive(c, &mut p.timers);
        }
        live.apply_pending();
        live.integrate_to(monotonic_ns());
        let t = (live.last_ns - go.epoch_ns) as f64 * 1e-9;
        let s = live.plant.sample(wake.n, t);
        ports::publish_stamped(&ports.sensors, s)?;
        p.timers
            .record(hist::COMPUTE, monotonic_ns() - wake.woke_ns);
        ports::drain(&ports.setpoints, |sp| recorder.on_setpoint(sp))?;
        p.stats.cycles += 1;
        p.stats.watchdog_trips = live.trips;
        note_refusals(&mut p.stats.rejected_inputs, live.plant.rejected());
        if !recorder.on_tick(&s, &live.in_force, circle.angles_at(t)) {
            break;
        }
        if monotonic_ns() > wake.deadline_ns + period_ns {
            p.stats.deadline_misses += 1;
        }
        if let Some((ControlCommand::Stop | ControlCommand::SafeState, _)) = p.poll_control()? {
            break;
        }
        if p.stats.cycles.is_multiple_of(stats_every) {
            p.send_stats(false)?;
        }
    }
    p.write_hlog("plant", (live.last_ns - go.epoch_ns) as f64 * 1e-9)?;
    live.plant.open_all();
    *plant = live.plant;
    Ok(())
}

fn write_outputs(out: &Path, recorder: Recorder) -> Result<(), RoleError> {
    let io = |what: &Path| {
        let what = what.display().to_string();
        move |e| RoleError::Io(what, e)
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let (tracking, rows) = recorder.finish();
    let tele = out.join("telemetry.csv");
    std::fs::write(&tele, telemetry::to_csv(&rows)).map_err(io(&tele))?;
    let mcap = out.join("telemetry.mcap");
    let bytes = telemetry::to_mcap(&rows).map_err(|e| io(&mcap)(std::io::Error::other(e)))?;
    std::fs::write(&mcap, bytes).map_err(io(&mcap))?;
    let tr = out.join("tracking.json");
    let json = serde_json::to_string_pretty(&tracking).expect("tracking serialises");
    std::fs::write(&tr, json).map_err(io(&tr))?;
    Ok(())
}
