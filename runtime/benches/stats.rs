//! What measuring costs a loop: one cycle's statistics (wake lateness, period, compute time
//! with its extra clock read, two hops) with `realtime.stats` on against off. Read the
//! difference against a cycle of 50 us (20 kHz).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use fjstack_contract::messages::hist;
use fjstack_runtime::monotonic_ns;
use fjstack_runtime::stats::Timers;

/// Lateness, compute and hop values spread over a few decades, as a loop sees them.
fn values() -> Vec<u64> {
    let mut x = 0x2545_f491_4f6c_dd1d_u64;
    (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            200 + x % 40_000
        })
        .collect()
}

fn one_cycle(t: &mut Timers, deadline: u64, v: &[u64]) {
    let woke = deadline + v[0];
    t.wake(deadline, woke);
    t.record(hist::HOP_SENSORS, v[1]);
    t.record(hist::HOP_UPSTREAM, v[2]);
    // The compute time needs a clock read of its own.
    t.record(hist::COMPUTE, monotonic_ns().wrapping_sub(woke) & 0xffff);
}

fn stats(c: &mut Criterion) {
    let v = values();
    for (name, enabled) in [("cycle stats on", true), ("cycle stats off", false)] {
        let mut t = Timers {
            enabled,
            ..Timers::default()
        };
        let (mut i, mut deadline) = (0usize, 1_000_000u64);
        c.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 3) % (v.len() - 3);
                deadline += 50_000;
                one_cycle(black_box(&mut t), deadline, &v[i..i + 3]);
            })
        });
    }
}

criterion_group!(benches, stats);
criterion_main!(benches);
