//! Physical and controller parameters (MODEL.md section 1, with the typos resolved as in
//! MODEL.md section 6). SI units; per-joint arrays are `[joint 1, joint 2]`; link-side
//! quantities unless a field says motor side.

use serde::{Deserialize, Serialize};

/// Start state of the plant (MODEL.md 2.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitialCondition {
    /// q = q_d(0), spring unloaded (theta = q), all rates and currents zero.
    Unloaded,
    /// Spring preloaded against gravity: theta = q + G(q)/k, i_q = G / (gamma kt).
    Equilibrium,
}

/// How the plant integrates duty cycles (`modulation::PWM` commands and the emulated drive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PwmModel {
    /// The period-average pole voltages, (2 d - 1) u0 per leg: no switching ripple, as cheap
    /// as held switch states (what a 20-kHz plant on a loaded CPU can afford in real time).
    #[default]
    Averaged,
    /// Centre-aligned PWM integrated edge to edge (up to 13 pieces per period): the current
    /// ripple of the switching included, at several times the cost.
    Switched,
}

/// The robot, its joints, motors and inverters (MODEL.md 2, Tables 1-3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct PlantParams {
    /// Link lengths L1, L2 (m).
    pub link_length: [f64; 2],
    /// Point masses at the link tips M1, M2 (kg).
    pub link_mass: [f64; 2],
    /// Gravity (m/s2), acting along -y.
    pub gravity: f64,
    /// Link viscous friction kv (Nm/(rad/s)).
    pub link_viscous: [f64; 2],
    /// Link Coulomb friction kc (Nm).
    pub link_coulomb: [f64; 2],
    /// Motor rotor inertia reflected to the link side, J = gamma^2 J_rotor (kg m2).
    pub motor_inertia: [f64; 2],
    /// Joint spring stiffness k (Nm/rad).
    pub stiffness: [f64; 2],
    /// Gear ratio gamma (motor angle / link-side motor angle).
    pub gear_ratio: [f64; 2],
    /// Motor viscous damping kw in link-side units (Nm/(rad/s)).
    pub motor_damping: [f64; 2],
    /// Stator phase resistance R (Ohm).
    pub resistance: f64,
    /// Stator inductance L = Ld = Lq (H).
    pub inductance: f64,
    /// Permanent-magnet flux linkage lambda0 (Wb, peak per phase).
    pub flux_linkage: f64,
    /// Pole pairs P.
    pub pole_pairs: f64,
    /// DC-link voltage U0 (V); each leg applies +-U0/2.
    pub dc_link_voltage: f64,
    /// Start state.
    pub initial: InitialCondition,
    /// How duty cycles are integrated.
    pub pwm_model: PwmModel,
}

impl PlantParams {
    /// Motor torque constant on the motor side, kt = 1.5 P lambda0 (Nm/A).
    pub fn kt(&self) -> f64 {
        1.5 * self.pole_pairs * self.flux_linkage
    }

    /// Pole voltage amplitude u0 = U0 / 2 (V).
    pub fn u0(&self) -> f64 {
        0.5 * self.dc_link_voltage
    }

    /// Link-side torque per ampere of i_q for joint `j`, gamma kt (Nm/A).
    pub fn torque_per_amp(&self, j: usize) -> f64 {
        self.gear_ratio[j] * self.kt()
    }

    /// Inertia m11 of the arm at q2 = 0, L1^2 M1 + (L1 + L2)^2 M2 (kg m2).
    pub fn m11_stretched(&self) -> f64 {
        let [l1, l2] = self.link_length;
        let [m1, m2] = self.link_mass;
        l1 * l1 * m1 + (l1 + l2) * (l1 + l2) * m2
    }

    /// Inertia m22 = L2^2 M2 (kg m2).
    pub fn m22(&self) -> f64 {
        self.link_length[1] * self.link_length[1] * self.link_mass[1]
    }

    /// The paper's values, MODEL.md section 1, at stiffness 1e4 Nm/rad.
    pub fn paper() -> Self {
        Self {
            link_length: [0.5, 0.5],
            link_mass: [4.0, 2.0],
            gravity: 9.81,
            link_viscous: [0.0, 0.0],
            link_coulomb: [0.0, 0.0],
            motor_inertia: [1.5, 1.5],
            stiffness: [1e4, 1e4],
            gear_ratio: [40.0, 40.0],
            motor_damping: [1.0, 1.0],
            resistance: 0.68,
            inductance: 4.45e-3,
            flux_linkage: 0.24,
            pole_pairs: 4.0,
            dc_link_voltage: 120.0,
            initial: InitialCondition::Unloaded,
            pwm_model: PwmModel::Averaged,
        }
    }
}

/// The circle of eq 18 (MODEL.md section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct TrajectoryParams {
    /// Time for one revolution t_f (s).
    pub period: f64,
    /// Circle centre (x_d0, y_d0) (m).
    pub centre: [f64; 2],
    /// Circle radius r_d (m).
    pub radius: f64,
}

impl Default for TrajectoryParams {
    fn default() -> Self {
        Self {
            period: 4.0,
            centre: [0.5, 0.5],
            radius: 0.1,
        }
    }
}

/// Loop rates (Hz). The switching rate is the base tick; the others divide it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Rates {
    /// Outer link-position loop (Hz).
    pub position: u32,
    /// Joint-torque loop for SPA and SME (Hz); the ERF runs at the switching rate.
    pub torque: u32,
    /// Switch-decision rate of the innermost law, the base tick (Hz).
    pub switching: u32,
}

/// The outer integral-sliding-mode loop (eq 20 and MODEL.md 4.1, 13).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct OuterParams {
    /// Which discrete law realises the ISM.
    pub law: crate::OuterLaw,
    /// Nominal inertia M0 (diagonal, kg m2).
    pub m0: [f64; 2],
    /// Proportional gain KP (diagonal, 1/s2).
    pub kp: [f64; 2],
    /// Derivative gain KD (diagonal, 1/s).
    pub kd: [f64; 2],
    /// Switching gain Gamma0 (Nm).
    pub gamma0: f64,
    /// Time constant T of the low-pass that extracts tau_1av (s).
    pub lowpass: f64,
    /// Ramp time of T in eq 21 (s); 0 keeps T constant from t = 0.
    pub lowpass_ramp: f64,
    /// Limit on |tau_d| per joint (Nm).
    pub tau_max: f64,
}

impl Default for OuterParams {
    fn default() -> Self {
        Self {
            law: crate::OuterLaw::Relay,
            m0: [2.0, 1.0],
            kp: [120.0, 120.0],
            kd: [50.0, 50.0],
            gamma0: 200.0,
            lowpass: 0.025,
            lowpass_ramp: 0.0,
            tau_max: 200.0,
        }
    }
}

/// Singular perturbation approach, eq 22 (MODEL.md 4.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SpaParams {
    /// Fast-mode damping D_SPB (s).
    pub damping: [f64; 2],
    /// Limit on the q-current reference (A).
    pub iq_max: f64,
}

impl Default for SpaParams {
    fn default() -> Self {
        Self {
            damping: [0.02, 0.02],
            iq_max: 60.0,
        }
    }
}

/// Reference shaping of tau_d (MODEL.md 4.2): a critically damped third-order filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ShapingParams {
    /// Filter bandwidth omega_r (rad/s).
    pub omega: f64,
}

/// Extended-regular-form direct torque control, eq 13 and 23 (MODEL.md 4.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ErfParams {
    /// Torque-error gain c0 (1/s2).
    pub c0: f64,
    /// Torque-error gain c1 (1/s).
    pub c1: f64,
    /// Gain (A^-1 L) on the d-current sliding variable (Nm/(A s2)).
    pub a_inv_l: f64,
    /// Reference shaping, run at the switching rate.
    pub shaping: ShapingParams,
}

impl Default for ErfParams {
    fn default() -> Self {
        Self {
            c0: 20000.0,
            c1: 200.0,
            a_inv_l: 3.84e5,
            shaping: ShapingParams { omega: 1000.0 },
        }
    }
}

/// Sliding-mode-estimator torque loop, eq 15 and 24 (MODEL.md 4.6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SmeParams {
    /// Stiffness the nominal model is designed for, k_design (Nm/rad).
    pub k_design: f64,
    /// Nominal motor inertia as a multiple of the true one, J_m-n = factor J / gamma^2.
    pub motor_inertia_factor: f64,
    /// Nominal link inertia as a multiple of m11(q2 = 0) and m22.
    pub link_inertia_factor: f64,
    /// Nominal stiffness as a multiple of k_design, k_n = factor k_design.
    pub stiffness_factor: f64,
    /// Torque-error gain c0 (1/s2).
    pub c0: f64,
    /// Torque-error gain c1 (1/s).
    pub c1: f64,
    /// Estimator switching gain M_s (Nm/s2).
    pub switching_gain: f64,
    /// Time constant mu of the low-pass that extracts u_eq (s).
    pub mu: f64,
    /// Limit on the q-current reference (A).
    pub iq_max: f64,
    /// Reference shaping, run at the torque rate.
    pub shaping: ShapingParams,
}

impl Default for SmeParams {
    fn default() -> Self {
        Self {
            k_design: 1e4,
            motor_inertia_factor: 1.3,
            link_inertia_factor: 1.5,
            stiffness_factor: 0.5,
            c0: 20000.0,
            c1: 200.0,
            switching_gain: 2e6,
            mu: 1e-3,
            iq_max: 60.0,
            shaping: ShapingParams { omega: 1000.0 },
        }
    }
}

/// The SME's nominal model constants (eq 24), per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmeNominal {
    /// bhat = k_n / (gamma^2 J_m-n) (1/s2 per Nm of link-side motor torque).
    pub bhat: [f64; 2],
    /// ahat = bhat + k_n / J_l-n (1/s2).
    pub ahat: [f64; 2],
}

impl SmeParams {
    /// Evaluates eq 24 against the plant's nominal inertias.
    pub fn nominal(&self, plant: &PlantParams) -> SmeNominal {
        let kn = self.stiffness_factor * self.k_design;
        let jl = [plant.m11_stretched(), plant.m22()].map(|m| self.link_inertia_factor * m);
        let bhat = plant
            .motor_inertia
            .map(|j| kn / (self.motor_inertia_factor * j));
        SmeNominal {
            bhat,
            ahat: [bhat[0] + kn / jl[0], bhat[1] + kn / jl[1]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_constants_match_model_section_1() {
        let p = PlantParams::paper();
        assert!((p.kt() - 1.44).abs() < 1e-12);
        assert!((p.torque_per_amp(0) - 57.6).abs() < 1e-12);
        // eq 23: A^-1 L = k gamma kt / J.
        let a_inv_l = p.stiffness[0] * p.torque_per_amp(0) / p.motor_inertia[0];
        assert!((a_inv_l - ErfParams::default().a_inv_l).abs() < 1e-6);
        let n = SmeParams::default().nominal(&p);
        assert!((n.bhat[0] - 2564.10).abs() < 0.01, "{:?}", n);
        assert!((n.ahat[0] - 3675.21).abs() < 0.01);
        assert!((n.ahat[1] - 9230.77).abs() < 0.01);
    }
}
