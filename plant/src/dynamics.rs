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
            s.q[0], s.q[1], s.dq[0], s.dq[1], s.theta[0], s.theta[1], s.dtheta[0], s.dtheta[1],
            s.i_d[0], s.i_d[1], s.i_q[0], s.i_q[1],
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
        let p = &self.p;
        let (s2, c2) = x.q[1].sin_cos();
        let (m11, m12, m22) = self.mass_matrix(c2);
        let h = self.l1l2m2 * s2;
        let [dq1, dq2] = x.dq;
        let grav = self.gravity(x.q);
        let mut tau = [0.0; 2];
        let mut rhs = [0.0; 2];
        let mut ddtheta = [0.0; 2];
        let coriolis = [-h * (2.0 * dq1 * dq2 + dq2 * dq2), h * dq1 * dq1];
        for j in 0..2 {
            tau[j] = p.stiffness[j] * (x.theta[j] - x.q[j]);
            let friction = p.link_viscous[j] * x.dq[j] + p.link_coulomb[j] * sign0(x.dq[j]);
            rhs[j] = tau[j] - (coriolis[j] + grav[j] + friction);
            ddtheta[j] = (p.gear_ratio[j] * self.kt * x.i_q[j]
                - tau[j]
                - p.motor_damping[j] * x.dtheta[j])
                / p.motor_inertia[j];
        }
        let det = m11 * m22 - m12 * m12;
        let ddq = [(m22 * rhs[0] - m12 * rhs[1]) / det, (m11 * rhs[1] - m12 * rhs[0]) / det];
        Accelerations { ddq, ddtheta, tau }
    }

    /// Electrical angle of joint `j` at motor angle `theta` (rad).
    #[inline]
    pub fn electrical_angle(&self, j: usize, theta: f64) -> f64 {
        self.p.pole_pairs * self.p.gear_ratio[j] * theta
    }

    /// Stator voltage of joint `j` with `legs` applied and current `i` (for freewheeling).
    #[inline]
    fn voltage(&self, legs: &JointLegs, i: Dq, ang: &PhaseAngles) -> Dq {
        if !legs.is_open() {
            return legs.voltage(self.u0, ang);
        }
        // All switches open: each phase current flows through the diode that opposes it,
        // clamping the pole to -u0 sign(i_m); with no current the diodes block (valid while
        // the line-to-line back-EMF stays below U0).
        let Abc(iph) = inverse_park(i, ang);
        park(Abc(iph.map(|i| -self.u0 * sign0(i))), ang)
    }

    /// dx/dt with the switch states `legs` held.
    #[inline]
    pub fn derivative(&self, x: &State, legs: &[JointLegs; 2]) -> State {
        let p = &self.p;
        let a = self.accelerations(x);
        let mut d = State { q: x.dq, dq: a.ddq, theta: x.dtheta, dtheta: a.ddtheta, ..State::default() };
        let (r, l) = (p.resistance, p.inductance);
        for j in 0..2 {
            let ang = PhaseAngles::new(self.electrical_angle(j, x.theta[j]));
            let we = p.pole_pairs * p.gear_ratio[j] * x.dtheta[j];
            let i = Dq { d: x.i_d[j], q: x.i_q[j] };
            if legs[j].is_open() && i.d == 0.0 && i.q == 0.0 {
                continue; // blocked diodes: no current, whatever the back-EMF
            }
            let u = self.voltage(&legs[j], i, &ang);
            d.i_d[j] = (u.d - r * i.d + we * l * i.q) / l;
            d.i_q[j] = (u.q - r * i.q - we * l * i.d - we * p.flux_linkage) / l;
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
