//! Ports, clocks and outputs of the plant process.
//!
//! Lockstep (`lockstep.rs`): the plant owns simulated time. Real time (`realtime.rs`): on its
//! own timer it integrates up to the present with the switch states in force. The recording
//! (telemetry, tracking figures, cascade latency) is the supervisor's recorder's, taken from
//! the services; the plant writes only what no other process can know, its inverters' events
//! (`events.json`), when the run ends, however it ends.

use crate::{lockstep, realtime};
use fjstack_contract::messages::{services, RoleId, SensorSample, SwitchCommand};
use fjstack_contract::trajectory::Circle;
use fjstack_plant::adapter::{conclude, Events, RecorderLink};
use fjstack_plant::{Plant, PlantRole};
use fjstack_runtime::ports::{Pub, Sub};
use fjstack_runtime::process::{ClockKind, RoleError, RoleProcess};

/// The plant's ports.
pub struct Ports {
    /// Sensor samples out.
    pub sensors: Pub<SensorSample>,
    /// Switch commands in (a few buffered: a plant that sleeps or is preempted between its
    /// ticks still applies each at its own instant).
    pub commands: Sub<SwitchCommand>,
    /// The supervisor's recorder, and the roles' `done` in lockstep.
    pub recorder: RecorderLink,
}

/// Everything the plant's loops work on.
pub struct PlantRun {
    /// The plant and its switch states.
    pub plant: PlantRole,
    /// Inverter events.
    pub events: Events,
}

pub fn run() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Plant, "plant")?;
    if p.config.drive.kind != fjstack_contract::drive::DriveKind::None {
        return Err(RoleError::Config(
            p.args.config.display().to_string(),
            "the configuration has a drive (drive.kind): start `drive` in the plant's place".into(),
        ));
    }
    let ports = Ports {
        sensors: p.stack.publisher::<SensorSample>(services::SENSORS)?,
        commands: p
            .stack
            .subscriber::<SwitchCommand>(services::SWITCH_COMMAND)?,
        recorder: RecorderLink::open(&p)?,
    };
    let config = p.config.clone();
    // The arm starts on the trajectory.
    let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
    let mut run = PlantRun {
        plant: PlantRole::new(
            Plant::new(config.plant.clone(), circle.at(0.0).q),
            1.0 / f64::from(config.rates.switching),
        ),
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
    // However the run ended, the inverters are open.
    run.plant.open_all();
    conclude(&mut p, result, &run.events)
}

/// Updates the count of refused commands; they are reported when the run ends, not on the
/// real-time thread.
pub fn note_refusals(count: &mut u64, now: u64) {
    *count = now;
}
