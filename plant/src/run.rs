//! Ports, clocks and outputs of the plant process.
//!
//! Lockstep (`lockstep.rs`): the plant owns simulated time. Real time (`realtime.rs`): on its
//! own timer it integrates up to the present with the switch states in force. Either way it
//! records the tracking figures, the telemetry and the inverter events of the run, and writes
//! them into its output directory when the run ends, however it ends.

use crate::{lockstep, realtime};
use fjstack_contract::messages::{
    services, EndReason, RoleId, SensorSample, SwitchCommand, TorqueSetpoint,
};
use fjstack_contract::trajectory::Circle;
use fjstack_plant::{telemetry, Plant, PlantRole, Recorder};
use fjstack_runtime::ports::{Pub, Sub};
use fjstack_runtime::process::{ClockKind, RoleError, RoleProcess};
use serde::Serialize;
use std::path::Path;

/// The plant's ports.
pub struct Ports {
    /// Sensor samples out.
    pub sensors: Pub<SensorSample>,
    /// Switch commands in (a few buffered: a plant that sleeps or is preempted between its
    /// ticks still applies each at its own instant).
    pub commands: Sub<SwitchCommand>,
    /// Torque setpoints in (for the recorder).
    pub setpoints: Sub<TorqueSetpoint>,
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
    /// Figures and telemetry.
    pub recorder: Recorder,
    /// Inverter events.
    pub events: Events,
    /// The reference (for the recorder only).
    pub circle: Circle,
}

pub fn run() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Plant, "plant")?;
    let ports = Ports {
        sensors: p.stack.publisher::<SensorSample>(services::SENSORS)?,
        commands: p
            .stack
            .subscriber::<SwitchCommand>(services::SWITCH_COMMAND)?,
        setpoints: p
            .stack
            .subscriber::<TorqueSetpoint>(services::TORQUE_SETPOINT)?,
    };
    let config = p.config.clone();
    let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
    let mut run = PlantRun {
        plant: PlantRole::new(Plant::new(config.plant.clone(), circle.at(0.0).q)),
        recorder: Recorder::new(&config),
        events: Events::new(),
        circle,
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
    let (tracking, rows) = run.recorder.finish();
    let tele = out.join("telemetry.csv");
    std::fs::write(&tele, telemetry::to_csv(&rows)).map_err(io(&tele))?;
    let mcap = out.join("telemetry.mcap");
    let bytes = telemetry::to_mcap(&rows).map_err(|e| io(&mcap)(std::io::Error::other(e)))?;
    std::fs::write(&mcap, bytes).map_err(io(&mcap))?;
    let ev = out.join("events.json");
    let json = serde_json::to_string(&run.events).expect("events serialise");
    std::fs::write(&ev, json).map_err(io(&ev))?;
    // Last: the supervisor takes the tracking figures as the sign that the rest is written.
    let tr = out.join("tracking.json");
    let json = serde_json::to_string_pretty(&tracking).expect("tracking serialises");
    std::fs::write(&tr, json).map_err(io(&tr))?;
    Ok(())
}
