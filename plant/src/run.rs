//! Ports, clocks and outputs of the plant process.
//!
//! Lockstep (`lockstep.rs`): the plant owns simulated time. Real time (`realtime.rs`): on its
//! own timer it integrates up to the present with the switch states in force. The recording
//! (telemetry, tracking figures, cascade latency) is the supervisor's recorder's, taken from
//! the services; the plant writes only what no other process can know, its inverters' events
//! (`events.json`), when the run ends, however it ends.

use crate::{lockstep, realtime};
use fjstack_contract::messages::{services, EndReason, RoleId, SensorSample, SwitchCommand};
use fjstack_contract::trajectory::Circle;
use fjstack_plant::{Plant, PlantRole};
use fjstack_runtime::ports::{self, EventListener, EventNotifier, Pub, Sub};
use fjstack_runtime::process::{RoleError, RoleProcess};
use fjstack_runtime::{monotonic_ns, process::ClockKind};
use serde::Serialize;
use std::path::Path;
use std::time::Duration;

/// The plant's ports.
pub struct Ports {
    /// Sensor samples out.
    pub sensors: Pub<SensorSample>,
    /// Switch commands in (a few buffered: a plant that sleeps or is preempted between its
    /// ticks still applies each at its own instant).
    pub commands: Sub<SwitchCommand>,
    /// Wakes the supervisor's recorder (`tick/recorder`).
    pub recorder: EventNotifier,
    /// The roles' and the recorder's `done` (lockstep; the recorder's alone in real time).
    pub done: EventListener,
}

/// Watchdog trips whose times are kept (the count goes on beyond).
const TRIP_LOG: usize = 100_000;

/// What happened to the inverters during the run (`<out>/events.json`).
#[derive(Debug, Serialize)]
pub struct Events {
    /// Trajectory times of the inverter watchdog trips (s), the first [`TRIP_LOG`].
    pub watchdog_trip_t_s: Vec<f64>,
    /// Trajectory time at which the plant opened every switch on the supervisor's command.
    pub safe_state_t_s: Option<f64>,
    /// Emulated time the plant dropped after stalls longer than its catch-up bound (s).
    pub lost_s: f64,
    /// Watchdog trips the plant caused itself: the command that ended the trip had been
    /// published before it (the plant was late, the controller was not silent).
    pub own_trips: u64,
}

impl Events {
    /// No events yet; room for the trip log is allocated here, not in the loop.
    pub fn new() -> Self {
        Self {
            watchdog_trip_t_s: Vec::with_capacity(TRIP_LOG),
            safe_state_t_s: None,
            lost_s: 0.0,
            own_trips: 0,
        }
    }

    /// Notes a watchdog trip at trajectory time `t_s` (no allocation).
    pub fn trip(&mut self, t_s: f64) {
        if self.watchdog_trip_t_s.len() < TRIP_LOG {
            self.watchdog_trip_t_s.push(t_s);
        }
    }
}

/// Everything the plant's loops work on.
pub struct PlantRun {
    /// The plant and its switch states.
    pub plant: PlantRole,
    /// Inverter events.
    pub events: Events,
}

/// Whether a sensor sample is finite: a plant whose integration blew up stops the run
/// (whether the link error has left its limit is the recorder's to judge).
pub fn finite(s: &SensorSample) -> bool {
    s.q.iter()
        .chain(&s.dq)
        .chain(&s.tau)
        .chain(&s.i_q)
        .chain(&s.i_d)
        .all(|v| v.is_finite())
}

/// Wakes the recorder with `id` and, if one listens, waits until it has taken what was
/// published (at most `timeout`: a recorder that is gone does not hold the plant).
pub fn sync_recorder(
    p: &RoleProcess,
    ports: &Ports,
    id: usize,
    timeout: Duration,
) -> Result<(), RoleError> {
    if ports::notify_count(&ports.recorder, id)? == 0 {
        return Ok(());
    }
    let until = monotonic_ns() + timeout.as_nanos() as u64;
    while monotonic_ns() < until {
        let got = ports::wait_events(&ports.done, Duration::from_millis(20))?;
        if got & (1 << services::RECORDER_DONE_ID) != 0 {
            return Ok(());
        }
        p.check_supervisor(monotonic_ns())?;
    }
    Ok(())
}

pub fn run() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Plant, "plant")?;
    let ports = Ports {
        sensors: p.stack.publisher::<SensorSample>(services::SENSORS)?,
        commands: p
            .stack
            .subscriber::<SwitchCommand>(services::SWITCH_COMMAND)?,
        recorder: p.stack.notifier(services::RECORDER)?,
        done: p.stack.listener(services::DONE)?,
    };
    let config = p.config.clone();
    // The arm starts on the trajectory.
    let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
    let mut run = PlantRun {
        plant: PlantRole::new(Plant::new(config.plant.clone(), circle.at(0.0).q)),
        events: Events::new(),
    };
    let result = match p.args.clock {
        ClockKind::Lockstep => lockstep::run(&mut p, &ports, &mut run),
        ClockKind::Realtime => realtime::run(&mut p, &ports, &mut run),
    };
    p.end_hot_path();
    if p.stats.rejected_inputs > 0 {
        eprintln!(
            "plant: refused {} switch command(s) (protocol or leg value): every switch opened each time",
            p.stats.rejected_inputs
        );
    }
    // However the run ended, the inverters are open and what was recorded is written. The
    // supervisor hears first that the plant is done: writing takes a while and the plant is
    // silent meanwhile.
    run.plant.open_all();
    if let Ok(end) = &result {
        p.stats.end = *end as u32;
        let _ = p.send_stats(false);
    }
    let written = match p.args.out.clone() {
        Some(out) => write_outputs(&out, run),
        None => Ok(()),
    };
    match result {
        Ok(end) => {
            written?;
            p.finish(end)
        }
        Err(e) => {
            if matches!(e, RoleError::SupervisorLost(_)) {
                let _ = p.finish(EndReason::SupervisorLost);
            }
            Err(e)
        }
    }
}

/// Updates the count of refused commands; they are reported when the run ends, not on the
/// real-time thread.
pub fn note_refusals(count: &mut u64, now: u64) {
    *count = now;
}

fn write_outputs(out: &Path, run: PlantRun) -> Result<(), RoleError> {
    let io = |what: &Path| {
        let what = what.display().to_string();
        move |e| RoleError::Io(what, e)
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let ev = out.join("events.json");
    let json = serde_json::to_string(&run.events).expect("events serialise");
    std::fs::write(&ev, json).map_err(io(&ev))?;
    Ok(())
}
