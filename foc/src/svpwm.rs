//! Space-vector PWM of the two-level inverter by min-max zero-sequence injection, which gives
//! the same leg duty cycles as the sector-and-dwell-time form; a voltage beyond the hexagon is
//! scaled back onto it along its own direction.

use fjstack_contract::frames::{inverse_park, park, Abc, Dq, PhaseAngles};

/// Duty cycles for a voltage, and what they apply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Modulation {
    /// Fraction of the period each leg's upper switch is closed, a, b, c (0..1).
    pub duty: [f64; 3],
    /// The average voltage those duty cycles apply (V, dq).
    pub applied: Dq,
    /// Whether the voltage asked for lay outside the hexagon.
    pub saturated: bool,
}

/// Duty cycles that apply `u` (V, dq at electrical angle `theta_e`) on average over a period,
/// with legs switching between -u_pole and +u_pole (V).
pub fn svpwm(u: Dq, theta_e: f64, u_pole: f64) -> Modulation {
    let ang = PhaseAngles::new(theta_e);
    let Abc(v) = inverse_park(u, &ang);
    let (hi, lo) = (v[0].max(v[1]).max(v[2]), v[0].min(v[1]).min(v[2]));
    // The legs can make any phase voltages whose spread is at most 2 u_pole (the hexagon);
    // the zero sequence (hi + lo) / 2 centres them and is invisible to the motor.
    let spread = hi - lo;
    let scale = if spread > 2.0 * u_pole {
        2.0 * u_pole / spread
    } else {
        1.0
    };
    let centre = 0.5 * (hi + lo);
    let pole = v.map(|x| (x - centre) * scale);
    let duty = pole.map(|p| (0.5 + p / (2.0 * u_pole)).clamp(0.0, 1.0));
    let applied = park(Abc(duty.map(|d| (2.0 * d - 1.0) * u_pole)), &ang);
    Modulation {
        duty,
        applied,
        saturated: scale < 1.0,
    }
}
