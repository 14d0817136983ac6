//! What every role process shares: its command line, the stack's control and statistics
//! ports, real-time setup, waiting for the supervisor's go, and watching that the supervisor
//! is still there.

use crate::fault::Faults;
use crate::ports::{self, PortError, Pub, Stack, Sub};
use crate::rt;
use crate::stats::Timers;
use clap::{Parser, ValueEnum};
use fjstack_contract::fault::FaultSpec;
use fjstack_contract::messages::{
    exit, services, Control, ControlCommand, EndReason, RoleId, RoleStats,
};
use fjstack_contract::realtime::RoleRealtime;
use fjstack_contract::{Config, Controller};
use std::cell::Cell;
use std::path::PathBuf;
use std::time::Duration;

/// Which clock the stack runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockKind {
    /// Simulated time: the plant advances a base tick when every due role has published.
    Lockstep,
    /// CLOCK_MONOTONIC: each role on its own timer.
    Realtime,
}

impl ClockKind {
    /// Name as in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

/// The command line every role takes (the supervisor writes it; a swapped-in executable
/// receives the same).
#[derive(Debug, Clone, Parser)]
pub struct RoleArgs {
    /// Stack id: services are fjstack/<stack-id>/<service>.
    #[arg(long)]
    pub stack_id: String,
    /// The effective configuration (TOML, as `supervisor check-config` prints it).
    #[arg(long)]
    pub config: PathBuf,
    /// Torque controller of this run.
    #[arg(long)]
    pub controller: Controller,
    /// Clock.
    #[arg(long, value_enum)]
    pub clock: ClockKind,
    /// Output directory: the plant's inverter events, every role's .hlog.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A fault to inject into this role (`supervisor run --fault`); repeatable.
    #[arg(long = "fault", value_name = "KIND@SECONDS[+FOR]")]
    pub faults: Vec<FaultSpec>,
}

/// Why a role could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum RoleError {
    /// Reading the configuration failed.
    #[error("config {0}: {1}")]
    Config(String, String),
    /// A port failed.
    #[error(transparent)]
    Port(#[from] PortError),
    /// A required real-time setting was refused.
    #[error("required real-time setting refused: {0}")]
    Realtime(String),
    /// A peer broke the protocol.
    #[error("protocol: {0}")]
    Protocol(String),
    /// An input had to be refused and the role cannot go on without it.
    #[error("refused its input: {0}")]
    Refused(String),
    /// The supervisor is gone or frozen.
    #[error("supervisor lost: {0}")]
    SupervisorLost(String),
    /// Writing an output failed.
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
}

impl RoleError {
    /// The process exit code of this failure ([`exit`]).
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Config(..) | Self::Realtime(_) => exit::CONFIG,
            Self::Refused(_) => exit::REFUSED_INPUT,
            Self::SupervisorLost(_) => exit::SUPERVISOR_LOST,
            Self::Port(_) | Self::Protocol(_) | Self::Io(..) => exit::FAILURE,
        }
    }
}

/// Cycles after which the allocation count starts (see [`RoleProcess::hot_path_cycle`]).
pub const WARM_UP_CYCLES: u64 = 100;

/// The scaffolding of one role process.
pub struct RoleProcess {
    /// Command line.
    pub args: RoleArgs,
    /// Checked configuration.
    pub config: Config,
    /// The stack's ports.
    pub stack: Stack,
    pub(crate) role: RoleId,
    control: Sub<Control>,
    stats_pub: Pub<RoleStats>,
    /// Statistics so far; the role updates the counters.
    pub stats: RoleStats,
    /// Latency histograms (real-time clock).
    pub timers: Timers,
    /// The faults this role injects into itself.
    pub faults: Faults,
    /// Print the allocations counted after start-up when the role ends
    /// (`FJSTACK_ALLOC_REPORT` set; for the allocation test).
    alloc_report: bool,
    /// The first input sample this role refused, reported when it ends: printing on the
    /// real-time thread could block it on a full stderr pipe.
    pub first_refusal: Option<crate::cycles::Refusal>,
    /// Samples this role has published: the next one's sequence number is one more, so that
    /// a gap tells a subscriber it lost samples.
    pub published: u64,
    name: String,
    /// CLOCK_MONOTONIC of the newest control sample (ns).
    last_control_ns: Cell<u64>,
    /// How long the supervisor may stay silent (ns).
    supervisor_timeout_ns: u64,
}

impl RoleProcess {
    /// Parses the command line, ties the process to its parent, loads the configuration and
    /// opens the control and statistics ports.
    pub fn start(role: RoleId, name: &str) -> Result<Self, RoleError> {
        let args = RoleArgs::parse();
        rt::die_with_parent();
        let text = std::fs::read_to_string(&args.config)
            .map_err(|e| RoleError::Config(args.config.display().to_string(), e.to_string()))?;
        let config = Config::from_toml(&text, &args.config.display().to_string(), None)
            .map_err(|e| RoleError::Config(args.config.display().to_string(), e.to_string()))?;
        if args.clock == ClockKind::Lockstep && config.sim.lockstep_cpu >= 0 {
            let id = config.sim.lockstep_cpu as usize;
            if !core_affinity::set_for_current(core_affinity::CoreId { id }) {
                eprintln!("{name}: cannot pin to CPU {id} for lockstep; going on unpinned");
            }
        }
        let stack = Stack::join(&args.stack_id, name)?;
        let control = stack.subscriber::<Control>(services::CONTROL)?;
        let stats_pub = stack.publisher::<RoleStats>(&format!("{}/{name}", services::STATS))?;
        let timers = Timers {
            enabled: config.realtime.stats,
            ..Timers::new()
        };
        let sv = &config.supervision;
        let timeout_ms = match args.clock {
            ClockKind::Realtime => sv.supervisor_timeout_ms,
            ClockKind::Lockstep => sv.supervisor_timeout_ms.max(sv.lockstep_stall_ms),
        };
        let faults = Faults::new(&args.faults);
        Ok(Self {
            args,
            config,
            stack,
            role,
            control,
            stats_pub,
            stats: RoleStats::new(role),
            timers,
            faults,
            first_refusal: None,
            published: 0,
            alloc_report: std::env::var_os("FJSTACK_ALLOC_REPORT").is_some(),
            name: name.to_owned(),
            last_control_ns: Cell::new(crate::clock::monotonic_ns()),
            supervisor_timeout_ns: (timeout_ms * 1e6) as u64,
        })
    }

    /// Applies this role's real-time settings; prints each refusal once.
    pub fn apply_realtime(&self, s: &RoleRealtime) -> Result<(), RoleError> {
        for r in rt::apply(s, self.config.realtime.mlockall) {
            if self.config.realtime.required {
                return Err(RoleError::Realtime(r));
            }
            eprintln!(
                "{:?}: real-time setting refused, going on without it: {r}",
                self.role
            );
        }
        Ok(())
    }

    /// The newest control command, if one arrived since the last call; any arrival counts as
    /// the supervisor's heartbeat.
    #[inline]
    pub fn poll_control(&self) -> Result<Option<(ControlCommand, Control)>, RoleError> {
        let Some(c) = ports::latest(&self.control)? else {
            return Ok(None);
        };
        self.last_control_ns.set(crate::clock::monotonic_ns());
        Ok(ControlCommand::from_wire(c.command).map(|cmd| (cmd, c)))
    }

    /// Whether the supervisor told this role to stop (or to go to the safe state), polling
    /// control once.
    #[inline]
    pub fn told_to_stop(&self) -> Result<Option<ControlCommand>, RoleError> {
        Ok(match self.poll_control()? {
            Some((c @ (ControlCommand::Stop | ControlCommand::SafeState), _)) => Some(c),
            _ => None,
        })
    }

    /// Err if no control sample arrived for the supervisor timeout before `now_ns`: the
    /// supervisor is gone or frozen, and a role must not run on unsupervised.
    #[inline]
    pub fn check_supervisor(&self, now_ns: u64) -> Result<(), RoleError> {
        let silent = now_ns.saturating_sub(self.last_control_ns.get());
        if silent > self.supervisor_timeout_ns {
            return Err(RoleError::SupervisorLost(format!(
                "no control sample for {:.0} ms",
                silent as f64 * 1e-6
            )));
        }
        Ok(())
    }

    /// Announces readiness (a statistics sample with zero cycles) and waits for `Run`;
    /// returns `None` if told to stop first.
    pub fn wait_for_run(&mut self) -> Result<Option<Control>, RoleError> {
        self.send_stats(false)?;
        // As long as the supervisor lives (an external role may wait for others to attach);
        // one that died, or never was, must not leave this role waiting forever.
        let mut n = 0u64;
        loop {
            match self.poll_control()? {
                Some((ControlCommand::Run, c)) => return Ok(Some(c)),
                Some(_) => return Ok(None),
                None => std::thread::sleep(Duration::from_millis(1)),
            }
            n += 1;
            if n.is_multiple_of(100) && !self.stack.node_alive("supervisor")? {
                return Err(RoleError::SupervisorLost(format!(
                    "no supervisor in stack {}",
                    self.args.stack_id
                )));
            }
        }
    }

    /// Publishes the statistics (with the CPU time so far).
    pub fn send_stats(&mut self, last: bool) -> Result<(), RoleError> {
        self.stats.header.seq += 1;
        self.stats.cpu_ns = crate::clock::process_cpu_ns();
        self.stats.last = u32::from(last);
        self.stats.fault_ns = self.faults.first_ns;
        // Summaries scan the whole histogram (~1 ms): only in the final statistics, which are
        // sent after the loop; the periodic ones carry the counters.
        if last {
            self.stats.hists = self.timers.summaries();
        }
        ports::publish(&self.stats_pub, self.stats)?;
        Ok(())
    }

    /// Counts allocations on the hot path from the loop's [`WARM_UP_CYCLES`]th cycle on
    /// (before it, iceoryx2 sets up its connections to the other ports as they first meet);
    /// call after each cycle.
    #[inline]
    pub fn hot_path_cycle(&self) {
        if self.stats.cycles == WARM_UP_CYCLES {
            crate::alloc_count::arm(true);
        }
    }

    /// Pauses (false) or resumes (true) the count: a lockstep role waiting for a tick that
    /// does not come is idle, and what iceoryx2 does when the other ports go away at the end
    /// of a run is not the hot path.
    pub fn hot_path_active(&self, active: bool) {
        crate::alloc_count::arm(active && self.stats.cycles >= WARM_UP_CYCLES);
    }

    /// The loop has ended: what follows (writing files, the final summaries) may allocate.
    pub fn end_hot_path(&self) {
        crate::alloc_count::arm(false);
    }

    /// Publishes the final statistics with the reason the role ends.
    pub fn finish(&mut self, end: EndReason) -> Result<(), RoleError> {
        self.end_hot_path();
        if self.alloc_report {
            let (allocs, publishes) = crate::alloc_count::counts();
            eprintln!(
                "{}: hot path after {WARM_UP_CYCLES} cycles: {allocs} allocations, {publishes} publishes, {} cycles",
                self.name,
                self.stats.cycles.saturating_sub(WARM_UP_CYCLES)
            );
        }
        if let Some(r) = self.first_refusal.take() {
            eprintln!(
                "{}: refused {} input sample(s), the first a {} sample ({}); each time the last valid one held",
                self.name, self.stats.rejected_inputs, r.service, r.why
            );
        }
        self.stats.end = end as u32;
        self.send_stats(true)
    }

    /// Writes this role's histograms as `<out>/<name>.hlog` (if the role has an output
    /// directory).
    pub fn write_hlog(&self, name: &str, run_s: f64) -> Result<(), RoleError> {
        if let Some(dir) = &self.args.out {
            let path = dir.join(format!("{name}.hlog"));
            crate::stats::write_hlog(&path, name, &self.timers, run_s)
                .map_err(|e| RoleError::Io(path.display().to_string(), e))?;
        }
        Ok(())
    }
}

/// Runs a role's `main`: prints a failure on one line and returns the exit code that names
/// its cause ([`exit`]).
pub fn exit_code(name: &str, r: Result<(), RoleError>) -> std::process::ExitCode {
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            std::process::ExitCode::from(e.exit_code())
        }
    }
}

/// Event id of each role on the lockstep `done` event.
pub fn done_id(role: RoleId) -> usize {
    role as usize
}
