//! Process management of one stack run: spawn the roles next to our own executable (or the
//! configured commands), wait until each has announced itself, hand out the epoch, watch the
//! run (`monitor.rs`), stop every role (control stop or safe state, then SIGTERM, then
//! SIGKILL) and remove the stack's iceoryx2 files.

use crate::child::{Child, Exit};
use crate::ending::{describe_exit, Cause, Ending, Failure, FaultRecord, Supervision};
use crate::monitor::Monitor;
use crate::outputs::Outputs;
use crate::signals;
use fjstack_contract::fault::FaultSpec;
use fjstack_contract::messages::{
    services, Control, ControlCommand, EndReason, Header, RoleId, RoleStats, SampleRef,
};
use fjstack_contract::{Config, Controller};
use fjstack_runtime::monotonic_ns;
use fjstack_runtime::ports::{self, Pub, Stack, Sub};
use fjstack_runtime::process::ClockKind;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How a role's process comes to be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Launch {
    /// The built-in binary of this name next to the supervisor's own executable (the role's
    /// name, or `drive` in the plant's place when an emulated drive closes the current loop).
    Builtin(&'static str),
    /// A configured command line (`[command]`), the role arguments appended.
    Command(Vec<String>),
    /// An outside process attaches by itself; the supervisor prints the arguments it needs
    /// and watches its iceoryx2 node instead of a child.
    External,
}

/// A role to start.
#[derive(Debug, Clone)]
pub struct RoleSpec {
    /// Process name, also its node and statistics service name.
    pub name: &'static str,
    /// Role id.
    pub role: RoleId,
    /// How it is started.
    pub launch: Launch,
    /// Faults to inject into it.
    pub faults: Vec<FaultSpec>,
}

/// What a finished run left.
#[derive(Debug)]
pub struct RunResult {
    /// How it ended.
    pub ending: Ending,
    /// The last statistics sample of each role.
    pub stats: BTreeMap<String, RoleStats>,
    /// The injected faults.
    pub faults: Vec<FaultRecord>,
    /// How closely the roles were watched.
    pub supervision: Supervision,
    /// Trajectory time zero (CLOCK_MONOTONIC ns), once handed out.
    pub epoch_ns: Option<u64>,
    /// iceoryx2 files of the stack still present after cleanup (should be none).
    pub leftover_files: Vec<PathBuf>,
    /// What the recorder took from the services.
    pub recording: Option<fjstack_recorder::Recording>,
}

/// A role during the run.
pub struct Role {
    /// What it is.
    pub spec: RoleSpec,
    /// Our child process; None for an external role.
    pub child: Option<Child>,
    /// An external role's pid, from its iceoryx2 node.
    pub ext_pid: Option<u32>,
    /// An external role whose node is gone.
    pub ext_gone: bool,
}

impl Role {
    /// Its pid, if known and alive.
    pub fn pid(&self) -> Option<u32> {
        match &self.child {
            Some(c) => c.exit.is_none().then_some(c.pid),
            None => (!self.ext_gone).then_some(self.ext_pid).flatten(),
        }
    }

    /// Whether it is still there.
    pub fn running(&self) -> bool {
        match &self.child {
            Some(c) => c.exit.is_none(),
            None => !self.ext_gone,
        }
    }

    /// Sends `sig` to it (its whole group if it is our child).
    pub fn signal(&self, sig: i32) {
        match &self.child {
            Some(c) => c.signal_group(sig),
            None => {
                if let Some(pid) = self.pid() {
                    // SAFETY: kill with a pid iceoryx2 reports as the owner of a live node.
                    unsafe { libc::kill(pid as libc::pid_t, sig) };
                }
            }
        }
    }
}

/// Everything needed to run one stack.
pub struct StackRun<'a> {
    /// Stack id.
    pub id: &'a str,
    /// Clock.
    pub clock: ClockKind,
    /// The case's configuration.
    pub config: &'a Config,
    /// Torque law.
    pub controller: Controller,
    /// Roles to spawn.
    pub roles: Vec<RoleSpec>,
    /// Arguments every role gets (config, controller, clock, stack id).
    pub common_args: Vec<String>,
    /// The case's output directory (the plant's inverter events, every role's .hlog).
    pub plant_out: &'a Path,
    /// Give up after this much wall time.
    pub wall_limit: Duration,
    /// How long external roles may take to attach.
    pub attach_timeout: Duration,
    /// Where the monitor shows its progress figures.
    pub progress: Option<std::sync::Arc<crate::progress::Live>>,
    /// Serve a live view at this address (`run --live`).
    pub live: Option<String>,
}

/// How long a spawned role may take to open its ports.
const READY_TIMEOUT: Duration = Duration::from_secs(30);

fn exe_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The supervisor's control publisher: every sample carries the next sequence number.
pub struct ControlPub {
    publisher: Pub<Control>,
    seq: u64,
}

impl ControlPub {
    /// Publishes `cmd`.
    pub fn send(&mut self, cmd: ControlCommand, epoch_ns: u64, duration_s: f64) {
        self.seq += 1;
        let c = Control {
            header: Header::new(
                RoleId::Supervisor,
                self.seq,
                0,
                SampleRef::default(),
                SampleRef::default(),
            ),
            command: cmd as u32,
            _pad: 0,
            epoch_ns,
            duration_s,
        };
        let _ = ports::publish(&self.publisher, c);
    }
}

/// The ports the supervisor holds during a run.
pub struct Ports {
    /// Its view of the stack.
    pub stack: Stack,
    /// Control out.
    pub control: ControlPub,
    /// Statistics in, by role name.
    pub stats: Vec<(String, Sub<RoleStats>)>,
    /// The roles' outputs.
    pub outputs: Outputs,
    /// The recorder (its own thread and node).
    pub recorder: Option<crate::recording::RecorderThread>,
}

impl Ports {
    /// Drains the statistics into `into`.
    pub fn collect(&self, into: &mut BTreeMap<String, RoleStats>) {
        for (name, s) in &self.stats {
            let _ = ports::drain(s, |v| {
                into.insert(name.clone(), *v);
            });
        }
    }
}

impl StackRun<'_> {
    /// Runs the stack to its end; never leaves a child or an iceoryx2 file behind.
    pub fn run(&self) -> anyhow::Result<RunResult> {
        let stack = Stack::join(self.id, "supervisor")?;
        let control = ControlPub {
            publisher: stack.publisher::<Control>(services::CONTROL)?,
            seq: 0,
        };
        let stats = self
            .roles
            .iter()
            .map(|r| {
                Ok((
                    r.name.to_owned(),
                    stack.subscriber::<RoleStats>(&format!("{}/{}", services::STATS, r.name))?,
                ))
            })
            .collect::<anyhow::Result<_>>()?;
        let outputs = Outputs::open(&stack)?;
        let recorder = crate::recording::RecorderThread::start(
            self.id,
            self.config,
            self.clock,
            if self.config.drive.kind == fjstack_contract::drive::DriveKind::None {
                crate::recording::Cut::Switch
            } else {
                crate::recording::Cut::Current {
                    delay_ticks: fjstack_runtime::Schedule::new(
                        &self.config.rates,
                        self.controller,
                    )
                    .torque,
                }
            },
        )?;
        let mut ports = Ports {
            stack,
            control,
            stats,
            outputs,
            recorder: Some(recorder),
        };
        let live = match &self.live {
            Some(addr) => {
                let names: Vec<&str> = self.roles.iter().map(|r| r.name).collect();
                Some(crate::live::LiveView::start(
                    addr,
                    self.id,
                    &names,
                    self.config,
                )?)
            }
            None => None,
        };
        let mut roles = Vec::new();
        let mut result = RunResult {
            ending: Ending::Completed,
            stats: BTreeMap::new(),
            faults: Vec::new(),
            supervision: Supervision::default(),
            epoch_ns: None,
            leftover_files: Vec::new(),
            recording: None,
        };
        if let Err(e) = self.spawn_all(&mut roles) {
            self.stop(&mut ports, &mut roles, &mut result, ControlCommand::Stop);
            drop(live);
            self.teardown(ports, &roles);
            return Err(e);
        }
        let ready = self.wait_ready(&mut ports, &mut roles, &mut result.stats);
        result.ending = match ready {
            Some(ending) => ending,
            None => {
                let epoch_ns = monotonic_ns() + 100_000_000;
                result.epoch_ns = Some(epoch_ns);
                let mut m = Monitor::new(self, epoch_ns);
                let ending = m.run(&mut ports, &mut roles, &mut result.stats);
                result.faults = m.fault_records();
                result.supervision = m.supervision();
                ending
            }
        };
        let cmd = if matches!(result.ending, Ending::Failed(_)) {
            ControlCommand::SafeState
        } else {
            ControlCommand::Stop
        };
        self.stop(&mut ports, &mut roles, &mut result, cmd);
        crate::monitor::lower_priority();
        ports.collect(&mut result.stats);
        if let Some(r) = ports.recorder.take() {
            match r.finish() {
                Ok(rec) => result.recording = Some(rec),
                Err(e) => eprintln!("warning: the recorder failed: {e:#}"),
            }
        }
        // What a role that exited said last (its stderr is drained by now).
        if let Ending::Failed(f) = &mut result.ending {
            let child = roles.iter().find(|r| r.spec.name == f.role);
            let last = child
                .and_then(|r| r.child.as_ref())
                .map(|c| c.stderr_tail());
            if let (Some(_), Some(line)) = (f.exit, last.as_ref().and_then(|t| t.last())) {
                f.detail = format!("{}; its last words: {line}", f.detail);
            }
        }
        // The live view's node goes before the stack's files do.
        drop(live);
        result.leftover_files = self.teardown(ports, &roles);
        Ok(result)
    }

    /// Removes dead nodes and, unless an external role still holds them, the stack's files.
    fn teardown(&self, mut ports: Ports, roles: &[Role]) -> Vec<PathBuf> {
        // The recorder's node goes with the rest (on an early error it still runs).
        if let Some(r) = ports.recorder.take() {
            let _ = r.finish();
        }
        // Every child is reaped: whatever a killed role left is stale now.
        let _ = ports.stack.node().try_cleanup_dead_nodes();
        let still_attached = roles.iter().any(|r| r.child.is_none() && !r.ext_gone);
        drop(ports);
        if !still_attached {
            ports::remove_stack_files(self.id);
        }
        ports::stack_files(self.id)
    }

    fn role_args(&self, spec: &RoleSpec) -> Vec<String> {
        let mut args = self.common_args.clone();
        args.push("--out".into());
        args.push(self.plant_out.display().to_string());
        for f in spec.faults.iter().filter(|f| !f.kind.by_supervisor()) {
            args.push("--fault".into());
            args.push(f.to_string());
        }
        args
    }

    fn spawn_all(&self, roles: &mut Vec<Role>) -> anyhow::Result<()> {
        let dir = exe_dir();
        for spec in &self.roles {
            let args = self.role_args(spec);
            let argv = match &spec.launch {
                Launch::Builtin(exe) => vec![dir.join(exe).display().to_string()],
                Launch::Command(c) => c.clone(),
                Launch::External => {
                    self.announce_external(spec, &dir, &args)?;
                    roles.push(Role {
                        spec: spec.clone(),
                        child: None,
                        ext_pid: None,
                        ext_gone: false,
                    });
                    continue;
                }
            };
            let child = Child::spawn(spec.name, &argv, &args)
                .map_err(|e| anyhow::anyhow!("cannot start {} ({}): {e}", spec.name, argv[0]))?;
            roles.push(Role {
                spec: spec.clone(),
                child: Some(child),
                ext_pid: None,
                ext_gone: false,
            });
        }
        Ok(())
    }

    /// Writes the role arguments an external process needs to `<out>/<role>.args` (one per
    /// line) and prints how to start it.
    fn announce_external(
        &self,
        spec: &RoleSpec,
        dir: &Path,
        args: &[String],
    ) -> anyhow::Result<()> {
        // Written whole, then renamed: whoever polls for the file never reads half of it.
        let file = self.plant_out.join(format!("{}.args", spec.name));
        let tmp = file.with_extension("args.tmp");
        std::fs::write(&tmp, args.join("\n") + "\n")
            .and_then(|()| std::fs::rename(&tmp, &file))
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", file.display()))?;
        eprintln!(
            "supervisor: waiting up to {:.0} s for external {} to attach; start it with\n  {} {}\n(the arguments, one per line: {})",
            self.attach_timeout.as_secs_f64(),
            spec.name,
            dir.join(spec.name).display(),
            args.join(" "),
            file.display()
        );
        Ok(())
    }

    /// Waits until every role has announced itself with a statistics sample; returns an
    /// ending if the run cannot begin.
    fn wait_ready(
        &self,
        ports: &mut Ports,
        roles: &mut [Role],
        stats: &mut BTreeMap<String, RoleStats>,
    ) -> Option<Ending> {
        let start = Instant::now();
        while stats.len() < ports.stats.len() {
            ports.collect(stats);
            for r in roles.iter_mut() {
                let Some(c) = r.child.as_mut() else { continue };
                if let Some(e) = c.poll() {
                    return Some(Ending::Failed(Failure {
                        role: r.spec.name.to_owned(),
                        cause: Cause::of_exit(e),
                        detail: format!("{} before the run began", e.describe()),
                        exit: Some(e),
                        detected_ns: monotonic_ns(),
                        detected_t_s: None,
                        last_progress_t_s: None,
                    }));
                }
            }
            if let Some(signal) = signals::received() {
                return Some(Ending::Interrupted { signal });
            }
            // A spawned role has READY_TIMEOUT to open its ports, an external one the
            // attach timeout.
            let late: Vec<_> = roles
                .iter()
                .filter(|r| !stats.contains_key(r.spec.name))
                .filter(|r| {
                    let limit = match r.child {
                        Some(_) => READY_TIMEOUT,
                        None => self.attach_timeout,
                    };
                    start.elapsed() > limit
                })
                .map(|r| r.spec.name)
                .collect();
            if !late.is_empty() {
                return Some(Ending::Failed(Failure {
                    role: late.join(", "),
                    cause: Cause::NotReady,
                    detail: format!(
                        "did not announce itself within {:.0} s",
                        start.elapsed().as_secs_f64()
                    ),
                    exit: None,
                    detected_ns: monotonic_ns(),
                    detected_t_s: None,
                    last_progress_t_s: None,
                }));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        // External roles: their pids, for signals and /proc.
        if let Ok(info) = crate::stacks::inspect(self.id) {
            for r in roles.iter_mut().filter(|r| r.child.is_none()) {
                r.ext_pid = info.pid_of(r.spec.name);
            }
        }
        None
    }

    /// How long the roles may take to stop (the plant writes its inverter events, the
    /// recorder drains what is queued).
    fn stop_wait(&self) -> Duration {
        Duration::from_secs_f64(5.0 + 0.1 * self.config.sim.duration)
    }

    /// Stop escalation: the control command (stop, or safe state after a failure), then
    /// SIGTERM, then SIGKILL; every child is reaped. A role that fails while stopping, or
    /// does not stop, fails a run that had not failed yet. An external role gets the control
    /// command and is waited for (its node leaving), not killed.
    fn stop(
        &self,
        ports: &mut Ports,
        roles: &mut [Role],
        result: &mut RunResult,
        cmd: ControlCommand,
    ) {
        ports.control.send(cmd, 0, 0.0);
        let started = monotonic_ns();
        // A hung role of ours is killed at once (after the plant was told to open its
        // switches): it will not obey the command, and waiting for it only delays the rest.
        if let Ending::Failed(f) = &result.ending {
            if matches!(f.cause, Cause::Hung | Cause::InvalidOutput) {
                if let Some(c) = roles
                    .iter_mut()
                    .find(|r| r.spec.name == f.role)
                    .and_then(|r| r.child.as_mut())
                {
                    c.kill();
                }
            }
        }
        let mut stats = std::mem::take(&mut result.stats);
        let settle = |roles: &mut [Role], ports: &mut Ports, stats: &mut BTreeMap<_, _>| {
            ports.collect(stats);
            let mut exits = Vec::new();
            for r in roles.iter_mut() {
                match r.child.as_mut() {
                    Some(c) if c.exit.is_none() => {
                        if let Some(e) = c.poll() {
                            exits.push((r.spec.name, e));
                        }
                    }
                    None if !r.ext_gone
                        && !ports.stack.node_alive(r.spec.name).unwrap_or(false) =>
                    {
                        r.ext_gone = true;
                    }
                    _ => {}
                }
            }
            exits
        };
        let wait = |limit: Duration,
                    roles: &mut [Role],
                    ports: &mut Ports,
                    stats: &mut BTreeMap<String, RoleStats>,
                    exits: &mut Vec<(&'static str, Exit)>| {
            let t = Instant::now();
            loop {
                exits.extend(settle(roles, ports, stats));
                if roles.iter().all(|r| !r.running()) || t.elapsed() > limit {
                    return;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        };
        let mut exits = Vec::new();
        wait(self.stop_wait(), roles, ports, &mut stats, &mut exits);
        let stuck: Vec<&'static str> = roles
            .iter()
            .filter(|r| r.running())
            .map(|r| r.spec.name)
            .collect();
        for r in roles.iter().filter(|r| r.running()) {
            match &r.child {
                Some(c) => c.signal_group(libc::SIGTERM),
                None => eprintln!(
                    "warning: external {} did not stop; it is not ours to kill",
                    r.spec.name
                ),
            }
        }
        if !stuck.is_empty() {
            let mut late = Vec::new();
            wait(Duration::from_secs(2), roles, ports, &mut stats, &mut late);
            for r in roles.iter_mut() {
                if let Some(c) = r.child.as_mut() {
                    if c.exit.is_none() {
                        c.kill();
                    }
                }
            }
        }
        // The first problem of the stop phase fails a run that was going to succeed.
        if matches!(
            result.ending,
            Ending::Completed | Ending::Interrupted { .. }
        ) {
            let failure = if let Some(name) = stuck.first() {
                Some(Failure {
                    role: (*name).to_owned(),
                    cause: Cause::NoStop,
                    detail: format!(
                        "did not stop within {:.1} s of the {} command",
                        self.stop_wait().as_secs_f64(),
                        if cmd == ControlCommand::Stop {
                            "stop"
                        } else {
                            "safe-state"
                        }
                    ),
                    exit: None,
                    detected_ns: monotonic_ns(),
                    detected_t_s: None,
                    last_progress_t_s: None,
                })
            } else {
                exits
                    .iter()
                    .find(|(_, e)| *e != Exit::Code(0))
                    .map(|(name, e)| Failure {
                        role: (*name).to_owned(),
                        cause: Cause::of_exit(*e),
                        detail: format!(
                            "{} while stopping",
                            describe_exit(
                                *e,
                                stats.get(*name).and_then(|s| EndReason::from_wire(s.end))
                            )
                        ),
                        exit: Some(*e),
                        detected_ns: started,
                        detected_t_s: None,
                        last_progress_t_s: None,
                    })
            };
            if let Some(f) = failure {
                result.ending = Ending::Failed(f);
            }
        }
        result.stats = stats;
    }
}
