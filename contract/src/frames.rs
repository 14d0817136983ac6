//! Reference frames and the two-level inverter (MODEL.md 2.3, 2.4).
//!
//! Phase order is a, b, c with theta_a = theta_e, theta_b = theta_e - 2 pi/3,
//! theta_c = theta_e + 2 pi/3. The Park transform is amplitude invariant:
//! `x_d = 2/3 sum x_m cos theta_m`, `x_q = -2/3 sum x_m sin theta_m`.

/// cos(2 pi / 3) and sin(2 pi / 3).
const C120: f64 = -0.5;
const S120: f64 = 0.866_025_403_784_438_6;

/// A quantity in the rotor-flux (d, q) frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dq {
    /// Direct-axis component.
    pub d: f64,
    /// Quadrature-axis component.
    pub q: f64,
}

/// A quantity in the stator phase frame (a, b, c).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Abc(pub [f64; 3]);

/// The three phase angles [theta_a, theta_b, theta_c] as (cos, sin) pairs, computed from one
/// sin/cos of the electrical angle.
#[derive(Debug, Clone, Copy)]
pub struct PhaseAngles {
    cos: [f64; 3],
    sin: [f64; 3],
}

impl PhaseAngles {
    /// Phase angles for the electrical angle `theta_e` (rad).
    #[inline]
    pub fn new(theta_e: f64) -> Self {
        Self::from_sin_cos(theta_e.sin_cos())
    }

    /// Phase angles from (sin theta_e, cos theta_e).
    #[inline(always)]
    pub fn from_sin_cos((s, c): (f64, f64)) -> Self {
        // theta_b = theta_e - 2pi/3, theta_c = theta_e + 2pi/3.
        let cb = c * C120 + s * S120;
        let sb = s * C120 - c * S120;
        let cc = c * C120 - s * S120;
        let sc = s * C120 + c * S120;
        Self {
            cos: [c, cb, cc],
            sin: [s, sb, sc],
        }
    }

    /// Cosines of the three phase angles.
    pub fn cos(&self) -> [f64; 3] {
        self.cos
    }

    /// Sines of the three phase angles.
    pub fn sin(&self) -> [f64; 3] {
        self.sin
    }
}

/// Park transform: phase quantities to (d, q).
#[inline(always)]
pub fn park(x: Abc, ang: &PhaseAngles) -> Dq {
    let [a, b, c] = x.0;
    Dq {
        d: (2.0 / 3.0) * (a * ang.cos[0] + b * ang.cos[1] + c * ang.cos[2]),
        q: -(2.0 / 3.0) * (a * ang.sin[0] + b * ang.sin[1] + c * ang.sin[2]),
    }
}

/// Inverse Park transform: (d, q) to phase quantities with no zero sequence.
#[inline]
pub fn inverse_park(x: Dq, ang: &PhaseAngles) -> Abc {
    let m = |i: usize| x.d * ang.cos[i] - x.q * ang.sin[i];
    Abc([m(0), m(1), m(2)])
}

/// State of one inverter leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(i8)]
pub enum LegState {
    /// Lower switch closed: pole voltage -u0.
    Low = -1,
    /// Both switches open (safe state): the current freewheels through the diodes.
    #[default]
    Open = 0,
    /// Upper switch closed: pole voltage +u0.
    High = 1,
}

impl LegState {
    /// Decodes the wire value (-1, 0, +1); anything else is `None`.
    pub fn from_wire(v: i8) -> Option<Self> {
        match v {
            -1 => Some(Self::Low),
            0 => Some(Self::Open),
            1 => Some(Self::High),
            _ => None,
        }
    }
}

/// The three legs of one joint's inverter, phases [a, b, c].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct JointLegs(pub [LegState; 3]);

impl JointLegs {
    /// All switches open: the inverter's safe state.
    pub const OPEN: Self = Self([LegState::Open; 3]);
    /// All lower switches closed: a zero voltage vector (windings shorted).
    pub const ZERO: Self = Self([LegState::Low; 3]);

    /// True if every leg is open.
    pub fn is_open(&self) -> bool {
        self.0.iter().all(|l| *l == LegState::Open)
    }

    /// The (u_d, u_q) this switch state applies at the given angles, for pole voltage `u0` (V).
    /// Open legs contribute nothing here; the plant models freewheeling separately.
    #[inline]
    pub fn voltage(&self, u0: f64, ang: &PhaseAngles) -> Dq {
        let u = |l: LegState| l as i8 as f64 * u0;
        park(Abc([u(self.0[0]), u(self.0[1]), u(self.0[2])]), ang)
    }

    /// Wire encoding (-1, 0, +1 per leg).
    pub fn to_wire(&self) -> [i8; 3] {
        [self.0[0] as i8, self.0[1] as i8, self.0[2] as i8]
    }

    /// Decodes the wire encoding; an invalid value is `None`.
    pub fn from_wire(w: [i8; 3]) -> Option<Self> {
        Some(Self([
            LegState::from_wire(w[0])?,
            LegState::from_wire(w[1])?,
            LegState::from_wire(w[2])?,
        ]))
    }
}

/// The switch state that makes V = |s|^2 / 2 decrease fastest: leg m gets
/// u_m = -u0 sign(Omega_m), with Omega = inverse Park of s = (s_d, s_q) at `theta_e`.
/// sign(0) is taken as +1 (lower switch), so s = 0 gives a zero vector.
#[inline]
pub fn sliding_switch(s: Dq, theta_e: f64) -> JointLegs {
    let omega = inverse_park(s, &PhaseAngles::new(theta_e));
    JointLegs(omega.0.map(|o| {
        if o >= 0.0 {
            LegState::Low
        } else {
            LegState::High
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_3;

    #[test]
    fn park_round_trip() {
        for i in 0..100 {
            let theta = -7.0 + 0.1437 * i as f64;
            let ang = PhaseAngles::new(theta);
            let x = Dq {
                d: 1.3 - 0.01 * i as f64,
                q: -0.7 + 0.03 * i as f64,
            };
            let back = park(inverse_park(x, &ang), &ang);
            assert!((back.d - x.d).abs() < 1e-12 && (back.q - x.q).abs() < 1e-12);
        }
    }

    #[test]
    fn phase_angles_match_direct_trig() {
        let th = 0.83;
        let a = PhaseAngles::new(th);
        let want = [th, th - 2.0 * FRAC_PI_3, th + 2.0 * FRAC_PI_3];
        for m in 0..3 {
            assert!((a.cos()[m] - want[m].cos()).abs() < 1e-15);
            assert!((a.sin()[m] - want[m].sin()).abs() < 1e-15);
        }
    }

    #[test]
    fn zero_sequence_does_not_enter_dq() {
        let ang = PhaseAngles::new(0.4);
        let dq = park(Abc([5.0, 5.0, 5.0]), &ang);
        assert!(dq.d.abs() < 1e-12 && dq.q.abs() < 1e-12);
    }

    #[test]
    fn switch_state_maps_to_model_voltage() {
        // MODEL.md 2.4 at theta_e = 0: state (+,-,-) is the active vector along phase a with
        // length 4 u0 / 3; u_d = (2/3) u0 (1 + 1/2 + 1/2), u_q = -(2/3) u0 (0 - s120 + s120).
        let u0 = 60.0;
        let ang = PhaseAngles::new(0.0);
        let v = JointLegs([LegState::High, LegState::Low, LegState::Low]).voltage(u0, &ang);
        assert!((v.d - 80.0).abs() < 1e-12, "{v:?}");
        assert!(v.q.abs() < 1e-12);
        // (+,+,-) at theta_e = 0: u_d = (2/3)60(1 - 1/2 + 1/2) = 40,
        // u_q = -(2/3)60(0 + (-s120) - s120) = 80 s120 = 69.28.
        let v = JointLegs([LegState::High, LegState::High, LegState::Low]).voltage(u0, &ang);
        assert!((v.d - 40.0).abs() < 1e-12);
        assert!((v.q - 80.0 * S120).abs() < 1e-12);
        // Every active vector has length 4 u0 / 3 = 80 V; both zero vectors give 0.
        let legs = [LegState::Low, LegState::High];
        for a in legs {
            for b in legs {
                for c in legs {
                    let v = JointLegs([a, b, c]).voltage(u0, &PhaseAngles::new(1.1));
                    let n = v.d.hypot(v.q);
                    if a == b && b == c {
                        assert!(n < 1e-12);
                    } else {
                        assert!((n - 80.0).abs() < 1e-9, "{n}");
                    }
                }
            }
        }
    }

    #[test]
    fn wire_round_trip_and_rejects_bad_values() {
        let l = JointLegs([LegState::High, LegState::Open, LegState::Low]);
        assert_eq!(JointLegs::from_wire(l.to_wire()), Some(l));
        assert_eq!(JointLegs::from_wire([2, 0, 0]), None);
    }
}
