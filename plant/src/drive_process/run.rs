//! Ports and clocks of the drive process: the emulated servo drive (`DriveRole`) takes the
//! plant's role slot (`plant`: it owns the robot and publishes `sensors`) but consumes
//! `current-setpoint`, the cut where a real drive joins (docs/CONTRACT.md, "A real drive").
//! No current loop runs in the stack.

use crate::{lockstep, realtime};
use fjstack_contract::messages::{services, ControlCommand, CurrentSetpoint, EndReason};
use fjstack_contract::messages::{RoleId, SensorSample};
use fjstack_contract::trajectory::Circle;
use fjstack_plant::adapter::{conclude, Events, RecorderLink};
use fjstack_plant::{DriveRole, Plant};
use fjstack_runtime::monotonic_ns;
use fjstack_runtime::ports::{Pub, Sub};
use fjstack_runtime::process::{ClockKind, RoleError, RoleProcess};

/// Setpoints the drive's queue holds: 6.4 ms of a 10-kHz torque loop, longer than the
/// drive's own stalls on the development VM.
pub const SETPOINT_QUEUE: usize = 64;

/// The drive's ports.
pub struct Ports {
    /// Sensor samples out.
    pub sensors: Pub<SensorSample>,
    /// Current setpoints in, queued: in real time each acts from its own stamp on, even
    /// when the drive collects several at once after a stall of its own.
    pub setpoints: Sub<CurrentSetpoint>,
    /// The supervisor's recorder, and the roles' `done` in lockstep.
    pub recorder: RecorderLink,
}

/// Everything the drive's loops work on.
pub struct DriveRun {
    /// The drive and the robot.
    pub drive: DriveRole,
    /// Inverter events.
    pub events: Events,
}

pub fn run() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Plant, "plant")?;
    if let Some(why) = p.config.refuses(p.args.controller) {
        return Err(RoleError::Config(p.args.config.display().to_string(), why));
    }
    let mut ports = Ports {
        sensors: p.stack.publisher::<SensorSample>(services::SENSORS)?,
        setpoints: p
            .stack
            .subscriber_queued(services::CURRENT_SETPOINT, SETPOINT_QUEUE)?,
        recorder: RecorderLink::open(&p)?,
    };
    let config = p.config.clone();
    // The arm starts on the trajectory.
    let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
    let mut run = DriveRun {
        drive: DriveRole::new(&config, Plant::new(config.plant.clone(), circle.at(0.0).q)),
        events: Events::new(),
    };
    let result = match p.args.clock {
        ClockKind::Lockstep => lockstep::run(&mut p, &mut ports, &mut run),
        ClockKind::Realtime => realtime::run(&mut p, &mut ports, &mut run),
    };
    p.end_hot_path();
    if p.stats.rejected_inputs > 0 {
        eprintln!(
            "drive: refused {} current setpoint(s); the previous one held each time",
            p.stats.rejected_inputs
        );
    }
    run.drive.open_all();
    conclude(&mut p, result, &run.events)
}

/// Obeys a stop or safe-state command at trajectory time `t_s`.
pub fn told(p: &mut RoleProcess, run: &mut DriveRun, c: ControlCommand, t_s: f64) -> EndReason {
    if c == ControlCommand::SafeState {
        run.drive.open_all();
        p.stats.safe_state_ns = monotonic_ns();
        run.events.safe_state_t_s = Some(t_s);
        EndReason::SafeState
    } else {
        EndReason::Stopped
    }
}
