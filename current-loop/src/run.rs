//! Ports and timing of the current loop: sensors and current setpoint in, switch command out,
//! whichever current law (`current-loop`: sliding mode; `current-loop-foc`: dq PI + SVPWM).

use fjstack_contract::messages::{services, CurrentSetpoint, RoleId, SensorSample, SwitchCommand};
use fjstack_current_loop::CurrentLaw;
use fjstack_runtime::cycles::Upstream;
use fjstack_runtime::process::{RoleError, RoleProcess};
use fjstack_runtime::Schedule;

/// Runs the current-loop role with law `L`.
pub fn run<L: CurrentLaw>() -> Result<(), RoleError> {
    let mut p = RoleProcess::start(RoleId::Current, "current-loop")?;
    let schedule = Schedule::new(&p.config.rates, p.args.controller);
    let sensors = p
        .stack
        .subscriber_newest::<SensorSample>(services::SENSORS)?;
    let mut setpoint =
        Upstream::<CurrentSetpoint>::new(&p, services::CURRENT_SETPOINT, schedule.torque)?;
    let out = p
        .stack
        .publisher::<SwitchCommand>(services::SWITCH_COMMAND)?;
    let mut role = L::new(&p.config);
    let period_ns = 1_000_000_000 / u64::from(schedule.base_hz);
    let settings = p.config.realtime.current.clone();
    p.run_cycles("current-loop", &settings, period_ns, &sensors, |s, io| {
        let sp = setpoint.at(s.header.tick, io)?;
        // A law with state (integrators) covers the periods a late cycle missed; the
        // sliding-mode switch has none.
        if L::stateful() {
            for _ in 1..io.periods {
                role.step(s, sp.as_ref());
            }
        }
        io.publish(&out, role.step(s, sp.as_ref()))?;
        Ok(())
    })
}
