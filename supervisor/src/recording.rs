//! The recorder thread: a subscriber of every data service, in a node of its own, that feeds
//! what the services carry into a [`Feed`]. It records the same whichever role is swapped
//! for another executable, the plant included.
//!
//! Lockstep: the plant wakes it every `RECORDER_SYNC_TICKS` base ticks and waits for its
//! `done`, so its queues never overflow and it sees every sample (its figures equal `sim`'s
//! to the bit). Real time: it wakes every millisecond and drains; a sample its queue lost is
//! counted, never guessed. Either way the plant wakes it once more after its last sample.

use anyhow::Context;
use fjstack_contract::messages::{
    services, CurrentSetpoint, SensorSample, SwitchCommand, TorqueSetpoint,
};
use fjstack_contract::Config;
use fjstack_recorder::{Feed, Recording, Timebase};
use fjstack_runtime::ports::{self, EventListener, EventNotifier, Stack, Sub};
use fjstack_runtime::process::ClockKind;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

/// Which service carries the commands that act on the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cut {
    /// Switch commands (the current loop, or the torque loop with the ERF).
    Switch,
    /// Current setpoints (a drive closes the current loop itself), acting `delay_ticks` base
    /// ticks after the tick they were computed at in simulated time (the torque loop's
    /// period).
    Current {
        /// The torque loop's period in base ticks.
        delay_ticks: u64,
    },
}

/// The recorder's ports.
struct Ports {
    sensors: Sub<SensorSample>,
    setpoints: Sub<TorqueSetpoint>,
    switch: Sub<SwitchCommand>,
    current: Sub<CurrentSetpoint>,
    wake: EventListener,
    done: EventNotifier,
}

impl Ports {
    fn open(stack: &Stack) -> Result<Self, ports::PortError> {
        let depth = services::DATA_MAX_BUFFER_SIZE;
        Ok(Self {
            sensors: stack.subscriber_queued(services::SENSORS, depth)?,
            setpoints: stack.subscriber_queued(services::TORQUE_SETPOINT, depth)?,
            switch: stack.subscriber_queued(services::SWITCH_COMMAND, depth)?,
            current: stack.subscriber_queued(services::CURRENT_SETPOINT, depth)?,
            wake: stack.listener(services::RECORDER)?,
            done: stack.notifier(services::DONE)?,
        })
    }

    /// Takes everything queued into `feed`.
    fn drain(&self, feed: &mut Feed, cut: Cut) -> Result<(), ports::PortError> {
        ports::drain(&self.sensors, |s| feed.sensor(s))?;
        ports::drain(&self.setpoints, |s| feed.setpoint(s))?;
        match cut {
            Cut::Switch => ports::drain(&self.switch, |c| feed.actuation(c.into()))?,
            Cut::Current { .. } => ports::drain(&self.current, |c| feed.actuation(c.into()))?,
        };
        feed.settle();
        Ok(())
    }
}

/// The running recorder.
pub struct RecorderThread {
    stop: Arc<AtomicBool>,
    diverged: Arc<AtomicBool>,
    handle: JoinHandle<anyhow::Result<Recording>>,
}

impl RecorderThread {
    /// Subscribes to stack `stack_id` and starts recording; returns once its ports exist, so
    /// that the roles started after it connect to them from the first sample.
    pub fn start(
        stack_id: &str,
        config: &Config,
        clock: ClockKind,
        cut: Cut,
    ) -> anyhow::Result<Self> {
        let (stop, diverged) = (
            Arc::new(AtomicBool::new(false)),
            Arc::new(AtomicBool::new(false)),
        );
        let (ready_tx, ready_rx) = mpsc::channel();
        let (id, config) = (stack_id.to_owned(), config.clone());
        let (stop_t, diverged_t) = (stop.clone(), diverged.clone());
        let handle = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                // iceoryx2's ipc ports are not Send: they are made in the thread that uses them.
                let opened =
                    Stack::join(&id, "recorder").and_then(|s| Ports::open(&s).map(|p| (s, p)));
                let (_stack, ports) = match opened {
                    Ok(p) => {
                        let _ = ready_tx.send(Ok(()));
                        p
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        anyhow::bail!("recorder: {e}");
                    }
                };
                let base = match clock {
                    ClockKind::Lockstep => Timebase::Simulated,
                    ClockKind::Realtime => Timebase::Realtime,
                };
                let delay = match cut {
                    Cut::Current { delay_ticks } => delay_ticks,
                    Cut::Switch => 0,
                };
                let feed = Feed::new(&config, base).delayed(delay);
                if clock == ClockKind::Realtime {
                    realtime_priority(config.supervision.recorder_priority);
                }
                record(&ports, feed, cut, &stop_t, &diverged_t)
            })
            .context("starting the recorder thread")?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                stop,
                diverged,
                handle,
            }),
            Ok(Err(e)) => anyhow::bail!("recorder: {e}"),
            Err(_) => Err(handle
                .join()
                .map_err(|_| anyhow::anyhow!("the recorder thread panicked"))?
                .err()
                .unwrap_or_else(|| anyhow::anyhow!("the recorder stopped at start-up"))),
        }
    }

    /// Whether the run has diverged: the recorder has stopped recording, the run may stop.
    pub fn diverged(&self) -> bool {
        self.diverged.load(Ordering::Relaxed)
    }

    /// Takes what is still queued and returns the recording.
    pub fn finish(self) -> anyhow::Result<Recording> {
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .join()
            .map_err(|_| anyhow::anyhow!("the recorder thread panicked"))?
    }
}

/// SCHED_FIFO at `priority` for the calling thread (0: left at the default policy); a refusal
/// is said once and the recorder goes on, counting what it misses.
fn realtime_priority(priority: u8) {
    if priority == 0 {
        return;
    }
    let p =
        thread_priority::ThreadPriority::Crossplatform(priority.min(99).try_into().expect("0-99"));
    let fifo = thread_priority::ThreadSchedulePolicy::Realtime(
        thread_priority::RealtimeThreadSchedulePolicy::Fifo,
    );
    if let Err(e) = thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        p,
        fifo,
    ) {
        eprintln!("supervisor: recorder going on without SCHED_FIFO {priority} ({e:?})");
    }
}

fn record(
    ports: &Ports,
    mut feed: Feed,
    cut: Cut,
    stop: &AtomicBool,
    diverged: &AtomicBool,
) -> anyhow::Result<Recording> {
    let mut ended = false;
    let (mut last, mut gap) = (fjstack_runtime::monotonic_ns(), 0u64);
    while !stop.load(Ordering::Relaxed) {
        let woken = ports::wait_events(&ports.wake, Duration::from_millis(1))?;
        if !ended {
            let now = fjstack_runtime::monotonic_ns();
            gap = gap.max(now - last);
            last = now;
            ports.drain(&mut feed, cut)?;
            diverged.store(feed.diverged(), Ordering::Relaxed);
        }
        // After the plant's last sample nothing more is taken: loops that run on until they
        // are stopped publish from stale samples.
        ended |= woken & (1 << services::RECORDER_FINAL) != 0;
        if woken != 0 {
            ports::notify(&ports.done, services::RECORDER_DONE_ID)?;
        }
    }
    if !ended {
        ports.drain(&mut feed, cut)?;
    }
    let mut rec = feed.finish();
    rec.longest_gap_ms = gap as f64 * 1e-6;
    Ok(rec)
}
