//! Pairs what the services carry into the recorder's ticks: each sensor sample with the
//! command that acted over it, counted and checked on the way.
//!
//! Which command acted over a sample: in lockstep the one for the sample's base tick (the
//! plant applies it over [t_k, t_k+1)); in real time the newest one published before the
//! sample was (the plant dates a command by its publication stamp). A sample is recorded once
//! that is certain: its own command (lockstep) or a later one (real time) has come, or the
//! commands have stopped (a silence), or the run is over.

use crate::{Actuation, Recorder, TelemetryRow, Tracking};
use fjstack_contract::messages::{hist, Header, SensorSample, TorqueSetpoint, Validate};
use fjstack_contract::trajectory::Circle;
use fjstack_contract::Config;
use fjstack_runtime::stats::Timers;
use serde::Serialize;
use std::collections::VecDeque;

/// How the stack keeps time: it decides how a command is matched to its sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timebase {
    /// Simulated time (offline or lockstep): samples and commands carry base ticks.
    Simulated,
    /// Wall-clock time: samples and commands carry CLOCK_MONOTONIC publish stamps.
    Realtime,
}

/// What the recorder received of one service.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ServiceCounts {
    /// Valid samples taken.
    pub received: u64,
    /// Samples the producer published that never reached the recorder (sequence gaps: the
    /// recorder's buffer overflowed).
    pub missed: u64,
    /// Samples refused (another protocol version, or invalid values).
    pub invalid: u64,
}

impl ServiceCounts {
    /// Takes sequence number `seq` of a valid sample; false if it was seen already.
    fn take(&mut self, last: &mut u64, seq: u64) -> bool {
        if seq <= *last {
            return false;
        }
        self.missed += seq - *last - 1;
        *last = seq;
        self.received += 1;
        true
    }
}

/// Sensor samples a real-time run may hold back waiting for a later command, about 3 ms at
/// 20 kHz: more than that and the commands have stopped (the inverters' watchdog trips on
/// far less).
const STALE_SAMPLES: usize = 64;

/// Command silences whose times are kept (the count goes on beyond).
const SILENCE_LOG: usize = 100_000;

/// What a run recorded.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Tracking figures.
    pub tracking: Tracking,
    /// Decimated telemetry.
    pub rows: Vec<TelemetryRow>,
    /// Sensor samples.
    pub sensors: ServiceCounts,
    /// Torque setpoints.
    pub setpoints: ServiceCounts,
    /// Commands that act on the plant (switch commands, or current setpoints at a drive).
    pub commands: ServiceCounts,
    /// Telemetry rows lost with the missed sensor samples (at the decimated rate).
    pub missed_rows: u64,
    /// Gaps between consecutive commands longer than the inverter watchdog's window: the
    /// watchdog trips the controller caused, as the wire shows them (real time only).
    pub silences: u64,
    /// Trajectory times at which those watchdogs ran out (s), the first [`SILENCE_LOG`].
    pub silence_t_s: Vec<f64>,
    /// Cascade latency at actuation ([`hist::CASCADE_POSITION`], [`hist::CASCADE_INNER`]):
    /// from a sample's publication to that of the first command computed behind it, the
    /// instant the plant takes the command to act.
    pub timers: Timers,
    /// Longest wall time between two drains of the recorder's queues (ms; set by the process
    /// that runs the feed): what its queues had to hold.
    pub longest_gap_ms: f64,
}

/// The recorder of one run, fed sample by sample.
#[derive(Debug)]
pub struct Feed {
    recorder: Recorder,
    circle: Circle,
    base: Timebase,
    delay_ticks: u64,
    every: u64,
    watchdog_ns: u64,
    sensors: VecDeque<SensorSample>,
    commands: VecDeque<Actuation>,
    setpoints: VecDeque<TorqueSetpoint>,
    in_force: Actuation,
    stopped: bool,
    last_seq: [u64; 3],
    counts: [ServiceCounts; 3],
    last_tick: Option<u64>,
    missed_rows: u64,
    newest_sensor: Option<(f64, u64)>,
    last_command_ns: u64,
    silences: u64,
    silence_t_s: Vec<f64>,
    timers: Timers,
    last_origin_ns: u64,
    last_input_ns: u64,
}

const SENSORS: usize = 0;
const SETPOINTS: usize = 1;
const COMMANDS: usize = 2;

impl Feed {
    /// A recorder for a run of `config` on `base`.
    pub fn new(config: &Config, base: Timebase) -> Self {
        let switching = u64::from(config.rates.switching);
        Self {
            recorder: Recorder::new(config),
            circle: Circle::new(config.trajectory.clone(), config.plant.link_length),
            base,
            delay_ticks: 0,
            every: (switching / u64::from(config.sim.telemetry_rate)).max(1),
            // The window of the watchdog of whatever takes the commands: the inverters' (a
            // number of switching periods) or a drive's.
            watchdog_ns: match config.drive.kind {
                fjstack_contract::drive::DriveKind::None => {
                    u64::from(config.realtime.watchdog_periods) * 1_000_000_000 / switching
                }
                fjstack_contract::drive::DriveKind::Emulated => {
                    (config.drive.watchdog_ms * 1e6) as u64
                }
            },
            sensors: VecDeque::with_capacity(4 * STALE_SAMPLES),
            commands: VecDeque::with_capacity(4 * STALE_SAMPLES),
            setpoints: VecDeque::with_capacity(STALE_SAMPLES),
            in_force: Actuation::none(),
            stopped: false,
            last_seq: [0; 3],
            counts: [ServiceCounts::default(); 3],
            last_tick: None,
            missed_rows: 0,
            newest_sensor: None,
            last_command_ns: 0,
            silences: 0,
            silence_t_s: Vec::new(),
            timers: Timers::new(),
            last_origin_ns: 0,
            last_input_ns: 0,
        }
    }

    /// Commands act `ticks` base ticks after the tick they were computed at (simulated time):
    /// a current setpoint of a torque loop of period p acts from j + p on, by the schedule's
    /// visibility rule; a switch command acts over its own tick (0, the default).
    pub fn delayed(mut self, ticks: u64) -> Self {
        self.delay_ticks = ticks;
        self
    }

    /// Whether the run has diverged (or gone non-finite): nothing more is recorded.
    pub fn diverged(&self) -> bool {
        self.stopped
    }

    fn valid<T: Validate>(&mut self, service: usize, v: &T, header: &Header) -> bool {
        if v.check().is_err() {
            self.counts[service].invalid += 1;
            // A refused sample that follows in sequence was not lost on the way.
            if header.seq == self.last_seq[service] + 1 {
                self.last_seq[service] = header.seq;
            }
            return false;
        }
        self.counts[service].take(&mut self.last_seq[service], header.seq)
    }

    /// Takes a sensor sample.
    pub fn sensor(&mut self, s: &SensorSample) {
        let missed = self.counts[SENSORS].missed;
        if !self.valid(SENSORS, s, &s.header) {
            return;
        }
        let tick = s.header.tick;
        if let (Some(last), true) = (self.last_tick, self.counts[SENSORS].missed > missed) {
            // Samples were lost between the previous one and this: the telemetry rows that
            // fell due in between (multiples of `every` in (last, tick)) are lost with them.
            self.missed_rows +=
                (tick.saturating_sub(1) / self.every).saturating_sub(last / self.every);
        }
        self.last_tick = Some(tick);
        self.newest_sensor = Some((s.t, s.header.stamp_ns));
        self.sensors.push_back(*s);
    }

    /// Takes a torque setpoint (for the saturation figures). It counts with the first sample
    /// at or after it, as the offline simulator counts it, so a diverged run counts the same.
    pub fn setpoint(&mut self, sp: &TorqueSetpoint) {
        if self.valid(SETPOINTS, sp, &sp.header) {
            self.setpoints.push_back(*sp);
        }
    }

    /// Takes a command that acts on the plant.
    pub fn actuation(&mut self, c: Actuation) {
        let h = c.header;
        if h.protocol != fjstack_contract::messages::PROTOCOL_VERSION {
            self.counts[COMMANDS].invalid += 1;
            if h.seq == self.last_seq[COMMANDS] + 1 {
                self.last_seq[COMMANDS] = h.seq;
            }
            return;
        }
        if !self.counts[COMMANDS].take(&mut self.last_seq[COMMANDS], h.seq) {
            return;
        }
        let at = h.stamp_ns;
        if self.base == Timebase::Realtime && at > 0 {
            if self.last_command_ns > 0 && at > self.last_command_ns + self.watchdog_ns {
                self.silences += 1;
                if self.silence_t_s.len() < SILENCE_LOG {
                    let ran_out = self.last_command_ns + self.watchdog_ns;
                    self.silence_t_s.push(self.trajectory_s(ran_out));
                }
            }
            self.last_command_ns = at;
            let (origin, input) = (h.origin.stamp_ns, h.input.stamp_ns);
            if origin > 0 && origin != self.last_origin_ns {
                self.timers
                    .record(hist::CASCADE_POSITION, at.saturating_sub(origin));
                self.last_origin_ns = origin;
            }
            if input > 0 && input != self.last_input_ns {
                self.timers
                    .record(hist::CASCADE_INNER, at.saturating_sub(input));
                self.last_input_ns = input;
            }
        }
        self.commands.push_back(c);
    }

    /// Trajectory time of the instant `ns` (CLOCK_MONOTONIC), from the newest sensor sample.
    fn trajectory_s(&self, ns: u64) -> f64 {
        self.newest_sensor.map_or(0.0, |(t, stamp)| {
            t + (i128::from(ns) - i128::from(stamp)) as f64 * 1e-9
        })
    }

    fn key(&self, h: &Header) -> u64 {
        match self.base {
            Timebase::Simulated => h.tick,
            Timebase::Realtime => h.stamp_ns,
        }
    }

    /// The key of a command: the instant from which it acts.
    fn command_key(&self, h: &Header) -> u64 {
        match self.base {
            Timebase::Simulated => h.tick + self.delay_ticks,
            Timebase::Realtime => h.stamp_ns,
        }
    }

    /// Records every sample whose command is certain by now.
    pub fn settle(&mut self) {
        self.resolve(false);
    }

    fn resolve(&mut self, all: bool) {
        while let Some(s) = self.sensors.front().copied() {
            let due = self.key(&s.header);
            while let Some(c) = self.commands.front() {
                if self.command_key(&c.header) > due {
                    break;
                }
                self.in_force = *c;
                self.commands.pop_front();
            }
            let certain = all
                || !self.commands.is_empty()
                || match self.base {
                    Timebase::Simulated => {
                        self.in_force.header.seq > 0
                            && self.command_key(&self.in_force.header) == s.header.tick
                    }
                    Timebase::Realtime => self.sensors.len() > STALE_SAMPLES,
                };
            if !certain {
                break;
            }
            self.sensors.pop_front();
            while let Some(sp) = self.setpoints.front() {
                if self.key(&sp.header) > due {
                    break;
                }
                if !self.stopped {
                    self.recorder.on_setpoint(sp);
                }
                self.setpoints.pop_front();
            }
            if !self.stopped {
                let q_d = self.circle.angles_at(s.t);
                self.stopped = !self.recorder.on_tick(&s, &self.in_force, q_d);
            }
        }
    }

    /// Records what is left and returns the recording.
    pub fn finish(mut self) -> Recording {
        self.resolve(true);
        let (tracking, rows) = self.recorder.finish();
        Recording {
            tracking,
            rows,
            sensors: self.counts[SENSORS],
            setpoints: self.counts[SETPOINTS],
            commands: self.counts[COMMANDS],
            missed_rows: self.missed_rows,
            silences: self.silences,
            silence_t_s: self.silence_t_s,
            timers: self.timers,
            longest_gap_ms: 0.0,
        }
    }
}
