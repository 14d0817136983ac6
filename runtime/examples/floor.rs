//! Bare wakers with given settings, in threads of one process (as `supervisor bench` runs them).
use fjstack_contract::realtime::{RealtimeParams, RoleRealtime};
use std::time::Duration;

fn main() {
    let rt = RealtimeParams::default();
    let all = std::env::args().nth(1).as_deref() == Some("all");
    let mut specs: Vec<(String, RoleRealtime, u64)> =
        vec![("plant".into(), rt.plant.clone(), 50_000)];
    if all {
        specs.push(("current".into(), rt.current.clone(), 50_000));
        specs.push(("torque".into(), rt.torque.clone(), 100_000));
        specs.push(("position".into(), rt.position.clone(), 1_000_000));
    }
    for (n, f) in fjstack_runtime::floor::wakers(&specs, Duration::from_secs(1)) {
        let h = f.lateness.summary();
        println!(
            "{n}: p50 {} p99 {} max {} count {}, skipped {} missed {}",
            h.p50, h.p99, h.max, h.count, f.skipped, f.misses
        );
    }
}
