//! What the plant process and the drive process share around their loops: the inverter
//! events they write, the recorder's wake-up, and how a run is concluded. Both own the robot
//! and publish `sensors`; they differ in what drives the motors.

use fjstack_contract::messages::{services, EndReason, RoleId, SensorSample};
use fjstack_runtime::monotonic_ns;
use fjstack_runtime::ports::{self, EventListener, EventNotifier};
use fjstack_runtime::process::{done_id, RoleError, RoleProcess};
use fjstack_runtime::Schedule;
use serde::Serialize;
use std::path::Path;
use std::time::Duration;

/// Watchdog trips whose times are kept (the count goes on beyond).
const TRIP_LOG: usize = 100_000;

/// What happened to the inverters during the run (`<out>/events.json`).
#[derive(Debug, Serialize)]
pub struct Events {
    /// Trajectory times of the inverter watchdog trips (s), the first [`TRIP_LOG`].
    pub watchdog_trip_t_s: Vec<f64>,
    /// Trajectory time at which the plant opened every switch on the supervisor's command.
    pub safe_state_t_s: Option<f64>,
    /// Emulated time the plant dropped after stalls longer than its catch-up bound (s).
    pub lost_s: f64,
    /// Watchdog trips the plant caused itself: the command that ended the trip had been
    /// published before it (the plant was late, the controller was not silent).
    pub own_trips: u64,
}

impl Default for Events {
    fn default() -> Self {
        Self::new()
    }
}

impl Events {
    /// No events yet; room for the trip log is allocated here, not in the loop.
    pub fn new() -> Self {
        Self {
            watchdog_trip_t_s: Vec::with_capacity(TRIP_LOG),
            safe_state_t_s: None,
            lost_s: 0.0,
            own_trips: 0,
        }
    }

    /// Notes a watchdog trip at trajectory time `t_s` (no allocation).
    pub fn trip(&mut self, t_s: f64) {
        if self.watchdog_trip_t_s.len() < TRIP_LOG {
            self.watchdog_trip_t_s.push(t_s);
        }
    }

    /// Writes `events.json` into `out`.
    pub fn write(&self, out: &Path) -> Result<(), RoleError> {
        let io = |what: &Path| {
            let what = what.display().to_string();
            move |e| RoleError::Io(what, e)
        };
        std::fs::create_dir_all(out).map_err(io(out))?;
        let ev = out.join("events.json");
        let json = serde_json::to_string(self).expect("events serialise");
        std::fs::write(&ev, json).map_err(io(&ev))
    }
}

/// Whether a sensor sample is finite: a plant whose integration blew up stops the run
/// (whether the link error has left its limit is the recorder's to judge).
pub fn finite(s: &SensorSample) -> bool {
    s.q.iter()
        .chain(&s.dq)
        .chain(&s.tau)
        .chain(&s.i_q)
        .chain(&s.i_d)
        .all(|v| v.is_finite())
}

/// The supervisor's recorder as the plant sees it: a wake-up, and its `done`.
pub struct RecorderLink {
    /// Wakes the recorder (`tick/recorder`).
    pub wake: EventNotifier,
    /// The roles' and the recorder's `done` (lockstep; the recorder's alone in real time).
    pub done: EventListener,
}

impl RecorderLink {
    /// Opens the recorder's wake-up and the `done` event of `p`'s stack.
    pub fn open(p: &RoleProcess) -> Result<Self, RoleError> {
        Ok(Self {
            wake: p.stack.notifier(services::RECORDER)?,
            done: p.stack.listener(services::DONE)?,
        })
    }

    /// Wakes the recorder with `id`; true if one listens (and will answer on `done`).
    #[inline]
    pub fn wake(&self, id: usize) -> Result<bool, RoleError> {
        Ok(ports::notify_count(&self.wake, id)? > 0)
    }

    /// Wakes the recorder with `id` and, if one listens, waits until it has taken what was
    /// published (at most `timeout`: a recorder that is gone does not hold the plant).
    pub fn sync(&self, p: &RoleProcess, id: usize, timeout: Duration) -> Result<(), RoleError> {
        if !self.wake(id)? {
            return Ok(());
        }
        let until = monotonic_ns() + timeout.as_nanos() as u64;
        while monotonic_ns() < until {
            let got = ports::wait_events(&self.done, Duration::from_millis(20))?;
            if got & (1 << services::RECORDER_DONE_ID) != 0 {
                return Ok(());
            }
            p.check_supervisor(monotonic_ns())?;
        }
        Ok(())
    }
}

/// The end of a real-time cycle of the plant or the drive, after its sample went out: the
/// supervisor's heartbeat, the statistics once every `stats_every` cycles, then the deadline
/// check, last, so that the statistics count against the deadline too.
pub fn end_of_cycle(
    p: &mut RoleProcess,
    wake: &fjstack_runtime::Wake,
    period_ns: u64,
    stats_every: u64,
) -> Result<(), RoleError> {
    p.check_supervisor(wake.woke_ns)?;
    if p.stats.cycles.is_multiple_of(stats_every) {
        p.send_stats(false)?;
    }
    if monotonic_ns() > wake.deadline_ns + period_ns {
        p.stats.deadline_misses += 1;
    }
    Ok(())
}

/// The lockstep wake-ups of the loops, by `tick/<role>`.
pub struct Wakers {
    position: EventNotifier,
    torque: EventNotifier,
    current: Option<EventNotifier>,
}

impl Wakers {
    /// The wake-ups of the position and torque loops, and of the current loop if one runs.
    pub fn open(p: &RoleProcess, current: bool) -> Result<Self, RoleError> {
        let tick = |name: &str| p.stack.notifier(&format!("{}/{name}", services::TICK));
        Ok(Self {
            position: tick("position-loop")?,
            torque: tick("torque-loop")?,
            current: if current {
                Some(tick("current-loop")?)
            } else {
                None
            },
        })
    }

    /// Wakes the loops due at base tick `k` and, every `RECORDER_SYNC_TICKS`, the recorder;
    /// returns the `done` bits to wait for.
    pub fn wake_due(
        &self,
        k: u64,
        schedule: &Schedule,
        recorder: &RecorderLink,
    ) -> Result<u8, RoleError> {
        let mut expected = 0u8;
        if Schedule::due(k, schedule.position) {
            ports::notify(&self.position, 0)?;
            expected |= 1 << done_id(RoleId::Position);
        }
        if Schedule::due(k, schedule.torque) {
            ports::notify(&self.torque, 0)?;
            expected |= 1 << done_id(RoleId::Torque);
        }
        if let Some(n) = &self.current {
            ports::notify(n, 0)?;
            expected |= 1 << done_id(RoleId::Current);
        }
        if k.is_multiple_of(services::RECORDER_SYNC_TICKS)
            && recorder.wake(services::RECORDER_DRAIN)?
        {
            expected |= 1 << services::RECORDER_DONE_ID;
        }
        Ok(expected)
    }
}

/// Ends a plant or drive process: the supervisor hears first that it is done (writing takes
/// a while and it is silent meanwhile), then the inverter events are written, then the final
/// statistics go out.
pub fn conclude(
    p: &mut RoleProcess,
    result: Result<EndReason, RoleError>,
    events: &Events,
) -> Result<(), RoleError> {
    if let Ok(end) = &result {
        p.stats.end = *end as u32;
        let _ = p.send_stats(false);
    }
    let written = match p.args.out.clone() {
        Some(out) => events.write(&out),
        None => Ok(()),
    };
    match result {
        Ok(end) => {
            written?;
            p.finish(end)
        }
        Err(e) => {
            if matches!(e, RoleError::SupervisorLost(_)) {
                let _ = p.finish(EndReason::SupervisorLost);
            }
            Err(e)
        }
    }
}
