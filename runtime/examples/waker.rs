//! A bare periodic waker at a given rate and wait strategy: the machine's floor for a loop.
//! Usage: waker <rate-hz> <sleep|hybrid|spin> <priority> <cpu> <seconds>

use fjstack_contract::realtime::RoleRealtime;
use fjstack_runtime::{monotonic_ns, Periodic, WaitStrategy};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let rate: u64 = a.get(1).and_then(|v| v.parse().ok()).unwrap_or(20_000);
    let wait = match a.get(2).map(String::as_str) {
        Some("sleep") => WaitStrategy::Sleep,
        Some("spin") => WaitStrategy::Spin,
        _ => WaitStrategy::Hybrid,
    };
    let priority: u8 = a.get(3).and_then(|v| v.parse().ok()).unwrap_or(80);
    let cpu: i32 = a.get(4).and_then(|v| v.parse().ok()).unwrap_or(1);
    let secs: f64 = a.get(5).and_then(|v| v.parse().ok()).unwrap_or(2.0);
    let s = RoleRealtime {
        wait,
        priority,
        cpu,
        margin_us: 20.0,
        phase_us: 0.0,
    };
    for r in fjstack_runtime::rt::apply(&s, true) {
        eprintln!("refused: {r}");
    }
    let _dma = fjstack_runtime::rt::hold_cpu_dma_latency();
    let period = 1_000_000_000 / rate;
    let mut p = Periodic::new(monotonic_ns(), period, period, wait, 20_000);
    let n = (secs * rate as f64) as u64;
    let (mut cycles, mut skipped, mut late) = (0u64, 0u64, Vec::with_capacity(n as usize));
    loop {
        let w = p.wait();
        skipped += w.skipped;
        cycles += 1;
        late.push(w.woke_ns - w.deadline_ns);
        if w.n >= n {
            break;
        }
    }
    late.sort_unstable();
    let q = |f: f64| late[((late.len() as f64 - 1.0) * f) as usize] as f64 / 1e3;
    println!(
        "{rate} Hz {wait:?}: cycles {cycles} skipped {skipped} lateness us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1}",
        q(0.5), q(0.99), q(0.999), q(1.0)
    );
}
