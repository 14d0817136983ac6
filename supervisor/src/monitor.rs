//! The supervisor's watch over a running stack, one poll every `supervision.poll-ms`: role
//! exits, progress on every output service, liveness (`liveness.rs`), the injected faults it
//! performs itself (kill, stop), the control heartbeat, signals and the wall-clock limit.
//! The first failure ends the watch.

use crate::child::Exit;
use crate::ending::{describe_exit, Cause, Ending, Failure, FaultRecord, Supervision};
use crate::liveness::{Bounds, Liveness};
use crate::outputs::{Service, View};
use crate::procfs::{self, CpuActivity, ProcState};
use crate::signals;
use crate::stack::{Ports, Role, StackRun};
use fjstack_contract::fault::{FaultKind, FaultSpec};
use fjstack_contract::messages::{ControlCommand, EndReason, RoleId, RoleStats};
use fjstack_runtime::periodic::sleep_until;
use fjstack_runtime::process::ClockKind;
use fjstack_runtime::{monotonic_ns, Schedule};
use std::collections::BTreeMap;
use std::time::Instant;

/// How often an external role's iceoryx2 node is checked while it publishes.
const NODE_CHECK_NS: u64 = 200_000_000;
/// How often the roles' resident set sizes are read.
const RSS_CHECK_NS: u64 = 1_000_000_000;

/// A fault the supervisor performs, or records for a role that performs it.
struct Planned {
    role: usize,
    spec: FaultSpec,
    injected_ns: Option<u64>,
    injected_t_s: Option<f64>,
    /// When to send SIGCONT (a `stop` with a duration).
    cont_at_ns: Option<u64>,
}

/// The watch over one run.
pub struct Monitor<'a> {
    run: &'a StackRun<'a>,
    epoch_ns: u64,
    poll_ns: u64,
    schedule: Schedule,
    /// Real time: per role. Lockstep: one entry, the stack's progress in wall time.
    live: Liveness,
    cpu: CpuActivity,
    planned: Vec<Planned>,
    next_heartbeat: u64,
    next_node_check: u64,
    scheduling: String,
    /// Trajectory time of each role's last progress (s).
    last_progress_t: Vec<f64>,
    /// Each role's RSS (kB): the first reading of the run and the newest.
    rss_kb: Vec<Option<(u64, u64)>>,
    next_rss: u64,
    begun: Instant,
}

impl<'a> Monitor<'a> {
    /// A watch over `run` with trajectory time zero at `epoch_ns`.
    pub fn new(run: &'a StackRun<'a>, epoch_ns: u64) -> Self {
        let sv = &run.config.supervision;
        let poll_ns = (sv.poll_ms * 1e6) as u64;
        let (hang_ms, n) = match run.clock {
            ClockKind::Realtime => (sv.hang_ms, run.roles.len()),
            ClockKind::Lockstep => (sv.lockstep_stall_ms, 1),
        };
        let planned = run
            .roles
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                r.faults.iter().map(move |f| Planned {
                    role: i,
                    spec: *f,
                    injected_ns: None,
                    injected_t_s: None,
                    cont_at_ns: None,
                })
            })
            .collect();
        Self {
            run,
            epoch_ns,
            poll_ns,
            schedule: Schedule::new(&run.config.rates, run.controller),
            live: Liveness::new(Bounds::new((hang_ms * 1e6) as u64, poll_ns), n, epoch_ns),
            cpu: CpuActivity::new(),
            planned,
            next_heartbeat: 0,
            next_node_check: 0,
            scheduling: "default policy".into(),
            last_progress_t: vec![0.0; run.roles.len()],
            rss_kb: vec![None; run.roles.len()],
            next_rss: epoch_ns,
            begun: Instant::now(),
        }
    }

    /// The service whose samples are role `r`'s progress.
    fn output_of(&self, role: RoleId) -> Service {
        match role {
            RoleId::Plant | RoleId::Supervisor => Service::Sensors,
            RoleId::Position => Service::TorqueSetpoint,
            RoleId::Torque if self.run.controller.uses_current_loop() => Service::CurrentSetpoint,
            RoleId::Torque | RoleId::Current => Service::SwitchCommand,
        }
    }

    /// Trajectory time now (s): wall time since the epoch, or in lockstep the newest sensor
    /// sample's time.
    fn traj_s(&self, now: u64, ports: &Ports) -> f64 {
        match self.run.clock {
            ClockKind::Realtime => (now as i64 - self.epoch_ns as i64) as f64 * 1e-9,
            ClockKind::Lockstep => ports.outputs.view(Service::Sensors).t_s,
        }
    }

    /// Hands out the epoch and watches until the run ends or a role fails.
    pub fn run(
        &mut self,
        ports: &mut Ports,
        roles: &mut [Role],
        stats: &mut BTreeMap<String, RoleStats>,
    ) -> Ending {
        let duration = self.run.config.sim.duration;
        ports
            .control
            .send(ControlCommand::Run, self.epoch_ns, duration);
        eprintln!(
            "supervisor: stack {} running ({} clock, {:.1} s)",
            self.run.id,
            self.run.clock.name(),
            duration
        );
        if self.run.clock == ClockKind::Realtime {
            self.raise_priority();
        }
        let mut next = monotonic_ns();
        let ending = loop {
            sleep_until(next);
            let now = monotonic_ns();
            next = (next + self.poll_ns).max(now);
            if let Some(e) = self.poll(now, ports, roles, stats) {
                break e;
            }
        };
        // The priority stays raised through the stop that follows (the safe state must not
        // wait behind the roles' real-time priorities); the caller lowers it.
        ending
    }

    fn poll(
        &mut self,
        now: u64,
        ports: &mut Ports,
        roles: &mut [Role],
        stats: &mut BTreeMap<String, RoleStats>,
    ) -> Option<Ending> {
        ports.collect(stats);
        self.note_role_faults(stats);
        if let Some(live) = &self.run.progress {
            let inner = self.run.config.innermost_loop(self.run.controller);
            let count = |role: &str, f: fn(&RoleStats) -> u64| stats.get(role).map_or(0, f);
            live.set(
                self.traj_s(now, ports).min(self.run.config.sim.duration),
                count(inner, |s| s.deadline_misses),
                count("plant", |s| s.watchdog_trips),
            );
        }
        if let Some(signal) = signals::received() {
            return Some(Ending::Interrupted { signal });
        }
        if let Some(e) = self.exits(now, ports, roles, stats) {
            // A role that injected its fault and exited in one go: its statistics came with
            // the exit.
            self.note_role_faults(stats);
            return Some(e);
        }
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + (self.run.config.supervision.heartbeat_ms * 1e6) as u64;
            ports.control.send(
                ControlCommand::Run,
                self.epoch_ns,
                self.run.config.sim.duration,
            );
        }
        let fresh = match ports.outputs.poll() {
            Ok(f) => f,
            Err(e) => {
                return Some(self.failure("supervisor", Cause::Exited, &e.to_string(), now, ports))
            }
        };
        self.perform_faults(now, ports, roles);
        if ports.recorder.as_ref().is_some_and(|r| r.diverged()) {
            // The link error left its limit: the run is over, its figures say diverged.
            return Some(Ending::Completed);
        }
        if now < self.epoch_ns || self.plant_finishing(ports, stats) {
            return None;
        }
        if now >= self.next_rss {
            self.next_rss = now + RSS_CHECK_NS;
            for (i, r) in roles.iter().enumerate() {
                if let Some(kb) = r.pid().and_then(procfs::rss_kb) {
                    let first = self.rss_kb[i].map_or(kb, |(f, _)| f);
                    self.rss_kb[i] = Some((first, kb));
                }
            }
        }
        let judged = match self.run.clock {
            ClockKind::Realtime => self.judge_realtime(now, &fresh, ports, roles),
            ClockKind::Lockstep => self.judge_lockstep(now, &fresh, ports, roles),
        };
        if judged.is_some() {
            return judged;
        }
        if self.begun.elapsed() > self.run.wall_limit {
            return Some(self.failure(
                "supervisor",
                Cause::TimedOut,
                &format!(
                    "the run exceeded its wall-clock limit of {:?}",
                    self.run.wall_limit
                ),
                now,
                ports,
            ));
        }
        None
    }

    /// Whether the plant has reached the end of the run (it then writes its recording and
    /// goes quiet): liveness is judged no further.
    fn plant_finishing(&self, ports: &Ports, stats: &BTreeMap<String, RoleStats>) -> bool {
        let said = stats
            .get("plant")
            .is_some_and(|s| s.end != EndReason::Running as u32);
        let t_end = self.run.config.sim.duration - self.schedule.tick_s();
        said || ports.outputs.view(Service::Sensors).t_s >= t_end - 1e-9
    }

    fn failure(&self, role: &str, cause: Cause, detail: &str, now: u64, ports: &Ports) -> Ending {
        Ending::Failed(Failure {
            role: role.to_owned(),
            cause,
            detail: detail.to_owned(),
            exit: None,
            detected_ns: now,
            detected_t_s: Some(self.traj_s(now, ports)),
            last_progress_t_s: None,
        })
    }

    /// Reaps exited roles and watches external roles' nodes: the plant finishing is the end
    /// of the run, any other exit a failure.
    fn exits(
        &mut self,
        now: u64,
        ports: &mut Ports,
        roles: &mut [Role],
        stats: &mut BTreeMap<String, RoleStats>,
    ) -> Option<Ending> {
        let check_nodes = now >= self.next_node_check;
        if check_nodes {
            self.next_node_check = now + NODE_CHECK_NS;
        }
        for (i, r) in roles.iter_mut().enumerate() {
            let name = r.spec.name;
            let exit = match r.child.as_mut() {
                Some(c) if c.exit.is_none() => match c.poll() {
                    Some(e) => e,
                    None => continue,
                },
                Some(_) => continue,
                None => {
                    let finished = stats.get(name).is_some_and(|s| s.last == 1);
                    if r.spec.role == RoleId::Plant && finished && plant_done(stats.get(name)) {
                        return Some(Ending::Completed);
                    }
                    if r.ext_gone || !check_nodes || ports.stack.node_alive(name).unwrap_or(true) {
                        continue;
                    }
                    r.ext_gone = true;
                    ports.collect(stats);
                    let end = stats.get(name).and_then(|s| EndReason::from_wire(s.end));
                    let detail = match end {
                        Some(EndReason::InjectedExit) => {
                            "its iceoryx2 node is gone (external process, injected exit)"
                        }
                        _ => "its iceoryx2 node is gone (external process)",
                    };
                    let mut f = self.failure(name, Cause::Exited, detail, now, ports);
                    self.note_progress(&mut f, i);
                    return Some(f);
                }
            };
            // Noticed now, not at the start of the poll.
            let now = monotonic_ns();
            // Its final statistics were sent before it exited.
            ports.collect(stats);
            let end = stats.get(name).and_then(|s| EndReason::from_wire(s.end));
            if r.spec.role == RoleId::Plant && exit == Exit::Code(0) && plant_done(stats.get(name))
            {
                return Some(Ending::Completed);
            }
            // The role's last words on stderr are added after the stop: the safe state must
            // not wait for them.
            let detail = describe_exit(exit, end);
            let mut f = Ending::Failed(Failure {
                role: name.to_owned(),
                cause: Cause::of_exit(exit),
                detail,
                exit: Some(exit),
                detected_ns: now,
                detected_t_s: Some(self.traj_s(now, ports)),
                last_progress_t_s: None,
            });
            self.note_progress(&mut f, i);
            return Some(f);
        }
        None
    }

    fn note_progress(&self, e: &mut Ending, r: usize) {
        if let Ending::Failed(f) = e {
            f.last_progress_t_s = Some(self.last_progress_t[r]);
        }
    }

    /// Notes when the roles' own faults took effect: their statistics carry the instant.
    pub fn note_role_faults(&mut self, stats: &BTreeMap<String, RoleStats>) {
        for p in self
            .planned
            .iter_mut()
            .filter(|p| !p.spec.kind.by_supervisor())
        {
            let name = self.run.roles[p.role].name;
            let f = stats.get(name).map_or(0, |s| s.fault_ns);
            if f > 0 && p.injected_ns.is_none() {
                p.injected_ns = Some(f);
                p.injected_t_s = Some(match self.run.clock {
                    ClockKind::Realtime => (f as i64 - self.epoch_ns as i64) as f64 * 1e-9,
                    ClockKind::Lockstep => {
                        let hz = f64::from(self.schedule.base_hz);
                        (p.spec.at_s * hz).ceil() / hz
                    }
                });
            }
        }
    }

    /// Kills or stops the roles whose fault time has come, and continues stopped ones whose
    /// stop has lasted its duration.
    fn perform_faults(&mut self, now: u64, ports: &Ports, roles: &[Role]) {
        let t = self.traj_s(now, ports);
        let started = now >= self.epoch_ns;
        for i in 0..self.planned.len() {
            let (r, spec) = (self.planned[i].role, self.planned[i].spec);
            let role = &roles[r];
            if !spec.kind.by_supervisor() {
                continue;
            }
            let p = &mut self.planned[i];
            if p.injected_ns.is_none() && started && t >= spec.at_s {
                let sig = match spec.kind {
                    FaultKind::Kill => libc::SIGKILL,
                    _ => libc::SIGSTOP,
                };
                // Dated before it is sent: sending may cost this thread the CPU.
                let at = monotonic_ns();
                role.signal(sig);
                p.injected_ns = Some(at);
                p.injected_t_s = Some(match self.run.clock {
                    ClockKind::Realtime => (at as i64 - self.epoch_ns as i64) as f64 * 1e-9,
                    ClockKind::Lockstep => t,
                });
                p.cont_at_ns = spec.for_s.map(|d| at + (d * 1e9) as u64);
            }
            if let Some(c) = p.cont_at_ns {
                if now >= c {
                    role.signal(libc::SIGCONT);
                    p.cont_at_ns = None;
                }
            }
        }
    }

    fn judge_realtime(
        &mut self,
        now: u64,
        fresh: &[bool; 4],
        ports: &Ports,
        roles: &[Role],
    ) -> Option<Ending> {
        for (i, r) in roles.iter().enumerate() {
            let service = self.output_of(r.spec.role);
            if fresh[service as usize] {
                self.live.progress(i, now);
                // When the sample was published, not when this poll saw it.
                let stamp = ports.outputs.view(service).stamp_ns;
                self.last_progress_t[i] = (stamp as i64 - self.epoch_ns as i64) as f64 * 1e-9;
            }
        }
        self.live.poll(now);
        if !self.live.suspects(now) {
            self.live.forget_counters();
            return None;
        }
        // Someone is quiet: where do the suspects run, and did their CPUs run?
        let mut states = vec![None; roles.len()];
        for (i, r) in roles.iter().enumerate() {
            if self.live.silence(i, now) < self.live.bounds().suspect_ns {
                continue;
            }
            if let Some(pid) = r.pid() {
                if let Some(st) = procfs::proc_stat(pid) {
                    self.live.set_cpu(i, Some(st.cpu));
                    states[i] = Some(st.state);
                }
                if let Some(d) = procfs::run_delay_ns(pid) {
                    self.live.run_delay(i, d);
                }
            }
        }
        if self.cpu.read() {
            self.live.cpu_counters(now, &self.cpu.counters);
        }
        for (i, r) in roles.iter().enumerate() {
            let stopped = states[i].is_some_and(ProcState::is_stopped);
            if let Some(silence) = self.live.hung(i, now, stopped) {
                let view = ports.outputs.view(self.output_of(r.spec.role));
                let (cause, detail) =
                    describe_silence(self.output_of(r.spec.role), view, silence, states[i]);
                let mut f = self.failure(r.spec.name, cause, &detail, now, ports);
                self.note_progress(&mut f, i);
                return Some(f);
            }
        }
        None
    }

    /// Lockstep: a loop is hung when its newest valid output is `hang-ms` of simulated time
    /// behind the plant; the stack is stalled when the plant has not advanced for
    /// `lockstep-stall-ms` of wall time, and then the role it waits for is named.
    fn judge_lockstep(
        &mut self,
        now: u64,
        fresh: &[bool; 4],
        ports: &Ports,
        roles: &[Role],
    ) -> Option<Ending> {
        let sensors = *ports.outputs.view(Service::Sensors);
        let t = sensors.t_s;
        for (i, r) in roles.iter().enumerate() {
            let v = ports.outputs.view(self.output_of(r.spec.role));
            if r.spec.role == RoleId::Plant {
                self.last_progress_t[i] = t;
            } else if v.valid > 0 {
                self.last_progress_t[i] = self.schedule.time_of(v.tick);
            }
        }
        if fresh[Service::Sensors as usize] {
            self.live.progress(0, now);
        }
        self.live.poll(now);
        let hang_s = self.run.config.supervision.hang_ms * 1e-3;
        for (i, r) in roles.iter().enumerate() {
            if r.spec.role == RoleId::Plant {
                continue;
            }
            let behind = t - self.last_progress_t[i];
            if sensors.valid > 0 && behind >= hang_s {
                let service = self.output_of(r.spec.role);
                let state = r.pid().and_then(procfs::proc_stat).map(|s| s.state);
                let (cause, detail) = describe_silence(
                    service,
                    ports.outputs.view(service),
                    (behind * 1e9) as u64,
                    state,
                );
                let mut f = self.failure(
                    r.spec.name,
                    cause,
                    &format!("{detail} (simulated time)"),
                    now,
                    ports,
                );
                self.note_progress(&mut f, i);
                return Some(f);
            }
        }
        let silence = self.live.hung(0, now, false)?;
        // Simulated time stands still: the plant waits for a role due at tick k that has
        // not published for k, or the plant itself is stuck.
        let k = sensors.tick;
        let waiting_for = roles.iter().position(|r| {
            let due = match r.spec.role {
                RoleId::Position => Schedule::due(k, self.schedule.position),
                RoleId::Torque => Schedule::due(k, self.schedule.torque),
                RoleId::Current => true,
                _ => false,
            };
            let v = ports.outputs.view(self.output_of(r.spec.role));
            due && (v.valid == 0 || v.tick < k)
        });
        let i = waiting_for.unwrap_or_else(|| {
            roles
                .iter()
                .position(|r| r.spec.role == RoleId::Plant)
                .unwrap_or(0)
        });
        let r = &roles[i];
        let service = self.output_of(r.spec.role);
        let state = r.pid().and_then(procfs::proc_stat).map(|s| s.state);
        let what = if waiting_for.is_some() {
            format!("did not publish its {} for tick {k}", service.name())
        } else {
            format!("did not advance past tick {k}")
        };
        let how = state.map_or(String::new(), |s| format!(" (process {})", s.describe()));
        let mut f = self.failure(
            r.spec.name,
            Cause::Hung,
            &format!(
                "{what}: the stack stood still for {:.0} ms{how}",
                silence as f64 * 1e-6
            ),
            now,
            ports,
        );
        self.note_progress(&mut f, i);
        Some(f)
    }

    fn raise_priority(&mut self) {
        let sv = &self.run.config.supervision;
        let mut notes = Vec::new();
        if sv.cpu >= 0
            && !core_affinity::set_for_current(core_affinity::CoreId {
                id: sv.cpu as usize,
            })
        {
            notes.push(format!("cannot pin to CPU {}", sv.cpu));
        }
        if sv.priority > 0 {
            let p = thread_priority::ThreadPriority::Crossplatform(
                sv.priority.min(99).try_into().expect("0-99"),
            );
            let fifo = thread_priority::ThreadSchedulePolicy::Realtime(
                thread_priority::RealtimeThreadSchedulePolicy::Fifo,
            );
            match thread_priority::set_thread_priority_and_policy(
                thread_priority::thread_native_id(),
                p,
                fifo,
            ) {
                Ok(()) => self.scheduling = format!("SCHED_FIFO {}", sv.priority),
                Err(e) => notes.push(format!("SCHED_FIFO {} refused ({e:?})", sv.priority)),
            }
        }
        if !notes.is_empty() {
            eprintln!(
                "supervisor: monitor going on without: {}; a role spinning at a real-time priority could starve it",
                notes.join(", ")
            );
            self.scheduling = format!("{} ({})", self.scheduling, notes.join(", "));
        }
    }

    /// The records of the faults.
    pub fn fault_records(&self) -> Vec<FaultRecord> {
        self.planned
            .iter()
            .map(|p| FaultRecord {
                role: self.run.roles[p.role].name.to_owned(),
                spec: p.spec,
                injected_ns: p.injected_ns,
                injected_t_s: p.injected_t_s,
            })
            .collect()
    }

    /// How closely the roles were watched.
    pub fn supervision(&self) -> Supervision {
        let ms = |ns: u64| ns as f64 * 1e-6;
        let silence_ms = match self.run.clock {
            ClockKind::Realtime => self
                .run
                .roles
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let f = self.live.figures(i);
                    (
                        r.name.to_owned(),
                        ms(f.max_silence_ns),
                        ms(f.max_credited_ns),
                        ms(f.max_starved_ns),
                    )
                })
                .collect(),
            ClockKind::Lockstep => {
                let f = self.live.figures(0);
                vec![(
                    "stack".to_owned(),
                    ms(f.max_silence_ns),
                    ms(f.max_credited_ns),
                    0.0,
                )]
            }
        };
        let rss_kb = self
            .run
            .roles
            .iter()
            .zip(&self.rss_kb)
            .filter_map(|(r, v)| v.map(|(a, b)| (r.name.to_owned(), a, b)))
            .collect();
        Supervision {
            silence_ms,
            rss_kb,
            pauses: self.live.pauses,
            max_pause_ms: ms(self.live.max_pause_ns),
            scheduling: self.scheduling.clone(),
        }
    }
}

/// Whether the plant's final statistics say it ran its whole duration (or diverged).
fn plant_done(s: Option<&RoleStats>) -> bool {
    s.and_then(|s| EndReason::from_wire(s.end))
        .is_some_and(|e| matches!(e, EndReason::Finished | EndReason::Diverged))
}

/// What a silent role stopped doing, and why the supervisor thinks so.
fn describe_silence(
    service: Service,
    view: &View,
    silence_ns: u64,
    state: Option<ProcState>,
) -> (Cause, String) {
    let ms = silence_ns as f64 * 1e-6;
    if view.invalid_since > 0 {
        let why = view.reject.map_or(String::new(), |r| format!(": {r}"));
        return (
            Cause::InvalidOutput,
            format!(
                "published only invalid {} samples for {ms:.0} ms ({} refused{why})",
                service.name(),
                view.invalid_since
            ),
        );
    }
    let how = state.map_or_else(
        || "process state unknown".to_owned(),
        |s| format!("process {}", s.describe()),
    );
    (
        Cause::Hung,
        format!("no new {} sample for {ms:.0} ms ({how})", service.name()),
    )
}

/// Returns the calling thread to the default scheduling policy.
pub fn lower_priority() {
    let _ = thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        thread_priority::ThreadPriority::Crossplatform(0u8.try_into().expect("0")),
        thread_priority::ThreadSchedulePolicy::Normal(
            thread_priority::NormalThreadSchedulePolicy::Other,
        ),
    );
}
