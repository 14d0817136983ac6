//! The `offline` clock: every role's law stepped in one thread under the multi-rate schedule
//! of DESIGN.md section 2 (each loop at its own rate, zero-order hold, one slower-loop period
//! of transport delay, the innermost output applied over the following base tick).

use fjstack_contract::drive::DriveKind;
use fjstack_contract::messages::{CurrentSetpoint, TorqueSetpoint};
use fjstack_contract::{Config, Controller};
use fjstack_current_loop::CurrentRole;
use fjstack_plant::{DriveRole, Plant, PlantRole};
use fjstack_position_loop::{Circle, PositionRole};
use fjstack_recorder::{Actuation, Recorder, TelemetryRow, Tracking};
use fjstack_runtime::{Mailbox, Schedule};
use fjstack_torque_loop::{TorqueOutput, TorqueRole};

/// What one offline case produced.
#[derive(Debug, Clone)]
pub struct CaseRun {
    /// Tracking figures.
    pub tracking: Tracking,
    /// Decimated telemetry.
    pub telemetry: Vec<TelemetryRow>,
    /// The schedule the case ran under.
    pub schedule: Schedule,
}

/// Runs one case of a checked configuration to its duration (or until it diverges).
pub fn run_case(config: &Config, controller: Controller) -> CaseRun {
    if config.drive.kind == DriveKind::Emulated {
        return run_drive_case(config, controller);
    }
    let schedule = Schedule::new(&config.rates, controller);
    let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
    let mut plant = PlantRole::new(
        Plant::new(config.plant.clone(), circle.at(0.0).q),
        1.0 / f64::from(config.rates.switching),
    );
    let mut position = PositionRole::new(config);
    let mut torque = TorqueRole::new(config, controller);
    let mut current = CurrentRole::new();
    let mut to_torque: Mailbox<TorqueSetpoint> = Mailbox::new();
    let mut to_current: Mailbox<CurrentSetpoint> = Mailbox::new();
    let mut recorder = Recorder::new(config);
    let (dt, nsub) = (schedule.tick_s(), config.sim.rk4_substeps);
    for k in 0..schedule.ticks_in(config.sim.duration) {
        let s = plant.sample(k, schedule.time_of(k));
        let setpoint = to_torque.at(k).copied();
        let current_setpoint = to_current.at(k).copied();
        if Schedule::due(k, schedule.position) {
            let sp = position.step(&s);
            recorder.on_setpoint(&sp);
            to_torque.post(k, schedule.position, sp);
        }
        let mut direct = None;
        if Schedule::due(k, schedule.torque) {
            match torque.step(&s, setpoint.as_ref()) {
                TorqueOutput::Current(c) => to_current.post(k, schedule.torque, c),
                TorqueOutput::Switch(c) => direct = Some(c),
            }
        }
        let command = direct.unwrap_or_else(|| current.step(&s, current_setpoint.as_ref()));
        plant.command(&command);
        if !recorder.on_tick(&s, &(&command).into(), circle.angles_at(s.t)) {
            break;
        }
        plant.advance(dt, nsub);
    }
    let (tracking, telemetry) = recorder.finish();
    CaseRun {
        tracking,
        telemetry,
        schedule,
    }
}

/// One case with the emulated drive in the plant's place: the torque loop's current setpoint
/// (visible one torque period after it was computed) goes to the drive, whose own current loop
/// and PWM run once per base tick.
fn run_drive_case(config: &Config, controller: Controller) -> CaseRun {
    let schedule = Schedule::new(&config.rates, controller);
    let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
    let mut drive = DriveRole::new(config, Plant::new(config.plant.clone(), circle.at(0.0).q));
    let mut position = PositionRole::new(config);
    let mut torque = TorqueRole::new(config, controller);
    let mut to_torque: Mailbox<TorqueSetpoint> = Mailbox::new();
    let mut to_drive: Mailbox<CurrentSetpoint> = Mailbox::new();
    let mut recorder = Recorder::new(config);
    for k in 0..schedule.ticks_in(config.sim.duration) {
        let s = drive.sample(k, schedule.time_of(k));
        let setpoint = to_torque.at(k).copied();
        let current_setpoint = to_drive.at(k).copied();
        if Schedule::due(k, schedule.position) {
            let sp = position.step(&s);
            recorder.on_setpoint(&sp);
            to_torque.post(k, schedule.position, sp);
        }
        if Schedule::due(k, schedule.torque) {
            match torque.step(&s, setpoint.as_ref()) {
                TorqueOutput::Current(c) => to_drive.post(k, schedule.torque, c),
                TorqueOutput::Switch(_) => unreachable!("the ERF is refused with a drive"),
            }
        }
        let acting = match &current_setpoint {
            Some(c) => {
                drive.setpoint(c);
                Actuation::from(c)
            }
            None => Actuation::none(),
        };
        if !recorder.on_tick(&s, &acting, circle.angles_at(s.t)) {
            break;
        }
        drive.period();
    }
    let (tracking, telemetry) = recorder.finish();
    CaseRun {
        tracking,
        telemetry,
        schedule,
    }
}
