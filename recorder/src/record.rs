//! Tracking figures and decimated telemetry, taken from what the services carry: the sensor
//! sample of each base tick, the command that acted over it, and the reference it should have
//! been at. The same recorder serves every clock, so offline, lockstep and real-time runs are
//! compared on equal terms. Pure: the caller supplies the reference and writes the results.

/// Tracking figures of one case (MODEL.md section 8 windows W1 = [0.5, 4] s, W2 = [1, 2] s).
/// A figure over a window the run did not reach is `None` (null in JSON, n/a when printed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// RMS of q - q_d on W1, per joint (rad).
    pub rms_qe_w1_rad: Option<[f64; 2]>,
    /// Max |q - q_d| on W1, per joint (rad).
    pub max_qe_w1_rad: Option<[f64; 2]>,
    /// Max |q_e1| on [0, 0.5] s (rad).
    pub startup_max_qe1_rad: Option<f64>,
    /// RMS of tau - tau_d (as the inner loop received it) on W2, per joint (Nm).
    pub rms_tau_err_w2_nm: Option<[f64; 2]>,
    /// Joint-seconds with |tau_d| at its limit after 0.5 s.
    pub tau_d_saturated_s: f64,
    /// Whether the run left the divergence limit or produced a non-finite state.
    pub diverged: bool,
    /// RMS of q - q_d over the whole run, per joint (rad).
    pub rms_qe_all_rad: Option<[f64; 2]>,
    /// Max |i_q| over the whole run, per joint (A).
    pub max_abs_iq_a: [f64; 2],
    /// Number of times tau_d entered its limit after 0.5 s (both joints).
    pub tau_d_saturation_episodes: u64,
    /// Time of the last recorded sample (s).
    pub t_end_s: f64,
}

use crate::Actuation;
use fjstack_contract::messages::{SensorSample, TorqueSetpoint};
use fjstack_contract::Config;
use serde::{Deserialize, Serialize};

/// One telemetry row (SI units; link side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TelemetryRow {
    /// Time (s).
    pub t: f64,
    /// Reference link angle q_d (rad).
    pub q_d: [f64; 2],
    /// Link angle q (rad).
    pub q: [f64; 2],
    /// Joint torque tau (Nm).
    pub tau: [f64; 2],
    /// tau_d as the inner loop received it (Nm).
    pub tau_d: [f64; 2],
    /// Torque reference the inner law tracked (Nm).
    pub tau_ref: [f64; 2],
    /// q current (A).
    pub i_q: [f64; 2],
    /// q-current reference (A); 0 for the ERF.
    pub i_q_ref: [f64; 2],
    /// d current (A).
    pub i_d: [f64; 2],
}

impl TelemetryRow {
    /// Link error q - q_d (rad).
    pub fn q_e(&self) -> [f64; 2] {
        [self.q[0] - self.q_d[0], self.q[1] - self.q_d[1]]
    }
}

/// RMS and max of a per-joint signal over a closed time window.
#[derive(Debug, Clone, Copy)]
struct Window {
    lo: f64,
    hi: f64,
    sum_sq: [f64; 2],
    max: [f64; 2],
    n: u64,
}

impl Window {
    fn new(lo: f64, hi: f64) -> Self {
        Self {
            lo,
            hi,
            sum_sq: [0.0; 2],
            max: [0.0; 2],
            n: 0,
        }
    }
    fn add(&mut self, t: f64, v: [f64; 2]) {
        if t >= self.lo && t <= self.hi {
            for j in 0..2 {
                self.sum_sq[j] += v[j] * v[j];
                self.max[j] = self.max[j].max(v[j].abs());
            }
            self.n += 1;
        }
    }
    /// RMS per joint; `None` if no sample fell in the window.
    fn rms(&self) -> Option<[f64; 2]> {
        (self.n > 0).then(|| self.sum_sq.map(|s| (s / self.n as f64).sqrt()))
    }
    /// Max per joint; `None` if no sample fell in the window.
    fn max_abs(&self) -> Option<[f64; 2]> {
        (self.n > 0).then_some(self.max)
    }
}

/// Accumulates one case's figures tick by tick.
#[derive(Debug)]
pub struct Recorder {
    every: u64,
    tau_max: f64,
    position_period_s: f64,
    divergence_limit: f64,
    w1: Window,
    w2_tau: Window,
    all: Window,
    startup: Window,
    max_iq: [f64; 2],
    saturated_s: f64,
    episodes: u64,
    was_saturated: [bool; 2],
    diverged: bool,
    t_end: f64,
    rows: Vec<TelemetryRow>,
}

impl Recorder {
    /// A recorder for a case of `config` (base tick at the switching rate).
    pub fn new(config: &Config) -> Self {
        let base = u64::from(config.rates.switching);
        let every = (base / u64::from(config.sim.telemetry_rate)).max(1);
        let ticks = (config.sim.duration * base as f64).round() as u64;
        Self {
            every,
            tau_max: config.outer.tau_max,
            position_period_s: 1.0 / f64::from(config.rates.position),
            divergence_limit: config.sim.divergence_limit,
            w1: Window::new(0.5, 4.0),
            w2_tau: Window::new(1.0, 2.0),
            all: Window::new(0.0, f64::INFINITY),
            startup: Window::new(0.0, 0.5),
            max_iq: [0.0; 2],
            saturated_s: 0.0,
            episodes: 0,
            was_saturated: [false; 2],
            diverged: false,
            t_end: 0.0,
            rows: Vec::with_capacity((ticks / every + 1) as usize),
        }
    }

    /// Notes a torque setpoint the position loop published.
    pub fn on_setpoint(&mut self, sp: &TorqueSetpoint) {
        for j in 0..2 {
            let sat = sp.tau_d[j].abs() >= self.tau_max;
            if sat && sp.sample_t > 0.5 {
                self.saturated_s += self.position_period_s;
                if !self.was_saturated[j] {
                    self.episodes += 1;
                }
            }
            self.was_saturated[j] = sat;
        }
    }

    /// Notes a base tick: its sensor sample, the command that acted over it and the reference
    /// link angles `q_d` at the sample's time. Returns false when the run has diverged and
    /// should stop.
    pub fn on_tick(&mut self, s: &SensorSample, cmd: &Actuation, q_d: [f64; 2]) -> bool {
        let q_e = [s.q[0] - q_d[0], s.q[1] - q_d[1]];
        let finite =
            s.q.iter()
                .chain(&s.dq)
                .chain(&s.tau)
                .chain(&s.i_q)
                .all(|v| v.is_finite());
        if !finite || q_e.iter().any(|e| e.abs() > self.divergence_limit) {
            self.diverged = true;
            return false;
        }
        self.t_end = s.t;
        self.w1.add(s.t, q_e);
        self.all.add(s.t, q_e);
        self.startup.add(s.t, q_e);
        self.w2_tau.add(
            s.t,
            [s.tau[0] - cmd.tau_d_in[0], s.tau[1] - cmd.tau_d_in[1]],
        );
        for j in 0..2 {
            self.max_iq[j] = self.max_iq[j].max(s.i_q[j].abs());
        }
        if s.header.tick.is_multiple_of(self.every) {
            self.rows.push(TelemetryRow {
                t: s.t,
                q_d,
                q: s.q,
                tau: s.tau,
                tau_d: cmd.tau_d_in,
                tau_ref: cmd.tau_ref,
                i_q: s.i_q,
                i_q_ref: cmd.i_q_ref,
                i_d: s.i_d,
            });
        }
        true
    }

    /// The figures and the telemetry.
    pub fn finish(self) -> (Tracking, Vec<TelemetryRow>) {
        let tracking = Tracking {
            rms_qe_w1_rad: self.w1.rms(),
            max_qe_w1_rad: self.w1.max_abs(),
            startup_max_qe1_rad: self.startup.max_abs().map(|m| m[0]),
            rms_tau_err_w2_nm: self.w2_tau.rms(),
            tau_d_saturated_s: self.saturated_s,
            diverged: self.diverged,
            rms_qe_all_rad: self.all.rms(),
            max_abs_iq_a: self.max_iq,
            tau_d_saturation_episodes: self.episodes,
            t_end_s: self.t_end,
        };
        (tracking, self.rows)
    }
}
