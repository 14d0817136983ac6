//! Ports and timing of the torque loop: sensors and torque setpoint in; current setpoint
//! (SPA, SME) or, for the ERF, switch command out. With the ERF this process is the innermost
//! loop: it runs at the switching rate with the current loop's real-time settings.

use fjstack_contract::messages::{
    services, CurrentSetpoint, RoleId, SensorSample, SwitchCommand, TorqueSetpoint,
};
use fjstack_runtime::cycles::Upstream;
use fjstack_runtime::process::{RoleError, RoleProcess};
use fjstack_runtime::Schedule;
use fjstack_torque_loop::{TorqueOutput, TorqueRole};

pub fn run() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Torque, "torque-loop")?;
    let controller = p.args.controller;
    let schedule = Schedule::new(&p.config.rates, controller);
    let sensors = p
        .stack
        .subscriber_newest::<SensorSample>(services::SENSORS)?;
    let mut setpoint =
        Upstream::<TorqueSetpoint>::new(&p, services::TORQUE_SETPOINT, schedule.position)?;
    let to_current = p
        .stack
        .publisher::<CurrentSetpoint>(services::CURRENT_SETPOINT)?;
    let to_plant = p
        .stack
        .publisher::<SwitchCommand>(services::SWITCH_COMMAND)?;
    let mut role = TorqueRole::new(&p.config, controller);
    let period_ns = schedule.torque * 1_000_000_000 / u64::from(schedule.base_hz);
    let settings = if controller.uses_current_loop() {
        p.config.realtime.torque.clone()
    } else {
        p.config.realtime.current.clone()
    };
    p.run_cycles("torque-loop", &settings, period_ns, &sensors, |s, io| {
        let sp = setpoint.at(s.header.tick, io)?;
        // After a late cycle the law covers the periods it missed (observer, shaping filter);
        // only the last step's output is sent.
        for _ in 1..io.periods {
            role.step(s, sp.as_ref());
        }
        match role.step(s, sp.as_ref()) {
            TorqueOutput::Current(c) => io.publish(&to_current, c)?,
            TorqueOutput::Switch(c) => io.publish(&to_plant, c)?,
        }
        Ok(())
    })
}
