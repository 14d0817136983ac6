//! What every role process shares: its command line, the stack's control and statistics
//! ports, real-time setup, and waiting for the supervisor's go.

use crate::ports::{self, PortError, Pub, Stack, Sub};
use crate::rt;
use crate::stats::Timers;
use clap::{Parser, ValueEnum};
use fjstack_contract::messages::hist;
use fjstack_contract::messages::Validate;
use fjstack_contract::messages::{
    services, Control, ControlCommand, Header, RoleId, RoleStats, SampleRef,
};
use fjstack_contract::realtime::RoleRealtime;
use fjstack_contract::{Config, Controller};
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
    /// Output directory: the plant's telemetry and tracking figures, every role's .hlog.
    #[arg(long)]
    pub out: Option<PathBuf>,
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
    /// Writing an output failed.
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
}

/// The scaffolding of one role process.
pub struct RoleProcess {
    /// Command line.
    pub args: RoleArgs,
    /// Checked configuration.
    pub config: Config,
    /// The stack's ports.
    pub stack: Stack,
    role: RoleId,
    control: Sub<Control>,
    stats_pub: Pub<RoleStats>,
    /// Statistics so far; the role updates the counters.
    pub stats: RoleStats,
    /// Latency histograms (real-time clock).
    pub timers: Timers,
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
        let stats = RoleStats {
            header: Header::new(role, 0, 0, SampleRef::default(), SampleRef::default()),
            cycles: 0,
            skipped: 0,
            deadline_misses: 0,
            rejected_inputs: 0,
            cpu_ns: 0,
            watchdog_trips: 0,
            last: 0,
            _pad: 0,
            hists: Default::default(),
        };
        let timers = Timers {
            enabled: config.realtime.stats,
            ..Timers::new()
        };
        Ok(Self {
            args,
            config,
            stack,
            role,
            control,
            stats_pub,
            stats,
            timers,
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

    /// The newest control command, if one arrived since the last call.
    #[inline]
    pub fn poll_control(&self) -> Result<Option<(ControlCommand, Control)>, RoleError> {
        Ok(ports::latest(&self.control)?
            .and_then(|c| ControlCommand::from_wire(c.command).map(|cmd| (cmd, c))))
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
                return Err(RoleError::Protocol(format!(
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
        // Summaries scan the whole histogram (~1 ms): only in the final statistics, which are
        // sent after the loop; the periodic ones carry the counters.
        if last {
            self.stats.hists = self.timers.summaries();
        }
        ports::publish(&self.stats_pub, self.stats)?;
        Ok(())
    }
}

/// Event id of each role on the lockstep `done` event.
pub fn done_id(role: RoleId) -> usize {
    role as usize
}

/// What a cycle's inputs report besides their values: latency histograms and refused
/// samples.
pub struct Inputs<'a> {
    /// Latency histograms.
    pub timers: &'a mut Timers,
    /// Samples refused so far (the role's `rejected_inputs`).
    pub rejected: &'a mut u64,
    role: &'a str,
}

impl Inputs<'_> {
    /// Whether `sample` of `service` may be used; a refused one is counted, and the first
    /// refusal of the process is reported on stderr (a fault path, not the hot path).
    pub fn accept(&mut self, service: &str, sample: &impl Validate) -> bool {
        match sample.check() {
            Ok(()) => true,
            Err(why) => {
                *self.rejected += 1;
                if *self.rejected == 1 {
                    eprintln!(
                        "{}: refused a {service} sample ({why}); holding the last valid one",
                        self.role
                    );
                }
                false
            }
        }
    }
}

impl RoleProcess {
    /// Runs the role's cycles until the supervisor says stop: in lockstep, one cycle each time
    /// the plant wakes this role; in real time, one cycle per period on this role's timer.
    /// `cycle` reads the newest sensor sample's inputs, steps the law and publishes.
    pub fn run_cycles(
        &mut self,
        name: &str,
        rt_settings: &RoleRealtime,
        period_ns: u64,
        sensors: &Sub<fjstack_contract::messages::SensorSample>,
        mut cycle: impl FnMut(
            &fjstack_contract::messages::SensorSample,
            &mut Inputs,
        ) -> Result<(), RoleError>,
    ) -> Result<(), RoleError> {
        match self.args.clock {
            ClockKind::Lockstep => {
                let tick = self.stack.listener(&format!("{}/{name}", services::TICK))?;
                let done = self.stack.notifier(services::DONE)?;
                if self.wait_for_run()?.is_none() {
                    return Ok(());
                }
                loop {
                    let woken = ports::wait_events(&tick, Duration::from_millis(20))?;
                    if woken != 0 {
                        let mut io = Inputs {
                            timers: &mut self.timers,
                            rejected: &mut self.stats.rejected_inputs,
                            role: name,
                        };
                        if let Some(s) = ports::latest(sensors)? {
                            // In simulated time a cycle belongs to this tick's sample: there
                            // is no older one to hold.
                            if let Err(why) = s.check() {
                                return Err(RoleError::Protocol(format!(
                                    "refused the sensor sample of tick {}: {why}",
                                    s.header.tick
                                )));
                            }
                            cycle(&s, &mut io)?;
                            self.stats.cycles += 1;
                        }
                        ports::notify(&done, done_id(self.role))?;
                    }
                    if matches!(
                        self.poll_control()?,
                        Some((ControlCommand::Stop | ControlCommand::SafeState, _))
                    ) {
                        break;
                    }
                }
            }
            ClockKind::Realtime => {
                self.apply_realtime(rt_settings)?;
                let Some(go) = self.wait_for_run()? else {
                    return Ok(());
                };
                let phase = (rt_settings.phase_us * 1e3) as u64;
                let margin = (rt_settings.margin_us * 1e3) as u64;
                let mut timer =
                    crate::Periodic::new(go.epoch_ns, phase, period_ns, rt_settings.wait, margin);
                let stats_every = (1_000_000_000 / period_ns).max(1);
                let mut held = None;
                loop {
                    let wake = timer.wait();
                    self.stats.skipped += wake.skipped;
                    self.timers.wake(wake.deadline_ns, wake.woke_ns);
                    // Zero-order hold: the newest sample, or the previous one if none arrived
                    // since the last wake; the law steps every period either way.
                    let mut io = Inputs {
                        timers: &mut self.timers,
                        rejected: &mut self.stats.rejected_inputs,
                        role: name,
                    };
                    if let Some(s) = ports::latest(sensors)? {
                        let taken = crate::clock::monotonic_ns();
                        io.timers
                            .record(hist::HOP_SENSORS, taken.saturating_sub(s.header.stamp_ns));
                        if io.accept("sensors", &s) {
                            held = Some(s);
                        }
                    }
                    if let Some(s) = held {
                        cycle(&s, &mut io)?;
                        io.timers
                            .record(hist::COMPUTE, crate::clock::monotonic_ns() - wake.woke_ns);
                    }
                    self.stats.cycles += 1;
                    if crate::clock::monotonic_ns() > wake.deadline_ns + period_ns {
                        self.stats.deadline_misses += 1;
                    }
                    if matches!(
                        self.poll_control()?,
                        Some((ControlCommand::Stop | ControlCommand::SafeState, _))
                    ) {
                        break;
                    }
                    if self.stats.cycles.is_multiple_of(stats_every) {
                        self.send_stats(false)?;
                    }
                }
            }
        }
        if self.args.clock == ClockKind::Realtime {
            self.write_hlog(
                name,
                (self.stats.cycles + self.stats.skipped) as f64 * period_ns as f64 * 1e-9,
            )?;
        }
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

/// Runs a role's `main`: prints a failure on one line and returns the exit code.
pub fn exit_code(name: &str, r: Result<(), RoleError>) -> std::process::ExitCode {
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// An upstream input of a role. In lockstep it follows the schedule's visibility rule (an
/// output computed at tick j by a producer of period p is used from tick j + p on); in real
/// time it is simply the newest sample received.
pub struct Upstream<T: Copy + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static> {
    service: &'static str,
    sub: Sub<T>,
    mailbox: crate::Mailbox<T>,
    period: u64,
    lockstep: bool,
    newest: Option<T>,
}

impl<T> Upstream<T>
where
    T: Copy
        + std::fmt::Debug
        + iceoryx2::prelude::ZeroCopySend
        + fjstack_contract::messages::WithHeader
        + Validate
        + 'static,
{
    /// Subscribes to `service`, produced by a role of period `period` base ticks.
    pub fn new(p: &RoleProcess, service: &'static str, period: u64) -> Result<Self, RoleError> {
        Ok(Self {
            service,
            sub: p.stack.subscriber::<T>(service)?,
            mailbox: crate::Mailbox::new(),
            period,
            lockstep: p.args.clock == ClockKind::Lockstep,
            newest: None,
        })
    }

    /// The input to use at base tick `k`; in real time each new sample's hop latency goes
    /// into `io`'s timers. A sample that fails its check is not used (the previous one holds)
    /// and is counted.
    #[inline]
    pub fn at(&mut self, k: u64, io: &mut Inputs) -> Result<Option<T>, RoleError> {
        let (mailbox, newest, period, lockstep, service) = (
            &mut self.mailbox,
            &mut self.newest,
            self.period,
            self.lockstep,
            self.service,
        );
        ports::drain(&self.sub, |m| {
            if !io.accept(service, m) {
                return;
            }
            let timers = &mut *io.timers;
            if lockstep {
                mailbox.post(m.header().tick, period, *m);
            } else {
                let taken = crate::clock::monotonic_ns();
                timers.record(
                    hist::HOP_UPSTREAM,
                    taken.saturating_sub(m.header().stamp_ns),
                );
                *newest = Some(*m);
            }
        })?;
        Ok(if lockstep {
            mailbox.at(k).copied()
        } else {
            *newest
        })
    }
}
