//! The integrated plant: state, fixed-step RK4 with held switch states, and sensors.

use crate::dynamics::{AngleBase, Dynamics, State};
use fjstack_contract::params::{InitialCondition, PlantParams};
use fjstack_contract::JointLegs;

/// What ideal sensors read at an instant (MODEL.md 2.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReadings {
    /// The plant state.
    pub state: State,
    /// Joint torque tau = k (theta - q) (Nm).
    pub tau: [f64; 2],
    /// tau' = k (theta' - q') (Nm/s).
    pub dtau: [f64; 2],
    /// tau'' = k (theta'' - q'') from the instantaneous state (Nm/s2).
    pub ddtau: [f64; 2],
    /// Electrical angle theta_e = P gamma theta (rad).
    pub theta_e: [f64; 2],
}

/// The plant with its state.
#[derive(Debug, Clone)]
pub struct Plant {
    dynamics: Dynamics,
    state: State,
    /// Steps taken, for diagnostics.
    steps: u64,
    /// Sines and cosines at the current state, carried from step to step.
    base: Option<AngleBase>,
}

/// Steps between exact (libm) evaluations of the base angles.
const REANCHOR_STEPS: u64 = 32;

impl Plant {
    /// A plant at rest at link angles `q0` in the configured initial condition.
    pub fn new(params: PlantParams, q0: [f64; 2]) -> Self {
        let dynamics = Dynamics::new(params);
        let p = dynamics.params();
        let mut state = State {
            q: q0,
            theta: q0,
            ..State::default()
        };
        if p.initial == InitialCondition::Equilibrium {
            let g = dynamics.gravity(q0);
            for j in 0..2 {
                state.theta[j] = q0[j] + g[j] / p.stiffness[j];
                state.i_q[j] = g[j] / p.torque_per_amp(j);
            }
        }
        Self {
            dynamics,
            state,
            steps: 0,
            base: None,
        }
    }

    /// A plant in an arbitrary state.
    pub fn with_state(params: PlantParams, state: State) -> Self {
        Self {
            dynamics: Dynamics::new(params),
            state,
            steps: 0,
            base: None,
        }
    }

    /// The equations.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// RK4 steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Integrates over `dt` seconds in `n` equal RK4 steps with `legs` held.
    pub fn advance(&mut self, legs: &[JointLegs; 2], dt: f64, n: u32) {
        let h = dt / f64::from(n.max(1));
        for _ in 0..n.max(1) {
            self.rk4(legs, h);
        }
    }

    /// Integrates over `dt` seconds in steps of at most `h_max` (for wall-clock time, where
    /// the interval is whatever elapsed).
    pub fn advance_by(&mut self, legs: &[JointLegs; 2], dt: f64, h_max: f64) {
        if dt > 0.0 {
            self.advance(legs, dt, (dt / h_max).ceil() as u32);
        }
    }

    fn rk4(&mut self, legs: &[JointLegs; 2], h: f64) {
        let drive = self.dynamics.drive(legs);
        self.rk4_with(&drive, h);
        self.extinguish_freewheeling(legs, h);
    }

    /// One RK4 step of `h` with the pole voltages `drive` held.
    fn rk4_with(&mut self, drive: &crate::dynamics::Drive, h: f64) {
        let base = match self.base {
            Some(b) if !self.steps.is_multiple_of(REANCHOR_STEPS) => b,
            _ => AngleBase::at(&self.dynamics, &self.state),
        };
        let f = |x: &[f64; 12]| {
            self.dynamics
                .derivative_near(&State::from_array(x), drive, &base)
                .to_array()
        };
        let x0 = self.state.to_array();
        let k1 = f(&x0);
        let k2 = f(&axpy(&x0, 0.5 * h, &k1));
        let k3 = f(&axpy(&x0, 0.5 * h, &k2));
        let k4 = f(&axpy(&x0, h, &k3));
        let mut x = x0;
        for i in 0..12 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        self.state = State::from_array(&x);
        self.base = Some(base.moved_to(&self.dynamics, &self.state));
        self.steps += 1;
    }

    /// With all switches of a joint open the current decays through the diodes; once it is
    /// below what one step can change it is taken as extinguished and the diodes block.
    fn extinguish_freewheeling(&mut self, legs: &[JointLegs; 2], h: f64) {
        let p = self.dynamics.params();
        let step_change = 2.0 * (4.0 / 3.0) * p.u0() / p.inductance * h;
        for j in 0..2 {
            if legs[j].is_open() && self.state.i_d[j].hypot(self.state.i_q[j]) < step_change {
                self.state.i_d[j] = 0.0;
                self.state.i_q[j] = 0.0;
            }
        }
    }

    /// Integrates `dt` seconds in `n` equal RK4 steps with the period-average voltages of
    /// PWM with leg duty cycles `duty` (the averaged inverter model: no switching ripple).
    pub fn advance_average(&mut self, duty: &[[f64; 3]; 2], dt: f64, n: u32) {
        let drive = self.dynamics.drive_average(duty);
        let h = dt / f64::from(n.max(1));
        for _ in 0..n.max(1) {
            self.rk4_with(&drive, h);
        }
    }

    /// What ideal sensors read now.
    pub fn sense(&self) -> SensorReadings {
        let x = &self.state;
        let p = self.dynamics.params();
        let a = self.dynamics.accelerations(x);
        let mut r = SensorReadings {
            state: *x,
            tau: a.tau,
            dtau: [0.0; 2],
            ddtau: [0.0; 2],
            theta_e: [0.0; 2],
        };
        for j in 0..2 {
            let k = p.stiffness[j];
            r.dtau[j] = k * (x.dtheta[j] - x.dq[j]);
            r.ddtau[j] = k * (a.ddtheta[j] - a.ddq[j]);
            r.theta_e[j] = self.dynamics.electrical_angle(j, x.theta[j]);
        }
        r
    }

    /// Stored energy (J), see [`Dynamics::energy`].
    pub fn energy(&self) -> f64 {
        self.dynamics.energy(&self.state)
    }
}

#[inline]
fn axpy(x: &[f64; 12], a: f64, y: &[f64; 12]) -> [f64; 12] {
    let mut r = *x;
    for i in 0..12 {
        r[i] += a * y[i];
    }
    r
}
