//! No allocation on a loop's hot path after start-up: a counting global allocator around each
//! role's per-cycle work (the law step, the plant's integration and recording, the waker, the
//! port operations), and the role processes themselves counting their whole loop. iceoryx2 0.10 allocates once per loan (iceoryx2.md, upstream issue
//! 101); that allocation is counted separately and must be exactly one per publish.

use fjstack_contract::messages::{services, SensorSample};
use fjstack_contract::{Config, Controller, Profile};
use fjstack_current_loop::CurrentRole;
use fjstack_plant::{Plant, PlantRole};
use fjstack_position_loop::{Circle, PositionRole};
use fjstack_recorder::Recorder;
use fjstack_runtime::ports::{self, Stack};
use fjstack_runtime::{monotonic_ns, Periodic, WaitStrategy};
use fjstack_torque_loop::{TorqueOutput, TorqueRole};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: defers to the system allocator; only counts, per thread.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(Cell::get)
}

/// Allocations made by `f` on this thread.
fn count(f: impl FnOnce()) -> u64 {
    let before = allocs();
    f();
    allocs() - before
}

/// Every role's step, the plant's integration and the recorder, over a whole 4-s case at the
/// real schedule, after one warm-up tick: zero allocations.
#[test]
fn role_steps_do_not_allocate() {
    for ctrl in Controller::ALL {
        let config = Config::preset(Profile::Default);
        let circle = Circle::new(config.trajectory.clone(), config.plant.link_length);
        let mut plant = PlantRole::new(
            Plant::new(config.plant.clone(), circle.at(0.0).q),
            1.0 / f64::from(config.rates.switching),
        );
        let mut position = PositionRole::new(&config);
        let mut torque = TorqueRole::new(&config, ctrl);
        let mut current = CurrentRole::new();
        let mut recorder = Recorder::new(&config);
        let (mut sp, mut cs) = (None, None);
        let mut tick = |k: u64| {
            let s = plant.sample(k, k as f64 / 20_000.0);
            if k.is_multiple_of(20) {
                let out = position.step(&s);
                recorder.on_setpoint(&out);
                sp = Some(out);
            }
            let mut cmd = None;
            if k.is_multiple_of(2) || ctrl == Controller::Erf {
                match torque.step(&s, sp.as_ref()) {
                    TorqueOutput::Current(c) => cs = Some(c),
                    TorqueOutput::Switch(c) => cmd = Some(c),
                }
            }
            let cmd = cmd.unwrap_or_else(|| current.step(&s, cs.as_ref()));
            plant.command(&cmd);
            recorder.on_tick(&s, &(&cmd).into(), circle.angles_at(s.t));
            plant.advance(50e-6, 2);
        };
        tick(0);
        let n = count(|| (1..80_000).for_each(&mut tick));
        assert_eq!(n, 0, "{ctrl}: {n} allocations in 80000 ticks");
    }
}

/// The periodic waker allocates nothing.
#[test]
fn waker_does_not_allocate() {
    let mut p = Periodic::new(monotonic_ns(), 0, 100_000, WaitStrategy::Sleep, 0);
    p.wait();
    assert_eq!(
        count(|| (0..200).for_each(|_| {
            p.wait();
        })),
        0
    );
}

/// Publish and take-latest over iceoryx2 after start-up: receive allocates nothing, each
/// publish allocates exactly once (the loan's bookkeeping inside iceoryx2 0.10). Events
/// (notify, try_wait) allocate nothing.
#[test]
fn ports_allocate_only_the_iceoryx2_loan() {
    let id = format!("t{}-alloc", std::process::id());
    {
        let stack = Stack::join(&id, "alloc-test").unwrap();
        let publisher = stack.publisher::<SensorSample>(services::SENSORS).unwrap();
        let subscriber = stack.subscriber::<SensorSample>(services::SENSORS).unwrap();
        let notifier = stack.notifier(services::DONE).unwrap();
        let listener = stack.listener(services::DONE).unwrap();
        let mut sample = PlantRole::new(
            Plant::new(Config::preset(Profile::Default).plant, [0.0, 1.0]),
            5e-5,
        )
        .sample(0, 0.0);
        // Start-up: the first exchange maps the peer's memory.
        for _ in 0..3 {
            ports::publish(&publisher, sample).unwrap();
            ports::latest(&subscriber).unwrap();
            ports::notify(&notifier, 1).unwrap();
            ports::take_events(&listener).unwrap();
        }
        let n = 1000;
        let rx = count(|| {
            for _ in 0..n {
                assert!(ports::latest(&subscriber).unwrap().is_none());
            }
        });
        assert_eq!(rx, 0, "receive allocated");
        let tx = count(|| {
            for k in 0..n {
                sample.header.tick = k;
                ports::publish(&publisher, sample).unwrap();
                ports::latest(&subscriber).unwrap().unwrap();
            }
        });
        assert_eq!(
            tx, n,
            "expected one allocation per loan, got {tx} for {n} publishes"
        );
        let ev = count(|| {
            for _ in 0..n {
                ports::notify(&notifier, 1).unwrap();
                ports::take_events(&listener).unwrap();
            }
        });
        assert_eq!(ev, 0, "events allocated {ev} times");
    }
    ports::remove_stack_files(&id);
    assert!(ports::stack_files(&id).is_empty());
}

/// The real role processes, whole: waker, ports, mailboxes, upstream inputs, the plant's
/// live integration and watchdog, the statistics sent once a second, the law. After a
/// warm-up of 100 cycles (iceoryx2 connects its ports as they first meet) every allocation
/// of each role's loop is one of iceoryx2's loans: exactly one per publish. Each role counts
/// itself (`FJSTACK_ALLOC_REPORT`) and says so when it ends.
#[test]
fn real_role_processes_allocate_only_their_loans() {
    let dir = fjstack_tests::Scratch::new("alloc");
    for (clock, ctrl, roles) in [
        ("lockstep", "sme", 4),
        ("realtime", "sme", 4),
        ("lockstep", "erf", 3),
        ("realtime", "erf", 3),
    ] {
        let id = fjstack_tests::stack_id(&format!("alloc-{clock}-{ctrl}"));
        let out = std::process::Command::new(fjstack_tests::bin("supervisor"))
            .args([
                "run",
                "--clock",
                clock,
                "--controller",
                ctrl,
                "--duration",
                "1",
            ])
            .args(["--stack-id", &id, "--out", &dir.arg(&id)])
            .env("FJSTACK_ALLOC_REPORT", "1")
            .output()
            .expect("supervisor starts");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{clock} {ctrl}: {err}");
        let lines: Vec<&str> = err
            .lines()
            .filter(|l| l.contains(": hot path after"))
            .collect();
        assert_eq!(lines.len(), roles, "{clock} {ctrl}: {err}");
        for line in lines {
            // "<role>: hot path after 100 cycles: A allocations, P publishes, C cycles"
            let nums: Vec<u64> = line
                .rsplit(": ")
                .next()
                .unwrap()
                .split(", ")
                .map(|w| w.split(' ').next().unwrap().parse().unwrap())
                .collect();
            let (allocs, publishes, cycles) = (nums[0], nums[1], nums[2]);
            // At least half of the 1-s run after the warm-up: a host stall skips deadlines.
            assert!(
                cycles >= 400,
                "{clock} {ctrl}: too few cycles counted: {line}"
            );
            assert!(publishes >= cycles, "{clock} {ctrl}: {line}");
            assert_eq!(allocs, publishes, "{clock} {ctrl}: {line}");
        }
        fjstack_tests::assert_clean(&id);
    }
}
