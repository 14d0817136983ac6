//! Field-oriented current control, the classical alternative to the paper's sliding-mode
//! current law (its section 4 allows one): a PI controller per axis in the rotor frame with
//! cross-coupling and back-EMF decoupling and anti-windup, and space-vector PWM of the
//! two-level inverter with the voltage hexagon as its limit. Pure: no I/O, no clock; the
//! caller steps it once per switching period.
//!
//! Tuning (`FocCurrent::new`): zero-pole cancellation of the winding, `kp = L wc`,
//! `ki = R wc`, with wc = 2 pi 1 kHz, a twentieth of the 20-kHz switching rate. With one period
//! of computation delay the loop per period is i(k+1) = i(k) + g (i_ref - i(k-1)), g = wc Ts =
//! 0.31 whatever the inductance (L cancels): poles 0.5 +- 0.25j, a 10-90 % rise in three
//! periods (0.15 ms for 4.45 mH at 20 kHz) with 2.3 % overshoot, well inside the torque loop's
//! 100-us period. A larger g damps less (g = 0.5: |z| = 0.71) and g = 1 is unstable.

mod svpwm;

pub use svpwm::{svpwm, Modulation};

use fjstack_contract::frames::Dq;

/// What the current law needs to know of the motor and the inverter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FocParams {
    /// Winding resistance R (ohm).
    pub resistance: f64,
    /// Winding inductance L (H).
    pub inductance: f64,
    /// Permanent-magnet flux linkage psi (Vs).
    pub flux_linkage: f64,
    /// Pole voltage of a leg, +-u_pole (V).
    pub u_pole: f64,
    /// Switching period Ts (s).
    pub ts: f64,
    /// Closed-loop current bandwidth (Hz).
    pub bandwidth_hz: f64,
    /// Periods between the sample and the period the voltage acts over: 1 for a drive that
    /// samples, computes and updates its PWM at the next period boundary; 0 where the voltage
    /// acts from the moment it is computed (the stack's current loop, whose command the
    /// plant applies at its publication).
    pub delay_periods: f64,
}

/// One period's output: the leg duty cycles and the voltages behind them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FocOutput {
    /// Fraction of the period each leg's upper switch is closed, a, b, c (0..1).
    pub duty: [f64; 3],
    /// The voltage the PI asked for (V, dq).
    pub u_ref: Dq,
    /// The voltage the inverter applies on average, within its hexagon (V, dq).
    pub u_applied: Dq,
    /// Whether the hexagon limited the voltage this period.
    pub saturated: bool,
}

/// The dq PI current controller with decoupling and anti-windup.
#[derive(Debug, Clone)]
pub struct FocCurrent {
    kp: f64,
    ki: f64,
    ts: f64,
    inductance: f64,
    flux: f64,
    u_pole: f64,
    /// Periods from the sample to the middle of the period the voltage acts over.
    advance: f64,
    /// Integrator states (V).
    integ: Dq,
}

impl FocCurrent {
    /// A controller at rest for `p`.
    pub fn new(p: &FocParams) -> Self {
        let wc = 2.0 * std::f64::consts::PI * p.bandwidth_hz;
        Self {
            kp: p.inductance * wc,
            ki: p.resistance * wc,
            ts: p.ts,
            inductance: p.inductance,
            flux: p.flux_linkage,
            u_pole: p.u_pole,
            advance: p.delay_periods + 0.5,
            integ: Dq::default(),
        }
    }

    /// Back at rest: the integrators cleared (after the inverter was opened).
    pub fn reset(&mut self) {
        self.integ = Dq::default();
    }

    /// Proportional and integral gains (V/A, V/(A s)).
    pub fn gains(&self) -> (f64, f64) {
        (self.kp, self.ki)
    }

    /// One switching period: measured currents `i` (A), references `i_ref` (A), electrical
    /// speed `omega_e` (rad/s) and angle `theta_e` (rad) at the sample. The voltage is
    /// placed at the angle the rotor will have in the middle of the period it acts over
    /// (`delay_periods` and a half on).
    pub fn step(&mut self, i: Dq, i_ref: Dq, omega_e: f64, theta_e: f64) -> FocOutput {
        let e = Dq {
            d: i_ref.d - i.d,
            q: i_ref.q - i.q,
        };
        let l = self.inductance;
        let u_ref = Dq {
            d: self.kp * e.d + self.integ.d + self.ki * self.ts * e.d - omega_e * l * i.q,
            q: self.kp * e.q
                + self.integ.q
                + self.ki * self.ts * e.q
                + omega_e * (l * i.d + self.flux),
        };
        let m = svpwm(
            u_ref,
            theta_e + self.advance * omega_e * self.ts,
            self.u_pole,
        );
        // Anti-windup by conditional integration: while the hexagon limits an axis, its
        // integrator does not grow further in the direction that is cut off, and it never
        // holds more than the inverter can apply. (Back-calculating the whole excess instead
        // would unload the proportional part into the integrator and, with ki = R wc small,
        // take ~10 ms to recover: measured 10.9 ms of rise for a 5-A step.)
        let limit = 2.0 * self.u_pole / 3f64.sqrt();
        let grow = |integ: f64, e: f64, cut: f64| {
            let next = integ + self.ki * self.ts * e;
            let winding_up = m.saturated && cut * e > 0.0;
            if winding_up {
                integ
            } else {
                next.clamp(-limit, limit)
            }
        };
        self.integ = Dq {
            d: grow(self.integ.d, e.d, u_ref.d - m.applied.d),
            q: grow(self.integ.q, e.q, u_ref.q - m.applied.q),
        };
        FocOutput {
            duty: m.duty,
            u_ref,
            u_applied: m.applied,
            saturated: m.saturated,
        }
    }
}

#[cfg(test)]
mod tests;
