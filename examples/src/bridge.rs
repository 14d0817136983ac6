//! A CiA 402 drive bridge in the plant's slot of a stack (docs/CONTRACT.md, "A real drive").
//! Written against `fjstack-contract` and iceoryx2 only: it is what a bridge to a real drive
//! looks like, with a [`Device`] standing for the fieldbus master.
//!
//! Per bus cycle (at `realtime.sensor-rate`): the newest `current-setpoint` becomes each axis's
//! target torque (0x6071); the actual values (0x6064 motor position, 0x606C velocity, 0x6078
//! current, 0x60E4 link position) become a `sensors` sample. What a drive does not give, the
//! bridge derives: the joint torque from the two encoders, tau = k (theta - q), and its
//! derivatives by filtered differences (the loops of the paper need tau' and tau'').

use crate::cia402::{controlword, RxPdo, Scaling, State, TxPdo, MODE_CST};
use fjstack_contract::messages::{
    services, Control, ControlCommand, CurrentSetpoint, EndReason, Header, RoleId, RoleStats,
    SampleRef, SensorSample, Validate,
};
use fjstack_contract::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::Duration;

/// What the bridge needs of the fieldbus master: one process-data exchange per cycle.
pub trait Device {
    /// The scaling objects of the axes.
    fn scaling(&self) -> Scaling;
    /// Writes the outputs, reads the inputs (one bus cycle at CLOCK_MONOTONIC `now_ns`).
    fn exchange(&mut self, now_ns: u64, rx: &[RxPdo; 2]) -> [TxPdo; 2];
}

impl Device for crate::sim_device::SimDevice {
    fn scaling(&self) -> Scaling {
        crate::sim_device::SimDevice::scaling(self)
    }
    fn exchange(&mut self, now_ns: u64, rx: &[RxPdo; 2]) -> [TxPdo; 2] {
        crate::sim_device::SimDevice::exchange(self, now_ns, rx)
    }
}

/// Exit codes the supervisor reads (docs/CONTRACT.md).
pub mod exit {
    /// Normal end.
    pub const OK: u8 = 0;
    /// Any other failure (a drive fault, a port error).
    pub const FAILURE: u8 = 1;
    /// The supervisor went silent: the drive was disabled, the bridge left.
    pub const SUPERVISOR_LOST: u8 = 69;
    /// Refused configuration or arguments.
    pub const CONFIG: u8 = 78;
}

/// CLOCK_MONOTONIC (ns): the stack's one time base.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC `t_ns` (absolute, so that the cycle does not drift).
fn sleep_until(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: clock_nanosleep reads one timespec; an interruption only wakes early.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// The cyclic task's scheduling, as a fieldbus master's cyclic task has it: the plant slot's
/// `realtime` settings (SCHED_FIFO priority, CPU), 1-ns timer slack. A refused setting is
/// said and the bridge goes on.
fn realtime_setup(settings: &fjstack_contract::realtime::RoleRealtime) {
    // SAFETY: plain syscalls on the calling thread with values they validate.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1, 0, 0, 0);
        if settings.cpu >= 0 {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(settings.cpu as usize, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                eprintln!("cia402-bridge: cannot pin to CPU {}", settings.cpu);
            }
        }
        if settings.priority > 0 {
            let p = libc::sched_param {
                sched_priority: i32::from(settings.priority),
            };
            if libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) != 0 {
                eprintln!(
                    "cia402-bridge: cannot take SCHED_FIFO {}; going on at the default policy",
                    settings.priority
                );
            }
        }
    }
}

/// A first-order low-pass differentiator: the difference quotient of a sampled signal,
/// filtered with corner `fc` (Hz), so that encoder quantisation does not become noise of the
/// size of one increment per cycle.
#[derive(Debug, Clone, Copy)]
pub struct Differentiator {
    last: Option<f64>,
    y: f64,
    fc: f64,
}

impl Differentiator {
    /// A differentiator with corner `fc` (Hz).
    pub fn new(fc: f64) -> Self {
        Self {
            last: None,
            y: 0.0,
            fc,
        }
    }

    /// The derivative after sample `x` taken `dt` seconds after the previous one.
    pub fn step(&mut self, x: f64, dt: f64) -> f64 {
        if let Some(last) = self.last.filter(|_| dt > 0.0) {
            let a = 1.0 - (-std::f64::consts::TAU * self.fc * dt).exp();
            self.y += a * ((x - last) / dt - self.y);
        }
        self.last = Some(x);
        self.y
    }
}

/// Turns the drive's actual values into the contract's sensor sample.
#[derive(Debug, Clone)]
pub struct Sensing {
    scaling: Scaling,
    stiffness: [f64; 2],
    electrical: [f64; 2],
    link_speed: [Differentiator; 2],
    torque_rate: [Differentiator; 2],
    last_ns: u64,
}

impl Sensing {
    /// Sensing for the robot of `config` behind a drive with `scaling`.
    pub fn new(config: &Config, scaling: Scaling, corner_hz: f64) -> Self {
        let p = &config.plant;
        Self {
            scaling,
            stiffness: p.stiffness,
            electrical: [0, 1].map(|j| p.pole_pairs * p.gear_ratio[j]),
            link_speed: [Differentiator::new(corner_hz); 2],
            torque_rate: [Differentiator::new(corner_hz); 2],
            last_ns: 0,
        }
    }

    /// The sample of the actual values `tx`, read at `now_ns`, trajectory time `t` (s).
    pub fn sample(
        &mut self,
        tx: &[TxPdo; 2],
        now_ns: u64,
        t: f64,
        seq: u64,
        tick: u64,
    ) -> SensorSample {
        let dt = if self.last_ns == 0 {
            0.0
        } else {
            now_ns.saturating_sub(self.last_ns) as f64 * 1e-9
        };
        self.last_ns = now_ns;
        let s = self.scaling;
        let me = SampleRef { tick, stamp_ns: 0 };
        let mut out = SensorSample {
            header: Header::new(RoleId::Plant, seq, tick, me, me),
            t,
            q: [0.0; 2],
            dq: [0.0; 2],
            theta: [0.0; 2],
            dtheta: [0.0; 2],
            tau: [0.0; 2],
            dtau: [0.0; 2],
            ddtau: [0.0; 2],
            i_d: [0.0; 2],
            i_q: [0.0; 2],
            theta_e: [0.0; 2],
        };
        for j in 0..2 {
            let (q, theta) = (
                s.link_angle(tx[j].link_position),
                s.motor_angle(tx[j].position),
            );
            out.q[j] = q;
            out.theta[j] = theta;
            out.dtheta[j] = s.motor_angle(tx[j].velocity);
            out.dq[j] = self.link_speed[j].step(q, dt);
            out.tau[j] = self.stiffness[j] * (theta - q);
            out.dtau[j] = self.stiffness[j] * (out.dtheta[j] - out.dq[j]);
            out.ddtau[j] = self.torque_rate[j].step(out.dtau[j], dt);
            out.i_q[j] = s.current(tx[j].current);
            out.theta_e[j] = self.electrical[j] * theta;
        }
        out
    }
}

type Pub<T> = Publisher<ipc::Service, T, ()>;
type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// The bridge's ports, named and configured as docs/CONTRACT.md says.
struct Ports {
    sensors: Pub<SensorSample>,
    setpoints: Sub<CurrentSetpoint>,
    control: Sub<Control>,
    stats: Pub<RoleStats>,
    recorder: Notifier<ipc::Service>,
    done: Listener<ipc::Service>,
    _node: Node<ipc::Service>,
}

fn fail(what: &str) -> impl Fn(&dyn std::fmt::Debug) -> String + '_ {
    move |e| format!("{what}: {e:?}")
}

impl Ports {
    fn open(stack_id: &str) -> Result<Self, String> {
        let mut config = iceoryx2::config::Config::default();
        let prefix = format!("{}{stack_id}_", services::RESOURCE_PREFIX);
        config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| fail("prefix")(&e))?;
        let node = NodeBuilder::new()
            .name(&NodeName::new("plant").map_err(|e| fail("node name")(&e))?)
            .config(&config)
            .create::<ipc::Service>()
            .map_err(|e| fail("node")(&e))?;
        let name = |s: &str| {
            ServiceName::new(&services::name(stack_id, s)).map_err(|e| fail("service name")(&e))
        };
        macro_rules! pubsub {
            ($t:ty, $s:expr, $depth:expr) => {
                node.service_builder(&name($s)?)
                    .publish_subscribe::<$t>()
                    .max_publishers(services::MAX_PUBLISHERS)
                    .max_subscribers(services::MAX_SUBSCRIBERS)
                    .max_nodes(services::MAX_NODES)
                    .history_size(services::HISTORY_SIZE)
                    .subscriber_max_buffer_size($depth)
                    .enable_safe_overflow(true)
                    .open_or_create()
                    .map_err(|e| fail($s)(&e))?
            };
        }
        macro_rules! event {
            ($s:expr) => {
                node.service_builder(&name($s)?)
                    .event()
                    .event_id_max_value(services::EVENT_ID_MAX_VALUE)
                    .max_notifiers(services::MAX_NOTIFIERS)
                    .max_listeners(services::MAX_LISTENERS)
                    .max_nodes(services::MAX_NODES)
                    .open_or_create()
                    .map_err(|e| fail($s)(&e))?
            };
        }
        let data = services::DATA_MAX_BUFFER_SIZE;
        let other = services::SUBSCRIBER_MAX_BUFFER_SIZE;
        let stats = format!("{}/plant", services::STATS);
        Ok(Self {
            sensors: pubsub!(SensorSample, services::SENSORS, data)
                .publisher_builder()
                .create()
                .map_err(|e| fail("sensors")(&e))?,
            setpoints: pubsub!(CurrentSetpoint, services::CURRENT_SETPOINT, data)
                .subscriber_builder()
                .buffer_size(other)
                .create()
                .map_err(|e| fail("current-setpoint")(&e))?,
            control: pubsub!(Control, services::CONTROL, other)
                .subscriber_builder()
                .buffer_size(other)
                .create()
                .map_err(|e| fail("control")(&e))?,
            stats: pubsub!(RoleStats, &stats, other)
                .publisher_builder()
                .create()
                .map_err(|e| fail("stats")(&e))?,
            recorder: event!(services::RECORDER)
                .notifier_builder()
                .create()
                .map_err(|e| fail("recorder")(&e))?,
            done: event!(services::DONE)
                .listener_builder()
                .create()
                .map_err(|e| fail("done")(&e))?,
            _node: node,
        })
    }

    fn publish<T: std::fmt::Debug + Copy + ZeroCopySend>(p: &Pub<T>, v: T) -> Result<(), String> {
        let s = p.loan_uninit().map_err(|e| fail("loan")(&e))?;
        s.write_payload(v).send().map_err(|e| fail("send")(&e))?;
        Ok(())
    }

    /// The newest control command, if one came.
    fn control(&self) -> Result<Option<Control>, String> {
        let mut newest = None;
        while let Some(c) = self.control.receive().map_err(|e| fail("control")(&e))? {
            if c.header.protocol == fjstack_contract::messages::PROTOCOL_VERSION {
                newest = Some(*c);
            }
        }
        Ok(newest)
    }
}

/// How the bridge was started (the role arguments the supervisor appends).
#[derive(Debug, Clone)]
pub struct Args {
    /// `--stack-id`.
    pub stack_id: String,
    /// `--config`: the effective configuration.
    pub config: std::path::PathBuf,
    /// `--clock`.
    pub clock: String,
}

impl Args {
    /// Parses the role arguments; unknown ones (`--out`, `--fault`, ...) are ignored.
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self, String> {
        let mut it = args.into_iter();
        let (mut stack_id, mut config, mut clock) = (None, None, None);
        while let Some(a) = it.next() {
            match a.as_str() {
                "--stack-id" => stack_id = it.next(),
                "--config" => config = it.next().map(Into::into),
                "--clock" => clock = it.next(),
                _ => {}
            }
        }
        Ok(Self {
            stack_id: stack_id.ok_or("--stack-id missing")?,
            config: config.ok_or("--config missing")?,
            clock: clock.ok_or("--clock missing")?,
        })
    }
}

/// Runs the bridge for one stack run; returns its exit code.
pub fn run(args: &Args, config: &Config, device: &mut impl Device) -> Result<u8, String> {
    if args.clock != "realtime" {
        eprintln!("cia402-bridge: a drive runs on wall-clock time: --clock realtime only");
        return Ok(exit::CONFIG);
    }
    let ports = Ports::open(&args.stack_id)?;
    let scaling = device.scaling();
    let kt = config.plant.kt();
    let mut stats = RoleStats::new(RoleId::Plant);
    let send_stats = |stats: &mut RoleStats, last: bool| {
        stats.header.seq += 1;
        stats.header.stamp_ns = monotonic_ns();
        stats.last = u32::from(last);
        Ports::publish(&ports.stats, *stats)
    };
    let period_ns = 1_000_000_000 / u64::from(config.realtime.sensor_rate);
    let rx = |cw: u16, torque: [i16; 2]| {
        [0, 1].map(|j| RxPdo {
            controlword: cw,
            mode: MODE_CST,
            target_torque: torque[j],
        })
    };
    // Power stage ready, no torque: shutdown, then switch on, with the bus cycling.
    for cw in [controlword::SHUTDOWN, controlword::SWITCH_ON] {
        let tx = device.exchange(monotonic_ns(), &rx(cw, [0, 0]));
        if tx.iter().any(|t| State::of(t.statusword) == State::Fault) {
            return Err("the drive reports a fault at start-up".into());
        }
        std::thread::sleep(Duration::from_nanos(period_ns));
    }
    // Announce, then wait for `run`, keeping the bus cycle and watching the supervisor.
    send_stats(&mut stats, false)?;
    let timeout_ns = (config.supervision.supervisor_timeout_ms * 1e6) as u64;
    let announced = monotonic_ns();
    let go = loop {
        let now = monotonic_ns();
        match ports.control()? {
            Some(c) if c.command == ControlCommand::Run as u32 => break c,
            Some(_) => {
                stats.end = EndReason::Stopped as u32;
                send_stats(&mut stats, true)?;
                return Ok(exit::OK);
            }
            // The supervisor starts the run once every role has announced itself.
            None if now > announced + 30_000_000_000 => return Ok(exit::SUPERVISOR_LOST),
            None => {}
        }
        device.exchange(now, &rx(controlword::SWITCH_ON, [0, 0]));
        std::thread::sleep(Duration::from_nanos(period_ns));
    };
    let (epoch, end_ns) = (go.epoch_ns, go.epoch_ns + (go.duration_s * 1e9) as u64);
    realtime_setup(config.plant_realtime());
    let phase_ns = (config.plant_realtime().phase_us * 1e3) as u64;
    let mut sensing = Sensing::new(config, scaling, 2000.0);
    let mut torque = [0i16; 2];
    let (mut seq, mut n) = (0u64, 0u64);
    let mut last_control = monotonic_ns();
    let mut next = epoch + phase_ns;
    let code = loop {
        sleep_until(next);
        let now = monotonic_ns();
        if now >= end_ns {
            stats.end = EndReason::Finished as u32;
            break exit::OK;
        }
        // The newest valid setpoint becomes the target torque; a refused one is counted
        // and the previous target holds.
        while let Some(c) = ports.setpoints.receive().map_err(|e| fail("receive")(&e))? {
            if c.check().is_ok() {
                torque = [0, 1].map(|j| scaling.torque_target(kt * c.i_q_ref[j]));
            } else {
                stats.rejected_inputs += 1;
            }
        }
        let tx = device.exchange(now, &rx(controlword::ENABLE_OPERATION, torque));
        if tx.iter().any(|t| State::of(t.statusword) == State::Fault) {
            device.exchange(now, &rx(controlword::DISABLE_VOLTAGE, [0, 0]));
            stats.end = EndReason::SafeState as u32;
            send_stats(&mut stats, true)?;
            return Err("the drive reports a fault".into());
        }
        seq += 1;
        let tick =
            ((u128::from(now - epoch) * u128::from(config.rates.switching)) / 1_000_000_000) as u64;
        let mut s = sensing.sample(&tx, now, (now - epoch) as f64 * 1e-9, seq, tick);
        s.header.stamp_ns = monotonic_ns();
        Ports::publish(&ports.sensors, s)?;
        stats.cycles += 1;
        match ports.control()? {
            Some(c) if c.command == ControlCommand::Run as u32 => last_control = now,
            Some(c) => {
                let safe = c.command == ControlCommand::SafeState as u32;
                if safe {
                    device.exchange(monotonic_ns(), &rx(controlword::DISABLE_VOLTAGE, [0, 0]));
                    stats.safe_state_ns = monotonic_ns();
                }
                stats.end = if safe {
                    EndReason::SafeState
                } else {
                    EndReason::Stopped
                } as u32;
                break exit::OK;
            }
            None if now > last_control + timeout_ns => {
                // The supervisor is gone or frozen: disable the drive and leave.
                device.exchange(now, &rx(controlword::DISABLE_VOLTAGE, [0, 0]));
                stats.end = EndReason::SupervisorLost as u32;
                send_stats(&mut stats, true)?;
                return Ok(exit::SUPERVISOR_LOST);
            }
            None => {}
        }
        if stats
            .cycles
            .is_multiple_of(u64::from(config.realtime.sensor_rate))
        {
            send_stats(&mut stats, false)?;
        }
        n += 1;
        next = epoch + phase_ns + n * period_ns;
        let done_ns = monotonic_ns();
        if done_ns > next {
            stats.deadline_misses += 1;
            let behind = (done_ns - next) / period_ns + 1;
            stats.skipped += behind;
            n += behind;
            next = epoch + phase_ns + n * period_ns;
        }
    };
    device.exchange(monotonic_ns(), &rx(controlword::DISABLE_VOLTAGE, [0, 0]));
    // The recorder takes what was published before the bridge says it is done.
    if ports
        .recorder
        .notify_with_custom_event_id(EventId::new(services::RECORDER_FINAL))
        .map_err(|e| fail("notify")(&e))?
        > 0
    {
        let until = monotonic_ns() + 1_000_000_000;
        let mut answered = false;
        while !answered && monotonic_ns() < until {
            ports
                .done
                .timed_wait(
                    |e| answered |= e.id.as_value() == services::RECORDER_DONE_ID,
                    Duration::from_millis(20),
                )
                .map_err(|e| fail("wait")(&e))?;
        }
    }
    send_stats(&mut stats, false)?;
    send_stats(&mut stats, true)?;
    Ok(code)
}
