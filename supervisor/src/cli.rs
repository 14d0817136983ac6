//! Command-line interface (clap). Parsing turns text into checked values; a bad value is a
//! usage error (exit code 2) with a one-line message that names it.

use clap::{Args, Parser, Subcommand};
use fjstack_contract::drive::DriveKind;
use fjstack_contract::{Config, ConfigError, Controller, Profile};
use std::path::{Path, PathBuf};

/// fjstack supervisor: runs the flexible-joint robot stack and reports on it.
#[derive(Debug, Parser)]
#[command(name = "supervisor", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run cases offline, in one process, with the multi-rate semantics of the stack.
    Sim(SimArgs),
    /// Run the multi-process stack over iceoryx2 (lockstep or real time).
    Run(RunArgs),
    /// Run every combination of a parameter envelope offline and judge the criteria on each.
    Sweep(SweepArgs),
    /// Measure the machine's floor and compare iceoryx2 with a Unix socket and a shared atomic.
    Bench(BenchArgs),
    /// Validate a configuration file and print the effective configuration.
    CheckConfig(CheckConfigArgs),
    /// Remove the iceoryx2 files of fjstack stacks whose processes are all gone.
    Clean,
    /// List the live fjstack stacks: id, clock, roles with their pids, uptime.
    Ps,
    /// Print a finished run's summary again and redraw its plots; with two directories,
    /// both side by side with the ratio of every figure and the configuration differences.
    Report(ReportArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(CompletionsArgs),
    /// Print the manual page (roff) to stdout.
    Man,
}

/// Options of `sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The sweep file: `[base]` laid over the profile, `[vary]` keys with lists of values,
    /// `[cases]` controllers and stiffnesses (see config/sweep-envelope.toml).
    #[arg(required_unless_present = "merge")]
    pub file: Option<PathBuf>,
    /// Preset to lay it over (default: `base.profile`, else default).
    #[arg(long, value_parser = parse_profile)]
    pub profile: Option<Profile>,
    /// Output directory.
    #[arg(long, default_value = "fjstack-sweep")]
    pub out: PathBuf,
    /// Workers (default: one per core); the outputs do not depend on it.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only the I-th of N disjoint shares of the combinations (1 <= I <= N).
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<crate::sweep::Shard>,
    /// Merge the output directories of shard runs into --out instead of running.
    #[arg(long, num_args = 1.., conflicts_with_all = ["file", "shard"])]
    pub merge: Vec<PathBuf>,
    /// The margin plot: a criterion and two varied keys, `A2:plant.inductance,rates.switching`
    /// (default: A2 over the first two keys).
    #[arg(long)]
    pub plot: Option<String>,
    /// Progress over the cases on stderr.
    #[arg(long, value_enum, default_value = "auto")]
    pub progress: crate::progress::ProgressMode,
}

fn parse_shard(s: &str) -> Result<crate::sweep::Shard, String> {
    s.parse()
}

/// Options of `report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The run's output directory (where its report.json is).
    pub dir: PathBuf,
    /// A second run to compare with the first (B against A).
    pub other: Option<PathBuf>,
}

/// Options of `completions`.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Options of `bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Preset whose real-time settings the bare wakers use.
    #[arg(long, value_parser = parse_profile)]
    pub profile: Option<Profile>,
    /// TOML file laid over the profile.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "fjstack-out")]
    pub out: PathBuf,
    /// Print the report (report.json) to stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// Options of `run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Clock: lockstep (simulated time, deterministic) or realtime (CLOCK_MONOTONIC).
    #[arg(long, value_enum, default_value = "realtime")]
    pub clock: fjstack_runtime::process::ClockKind,
    /// Preset to start from: default or paper.
    #[arg(long, value_parser = parse_profile)]
    pub profile: Option<Profile>,
    /// Torque controller: spa, erf or sme.
    #[arg(long, default_value = "erf", value_parser = parse_controller)]
    pub controller: Controller,
    /// Joint stiffness (Nm/rad).
    #[arg(long, default_value = "10000", value_parser = parse_one_stiffness)]
    pub stiffness: f64,
    /// Trajectory time to run (s).
    #[arg(long, value_parser = parse_duration)]
    pub duration: Option<f64>,
    /// TOML file laid over the profile.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// What closes the current loop: none (the stack's current loop) or emulated (a servo
    /// drive in the plant's place, taking current setpoints); overrides `drive.kind`.
    #[arg(long, value_parser = parse_drive)]
    pub drive: Option<DriveKind>,
    /// Output directory.
    #[arg(long, default_value = "fjstack-out")]
    pub out: PathBuf,
    /// Stack id (1-32 of [A-Za-z0-9_-]); default derived from the pid and start time.
    #[arg(long, value_parser = parse_stack_id)]
    pub stack_id: Option<String>,
    /// Do not start ROLE (plant, position-loop, torque-loop, current-loop): wait for an
    /// outside process to attach with the arguments the supervisor prints (repeatable).
    #[arg(long, value_name = "ROLE", value_parser = parse_role)]
    pub external: Vec<String>,
    /// How long to wait for external roles to attach (s).
    #[arg(long, default_value = "60", value_parser = parse_duration)]
    pub attach_timeout: f64,
    /// Inject a fault: ROLE:KIND@SECONDS[+FOR], KIND one of kill, stop, hang, exit, silence,
    /// garbage; SECONDS of trajectory time (repeatable). Example: current-loop:stop@1.5
    #[arg(long, value_name = "ROLE:KIND@SECONDS[+FOR]")]
    pub fault: Vec<fjstack_contract::fault::RoleFault>,
    /// Print the report (report.json) to stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Progress while the stack runs, on stderr: a bar with the trajectory time, the
    /// innermost loop's misses and the watchdog trips (auto: on a terminal), plain lines
    /// (every 5 s, or a quarter of a shorter run), or none.
    #[arg(long, value_enum, default_value = "auto")]
    pub progress: crate::progress::ProgressMode,
    /// Serve the running stack over the Foxglove WebSocket protocol at ADDR (HOST:PORT,
    /// default 127.0.0.1:8765; port 0 picks a free one): telemetry, per-role timing, state.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR, value_parser = parse_live)]
    pub live: Option<String>,
}

fn parse_live(s: &str) -> Result<String, String> {
    crate::live::parse_addr(s).map(|_| s.to_owned())
}

/// The roles a stack can run, by process name.
pub const ROLES: [&str; 4] = ["plant", "position-loop", "torque-loop", "current-loop"];

fn parse_role(s: &str) -> Result<String, String> {
    if ROLES.contains(&s) {
        Ok(s.to_owned())
    } else {
        Err(format!("role '{s}' must be one of {}", ROLES.join(", ")))
    }
}

fn parse_controller(s: &str) -> Result<Controller, String> {
    s.parse()
}

fn parse_one_stiffness(s: &str) -> Result<f64, String> {
    match parse_stiffness(s)?.0.as_slice() {
        [k] => Ok(*k),
        _ => Err(format!("stiffness '{s}': run takes one value")),
    }
}

fn parse_duration(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(d) if d.is_finite() && d > 0.0 && d <= 3600.0 => Ok(d),
        _ => Err(format!(
            "duration '{s}' must be a number of seconds in (0, 3600]"
        )),
    }
}

fn parse_stack_id(s: &str) -> Result<String, String> {
    if fjstack_runtime::ports::valid_stack_id(s) {
        Ok(s.to_owned())
    } else {
        Err(format!(
            "stack id '{s}' must be 1-32 characters of [A-Za-z0-9_-]"
        ))
    }
}

/// Options of `sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Preset to start from: default (1/10/20 kHz) or paper (10/20/40 kHz).
    #[arg(long, value_parser = parse_profile)]
    pub profile: Option<Profile>,
    /// Torque controller: spa, erf, sme or all.
    #[arg(long, default_value = "all", value_parser = parse_controllers)]
    pub controller: Controllers,
    /// Joint stiffness in Nm/rad: 10000, 1000, both, or any positive number.
    #[arg(long, default_value = "both", value_parser = parse_stiffness)]
    pub stiffness: Stiffnesses,
    /// TOML file laid over the profile (see config/*.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// What closes the current loop: none (the stack's current loop) or emulated (a servo
    /// drive in the plant's place, taking current setpoints; the ERF is left out); overrides
    /// `drive.kind`.
    #[arg(long, value_parser = parse_drive)]
    pub drive: Option<DriveKind>,
    /// Output directory.
    #[arg(long, default_value = "fjstack-out")]
    pub out: PathBuf,
    /// Print the report (report.json) to stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Progress over the cases, on stderr: a bar once the run has taken a second (auto: on a
    /// terminal), a line per finished case, or none.
    #[arg(long, value_enum, default_value = "auto")]
    pub progress: crate::progress::ProgressMode,
}

/// Options of `check-config`.
#[derive(Debug, Args)]
pub struct CheckConfigArgs {
    /// The file to check.
    pub file: PathBuf,
    /// Preset to lay it over (default: the file's own `profile` key, else default).
    #[arg(long, value_parser = parse_profile)]
    pub profile: Option<Profile>,
}

/// The controllers chosen on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct Controllers(pub Vec<Controller>);

/// The stiffnesses chosen on the command line (Nm/rad).
#[derive(Debug, Clone, PartialEq)]
pub struct Stiffnesses(pub Vec<f64>);

fn parse_drive(s: &str) -> Result<DriveKind, String> {
    s.parse()
}

fn parse_profile(s: &str) -> Result<Profile, String> {
    s.parse()
}

fn parse_controllers(s: &str) -> Result<Controllers, String> {
    if s == "all" {
        return Ok(Controllers(Controller::ALL.to_vec()));
    }
    s.parse::<Controller>()
        .map(|c| Controllers(vec![c]))
        .map_err(|_| format!("unknown controller '{s}' (expected spa, erf, sme or all)"))
}

fn parse_stiffness(s: &str) -> Result<Stiffnesses, String> {
    if s == "both" {
        return Ok(Stiffnesses(vec![1e4, 1e3]));
    }
    match s.parse::<f64>() {
        Ok(k) if k.is_finite() && k > 0.0 => Ok(Stiffnesses(vec![k])),
        Ok(_) => Err(format!(
            "stiffness '{s}' must be a positive finite number of Nm/rad"
        )),
        Err(_) => Err(format!(
            "stiffness '{s}' is not a number (expected 10000, 1000, both or N)"
        )),
    }
}

/// A problem with what the user asked for (exit code 2), as opposed to a failure while
/// doing it.
#[derive(Debug, thiserror::Error)]
pub enum UsageError {
    /// The configuration file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The configuration was refused.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// An option does not fit the rest of the command line.
    #[error("{0}")]
    Option(String),
}

/// Loads and checks the configuration: `file` (if any) laid over `profile`.
pub fn load_config(file: Option<&Path>, profile: Option<Profile>) -> Result<Config, UsageError> {
    match file {
        None => Ok(Config::preset(profile.unwrap_or(Profile::Default))),
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| UsageError::Read {
                path: path.display().to_string(),
                source,
            })?;
            Ok(Config::from_toml(
                &text,
                &path.display().to_string(),
                profile,
            )?)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stiffness_values() {
        assert_eq!(parse_stiffness("both").unwrap().0, vec![1e4, 1e3]);
        assert_eq!(parse_stiffness("2500").unwrap().0, vec![2500.0]);
        for bad in ["-1", "0", "abc", "nan", "inf"] {
            let e = parse_stiffness(bad).unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn controller_values() {
        assert_eq!(parse_controllers("all").unwrap().0.len(), 3);
        assert_eq!(parse_controllers("erf").unwrap().0, vec![Controller::Erf]);
        assert!(parse_controllers("pid").unwrap_err().contains("pid"));
    }
}
