//! Ports and timing of the position loop: sensors in, torque setpoint out.

use fjstack_contract::messages::{services, RoleId, SensorSample, TorqueSetpoint};
use fjstack_position_loop::PositionRole;
use fjstack_runtime::process::{RoleError, RoleProcess};

pub fn run() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Position, "position-loop")?;
    let sensors = p
        .stack
        .subscriber_newest::<SensorSample>(services::SENSORS)?;
    let out = p
        .stack
        .publisher::<TorqueSetpoint>(services::TORQUE_SETPOINT)?;
    let mut role = PositionRole::new(&p.config);
    let period_ns = 1_000_000_000 / u64::from(p.config.rates.position);
    let settings = p.config.realtime.position.clone();
    p.run_cycles("position-loop", &settings, period_ns, &sensors, |s, io| {
        // After a late cycle the law covers the periods it missed (its integrators and its
        // low-pass keep to real time); only the last step's output is sent.
        for _ in 1..io.periods {
            role.step(s);
        }
        io.publish(&out, role.step(s))?;
        Ok(())
    })
}
