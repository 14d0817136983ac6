//! `run --live`: the stack seen while it runs, over the Foxglove WebSocket protocol (the
//! `foxglove` SDK). A thread of the supervisor at the default policy, never a loop, subscribes
//! to the stack's services like any other consumer and publishes at a decimated rate:
//! `/fjstack/telemetry` (q, q_d, q_e, tau, tau_d, i_q per joint, 50 Hz), `/fjstack/timing`
//! (per role once a second: cycles, deadline misses, skipped deadlines, watchdog trips, CPU
//! time) and `/fjstack/state` (the run's state, once a second). JSON messages with JSON
//! schemas, which Foxglove decodes. The loops never wait for it: a slow or absent client
//! costs them nothing but the iceoryx2 subscriber it reads from.

use anyhow::{Context as _, Result};
use fjstack_contract::messages::{services, RoleStats, SensorSample, TorqueSetpoint};
use fjstack_contract::trajectory::Circle;
use fjstack_contract::Config;
use fjstack_runtime::ports::{self, Stack, Sub};
use schemars::JsonSchema;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Default address of the live view.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Link-side telemetry of one sample, per joint `[j1, j2]` (SI units).
#[derive(Debug, Serialize, JsonSchema)]
pub struct Telemetry {
    /// Trajectory time (s).
    pub t: f64,
    /// Link angles (rad).
    pub q: [f64; 2],
    /// Reference link angles (rad).
    pub q_d: [f64; 2],
    /// Link error q - q_d (rad).
    pub q_e: [f64; 2],
    /// Joint torques (Nm).
    pub tau: [f64; 2],
    /// Newest torque setpoint of the position loop (Nm).
    pub tau_d: [f64; 2],
    /// q currents (A).
    pub i_q: [f64; 2],
}

/// One role's counters, once a second.
#[derive(Debug, Serialize, JsonSchema)]
pub struct RoleTiming {
    /// Role (process) name.
    pub role: String,
    /// Cycles so far.
    pub cycles: u64,
    /// Cycles that ended after the next deadline.
    pub deadline_misses: u64,
    /// Deadlines skipped after overruns.
    pub skipped_deadlines: u64,
    /// Inverter watchdog trips (the plant).
    pub watchdog_trips: u64,
    /// CPU time of the process (s).
    pub cpu_s: f64,
}

/// The run, once a second.
#[derive(Debug, Serialize, JsonSchema)]
pub struct RunState {
    /// Stack id.
    pub stack_id: String,
    /// `running`, then `ended`.
    pub state: String,
    /// Newest sample's trajectory time (s).
    pub t: f64,
    /// The run's length (s).
    pub duration_s: f64,
}

/// The live view: its server and the thread feeding it.
pub struct LiveView {
    done: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    server: Option<foxglove::WebSocketServerHandle>,
    /// The server and the channels hold it weakly: it lives as long as the view.
    _context: Arc<foxglove::Context>,
    /// The port it listens on.
    pub port: u16,
}

/// Parses `HOST:PORT`.
pub fn parse_addr(addr: &str) -> Result<(String, u16), String> {
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| format!("--live '{addr}': expected HOST:PORT"))?;
    let port = port
        .parse()
        .map_err(|_| format!("--live '{addr}': port '{port}' is not a number 0-65535"))?;
    Ok((host.to_owned(), port))
}

impl LiveView {
    /// Serves the stack `stack_id` (roles `roles`) at `addr` (HOST:PORT; port 0 picks one).
    pub fn start(addr: &str, stack_id: &str, roles: &[&str], config: &Config) -> Result<Self> {
        let (host, port) = parse_addr(addr).map_err(anyhow::Error::msg)?;
        let ctx = foxglove::Context::new();
        let server = foxglove::WebSocketServer::new()
            .name(format!("fjstack {stack_id}"))
            .bind(host, port)
            .context(&ctx)
            .start_blocking()
            .with_context(|| format!("--live {addr}: cannot serve"))?;
        let port = server.port();
        let telemetry = foxglove::ChannelBuilder::new("/fjstack/telemetry")
            .context(&ctx)
            .build::<Telemetry>();
        let timing = foxglove::ChannelBuilder::new("/fjstack/timing")
            .context(&ctx)
            .build::<RoleTiming>();
        let state = foxglove::ChannelBuilder::new("/fjstack/state")
            .context(&ctx)
            .build::<RunState>();
        let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
        let (duration_s, id) = (config.sim.duration, stack_id.to_owned());
        let roles: Vec<String> = roles.iter().map(|r| (*r).to_owned()).collect();
        let done = Arc::new(AtomicBool::new(false));
        let stop = Arc::clone(&done);
        // iceoryx2 ports stay on the thread that made them: the feed opens its own.
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("live-view".into())
            .spawn(move || {
                let feed = (|| -> Result<Feed> {
                    let stack = Stack::join(&id, "live-view")?;
                    Ok(Feed {
                        sensors: stack.subscriber_newest::<SensorSample>(services::SENSORS)?,
                        setpoints: stack
                            .subscriber_newest::<TorqueSetpoint>(services::TORQUE_SETPOINT)?,
                        stats: roles
                            .iter()
                            .map(|r| {
                                let service = format!("{}/{r}", services::STATS);
                                Ok((r.clone(), stack.subscriber_newest::<RoleStats>(&service)?))
                            })
                            .collect::<Result<_>>()?,
                        circle,
                        duration_s,
                        stack_id: id,
                        telemetry,
                        timing,
                        state,
                        _stack: stack,
                    })
                })();
                match feed {
                    Ok(feed) => {
                        let _ = ready_tx.send(Ok(()));
                        feed.run(&stop);
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                    }
                }
            })?;
        ready_rx
            .recv()
            .map_err(|_| anyhow::anyhow!("the live view's thread ended before it started"))??;
        eprintln!("supervisor: live view on ws://{addr} (port {port}): open it in Foxglove");
        Ok(Self {
            done,
            thread: Some(thread),
            server: Some(server),
            _context: ctx,
            port,
        })
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.done.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }
}

struct Feed {
    sensors: Sub<SensorSample>,
    setpoints: Sub<TorqueSetpoint>,
    stats: Vec<(String, Sub<RoleStats>)>,
    circle: Circle,
    duration_s: f64,
    stack_id: String,
    telemetry: foxglove::Channel<Telemetry>,
    timing: foxglove::Channel<RoleTiming>,
    state: foxglove::Channel<RunState>,
    _stack: Stack,
}

impl Feed {
    fn run(self, done: &AtomicBool) {
        let mut tau_d = [0.0; 2];
        let mut t = 0.0;
        let mut newest: Vec<Option<RoleStats>> = vec![None; self.stats.len()];
        let mut last_second = Instant::now();
        while !done.load(Relaxed) {
            std::thread::sleep(Duration::from_millis(20));
            if let Ok(Some(sp)) = ports::latest(&self.setpoints) {
                tau_d = sp.tau_d;
            }
            if let Ok(Some(s)) = ports::latest(&self.sensors) {
                if s.t >= t {
                    t = s.t;
                    let q_d = self.circle.angles_at(s.t);
                    self.telemetry.log(&Telemetry {
                        t: s.t,
                        q: s.q,
                        q_d,
                        q_e: [s.q[0] - q_d[0], s.q[1] - q_d[1]],
                        tau: s.tau,
                        tau_d,
                        i_q: s.i_q,
                    });
                }
            }
            for (i, (_, sub)) in self.stats.iter().enumerate() {
                if let Ok(Some(s)) = ports::latest(sub) {
                    newest[i] = Some(s);
                }
            }
            if last_second.elapsed() >= Duration::from_secs(1) {
                last_second = Instant::now();
                self.second(&newest, t, "running");
            }
        }
        self.second(&newest, t, "ended");
    }

    fn second(&self, newest: &[Option<RoleStats>], t: f64, state: &str) {
        for ((role, _), s) in self.stats.iter().zip(newest) {
            if let Some(s) = s {
                self.timing.log(&RoleTiming {
                    role: role.clone(),
                    cycles: s.cycles,
                    deadline_misses: s.deadline_misses,
                    skipped_deadlines: s.skipped,
                    watchdog_trips: s.watchdog_trips,
                    cpu_s: s.cpu_ns as f64 * 1e-9,
                });
            }
        }
        self.state.log(&RunState {
            stack_id: self.stack_id.clone(),
            state: state.into(),
            t,
            duration_s: self.duration_s,
        });
    }
}
