//! Deciding that a role has stopped making progress, without blaming it for a pause that was
//! not its own (pure: the caller supplies times and counters).
//!
//! A role makes progress when a new valid sample appears on its output service. Its silence
//! counts against it only where there is evidence that it could have run: its CPU was seen
//! running (the CPU's activity counters, see `procfs.rs`, changed at two readings no more than
//! `fine_gap` apart) and, for that, the supervisor was awake to read them (a supervisor that
//! was itself paused reads sparsely, so its pause earns no credit). A host stall of the role's
//! vCPU freezes its counters and earns no credit either. A stopped process (SIGSTOP) needs no
//! evidence: nothing the host does explains it.

/// The bounds of the judgement (ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bounds {
    /// Silence after which a role is hung.
    pub hang_ns: u64,
    /// Silence after which the caller starts reading CPU counters for the role.
    pub suspect_ns: u64,
    /// Longest interval between two counter changes that still counts as "the CPU ran".
    pub fine_gap_ns: u64,
}

impl Bounds {
    /// Bounds for a hang bound of `hang_ns` with the monitor polling every `poll_ns`.
    pub fn new(hang_ns: u64, poll_ns: u64) -> Self {
        Self {
            hang_ns,
            suspect_ns: (2 * poll_ns).min(hang_ns / 2),
            // /proc/stat moves in 10-ms steps on an idle CPU: two such steps read by polls
            // a few ms late are still "running".
            fine_gap_ns: 16_000_000u64.max(3 * poll_ns),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Track {
    /// Last progress (ns).
    since: u64,
    /// Silence since `since` backed by evidence that the role could have run (ns).
    credited: u64,
    /// CPU the role runs on, if known.
    cpu: Option<usize>,
    /// Largest silence seen at a poll (ns).
    max_silence: u64,
    /// Largest credited silence seen at a poll (ns).
    max_credited: u64,
    /// The role's runqueue wait at the previous reading (ns).
    run_delay: Option<u64>,
    /// Runqueue wait since `since`, not held against it (ns).
    starved: u64,
    /// Largest runqueue wait within one silence (ns).
    max_starved: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct CpuTrack {
    value: u64,
    changed: Option<u64>,
}

/// Per-role silence figures of a run (ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SilenceFigures {
    /// Longest silence seen, host stalls included.
    pub max_silence_ns: u64,
    /// Longest silence that counted against the role.
    pub max_credited_ns: u64,
    /// Longest runqueue wait within one silence (starved by another task on its CPU).
    pub max_starved_ns: u64,
}

/// The liveness judgement of a run's roles.
#[derive(Debug, Clone)]
pub struct Liveness {
    bounds: Bounds,
    roles: Vec<Track>,
    cpus: Vec<CpuTrack>,
    last_poll: Option<u64>,
    /// Monitor polls that came more than `fine_gap` after the previous one.
    pub pauses: u64,
    /// Longest gap between two polls (ns).
    pub max_pause_ns: u64,
}

impl Liveness {
    /// `n` roles, all considered to have made progress at `start_ns`.
    pub fn new(bounds: Bounds, n: usize, start_ns: u64) -> Self {
        let t = Track {
            since: start_ns,
            credited: 0,
            cpu: None,
            max_silence: 0,
            max_credited: 0,
            run_delay: None,
            starved: 0,
            max_starved: 0,
        };
        Self {
            bounds,
            roles: vec![t; n],
            cpus: Vec::new(),
            last_poll: None,
            pauses: 0,
            max_pause_ns: 0,
        }
    }

    /// The bounds.
    pub fn bounds(&self) -> Bounds {
        self.bounds
    }

    /// Tells on which CPU role `r` runs (None: unknown, the supervisor's own awakeness is the
    /// only evidence).
    pub fn set_cpu(&mut self, r: usize, cpu: Option<usize>) {
        self.roles[r].cpu = cpu;
    }

    /// Role `r` made progress at `now`.
    pub fn progress(&mut self, r: usize, now: u64) {
        let t = &mut self.roles[r];
        t.since = t.since.max(now);
        t.credited = 0;
        t.starved = 0;
        t.run_delay = None;
    }

    /// The kernel's count of the time role `r` spent runnable but not running (its
    /// runqueue wait, ns). What grew since the previous reading is time the role was
    /// starved by another task on its CPU: its silence then is not its own.
    pub fn run_delay(&mut self, r: usize, total_ns: u64) {
        let t = &mut self.roles[r];
        if let Some(prev) = t.run_delay {
            t.starved += total_ns.saturating_sub(prev);
            t.max_starved = t.max_starved.max(t.starved);
        }
        t.run_delay = Some(total_ns);
    }

    /// Silence of role `r` at `now` (ns).
    pub fn silence(&self, r: usize, now: u64) -> u64 {
        now.saturating_sub(self.roles[r].since)
    }

    /// Whether some role is silent long enough that the caller should read the CPU counters.
    pub fn suspects(&self, now: u64) -> bool {
        (0..self.roles.len()).any(|r| self.silence(r, now) >= self.bounds.suspect_ns)
    }

    /// A monitor poll at `now`: roles without a known CPU earn the interval since the last
    /// poll if it was short (the supervisor was awake).
    pub fn poll(&mut self, now: u64) {
        if let Some(last) = self.last_poll {
            let dt = now.saturating_sub(last);
            self.max_pause_ns = self.max_pause_ns.max(dt);
            if dt > self.bounds.fine_gap_ns {
                self.pauses += 1;
            } else {
                for t in self.roles.iter_mut().filter(|t| t.cpu.is_none()) {
                    t.credited += now.saturating_sub(last.max(t.since));
                }
            }
        }
        self.last_poll = Some(now);
        for t in &mut self.roles {
            let silence = now.saturating_sub(t.since);
            t.max_silence = t.max_silence.max(silence);
            t.max_credited = t.max_credited.max(t.credited.saturating_sub(t.starved));
        }
    }

    /// CPU activity counters read at `now` (indexed by CPU): a counter that changed within
    /// `fine_gap` of its previous change credits the interval between to the roles on it.
    pub fn cpu_counters(&mut self, now: u64, counters: &[u64]) {
        if self.cpus.len() < counters.len() {
            self.cpus.resize(counters.len(), CpuTrack::default());
        }
        for (c, &v) in counters.iter().enumerate() {
            let track = &mut self.cpus[c];
            if track.changed.is_some() && track.value == v {
                continue;
            }
            if let Some(prev) = track.changed {
                if now.saturating_sub(prev) <= self.bounds.fine_gap_ns {
                    for t in self.roles.iter_mut().filter(|t| t.cpu == Some(c)) {
                        t.credited += now.saturating_sub(prev.max(t.since));
                    }
                }
            }
            *track = CpuTrack {
                value: v,
                changed: Some(now),
            };
        }
    }

    /// Forgets the counters (the caller stopped reading them): the next reading starts afresh
    /// and earns nothing by itself.
    pub fn forget_counters(&mut self) {
        self.cpus.clear();
    }

    /// Whether role `r` is hung at `now`: silent for the bound, and either stopped or shown
    /// able to run for all of it but the time before the counters were read. Returns its
    /// silence (ns).
    pub fn hung(&self, r: usize, now: u64, stopped: bool) -> Option<u64> {
        let silence = self.silence(r, now);
        if silence < self.bounds.hang_ns {
            return None;
        }
        let needed = self.bounds.hang_ns.saturating_sub(self.bounds.suspect_ns);
        let t = &self.roles[r];
        (stopped || t.credited.saturating_sub(t.starved) >= needed).then_some(silence)
    }

    /// The silence figures of role `r`.
    pub fn figures(&self, r: usize) -> SilenceFigures {
        SilenceFigures {
            max_silence_ns: self.roles[r].max_silence,
            max_credited_ns: self.roles[r].max_credited,
            max_starved_ns: self.roles[r].max_starved,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// One role on CPU 0, hang bound 30 ms, polls every 5 ms.
    fn watch() -> Liveness {
        let mut w = Liveness::new(Bounds::new(30 * MS, 5 * MS), 1, 0);
        w.set_cpu(0, Some(0));
        w
    }

    /// Polls from `from` to `to` every 5 ms; CPU 0's counter moves every `step` ms (0: never)
    /// and the role publishes while `publishing(t)`. Returns the first poll at which it is
    /// hung.
    fn run(
        w: &mut Liveness,
        from: u64,
        to: u64,
        step: u64,
        publishing: impl Fn(u64) -> bool,
        stopped: bool,
    ) -> Option<u64> {
        let mut t = from;
        while t <= to {
            if publishing(t) {
                w.progress(0, t);
            }
            w.poll(t);
            if w.suspects(t) {
                let v = if step == 0 { 7 } else { t / (step * MS) };
                w.cpu_counters(t, &[v]);
            } else {
                w.forget_counters();
            }
            if w.hung(0, t, stopped).is_some() {
                return Some(t);
            }
            t += 5 * MS;
        }
        None
    }

    #[test]
    fn a_silent_role_on_a_running_cpu_is_hung_after_the_bound() {
        let mut w = watch();
        let at = run(&mut w, 0, 500 * MS, 4, |t| t < 100 * MS, false).unwrap();
        assert!((125 * MS..=150 * MS).contains(&at), "{at}");
    }

    #[test]
    fn an_idle_cpu_in_10_ms_steps_still_counts() {
        let mut w = watch();
        let at = run(&mut w, 0, 500 * MS, 10, |t| t < 100 * MS, false).unwrap();
        assert!((125 * MS..=160 * MS).contains(&at), "{at}");
    }

    #[test]
    fn a_stall_of_the_roles_cpu_is_not_its_fault() {
        let mut w = watch();
        // Silent from 100 to 190 ms while its CPU's counters are frozen (a host stall), then
        // it publishes again.
        let frozen = |t: u64| (100 * MS..190 * MS).contains(&t);
        let mut t = 0;
        while t <= 400 * MS {
            if !frozen(t) {
                w.progress(0, t);
            }
            w.poll(t);
            let v = if frozen(t) { 25 } else { t / (4 * MS) };
            w.cpu_counters(t, &[v]);
            assert!(w.hung(0, t, false).is_none(), "blamed at {t}");
            t += 5 * MS;
        }
        let f = w.figures(0);
        assert!(
            f.max_silence_ns >= 85 * MS && f.max_credited_ns < 30 * MS,
            "{f:?}"
        );
    }

    #[test]
    fn a_pause_of_the_supervisor_is_not_the_roles_fault() {
        let mut w = watch();
        w.progress(0, 0);
        w.poll(0);
        w.cpu_counters(0, &[1]);
        // The supervisor sleeps 80 ms; the role published meanwhile but the supervisor could
        // not see it before this poll, where its sample is 80 ms old.
        w.poll(80 * MS);
        w.cpu_counters(80 * MS, &[2]);
        assert!(w.hung(0, 80 * MS, false).is_none());
        assert_eq!(w.pauses, 1);
        w.progress(0, 80 * MS);
        assert!(run(&mut w, 85 * MS, 300 * MS, 4, |_| true, false).is_none());
    }

    #[test]
    fn a_role_starved_by_another_task_is_not_hung() {
        let mut w = watch();
        let mut t = 0;
        while t <= 400 * MS {
            if t < 100 * MS {
                w.progress(0, t);
            }
            w.poll(t);
            w.cpu_counters(t, &[t / (4 * MS)]);
            // Runnable all along from 100 ms on: the runqueue wait grows with the time.
            w.run_delay(0, t.saturating_sub(100 * MS));
            assert!(w.hung(0, t, false).is_none(), "blamed at {t}");
            t += 5 * MS;
        }
        assert!(w.figures(0).max_starved_ns >= 290 * MS);
    }

    #[test]
    fn a_stopped_role_needs_no_evidence() {
        let mut w = watch();
        let at = run(&mut w, 0, 500 * MS, 0, |t| t < 100 * MS, true).unwrap();
        assert!((125 * MS..=135 * MS).contains(&at), "{at}");
        // Not stopped, CPU frozen for good: never blamed.
        let mut w = watch();
        assert!(run(&mut w, 0, 500 * MS, 0, |t| t < 100 * MS, false).is_none());
    }

    #[test]
    fn without_a_cpu_the_supervisors_own_polls_are_the_evidence() {
        let mut w = Liveness::new(Bounds::new(30 * MS, 5 * MS), 1, 0);
        let at = run(&mut w, 0, 500 * MS, 0, |t| t < 100 * MS, false).unwrap();
        assert!((125 * MS..=140 * MS).contains(&at), "{at}");
    }
}
