//! `supervisor bench`: one-way hop latency between two cores by iceoryx2 (busy-poll and event
//! wake-up), a Unix datagram socket (busy-poll) and the shared-atomic floor, all in one run;
//! plus the bare periodic waker of each role. Each figure is half a round trip.

use crate::report::Hist;
use fjstack_contract::messages::HistSummary;
use fjstack_contract::Config;
use fjstack_runtime::floor;
use fjstack_runtime::monotonic_ns;
use fjstack_runtime::ports::{self, Stack};
use fjstack_runtime::stats::LatencyHist;
use serde::Serialize;
use std::collections::BTreeMap;
use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// Round trips per busy-poll measurement.
const TRIPS: u64 = 20_000;
/// Round trips per wake-up measurement (each costs ~100 us here).
const EVENT_TRIPS: u64 = 2_000;

/// Results of `bench`, as in report.json's `bench` object (ns).
#[derive(Debug, Clone, Serialize)]
pub struct Bench {
    /// iceoryx2 publish -> busy-polled receive.
    pub iceoryx2_poll_hop_ns: Hist,
    /// iceoryx2 notify -> blocking listener wake-up.
    pub iceoryx2_event_hop_ns: Hist,
    /// Unix datagram send -> non-blocking spinning receive.
    pub uds_poll_hop_ns: Hist,
    /// Shared atomic store -> spinning load.
    pub atomic_hop_ns: Hist,
    /// iceoryx2 publish -> busy-polled receive of a sensor-sample-sized payload (224 B).
    pub iceoryx2_poll_sample_hop_ns: Hist,
    /// iceoryx2 blackboard (latest value) write -> busy-polled read of the same 224 B.
    pub iceoryx2_blackboard_sample_hop_ns: Hist,
}

/// A payload of a sensor sample's size (224 B), its first word the trip number.
type Sample = [u64; 28];

/// This side's blackboard `mine` (created here, one writer) and the other side's `theirs`
/// (opened once the other side has created it), as a writer and a reader.
fn boards(
    stack: &Stack,
    id: &str,
    mine: &str,
    theirs: &str,
) -> anyhow::Result<(
    iceoryx2::port::writer::Writer<iceoryx2::prelude::ipc::Service, u64>,
    iceoryx2::port::reader::Reader<iceoryx2::prelude::ipc::Service, u64>,
)> {
    use iceoryx2::prelude::*;
    let fail = |e: &dyn std::fmt::Debug| anyhow::anyhow!("blackboard: {e:?}");
    let name = |n: &str| ServiceName::new(&format!("fjstack/{id}/bench/{n}")).map_err(|e| fail(&e));
    let mine = stack
        .node()
        .service_builder(&name(mine)?)
        .blackboard_creator::<u64>()
        .add::<Sample>(0, [0; 28])
        .create()
        .map_err(|e| fail(&e))?;
    let theirs = loop {
        match stack
            .node()
            .service_builder(&name(theirs)?)
            .blackboard_opener::<u64>()
            .open()
        {
            Ok(b) => break b,
            Err(_) => std::thread::sleep(Duration::from_millis(1)),
        }
    };
    Ok((
        mine.writer_builder().create().map_err(|e| fail(&e))?,
        theirs.reader_builder().create().map_err(|e| fail(&e))?,
    ))
}

/// One-way hop of a 224-byte latest value over iceoryx2's blackboard: each side writes its
/// own board (a blackboard has one writer) and spins on the other's, as a consumer of the
/// latest sensor sample would.
fn iceoryx2_blackboard(id: &str) -> anyhow::Result<HistSummary> {
    let fail = |e: &dyn std::fmt::Debug| anyhow::anyhow!("blackboard entry: {e:?}");
    let ready = std::sync::Barrier::new(2);
    std::thread::scope(|s| {
        let pong = s.spawn(|| -> anyhow::Result<()> {
            pinned(1);
            let stack = Stack::join(id, "bench-bbpong")?;
            let (writer, reader) = boards(&stack, id, "bb-pong", "bb-ping")?;
            let out = writer.entry::<Sample>(&0).map_err(|e| fail(&e))?;
            let inp = reader.entry::<Sample>(&0).map_err(|e| fail(&e))?;
            ready.wait();
            for i in 1..=TRIPS + 10 {
                while inp.get()[0] != i {
                    std::hint::spin_loop();
                }
                out.update_with_copy([i; 28]);
            }
            Ok(())
        });
        pinned(0);
        let stack = Stack::join(id, "bench-bbping")?;
        let (writer, reader) = boards(&stack, id, "bb-ping", "bb-pong")?;
        let out = writer.entry::<Sample>(&0).map_err(|e| fail(&e))?;
        let inp = reader.entry::<Sample>(&0).map_err(|e| fail(&e))?;
        ready.wait();
        let mut h = LatencyHist::new();
        for i in 1..=TRIPS + 10 {
            let t0 = monotonic_ns();
            out.update_with_copy([i; 28]);
            while inp.get()[0] != i {
                std::hint::spin_loop();
            }
            if i > 10 {
                h.record((monotonic_ns() - t0) / 2);
            }
        }
        pong.join().expect("pong thread")?;
        Ok(h.summary())
    })
}

/// The busy-poll hop of [`iceoryx2_poll`] with a 224-byte payload.
fn iceoryx2_poll_sample(id: &str) -> anyhow::Result<HistSummary> {
    poll_hop(id, "s", |i| [i; 28], |v: &Sample| v[0])
}

/// A summary kept in ns.
pub fn ns(h: HistSummary) -> Hist {
    let f = |v: u64| v as f64;
    Hist {
        p50: f(h.p50),
        p90: f(h.p90),
        p99: f(h.p99),
        p999: f(h.p999),
        max: f(h.max),
        count: h.count,
    }
}

fn pinned(cpu: usize) {
    core_affinity::set_for_current(core_affinity::CoreId { id: cpu });
}

fn iceoryx2_poll(id: &str) -> anyhow::Result<HistSummary> {
    poll_hop(id, "", |i| i, |v| *v)
}

/// The busy-poll hop of a payload `T` made by `make` from the trip number, which `key` reads
/// back; each side keeps the newest sample only, as a loop does.
fn poll_hop<T: std::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend + Send + 'static>(
    id: &str,
    tag: &str,
    make: impl Fn(u64) -> T + Sync,
    key: impl Fn(&T) -> u64 + Sync,
) -> anyhow::Result<HistSummary> {
    let (ping, pong) = (format!("bench/{tag}ping"), format!("bench/{tag}pong"));
    let ready = std::sync::Barrier::new(2);
    let seen = |rx: &ports::Sub<T>, i: u64| -> anyhow::Result<bool> {
        Ok(ports::latest(rx)?.is_some_and(|v| key(&v) == i))
    };
    std::thread::scope(|s| {
        let pong_thread = s.spawn(|| -> anyhow::Result<()> {
            pinned(1);
            let stack = Stack::join(id, &format!("bench-{tag}pong"))?;
            let rx = stack.subscriber_newest::<T>(&ping)?;
            let tx = stack.publisher::<T>(&pong)?;
            ready.wait();
            for i in 0..TRIPS + 10 {
                while !seen(&rx, i)? {
                    std::hint::spin_loop();
                }
                ports::publish(&tx, make(i))?;
            }
            Ok(())
        });
        pinned(0);
        let stack = Stack::join(id, &format!("bench-{tag}ping"))?;
        let tx = stack.publisher::<T>(&ping)?;
        let rx = stack.subscriber_newest::<T>(&pong)?;
        ready.wait();
        let mut h = LatencyHist::new();
        for i in 0..TRIPS + 10 {
            let t0 = monotonic_ns();
            ports::publish(&tx, make(i))?;
            while !seen(&rx, i)? {
                std::hint::spin_loop();
            }
            if i >= 10 {
                h.record((monotonic_ns() - t0) / 2);
            }
        }
        pong_thread.join().expect("pong thread")?;
        Ok(h.summary())
    })
}

fn iceoryx2_event(id: &str) -> anyhow::Result<HistSummary> {
    let ready = std::sync::Barrier::new(2);
    std::thread::scope(|s| {
        let pong = s.spawn(|| -> anyhow::Result<()> {
            pinned(1);
            let stack = Stack::join(id, "bench-epong")?;
            let l = stack.listener("bench/eping")?;
            let n = stack.notifier("bench/epong")?;
            ready.wait();
            for _ in 0..EVENT_TRIPS + 10 {
                while ports::wait_events(&l, Duration::from_secs(1))? == 0 {}
                ports::notify(&n, 1)?;
            }
            Ok(())
        });
        pinned(0);
        let stack = Stack::join(id, "bench-eping")?;
        let n = stack.notifier("bench/eping")?;
        let l = stack.listener("bench/epong")?;
        ready.wait();
        let mut h = LatencyHist::new();
        for i in 0..EVENT_TRIPS + 10 {
            let t0 = monotonic_ns();
            ports::notify(&n, 1)?;
            while ports::wait_events(&l, Duration::from_secs(1))? == 0 {}
            if i >= 10 {
                h.record((monotonic_ns() - t0) / 2);
            }
        }
        pong.join().expect("pong thread")?;
        Ok(h.summary())
    })
}

fn uds_poll() -> anyhow::Result<HistSummary> {
    let (a, b) = UnixDatagram::pair()?;
    a.set_nonblocking(true)?;
    b.set_nonblocking(true)?;
    std::thread::scope(|s| {
        let pong = s.spawn(|| -> std::io::Result<()> {
            pinned(1);
            let mut buf = [0u8; 8];
            for _ in 0..TRIPS + 10 {
                while b.recv(&mut buf).is_err() {
                    std::hint::spin_loop();
                }
                while b.send(&buf).is_err() {}
            }
            Ok(())
        });
        pinned(0);
        let mut h = LatencyHist::new();
        let mut buf = [0u8; 8];
        for i in 0..TRIPS + 10 {
            let t0 = monotonic_ns();
            while a.send(&i.to_ne_bytes()).is_err() {}
            while a.recv(&mut buf).is_err() {
                std::hint::spin_loop();
            }
            if i >= 10 {
                h.record((monotonic_ns() - t0) / 2);
            }
        }
        pong.join().expect("pong thread")?;
        Ok(h.summary())
    })
}

/// Runs every measurement; the stack id isolates the iceoryx2 services.
pub fn run(id: &str) -> anyhow::Result<Bench> {
    let poll = iceoryx2_poll(id);
    let event = iceoryx2_event(id);
    let sample = iceoryx2_poll_sample(id);
    let board = iceoryx2_blackboard(id);
    ports::remove_stack_files(id);
    Ok(Bench {
        iceoryx2_poll_hop_ns: ns(poll?),
        iceoryx2_event_hop_ns: ns(event?),
        uds_poll_hop_ns: ns(uds_poll()?),
        atomic_hop_ns: ns(floor::atomic_handoff((0, 1), TRIPS).summary()),
        iceoryx2_poll_sample_hop_ns: ns(sample?),
        iceoryx2_blackboard_sample_hop_ns: ns(board?),
    })
}

/// The floor of a configuration's roles: bare wakers with each role's real-time settings,
/// all running at once.
pub fn waker_floor(
    config: &Config,
    controller: fjstack_contract::Controller,
    duration: Duration,
) -> BTreeMap<String, fjstack_runtime::floor::WakerFloor> {
    let rt = &config.realtime;
    let period = |hz: u32| 1_000_000_000 / u64::from(hz);
    let mut specs = vec![
        (
            "plant".to_owned(),
            config.plant_realtime().clone(),
            period(rt.sensor_rate),
        ),
        (
            "position-loop".to_owned(),
            rt.position.clone(),
            period(config.rates.position),
        ),
    ];
    if controller.uses_current_loop() {
        specs.push((
            "torque-loop".to_owned(),
            rt.torque.clone(),
            period(config.rates.torque),
        ));
    }
    if config.runs_current_loop(controller) {
        specs.push((
            "current-loop".to_owned(),
            rt.current.clone(),
            period(config.rates.switching),
        ));
    }
    if !controller.uses_current_loop() {
        specs.push((
            "torque-loop".to_owned(),
            rt.current.clone(),
            period(config.rates.switching),
        ));
    }
    floor::wakers(&specs, duration).into_iter().collect()
}

/// The report's view of a floor: waker lateness in us and deadlines, the handoff in ns.
pub fn floor_report(
    wakers: &BTreeMap<String, fjstack_runtime::floor::WakerFloor>,
    handoff: &LatencyHist,
) -> crate::report::Floor {
    crate::report::Floor {
        waker_lateness_us: wakers
            .iter()
            .map(|(n, f)| (n.clone(), f.lateness.summary().into()))
            .collect(),
        waker_deadlines: wakers
            .iter()
            .map(|(n, f)| (n.clone(), deadlines(f)))
            .collect(),
        handoff_ns: ns(handoff.summary()),
    }
}

fn deadlines(f: &fjstack_runtime::floor::WakerFloor) -> crate::report::Deadlines {
    crate::report::Deadlines {
        cycles: f.cycles,
        skipped: f.skipped,
        misses: f.misses,
    }
}

/// Runs `bench` and writes `report.json` into `out`; returns the human summary.
pub fn execute(config: &Config, out: &std::path::Path) -> anyhow::Result<String> {
    use anyhow::Context;
    use std::fmt::Write;
    let id = format!("bench{}", std::process::id());
    let bench = run(&id)?;
    let floor = waker_floor(
        config,
        fjstack_contract::Controller::Sme,
        Duration::from_secs(1),
    );
    let wakers: BTreeMap<String, Hist> = floor
        .iter()
        .map(|(n, f)| (n.clone(), f.lateness.summary().into()))
        .collect();
    let counts: BTreeMap<String, crate::report::Deadlines> = floor
        .iter()
        .map(|(n, f)| (n.clone(), deadlines(f)))
        .collect();
    let handoff = bench.atomic_hop_ns;
    let report = serde_json::json!({
        "schema": crate::report::SCHEMA,
        "profile": config.profile.name(),
        "clock": "bench",
        "bench": bench,
        "floor": { "waker_lateness_us": wakers, "waker_deadlines": counts, "handoff_ns": handoff },
    });
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "one-way hop between CPU 0 and CPU 1 (ns)   p50      p99    p99.9       max"
    );
    for (name, h) in [
        ("iceoryx2 busy-poll", &bench.iceoryx2_poll_hop_ns),
        ("iceoryx2 event wake-up", &bench.iceoryx2_event_hop_ns),
        ("Unix datagram busy-poll", &bench.uds_poll_hop_ns),
        ("shared atomic (floor)", &bench.atomic_hop_ns),
        (
            "iceoryx2 busy-poll, 224 B",
            &bench.iceoryx2_poll_sample_hop_ns,
        ),
        (
            "iceoryx2 blackboard, 224 B",
            &bench.iceoryx2_blackboard_sample_hop_ns,
        ),
    ] {
        let _ = writeln!(
            s,
            "  {name:<38} {:>7.0} {:>8.0} {:>8.0} {:>9.0}",
            h.p50, h.p99, h.p999, h.max
        );
    }
    let p = bench.iceoryx2_poll_hop_ns.p50;
    let _ = writeln!(
        s,
        "  ratios at p50: iceoryx2 / atomic {:.1}x, Unix socket / iceoryx2 {:.1}x",
        p / bench.atomic_hop_ns.p50.max(1.0),
        bench.uds_poll_hop_ns.p50 / p.max(1.0)
    );
    let _ = writeln!(
        s,
        "bare waker with each role's settings, all at once   lateness p50 / p99 / max (us)   skipped  missed  of"
    );
    for (name, h) in &wakers {
        let c = &counts[name];
        let _ = writeln!(
            s,
            "  {name:<48} {:>7.1} {:>8.1} {:>8.1}  {:>8} {:>7} {:>7}",
            h.p50, h.p99, h.max, c.skipped, c.misses, c.cycles
        );
    }
    Ok(s)
}
