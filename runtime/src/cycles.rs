//! A loop role's cycles on either clock: wake (on the plant's tick event in lockstep, on its
//! own timer in real time), take the newest sensor sample and the upstream outputs, step the
//! law, publish, and between cycles obey control, watch the supervisor's heartbeat and apply
//! the faults the role was told to inject into itself.

use crate::fault::{self, FaultStep};
use crate::ports::{self, PortError, Pub, Sub};
use crate::process::{done_id, ClockKind, RoleError, RoleProcess};
use crate::stats::Timers;
use fjstack_contract::messages::{
    hist, services, ControlCommand, EndReason, SensorSample, Validate, WithHeader,
};
use fjstack_contract::realtime::RoleRealtime;
use iceoryx2::prelude::ZeroCopySend;
use std::fmt::Debug;
use std::time::Duration;

/// The protocol version an injected `garbage` fault writes: no consumer accepts it.
pub const GARBAGE_PROTOCOL: u32 = 0xDEAD;

/// Most periods a law catches up in one cycle. A longer gap (a host stall of milliseconds is
/// hundreds of periods) is not caught up at all: stepping a law hundreds of times on one
/// sample would make the next cycle late too, and a partial catch-up measured worse than none
/// after 30-ms stops of the SME's torque loop (worse-joint RMS 1.1e-2 twice in six runs against
/// at most 5.5e-3); the law steps once and its state skips the gap, as before.
pub const MAX_CATCH_UP: u32 = 8;

/// How far a role's law has stepped in sample time, to tell how many periods a cycle must
/// cover after a late one.
#[derive(Debug, Clone, Copy, Default)]
pub struct LawTime {
    /// Sample time the law's state has reached (s).
    law_t: Option<f64>,
    /// Time of the newest sample it stepped on (s).
    sample_t: Option<f64>,
}

impl LawTime {
    /// Periods of `period_s` to step on the sample of time `t` (s): the periods of sample time
    /// since the law's state if at most [`MAX_CATCH_UP`], else 1. A sample seen again (a plant
    /// that was late) steps the law once, as a zero-order hold, and the next fresh sample does
    /// not step that period again.
    pub fn periods(&mut self, t: f64, period_s: f64) -> u32 {
        let fresh = self.sample_t.is_none_or(|last| t > last);
        let n = match (fresh, self.law_t) {
            (true, Some(law)) => match ((t - law) / period_s).round() {
                n if n >= 1.0 && n <= f64::from(MAX_CATCH_UP) => n as u32,
                _ => 1,
            },
            _ => 1,
        };
        self.law_t = Some(match (fresh, self.law_t) {
            (false, Some(law)) => law + period_s,
            _ => t,
        });
        self.sample_t = Some(t);
        n
    }
}

/// The first input sample a role refused: which service, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    /// The service the sample came from.
    pub service: &'static str,
    /// What was wrong with it.
    pub why: fjstack_contract::messages::Reject,
}

/// What a cycle reads and writes besides the law: latency histograms, refused samples, and
/// the outputs (which an injected fault may silence or corrupt).
pub struct CycleIo<'a> {
    /// Latency histograms.
    pub timers: &'a mut Timers,
    /// Samples refused so far (the role's `rejected_inputs`).
    pub rejected: &'a mut u64,
    /// The first refusal, kept for the end of the run.
    pub first: &'a mut Option<Refusal>,
    /// Periods of this role the law should cover in this cycle: 1, or in real time after a
    /// late cycle the periods of sample time since the law last stepped (if at most
    /// [`MAX_CATCH_UP`]). A law with state steps that many times on the sample, so that its
    /// integrators, filters and observers keep to real time; the last step's output is sent.
    pub periods: u32,
    published: &'a mut u64,
    silence: bool,
    garbage: bool,
}

impl<'a> CycleIo<'a> {
    /// The io of a cycle of `role` under the faults in force.
    pub fn new(
        timers: &'a mut Timers,
        rejected: &'a mut u64,
        first: &'a mut Option<Refusal>,
        published: &'a mut u64,
        faults: FaultStep,
    ) -> Self {
        Self {
            timers,
            rejected,
            first,
            periods: 1,
            published,
            silence: faults.silence,
            garbage: faults.garbage,
        }
    }

    /// Whether `sample` of `service` may be used; a refused one is counted, and the first
    /// is kept to be reported when the role ends (no I/O on the real-time thread).
    pub fn accept(&mut self, service: &'static str, sample: &impl Validate) -> bool {
        match sample.check() {
            Ok(()) => true,
            Err(why) => {
                *self.rejected += 1;
                self.first.get_or_insert(Refusal { service, why });
                false
            }
        }
    }

    /// Numbers `value` as this role's next sample, stamps it with CLOCK_MONOTONIC now and
    /// publishes it, unless an injected fault silences this role (nothing is sent) or makes
    /// it publish garbage (a wrong protocol). The law's own count is replaced: a law that
    /// stepped several periods in one cycle still sends one sample, and the sequence of what
    /// reaches the wire has no gap unless a subscriber lost a sample.
    #[inline]
    pub fn publish<T>(&mut self, p: &Pub<T>, mut value: T) -> Result<(), PortError>
    where
        T: Debug + Copy + ZeroCopySend + WithHeader,
    {
        if self.silence {
            return Ok(());
        }
        *self.published += 1;
        value.header_mut().seq = *self.published;
        if self.garbage {
            value.header_mut().protocol = GARBAGE_PROTOCOL;
        }
        ports::publish_stamped(p, value)
    }
}

impl RoleProcess {
    /// The io of one cycle of this role under the faults in force.
    pub fn cycle_io(&mut self, faults: FaultStep) -> CycleIo<'_> {
        CycleIo::new(
            &mut self.timers,
            &mut self.stats.rejected_inputs,
            &mut self.first_refusal,
            &mut self.published,
            faults,
        )
    }

    /// Checks the injected faults at trajectory time `t_s`: announces one that starts (a
    /// statistics sample carrying its instant), blocks through a hang, and returns what the
    /// cycle must do about the rest.
    pub fn fault_step(&mut self, t_s: f64) -> Result<FaultStep, RoleError> {
        if !self.faults.any() {
            return Ok(FaultStep::default());
        }
        let step = self.faults.at(t_s, crate::clock::monotonic_ns());
        if step.started {
            self.send_stats(false)?;
        }
        if let Some(until) = step.hang_until_ns {
            fault::hang(until);
        }
        Ok(step)
    }

    /// Ends the role because the supervisor is gone: final statistics, then the error.
    fn supervisor_lost(&mut self, e: RoleError) -> RoleError {
        let _ = self.finish(EndReason::SupervisorLost);
        e
    }

    /// Runs the role's cycles until the supervisor says stop: in lockstep, one cycle each time
    /// the plant wakes this role; in real time, one cycle per period on this role's timer.
    /// `cycle` reads the newest sensor sample's inputs, steps the law and publishes through
    /// its [`CycleIo`].
    pub fn run_cycles(
        &mut self,
        name: &str,
        rt_settings: &RoleRealtime,
        period_ns: u64,
        sensors: &Sub<SensorSample>,
        mut cycle: impl FnMut(&SensorSample, &mut CycleIo) -> Result<(), RoleError>,
    ) -> Result<(), RoleError> {
        let end = match self.args.clock {
            ClockKind::Lockstep => self.lockstep_cycles(name, sensors, &mut cycle)?,
            ClockKind::Realtime => {
                self.realtime_cycles(rt_settings, period_ns, sensors, &mut cycle)?
            }
        };
        self.end_hot_path();
        if self.args.clock == ClockKind::Realtime {
            self.write_hlog(
                name,
                (self.stats.cycles + self.stats.skipped) as f64 * period_ns as f64 * 1e-9,
            )?;
        }
        self.finish(end)
    }

    fn lockstep_cycles(
        &mut self,
        name: &str,
        sensors: &Sub<SensorSample>,
        cycle: &mut impl FnMut(&SensorSample, &mut CycleIo) -> Result<(), RoleError>,
    ) -> Result<EndReason, RoleError> {
        let tick = self.stack.listener(&format!("{}/{name}", services::TICK))?;
        let done = self.stack.notifier(services::DONE)?;
        if self.wait_for_run()?.is_none() {
            return Ok(EndReason::Finished);
        }
        loop {
            let woken = ports::wait_events(&tick, Duration::from_millis(20))?;
            self.hot_path_active(woken != 0);
            if woken != 0 {
                if let Some(s) = ports::latest(sensors)? {
                    // In simulated time a cycle belongs to this tick's sample: there is no
                    // older one to hold.
                    if let Err(why) = s.check() {
                        return Err(RoleError::Refused(format!(
                            "the sensor sample of tick {}: {why}",
                            s.header.tick
                        )));
                    }
                    let faults = self.fault_step(s.t)?;
                    if faults.exit {
                        return Ok(EndReason::InjectedExit);
                    }
                    let mut io = self.cycle_io(faults);
                    cycle(&s, &mut io)?;
                    self.stats.cycles += 1;
                    self.hot_path_cycle();
                }
                ports::notify(&done, done_id(self.role))?;
            }
            if let Some(c) = self.told_to_stop()? {
                // Before the ports drop (iceoryx2 allocates while it takes them down).
                self.end_hot_path();
                return Ok(end_of(c));
            }
            if let Err(e) = self.check_supervisor(crate::clock::monotonic_ns()) {
                return Err(self.supervisor_lost(e));
            }
        }
    }

    fn realtime_cycles(
        &mut self,
        rt_settings: &RoleRealtime,
        period_ns: u64,
        sensors: &Sub<SensorSample>,
        cycle: &mut impl FnMut(&SensorSample, &mut CycleIo) -> Result<(), RoleError>,
    ) -> Result<EndReason, RoleError> {
        self.apply_realtime(rt_settings)?;
        let Some(go) = self.wait_for_run()? else {
            return Ok(EndReason::Finished);
        };
        let phase = (rt_settings.phase_us * 1e3) as u64;
        let margin = (rt_settings.margin_us * 1e3) as u64;
        let mut timer =
            crate::Periodic::new(go.epoch_ns, phase, period_ns, rt_settings.wait, margin);
        let stats_every = (1_000_000_000 / period_ns).max(1);
        let mut held = None;
        let mut law_time = LawTime::default();
        let period_s = period_ns as f64 * 1e-9;
        loop {
            let wake = timer.wait();
            self.stats.skipped += wake.skipped;
            self.timers.wake(wake.deadline_ns, wake.woke_ns);
            let t_s = wake.woke_ns.saturating_sub(go.epoch_ns) as f64 * 1e-9;
            let faults = self.fault_step(t_s)?;
            if faults.exit {
                return Ok(EndReason::InjectedExit);
            }
            // Zero-order hold: the newest sample, or the previous one if none arrived since
            // the last wake; the law steps every period either way, and after a late cycle
            // covers the periods of sample time it missed.
            let mut io = self.cycle_io(faults);
            if let Some(s) = ports::latest(sensors)? {
                let taken = crate::clock::monotonic_ns();
                io.timers
                    .record(hist::HOP_SENSORS, taken.saturating_sub(s.header.stamp_ns));
                if io.accept("sensors", &s) {
                    held = Some(s);
                }
            }
            if let Some(s) = held {
                io.periods = law_time.periods(s.t, period_s);
                cycle(&s, &mut io)?;
                io.timers
                    .record(hist::COMPUTE, crate::clock::monotonic_ns() - wake.woke_ns);
            }
            self.stats.cycles += 1;
            self.hot_path_cycle();
            if let Some(c) = self.told_to_stop()? {
                return Ok(end_of(c));
            }
            if let Err(e) = self.check_supervisor(wake.woke_ns) {
                return Err(self.supervisor_lost(e));
            }
            if self.stats.cycles.is_multiple_of(stats_every) {
                self.send_stats(false)?;
            }
            // Last, so that the cycle's bookkeeping (the statistics sent once a second, a
            // CPU-time syscall and a publish) counts against its deadline too.
            if crate::clock::monotonic_ns() > wake.deadline_ns + period_ns {
                self.stats.deadline_misses += 1;
            }
        }
    }
}

/// How a loop ends on a control command.
fn end_of(c: ControlCommand) -> EndReason {
    match c {
        ControlCommand::SafeState => EndReason::SafeState,
        _ => EndReason::Finished,
    }
}

/// An upstream input of a role. In lockstep it follows the schedule's visibility rule (an
/// output computed at tick j by a producer of period p is used from tick j + p on); in real
/// time it is simply the newest sample received.
pub struct Upstream<T: Copy + Debug + ZeroCopySend + 'static> {
    service: &'static str,
    sub: Sub<T>,
    mailbox: crate::Mailbox<T>,
    period: u64,
    lockstep: bool,
    newest: Option<T>,
}

impl<T> Upstream<T>
where
    T: Copy + Debug + ZeroCopySend + WithHeader + Validate + 'static,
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
    pub fn at(&mut self, k: u64, io: &mut CycleIo) -> Result<Option<T>, RoleError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-3;

    #[test]
    fn a_late_cycle_covers_the_periods_it_missed_and_no_more() {
        let mut l = LawTime::default();
        assert_eq!(l.periods(0.010, T), 1, "the first step");
        assert_eq!(l.periods(0.011, T), 1, "on time");
        // Two deadlines skipped: the next sample is three periods on.
        assert_eq!(l.periods(0.014, T), 3);
        // Jitter of the sample's time rounds away.
        assert_eq!(l.periods(0.01502, T), 1);
        // Up to MAX_CATCH_UP periods are caught up; a longer stall is skipped over.
        assert_eq!(
            l.periods(0.015 + f64::from(MAX_CATCH_UP) * T, T),
            MAX_CATCH_UP
        );
        assert_eq!(l.periods(0.100, T), 1);
        assert_eq!(
            l.periods(0.102, T),
            2,
            "counted from the skipped-over sample"
        );
    }

    #[test]
    fn a_sample_seen_again_steps_once_and_is_not_stepped_twice() {
        let mut l = LawTime::default();
        l.periods(0.010, T);
        // The plant was late: the same sample twice, then the fresh one two periods on.
        assert_eq!(l.periods(0.010, T), 1);
        assert_eq!(
            l.periods(0.012, T),
            1,
            "the held step already covered 0.011"
        );
        // Many held samples run the law ahead; the next fresh sample resynchronises it.
        for _ in 0..20 {
            assert_eq!(l.periods(0.012, T), 1);
        }
        assert_eq!(l.periods(0.013, T), 1);
        assert_eq!(l.periods(0.016, T), 3, "back on the sample's time");
    }
}
