//! Process management of one stack run: spawn the roles next to our own executable, hand out
//! the epoch, watch children and statistics, stop them (control stop, then SIGTERM, then
//! SIGKILL), and remove the stack's iceoryx2 files.

use fjstack_contract::messages::{
    services, Control, ControlCommand, Header, RoleId, RoleStats, SampleRef,
};
use fjstack_runtime::monotonic_ns;
use fjstack_runtime::ports::{self, Pub, Stack, Sub};
use fjstack_runtime::process::ClockKind;
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Set by SIGINT / SIGTERM.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Routes SIGINT and SIGTERM to a flag the monitor loop polls.
pub fn catch_interrupts() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// Whether the user asked us to stop.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// How a role's process comes to be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Launch {
    /// The built-in binary next to the supervisor's own executable.
    Builtin,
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
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// The plant ran the whole duration (or its run diverged) and exited cleanly.
    Completed,
    /// The user interrupted the run.
    Interrupted,
    /// A role died or failed; the plant was put in its safe state.
    RoleFailed {
        /// Which role.
        role: String,
        /// Seconds after the start.
        after_s: f64,
        /// Its exit status.
        status: String,
    },
    /// A role did not become ready in time.
    NotReady(String),
    /// The run took longer than its wall-clock limit.
    TimedOut,
}

/// What a finished run left.
#[derive(Debug)]
pub struct RunResult {
    /// How it ended.
    pub ending: Ending,
    /// The last statistics sample of each role.
    pub stats: BTreeMap<String, RoleStats>,
    /// iceoryx2 files of the stack still present after cleanup (should be none).
    pub leftover_files: Vec<PathBuf>,
}

struct Running {
    spec: RoleSpec,
    /// None for an external role.
    child: Option<Child>,
    exited: Option<ExitStatus>,
}

/// Everything needed to run one stack.
pub struct StackRun<'a> {
    /// Stack id.
    pub id: &'a str,
    /// Clock.
    pub clock: ClockKind,
    /// Roles to spawn.
    pub roles: Vec<RoleSpec>,
    /// Arguments every role gets (config, controller, clock, stack id).
    pub common_args: Vec<String>,
    /// The case's output directory (the plant's telemetry, every role's .hlog).
    pub plant_out: &'a Path,
    /// Trajectory duration (s).
    pub duration_s: f64,
    /// Give up after this much wall time.
    pub wall_limit: Duration,
    /// How long external roles may take to attach.
    pub attach_timeout: Duration,
}

/// How long a spawned role may take to open its ports.
const READY_TIMEOUT: Duration = Duration::from_secs(30);
/// How often the liveness of external roles' nodes is checked.
const NODE_CHECK: Duration = Duration::from_millis(100);

fn exe_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

impl StackRun<'_> {
    /// Runs the stack to its end; never leaves a child or an iceoryx2 file behind.
    pub fn run(&self) -> anyhow::Result<RunResult> {
        ports::remove_stack_files(self.id);
        let stack = Stack::join(self.id, "supervisor")?;
        let control = stack.publisher::<Control>(services::CONTROL)?;
        let subs: Vec<(String, Sub<RoleStats>)> = self
            .roles
            .iter()
            .map(|r| {
                Ok((
                    r.name.to_owned(),
                    stack.subscriber::<RoleStats>(&format!("{}/{}", services::STATS, r.name))?,
                ))
            })
            .collect::<anyhow::Result<_>>()?;
        let mut running = Vec::new();
        let mut result = RunResult {
            ending: Ending::Completed,
            stats: BTreeMap::new(),
            leftover_files: Vec::new(),
        };
        let spawned = self.spawn_all(&mut running);
        if let Err(e) = spawned {
            stop_all(&stack, &control, &mut running, ControlCommand::Stop);
            drop(subs);
            drop(stack);
            ports::remove_stack_files(self.id);
            return Err(e);
        }
        result.ending = self.supervise(&stack, &control, &subs, &mut running, &mut result.stats);
        let cmd = if matches!(result.ending, Ending::RoleFailed { .. }) {
            ControlCommand::SafeState
        } else {
            ControlCommand::Stop
        };
        stop_all(&stack, &control, &mut running, cmd);
        for (name, s) in &subs {
            let _ = ports::drain(s, |v| {
                result.stats.insert(name.clone(), *v);
            });
        }
        // Every child is reaped: whatever a killed role left is stale now.
        let _ = stack.node().try_cleanup_dead_nodes();
        // An external role that ignored the stop still uses the stack's files: leave them.
        let still_attached = running
            .iter()
            .any(|r| r.child.is_none() && r.exited.is_none());
        drop(subs);
        drop(control);
        drop(stack);
        if !still_attached {
            ports::remove_stack_files(self.id);
        }
        result.leftover_files = ports::stack_files(self.id);
        Ok(result)
    }

    fn role_args(&self) -> Vec<String> {
        let mut args = self.common_args.clone();
        args.push("--out".into());
        args.push(self.plant_out.display().to_string());
        args
    }

    fn spawn_all(&self, running: &mut Vec<Running>) -> anyhow::Result<()> {
        let dir = exe_dir();
        let args = self.role_args();
        for spec in &self.roles {
            let argv = match &spec.launch {
                Launch::Builtin => vec![dir.join(spec.name).display().to_string()],
                Launch::Command(c) => c.clone(),
                Launch::External => {
                    self.announce_external(spec, &dir, &args)?;
                    running.push(Running {
                        spec: spec.clone(),
                        child: None,
                        exited: None,
                    });
                    continue;
                }
            };
            let mut cmd = Command::new(&argv[0]);
            cmd.args(&argv[1..]).args(&args).stdin(Stdio::null());
            // Own process group: a Ctrl-C in the terminal reaches the supervisor only, which
            // then stops the roles in order and still collects what they have.
            cmd.process_group(0);
            let child = cmd
                .spawn()
                .map_err(|e| anyhow::anyhow!("cannot start {} ({}): {e}", spec.name, argv[0]))?;
            running.push(Running {
                spec: spec.clone(),
                child: Some(child),
                exited: None,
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

    fn supervise(
        &self,
        stack: &Stack,
        control: &Pub<Control>,
        subs: &[(String, Sub<RoleStats>)],
        running: &mut [Running],
        stats: &mut BTreeMap<String, RoleStats>,
    ) -> Ending {
        let start = Instant::now();
        let collect = |stats: &mut BTreeMap<String, RoleStats>| {
            for (name, s) in subs {
                let _ = ports::drain(s, |v| {
                    stats.insert(name.clone(), *v);
                });
            }
        };
        // Every role announces itself with a statistics sample once its ports are up.
        while stats.len() < subs.len() {
            collect(stats);
            if let Some(e) = check_children(running, start) {
                return e;
            }
            if interrupted() {
                return Ending::Interrupted;
            }
            // A spawned role has READY_TIMEOUT to open its ports, an external one the
            // attach timeout.
            let late: Vec<_> = running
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
                return Ending::NotReady(late.join(", "));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        // One epoch for everyone, far enough ahead for all roles to see the command.
        let epoch_ns = monotonic_ns() + 100_000_000;
        send(control, ControlCommand::Run, epoch_ns, self.duration_s);
        let begun = Instant::now();
        let mut node_checked = Instant::now();
        loop {
            collect(stats);
            if let Some(e) = check_children(running, begun) {
                return e;
            }
            if node_checked.elapsed() >= NODE_CHECK {
                node_checked = Instant::now();
                // A role publishes its final statistics before its node goes: take them first.
                collect(stats);
                if let Some(e) = check_external(stack, running, stats, begun) {
                    return e;
                }
            }
            if running
                .iter()
                .any(|r| r.spec.role == RoleId::Plant && r.exited.is_some())
            {
                return Ending::Completed;
            }
            if interrupted() {
                return Ending::Interrupted;
            }
            if begun.elapsed() > self.wall_limit {
                return Ending::TimedOut;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn send(control: &Pub<Control>, cmd: ControlCommand, epoch_ns: u64, duration_s: f64) {
    let c = Control {
        header: Header::new(
            RoleId::Supervisor,
            1,
            0,
            SampleRef::default(),
            SampleRef::default(),
        ),
        command: cmd as u32,
        _pad: 0,
        epoch_ns,
        duration_s,
    };
    let _ = ports::publish(control, c);
}

/// An external role whose node is gone failed, unless it is the plant and its final
/// statistics arrived: then the run completed (an external process cannot be reaped by us).
fn check_external(
    stack: &Stack,
    running: &mut [Running],
    stats: &BTreeMap<String, RoleStats>,
    start: Instant,
) -> Option<Ending> {
    for r in running
        .iter_mut()
        .filter(|r| r.child.is_none() && r.exited.is_none())
    {
        if !stack.node_alive(r.spec.name).unwrap_or(true) {
            r.exited = Some(ExitStatus::default());
            let finished = stats.get(r.spec.name).is_some_and(|s| s.last == 1);
            return Some(if r.spec.role == RoleId::Plant && finished {
                Ending::Completed
            } else {
                Ending::RoleFailed {
                    role: r.spec.name.to_owned(),
                    after_s: start.elapsed().as_secs_f64(),
                    status: "its iceoryx2 node is gone (external process)".into(),
                }
            });
        }
    }
    None
}

/// Reaps exited children; a role other than the plant exiting, or the plant failing, is a
/// role failure.
fn check_children(running: &mut [Running], start: Instant) -> Option<Ending> {
    for r in running.iter_mut() {
        let Some(child) = r.child.as_mut() else {
            continue;
        };
        if r.exited.is_none() {
            if let Ok(Some(status)) = child.try_wait() {
                r.exited = Some(status);
                let clean = status.success() && r.spec.role == RoleId::Plant;
                if !clean {
                    return Some(Ending::RoleFailed {
                        role: r.spec.name.to_owned(),
                        after_s: start.elapsed().as_secs_f64(),
                        status: status.to_string(),
                    });
                }
            }
        }
    }
    None
}

/// Stop escalation: control command, then SIGTERM, then SIGKILL; every child is reaped. An
/// external role gets the control command and is waited for (its node leaving), not killed.
fn stop_all(stack: &Stack, control: &Pub<Control>, running: &mut [Running], cmd: ControlCommand) {
    send(control, cmd, 0, 0.0);
    let wait = |running: &mut [Running], limit: Duration| {
        let t = Instant::now();
        while t.elapsed() < limit {
            let mut all = true;
            for r in running.iter_mut().filter(|r| r.exited.is_none()) {
                let gone = match r.child.as_mut() {
                    Some(c) => c.try_wait().ok().flatten(),
                    None => {
                        (!stack.node_alive(r.spec.name).unwrap_or(false)).then(ExitStatus::default)
                    }
                };
                match gone {
                    Some(s) => r.exited = Some(s),
                    None => all = false,
                }
            }
            if all {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    };
    if wait(running, Duration::from_secs(3)) {
        return;
    }
    for r in running.iter().filter(|r| r.exited.is_none()) {
        match &r.child {
            // The child leads its own process group: a wrapper command's children go too.
            // SAFETY: kill with the group of our own, unreaped child.
            Some(c) => unsafe {
                libc::kill(-(c.id() as libc::pid_t), libc::SIGTERM);
            },
            None => eprintln!(
                "warning: external {} did not stop; it is not ours to kill",
                r.spec.name
            ),
        }
    }
    if wait(running, Duration::from_secs(2)) {
        return;
    }
    for r in running.iter_mut().filter(|r| r.exited.is_none()) {
        if let Some(c) = r.child.as_mut() {
            // SAFETY: as above.
            unsafe { libc::kill(-(c.id() as libc::pid_t), libc::SIGKILL) };
            let _ = c.kill();
            r.exited = c.wait().ok();
        }
    }
}
