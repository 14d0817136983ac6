//! The right-hand side of the plant's 12 ODEs and its energy (MODEL.md 2.1-2.4).

use fjstack_contract::frames::{inverse_park, park, Abc, Dq, PhaseAngles};
use fjstack_contract::params::PlantParams;
use fjstack_contract::JointLegs;

/// Plant state, per joint: link angle and rate, link-side motor angle and rate, dq currents.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Link angle q (rad).
    pub q: [f64; 2],
    /// Link rate q' (rad/s).
    pub dq: [f64; 2],
    /// Link-side motor angle theta (rad).
    pub theta: [f64; 2],
    /// Link-side motor rate theta' (rad/s).
    pub dtheta: [f64; 2],
    /// d-axis current (A).
    pub i_d: [f64; 2],
    /// q-axis current (A).
    pub i_q: [f64; 2],
}

impl State {
    pub(crate) fn to_array(self) -> [f64; 12] {
        let s = self;
        [
            s.q[0],
            s.q[1],
            s.dq[0],
            s.dq[1],
            s.theta[0],
            s.theta[1],
            s.dtheta[0],
            s.dtheta[1],
            s.i_d[0],
            s.i_d[1],
            s.i_q[0],
            s.i_q[1],
        ]
    }

    pub(crate) fn from_array(x: &[f64; 12]) -> Self {
        Self {
            q: [x[0], x[1]],
            dq: [x[2], x[3]],
            theta: [x[4], x[5]],
            dtheta: [x[6], x[7]],
            i_d: [x[8], x[9]],
            i_q: [x[10], x[11]],
        }
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Accelerations at a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accelerations {
    /// Link acceleration q'' (rad/s2).
    pub ddq: [f64; 2],
    /// Motor acceleration theta'' (rad/s2).
    pub ddtheta: [f64; 2],
    /// Spring torque tau = k (theta - q) (Nm).
    pub tau: [f64; 2],
}

/// The plant's equations with precomputed constants.
#[derive(Debug, Clone)]
pub struct Dynamics {
    p: PlantParams,
    kt: f64,
    u0: f64,
    /// L1 L2 M2.
    l1l2m2: f64,
    m22: f64,
    /// L1^2 (M1 + M2).
    l1sq_m: f64,
    /// 1 / J per joint.
    inv_j: [f64; 2],
    /// 1 / L.
    inv_l: f64,
}

impl Dynamics {
    /// Equations for the given parameters.
    pub fn new(p: PlantParams) -> Self {
        let [l1, l2] = p.link_length;
        let [m1, m2] = p.link_mass;
        Self {
            kt: p.kt(),
            u0: p.u0(),
            l1l2m2: l1 * l2 * m2,
            m22: l2 * l2 * m2,
            l1sq_m: l1 * l1 * (m1 + m2),
            inv_j: p.motor_inertia.map(|j| 1.0 / j),
            inv_l: 1.0 / p.inductance,
            p,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.p
    }

    /// Mass matrix entries (m11, m12, m22) at link angle q2.
    #[inline]
    pub fn mass_matrix(&self, cos_q2: f64) -> (f64, f64, f64) {
        let m12 = self.m22 + self.l1l2m2 * cos_q2;
        (self.l1sq_m + 2.0 * m12 - self.m22, m12, self.m22)
    }

    /// Gravity torques G(q) (Nm).
    pub fn gravity(&self, q: [f64; 2]) -> [f64; 2] {
        let p = &self.p;
        let g2 = p.link_length[1] * p.link_mass[1] * p.gravity * (q[0] + q[1]).cos();
        let g1 = p.link_length[0] * (p.link_mass[0] + p.link_mass[1]) * p.gravity * q[0].cos();
        [g1 + g2, g2]
    }

    /// Mechanical accelerations; depend on the state only (not on the voltages).
    #[inline]
    pub fn accelerations(&self, x: &State) -> Accelerations {
        self.accelerations_with(x, x.q[0].sin_cos(), x.q[1].sin_cos())
    }

    /// [`Self::accelerations`] with (sin, cos) of q1 and q2 supplied.
    #[inline]
    fn accelerations_with(
        &self,
        x: &State,
        (s1, c1): (f64, f64),
        (s2, c2): (f64, f64),
    ) -> Accelerations {
        let p = &self.p;
        let (m11, m12, m22) = self.mass_matrix(c2);
        let h = self.l1l2m2 * s2;
        let [dq1, dq2] = x.dq;
        let c12 = c1 * c2 - s1 * s2;
        let g2 = p.link_length[1] * p.link_mass[1] * p.gravity * c12;
        let grav = [
            p.link_length[0] * (p.link_mass[0] + p.link_mass[1]) * p.gravity * c1 + g2,
            g2,
        ];
        let mut tau = [0.0; 2];
        let mut rhs = [0.0; 2];
        let mut ddtheta = [0.0; 2];
        let coriolis = [-h * (2.0 * dq1 * dq2 + dq2 * dq2), h * dq1 * dq1];
        for j in 0..2 {
            tau[j] = p.stiffness[j] * (x.theta[j] - x.q[j]);
            let friction = p.link_viscous[j] * x.dq[j] + p.link_coulomb[j] * sign0(x.dq[j]);
            rhs[j] = tau[j] - (coriolis[j] + grav[j] + friction);
            ddtheta[j] =
                (p.gear_ratio[j] * self.kt * x.i_q[j] - tau[j] - p.motor_damping[j] * x.dtheta[j])
                    * self.inv_j[j];
        }
        let inv_det = 1.0 / (m11 * m22 - m12 * m12);
        let ddq = [
            (m22 * rhs[0] - m12 * rhs[1]) * inv_det,
            (m11 * rhs[1] - m12 * rhs[0]) * inv_det,
        ];
        Accelerations { ddq, ddtheta, tau }
    }

    /// Electrical angle of joint `j` at motor angle `theta` (rad).
    #[inline]
    pub fn electrical_angle(&self, j: usize, theta: f64) -> f64 {
        self.p.pole_pairs * self.p.gear_ratio[j] * theta
    }

    /// Stator voltage with pole voltages `poles` applied (`None`: all switches open) and
    /// current `i` (for freewheeling).
    #[inline(always)]
    fn voltage(&self, poles: &Option<Abc>, i: Dq, ang: &PhaseAngles) -> Dq {
        if let Some(poles) = poles {
            return park(*poles, ang);
        }
        // All switches open: each phase current flows through the diode that opposes it,
        // clamping the pole to -u0 sign(i_m); with no current the diodes block (valid while
        // the line-to-line back-EMF stays below U0).
        let Abc(iph) = inverse_park(i, ang);
        park(Abc(iph.map(|i| -self.u0 * sign0(i))), ang)
    }

    /// The pole voltages of a switch state, computed once per step.
    #[inline]
    pub(crate) fn drive(&self, legs: &[JointLegs; 2]) -> Drive {
        Drive(
            legs.map(|l| {
                (!l.is_open()).then(|| Abc(l.0.map(|leg| f64::from(leg as i8) * self.u0)))
            }),
        )
    }

    /// The period-average pole voltages of centre-aligned PWM with leg duty cycles `duty`:
    /// (2 d - 1) u0 per leg.
    #[inline]
    pub(crate) fn drive_average(&self, duty: &[[f64; 3]; 2]) -> Drive {
        Drive(duty.map(|d| Some(Abc(d.map(|x| (2.0 * x.clamp(0.0, 1.0) - 1.0) * self.u0)))))
    }

    /// dx/dt with the switch states `legs` held.
    #[inline]
    pub fn derivative(&self, x: &State, legs: &[JointLegs; 2]) -> State {
        self.derivative_near(x, &self.drive(legs), &AngleBase::at(self, x))
    }

    /// The four angles of a state (q1, q2, theta_e1, theta_e2) with their sines and cosines.
    #[inline]
    pub(crate) fn angles(&self, x: &State) -> [f64; 4] {
        [
            x.q[0],
            x.q[1],
            self.electrical_angle(0, x.theta[0]),
            self.electrical_angle(1, x.theta[1]),
        ]
    }

    /// dx/dt, taking the sines and cosines of the state's angles from `base` (a nearby state,
    /// the start of the RK4 step) by a small rotation.
    #[inline]
    pub(crate) fn derivative_near(&self, x: &State, drive: &Drive, base: &AngleBase) -> State {
        let p = &self.p;
        let ang = self.angles(x);
        let a = self.accelerations_with(x, base.0[0].near(ang[0]), base.0[1].near(ang[1]));
        let mut d = State {
            q: x.dq,
            dq: a.ddq,
            theta: x.dtheta,
            dtheta: a.ddtheta,
            ..State::default()
        };
        let (r, l, inv_l) = (p.resistance, p.inductance, self.inv_l);
        for j in 0..2 {
            let ang = PhaseAngles::from_sin_cos(base.0[2 + j].near(ang[2 + j]));
            let we = p.pole_pairs * p.gear_ratio[j] * x.dtheta[j];
            let i = Dq {
                d: x.i_d[j],
                q: x.i_q[j],
            };
            if drive.0[j].is_none() && i.d == 0.0 && i.q == 0.0 {
                continue; // blocked diodes: no current, whatever the back-EMF
            }
            let u = self.voltage(&drive.0[j], i, &ang);
            d.i_d[j] = (u.d - r * i.d + we * l * i.q) * inv_l;
            d.i_q[j] = (u.q - r * i.q - we * l * i.d - we * p.flux_linkage) * inv_l;
        }
        d
    }

    /// Stored energy (J): link kinetic + gravity potential + springs + rotor kinetic +
    /// magnetic (3/2 L/2 |i|^2 in the amplitude-invariant frame).
    pub fn energy(&self, x: &State) -> f64 {
        let p = &self.p;
        let [l1, l2] = p.link_length;
        let [m1, m2] = p.link_mass;
        let (m11, m12, m22) = self.mass_matrix(x.q[1].cos());
        let [v1, v2] = x.dq;
        let kinetic = 0.5 * (m11 * v1 * v1 + 2.0 * m12 * v1 * v2 + m22 * v2 * v2);
        let s1 = x.q[0].sin();
        let s12 = (x.q[0] + x.q[1]).sin();
        let potential = p.gravity * (m1 * l1 * s1 + m2 * (l1 * s1 + l2 * s12));
        let mut joints = 0.0;
        for j in 0..2 {
            let twist = x.theta[j] - x.q[j];
            joints += 0.5 * p.stiffness[j] * twist * twist
                + 0.5 * p.motor_inertia[j] * x.dtheta[j] * x.dtheta[j]
                + 0.75 * p.inductance * (x.i_d[j] * x.i_d[j] + x.i_q[j] * x.i_q[j]);
        }
        kinetic + potential + joints
    }
}

/// An angle with its sine and cosine.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SinCos {
    x: f64,
    s: f64,
    c: f64,
}

impl SinCos {
    fn new(x: f64) -> Self {
        let (s, c) = x.sin_cos();
        Self { x, s, c }
    }

    /// (sin y, cos y) for y near x: a rotation by d = y - x with sin d and cos d from their
    /// Taylor series, which for |d| < 0.02 is exact to double precision (remainder below
    /// d^9 / 9! < 1e-20). Farther away it falls back to libm. Within one RK4 step the angles
    /// move by milliradians, so this replaces 16 of every 20 sin/cos evaluations.
    #[inline(always)]
    fn near(&self, y: f64) -> (f64, f64) {
        let d = y - self.x;
        if d.abs() >= 0.02 {
            return y.sin_cos();
        }
        let d2 = d * d;
        if d.abs() < 1e-3 {
            // Remainders below d^5 / 5! < 1e-17 relative.
            let sd = d * (1.0 - d2 * (1.0 / 6.0));
            let cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0));
            return (self.s * cd + self.c * sd, self.c * cd - self.s * sd);
        }
        // Multiplications by reciprocals: a division costs ~10x a multiplication here.
        const S3: f64 = 1.0 / 6.0;
        const S5: f64 = 1.0 / 20.0;
        const S7: f64 = 1.0 / 42.0;
        const C4: f64 = 1.0 / 12.0;
        const C6: f64 = 1.0 / 30.0;
        const C8: f64 = 1.0 / 56.0;
        let sd = d * (1.0 - d2 * S3 * (1.0 - d2 * S5 * (1.0 - d2 * S7)));
        let cd = 1.0 - d2 * 0.5 * (1.0 - d2 * C4 * (1.0 - d2 * C6 * (1.0 - d2 * C8)));
        (self.s * cd + self.c * sd, self.c * cd - self.s * sd)
    }
}

/// Pole voltages per joint (V); `None` where all switches are open.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Drive([Option<Abc>; 2]);

/// Sines and cosines of a state's four angles, the base for [`Dynamics::derivative_near`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct AngleBase([SinCos; 4]);

impl AngleBase {
    #[inline]
    pub(crate) fn at(d: &Dynamics, x: &State) -> Self {
        Self(d.angles(x).map(SinCos::new))
    }

    /// The base for a nearby state `x`, rotated from this one instead of calling libm (the
    /// state one RK4 step later is milliradians away). Each rotation adds at most a few ulp,
    /// so the caller re-anchors with [`Self::at`] every few dozen steps.
    #[inline]
    pub(crate) fn moved_to(&self, d: &Dynamics, x: &State) -> Self {
        let a = d.angles(x);
        Self(std::array::from_fn(|i| {
            let (s, c) = self.0[i].near(a[i]);
            SinCos { x: a[i], s, c }
        }))
    }
}

/// sign with sign(0) = 0.
#[inline]
fn sign0(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_matches_libm_near_and_far() {
        for i in 0..2000 {
            let x = -300.0 + 0.3 * i as f64;
            let base = SinCos::new(x);
            for d in [0.0, 1e-9, -3e-4, 4e-3, -0.0199, 0.05, -1.0] {
                let (s, c) = base.near(x + d);
                let (ws, wc) = (x + d).sin_cos();
                assert!(
                    (s - ws).abs() < 4e-16 && (c - wc).abs() < 4e-16,
                    "x {x} d {d}"
                );
            }
        }
    }

    #[test]
    fn derivative_near_equals_exact_derivative() {
        let p = PlantParams::paper();
        let dy = Dynamics::new(p);
        let x0 = State {
            q: [0.3, 1.2],
            dq: [0.5, -0.8],
            theta: [0.31, 1.19],
            dtheta: [0.2, 0.4],
            i_d: [0.1, 0.2],
            i_q: [1.0, -1.0],
        };
        let x1 = State {
            q: [0.3001, 1.1999],
            theta: [0.31002, 1.19001],
            ..x0
        };
        let legs = [JointLegs::ZERO, JointLegs::OPEN];
        let a = dy.derivative(&x1, &legs).to_array();
        let b = dy
            .derivative_near(&x1, &dy.drive(&legs), &AngleBase::at(&dy, &x0))
            .to_array();
        for i in 0..12 {
            assert!(
                (a[i] - b[i]).abs() <= 1e-12 * (1.0 + a[i].abs()),
                "{i}: {} vs {}",
                a[i],
                b[i]
            );
        }
    }
}
