//! The run configuration: one TOML document (kebab-case keys, unknown keys rejected) laid over
//! one of the two shipped profiles, then checked before anything runs.

use crate::params::{
    ErfParams, OuterParams, PlantParams, Rates, ShapingParams, SmeParams, SpaParams,
    TrajectoryParams,
};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The two shipped presets (MODEL.md section 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// 1 kHz / 10 kHz / 20 kHz with the deadbeat discrete ISM (MODEL.md 13); runs in real time.
    Default,
    /// 10 kHz / 20 kHz / 40 kHz with the paper's laws; simulated time only on a small machine.
    Paper,
}

impl Profile {
    /// Name as used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Default => "default",
            Self::Paper => "paper",
        }
    }
}

impl FromStr for Profile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "default" => Ok(Self::Default),
            "paper" => Ok(Self::Paper),
            _ => Err(format!("unknown profile '{s}' (expected default or paper)")),
        }
    }
}

/// The joint-torque controller families of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum Controller {
    /// Singular perturbation approach (eqs 3-4) over the current loop.
    Spa,
    /// Extended regular form: the torque loop switches the inverter (eq 13).
    Erf,
    /// Sliding-mode estimator torque loop (eq 15) over the current loop.
    Sme,
}

impl Controller {
    /// All three, in the paper's order.
    pub const ALL: [Controller; 3] = [Self::Spa, Self::Erf, Self::Sme];

    /// Name as used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Spa => "spa",
            Self::Erf => "erf",
            Self::Sme => "sme",
        }
    }

    /// True when a separate current loop turns the torque loop's output into switch states.
    pub fn uses_current_loop(self) -> bool {
        self != Self::Erf
    }
}

impl fmt::Display for Controller {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Controller {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "spa" => Ok(Self::Spa),
            "erf" => Ok(Self::Erf),
            "sme" => Ok(Self::Sme),
            _ => Err(format!(
                "unknown controller '{s}' (expected spa, erf or sme)"
            )),
        }
    }
}

/// Discrete realisation of the outer integral sliding mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OuterLaw {
    /// The paper's unit-vector relay plus low-pass (MODEL.md 4.1); needs >= 10 kHz.
    Relay,
    /// Deadbeat discrete ISM: the relay replaced by its discrete equivalent control (MODEL.md 13).
    Deadbeat,
}

/// How consumers of tau_d turn the sampled setpoint into a value at their own tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SetpointParams {
    /// Extrapolate linearly from the two newest time-stamped setpoints (MODEL.md 13) instead
    /// of holding the newest one.
    pub extrapolate: bool,
    /// Longest extrapolation horizon, in position periods.
    pub horizon_periods: f64,
}

/// Offline and lockstep run settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SimParams {
    /// Trajectory time to run (s).
    pub duration: f64,
    /// RK4 steps per base tick.
    pub rk4_substeps: u32,
    /// Telemetry rate (Hz); the recording keeps every n-th base tick.
    pub telemetry_rate: u32,
    /// A run whose link error exceeds this (rad) is stopped and marked diverged.
    pub divergence_limit: f64,
    /// Lockstep: CPU every role is pinned to (-1: no pinning). On one core a wake-up costs
    /// ~5 us instead of ~45 us across cores (iceoryx2.md), so lockstep runs ~4x faster.
    pub lockstep_cpu: i32,
}

/// Per-role command lines: the executable (and its leading arguments) that `supervisor run`
/// starts for a role instead of the built-in binary. Empty: the built-in binary next to the
/// supervisor. The supervisor appends the role arguments documented in docs/CONTRACT.md.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Commands {
    /// The plant (a bridge to a real drive and robot, for instance).
    pub plant: Vec<String>,
    /// The position loop.
    pub position_loop: Vec<String>,
    /// The torque loop.
    pub torque_loop: Vec<String>,
    /// The current loop.
    pub current_loop: Vec<String>,
}

impl Commands {
    /// The command line configured for role `name` (plant, position-loop, ...), if any.
    pub fn for_role(&self, name: &str) -> Option<&[String]> {
        let c = match name {
            "plant" => &self.plant,
            "position-loop" => &self.position_loop,
            "torque-loop" => &self.torque_loop,
            "current-loop" => &self.current_loop,
            _ => return None,
        };
        (!c.is_empty()).then_some(c.as_slice())
    }
}

/// A complete run configuration (all sections have defaults from the chosen profile).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Config {
    /// The preset this configuration was laid over.
    pub profile: Profile,
    /// Loop rates.
    pub rates: Rates,
    /// Plant physics.
    pub plant: PlantParams,
    /// Reference trajectory.
    pub trajectory: TrajectoryParams,
    /// Outer loop.
    pub outer: OuterParams,
    /// Setpoint handling in the consumers of tau_d.
    pub setpoint: SetpointParams,
    /// SPA torque loop.
    pub spa: SpaParams,
    /// ERF torque loop.
    pub erf: ErfParams,
    /// SME torque loop.
    pub sme: SmeParams,
    /// Simulation settings.
    pub sim: SimParams,
    /// Real-time settings (the `realtime` clock).
    pub realtime: crate::realtime::RealtimeParams,
    /// Liveness bounds and the supervisor's monitor.
    pub supervision: crate::supervision::SupervisionParams,
    /// Command lines that replace the built-in role binaries in `supervisor run`.
    pub command: Commands,
    /// What closes the current loop: the stack's current loop, or a drive.
    pub drive: crate::drive::DriveParams,
}

/// Why a configuration was refused. Each message fits one line and names the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML did not parse or did not fit the schema (unknown key, wrong type).
    #[error("{source_name}:{line}: {message}")]
    Syntax {
        /// File name or other origin of the text.
        source_name: String,
        /// 1-based line of the offending text (0 if unknown).
        line: usize,
        /// The parser's message, on one line.
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("{key} = {value} is out of range (allowed: {allowed})")]
    OutOfRange {
        /// Dotted key, e.g. `plant.inductance`.
        key: String,
        /// The offending value as written.
        value: String,
        /// The allowed range.
        allowed: String,
    },
}

impl Config {
    /// The built-in preset of a profile.
    pub fn preset(profile: Profile) -> Self {
        let base = Self {
            profile,
            rates: Rates {
                position: 1000,
                torque: 10_000,
                switching: 20_000,
            },
            plant: PlantParams::paper(),
            trajectory: TrajectoryParams::default(),
            outer: OuterParams {
                law: OuterLaw::Deadbeat,
                ..OuterParams::default()
            },
            setpoint: SetpointParams {
                extrapolate: true,
                horizon_periods: 2.0,
            },
            spa: SpaParams::default(),
            erf: ErfParams::default(),
            sme: SmeParams {
                mu: 0.5e-3,
                shaping: ShapingParams { omega: 2000.0 },
                ..SmeParams::default()
            },
            sim: SimParams {
                duration: 4.0,
                rk4_substeps: 2,
                telemetry_rate: 2000,
                divergence_limit: 1.0,
                lockstep_cpu: 0,
            },
            realtime: crate::realtime::RealtimeParams::default(),
            supervision: crate::supervision::SupervisionParams::default(),
            command: Commands::default(),
            drive: crate::drive::DriveParams::default(),
        };
        match profile {
            Profile::Default => base,
            Profile::Paper => Self {
                rates: Rates {
                    position: 10_000,
                    torque: 20_000,
                    switching: 40_000,
                },
                outer: OuterParams::default(),
                setpoint: SetpointParams {
                    extrapolate: false,
                    ..base.setpoint
                },
                sme: SmeParams::default(),
                ..base
            },
        }
    }

    /// Parses a TOML document laid over a preset and checks it.
    ///
    /// The preset is `profile` if given, else the document's own `profile` key, else
    /// `default`. Keys the document leaves out keep the preset's values.
    pub fn from_toml(
        text: &str,
        source_name: &str,
        profile: Option<Profile>,
    ) -> Result<Self, ConfigError> {
        let syntax = |e: toml::de::Error| ConfigError::Syntax {
            source_name: source_name.to_owned(),
            line: e.span().map(|s| line_of(text, s.start)).unwrap_or(0),
            message: e.message().replace('\n', " ").trim().to_owned(),
        };
        let overlay: toml::Table = toml::from_str(text).map_err(syntax)?;
        let file_profile = match overlay.get("profile") {
            None => None,
            Some(v) => Some(v.as_str().and_then(|s| s.parse().ok()).ok_or_else(|| {
                ConfigError::OutOfRange {
                    key: "profile".into(),
                    value: v.to_string(),
                    allowed: "\"default\" or \"paper\"".into(),
                }
            })?),
        };
        let profile = profile.or(file_profile).unwrap_or(Profile::Default);
        let mut merged = match toml::Value::try_from(Self::preset(profile)) {
            Ok(toml::Value::Table(t)) => t,
            _ => unreachable!("presets serialise to a TOML table"),
        };
        merge(&mut merged, overlay);
        merged.insert("profile".into(), toml::Value::String(profile.name().into()));
        // The merged table has no spans: find the offending key in the user's text instead.
        let config: Self =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| {
                    let message = e.message().replace('\n', " ").trim().to_owned();
                    let line = message
                        .split('`')
                        .nth(1)
                        .and_then(|key| {
                            text.lines().position(|l| {
                                l.trim_start()
                                    .strip_prefix(key)
                                    .is_some_and(|r| r.trim_start().starts_with('='))
                            })
                        })
                        .map_or(0, |i| i + 1);
                    ConfigError::Syntax {
                        source_name: source_name.to_owned(),
                        line,
                        message,
                    }
                })?;
        config.validate()?;
        Ok(config)
    }

    /// Rejects values outside the ranges the models and the schedule can handle.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut c = Checker::default();
        let r = &self.rates;
        c.int("rates.switching", r.switching, 1_000, 1_000_000);
        c.int("rates.torque", r.torque, 100, r.switching.max(100));
        c.int("rates.position", r.position, 10, r.torque.max(10));
        c.divides("rates.torque", r.torque, "rates.switching", r.switching);
        c.divides("rates.position", r.position, "rates.torque", r.torque);
        let p = &self.plant;
        c.pos_arr("plant.link-length", &p.link_length, 10.0);
        c.pos_arr("plant.link-mass", &p.link_mass, 1e4);
        c.range("plant.gravity", p.gravity, 0.0, 100.0);
        c.arr_range("plant.link-viscous", &p.link_viscous, 0.0, 1e4);
        c.arr_range("plant.link-coulomb", &p.link_coulomb, 0.0, 1e4);
        c.pos_arr("plant.motor-inertia", &p.motor_inertia, 1e4);
        c.pos_arr("plant.stiffness", &p.stiffness, 1e8);
        c.pos_arr("plant.gear-ratio", &p.gear_ratio, 1e4);
        c.arr_range("plant.motor-damping", &p.motor_damping, 0.0, 1e4);
        c.range("plant.resistance", p.resistance, 0.0, 1e3);
        c.pos("plant.inductance", p.inductance, 10.0);
        c.pos("plant.flux-linkage", p.flux_linkage, 100.0);
        c.pos("plant.pole-pairs", p.pole_pairs, 100.0);
        c.pos("plant.dc-link-voltage", p.dc_link_voltage, 1e5);
        let t = &self.trajectory;
        c.pos("trajectory.period", t.period, 1e4);
        c.arr_range("trajectory.centre", &t.centre, -10.0, 10.0);
        c.pos("trajectory.radius", t.radius, 10.0);
        let reach = p.link_length[0] + p.link_length[1];
        let inner = (p.link_length[0] - p.link_length[1]).abs();
        let dist = t.centre[0].hypot(t.centre[1]);
        if c.first.is_none() && (dist + t.radius >= reach || dist - t.radius <= inner) {
            c.fail(
                "trajectory.radius",
                t.radius,
                format!("the circle must stay inside the annulus ({inner}, {reach}) m"),
            );
        }
        let o = &self.outer;
        c.pos_arr("outer.m0", &o.m0, 1e4);
        c.pos_arr("outer.kp", &o.kp, 1e6);
        c.pos_arr("outer.kd", &o.kd, 1e6);
        c.range("outer.gamma0", o.gamma0, 0.0, 1e5);
        c.pos("outer.lowpass", o.lowpass, 10.0);
        c.range("outer.lowpass-ramp", o.lowpass_ramp, 0.0, 100.0);
        c.pos("outer.tau-max", o.tau_max, 1e5);
        c.range(
            "setpoint.horizon-periods",
            self.setpoint.horizon_periods,
            0.0,
            100.0,
        );
        c.arr_range("spa.damping", &self.spa.damping, 0.0, 10.0);
        c.pos("spa.iq-max", self.spa.iq_max, 1e4);
        let e = &self.erf;
        c.range("erf.c0", e.c0, 0.0, 1e12);
        c.range("erf.c1", e.c1, 0.0, 1e8);
        c.pos("erf.a-inv-l", e.a_inv_l, 1e12);
        c.pos("erf.shaping.omega", e.shaping.omega, 1e6);
        let s = &self.sme;
        c.pos("sme.k-design", s.k_design, 1e8);
        c.pos("sme.motor-inertia-factor", s.motor_inertia_factor, 100.0);
        c.pos("sme.link-inertia-factor", s.link_inertia_factor, 100.0);
        c.pos("sme.stiffness-factor", s.stiffness_factor, 100.0);
        c.range("sme.c0", s.c0, 0.0, 1e12);
        c.range("sme.c1", s.c1, 0.0, 1e8);
        c.range("sme.switching-gain", s.switching_gain, 0.0, 1e12);
        c.range("sme.mu", s.mu, 0.0, 10.0);
        c.pos("sme.iq-max", s.iq_max, 1e4);
        c.pos("sme.shaping.omega", s.shaping.omega, 1e6);
        let m = &self.sim;
        c.pos("sim.duration", m.duration, 3600.0);
        c.int("sim.rk4-substeps", m.rk4_substeps, 1, 64);
        c.int(
            "sim.telemetry-rate",
            m.telemetry_rate,
            1,
            r.switching.max(1),
        );
        c.pos("sim.divergence-limit", m.divergence_limit, 100.0);
        if m.lockstep_cpu < -1 || m.lockstep_cpu > 1023 {
            c.fail(
                "sim.lockstep-cpu",
                m.lockstep_cpu,
                "-1 (no pinning) or a CPU number".into(),
            );
        }
        let rt = &self.realtime;
        for (name, role) in [
            ("plant", &rt.plant),
            ("position", &rt.position),
            ("torque", &rt.torque),
            ("current", &rt.current),
        ] {
            c.int(
                &format!("realtime.{name}.priority"),
                u32::from(role.priority),
                0,
                99,
            );
            if role.cpu < -1 || role.cpu > 1023 {
                c.fail(
                    &format!("realtime.{name}.cpu"),
                    role.cpu,
                    "-1 (any) or a CPU number".into(),
                );
            }
            c.range(
                &format!("realtime.{name}.margin-us"),
                role.margin_us,
                0.0,
                10_000.0,
            );
            c.range(
                &format!("realtime.{name}.phase-us"),
                role.phase_us,
                0.0,
                1e6,
            );
        }
        c.int(
            "realtime.sensor-rate",
            rt.sensor_rate,
            100,
            r.switching.max(100),
        );
        c.int(
            "realtime.watchdog-periods",
            rt.watchdog_periods,
            0,
            1_000_000,
        );
        c.range("realtime.floor-s", rt.floor_s, 0.1, 600.0);
        c.range(
            "drive.current-bandwidth-hz",
            self.drive.current_bandwidth_hz,
            1.0,
            f64::from(r.switching) / 10.0,
        );
        c.range("drive.watchdog-ms", self.drive.watchdog_ms, 0.0, 10_000.0);
        let sv = &self.supervision;
        c.range("supervision.poll-ms", sv.poll_ms, 0.1, 1000.0);
        c.range(
            "supervision.hang-ms",
            sv.hang_ms,
            2.0 * sv.poll_ms,
            600_000.0,
        );
        c.range(
            "supervision.lockstep-stall-ms",
            sv.lockstep_stall_ms,
            2.0 * sv.poll_ms,
            3_600_000.0,
        );
        c.range("supervision.heartbeat-ms", sv.heartbeat_ms, 1.0, 60_000.0);
        c.range(
            "supervision.supervisor-timeout-ms",
            sv.supervisor_timeout_ms,
            2.0 * sv.heartbeat_ms,
            3_600_000.0,
        );
        c.int("supervision.priority", u32::from(sv.priority), 0, 99);
        c.int(
            "supervision.recorder-priority",
            u32::from(sv.recorder_priority),
            0,
            99,
        );
        if sv.cpu < -1 || sv.cpu > 1023 {
            c.fail(
                "supervision.cpu",
                sv.cpu,
                "-1 (every CPU but those of spinning roles) or a CPU number".into(),
            );
        }
        for role in ["plant", "position-loop", "torque-loop", "current-loop"] {
            if let Some(cmd) = self.command.for_role(role) {
                if cmd[0].trim().is_empty() {
                    c.fail(
                        &format!("command.{role}"),
                        format!("{cmd:?}"),
                        "[] (the built-in binary) or an executable first".into(),
                    );
                }
            }
        }
        c.first.map_or(Ok(()), Err)
    }

    /// This configuration with both joints at stiffness `k` (Nm/rad), checked.
    pub fn with_stiffness(&self, k: f64) -> Result<Self, ConfigError> {
        let mut c = self.clone();
        c.plant.stiffness = [k, k];
        c.validate()?;
        Ok(c)
    }

    /// Whether a current-loop process runs for `controller`: SPA and SME need one unless a
    /// drive closes the current loop itself; the ERF switches the inverters itself.
    pub fn runs_current_loop(&self, controller: Controller) -> bool {
        controller.uses_current_loop() && self.drive.kind == crate::drive::DriveKind::None
    }

    /// The real-time settings of the process in the plant's place: the plant's, or with an
    /// emulated drive, which runs the 20-kHz current loop and PWM itself, the innermost
    /// loop's (`realtime.current`: by default alone on CPU 1, where the current loop would be).
    pub fn plant_realtime(&self) -> &crate::realtime::RoleRealtime {
        match self.drive.kind {
            crate::drive::DriveKind::None => &self.realtime.plant,
            crate::drive::DriveKind::Emulated => &self.realtime.current,
        }
    }

    /// The process of the innermost loop the stack runs for `controller`.
    pub fn innermost_loop(&self, controller: Controller) -> &'static str {
        if self.runs_current_loop(controller) {
            "current-loop"
        } else {
            "torque-loop"
        }
    }

    /// Why `controller` cannot run with this configuration's drive, if it cannot.
    pub fn refuses(&self, controller: Controller) -> Option<String> {
        (controller == Controller::Erf && self.drive.kind != crate::drive::DriveKind::None).then(
            || {
                format!(
                "the ERF switches the inverters itself and cannot run behind a drive that closes \
                 its own current loop (drive {}): choose spa or sme, or drive none",
                self.drive.kind.name()
            )
            },
        )
    }

    /// The configuration as TOML, as `check-config` prints it.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("configurations serialise to TOML")
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|b| *b == b'\n')
        .count()
        + 1
}

/// Lays `overlay` over `base`, table by table.
fn merge(base: &mut toml::Table, overlay: toml::Table) {
    for (k, v) in overlay {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Collects the first range violation.
#[derive(Default)]
struct Checker {
    first: Option<ConfigError>,
}

impl Checker {
    fn fail(&mut self, key: &str, value: impl fmt::Display, allowed: String) {
        if self.first.is_none() {
            self.first = Some(ConfigError::OutOfRange {
                key: key.into(),
                value: value.to_string(),
                allowed,
            });
        }
    }
    fn range(&mut self, key: &str, v: f64, lo: f64, hi: f64) {
        if !(v.is_finite() && v >= lo && v <= hi) {
            self.fail(key, v, format!("[{lo}, {hi}]"));
        }
    }
    fn pos(&mut self, key: &str, v: f64, hi: f64) {
        if !(v.is_finite() && v > 0.0 && v <= hi) {
            self.fail(key, v, format!("(0, {hi}]"));
        }
    }
    fn pos_arr(&mut self, key: &str, v: &[f64], hi: f64) {
        for x in v {
            self.pos(key, *x, hi);
        }
    }
    fn arr_range(&mut self, key: &str, v: &[f64], lo: f64, hi: f64) {
        for x in v {
            self.range(key, *x, lo, hi);
        }
    }
    fn int(&mut self, key: &str, v: u32, lo: u32, hi: u32) {
        if v < lo || v > hi {
            self.fail(key, v, format!("[{lo}, {hi}]"));
        }
    }
    fn divides(&mut self, key: &str, v: u32, of_key: &str, of: u32) {
        if v == 0 || !of.is_multiple_of(v) {
            self.fail(key, v, format!("a divisor of {of_key} = {of}"));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_round_trip() {
        for p in [Profile::Default, Profile::Paper] {
            let c = Config::preset(p);
            c.validate().unwrap();
            let back = Config::from_toml(&c.to_toml(), "x", None).unwrap();
            assert_eq!(back, c);
        }
    }

    #[test]
    fn overlay_keeps_preset_values() {
        let c = Config::from_toml(
            "profile = \"paper\"\n[plant]\ninductance = 6e-3\n",
            "f",
            None,
        )
        .unwrap();
        assert_eq!(c.profile, Profile::Paper);
        assert_eq!(c.plant.inductance, 6e-3);
        assert_eq!(c.rates, Config::preset(Profile::Paper).rates);
        let c = Config::from_toml("", "f", Some(Profile::Paper)).unwrap();
        assert_eq!(c, Config::preset(Profile::Paper));
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let e = Config::from_toml("[plant]\n\ninductanse = 1.0\n", "cfg.toml", None).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("inductanse") && msg.starts_with("cfg.toml:3:"),
            "{msg}"
        );
        assert!(!msg.contains('\n'));
    }

    #[test]
    fn out_of_range_value_is_named() {
        let e = Config::from_toml("[plant]\ninductance = -1.0\n", "f", None).unwrap_err();
        assert_eq!(
            e,
            ConfigError::OutOfRange {
                key: "plant.inductance".into(),
                value: "-1".into(),
                allowed: "(0, 10]".into()
            }
        );
        let e = Config::from_toml("[rates]\ntorque = 7000\n", "f", None).unwrap_err();
        assert!(e.to_string().contains("rates.torque = 7000"), "{e}");
        let e = Config::preset(Profile::Default)
            .with_stiffness(f64::NAN)
            .unwrap_err();
        assert!(e.to_string().contains("plant.stiffness = NaN"), "{e}");
    }

    #[test]
    fn wrong_type_is_refused() {
        let e = Config::from_toml("[sim]\nduration = \"long\"\n", "f", None).unwrap_err();
        assert!(matches!(e, ConfigError::Syntax { .. }), "{e}");
    }
}

#[cfg(test)]
mod preset_files {
    use super::*;

    /// config/default.toml and config/paper.toml are the presets written out in full.
    #[test]
    fn shipped_files_are_the_presets() {
        for (text, profile) in [
            (include_str!("../../config/default.toml"), Profile::Default),
            (include_str!("../../config/paper.toml"), Profile::Paper),
        ] {
            let c = Config::from_toml(text, profile.name(), None).unwrap();
            assert_eq!(c, Config::preset(profile), "config/{}.toml", profile.name());
            assert_eq!(
                text.lines().filter(|l| l.contains('=')).count(),
                c.to_toml().lines().filter(|l| l.contains('=')).count(),
                "config/{}.toml leaves keys out",
                profile.name()
            );
        }
    }
}
