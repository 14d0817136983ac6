//! Whether a real-time schedule can be held on this machine, judged from the bare wakers the
//! run measures anyway (the floor): before the stack starts, a warning per role whose rate its
//! waker could not hold; after the run, a one-line verdict on the timing table.

use crate::report::{Deadlines, Timing};
use fjstack_contract::{Config, Controller};
use fjstack_runtime::floor::WakerFloor;
use std::collections::BTreeMap;

/// A bare waker that misses more than this share of its deadlines cannot carry a role.
const MAX_FLOOR_MISSES: f64 = 0.05;
/// Innermost misses up to this multiple of its bare waker's count as held.
const HELD_RATIO: f64 = 1.5;

/// The rate in Hz of each role's waker in this configuration.
fn rates(config: &Config, controller: Controller) -> BTreeMap<&'static str, f64> {
    let mut r = BTreeMap::from([
        ("plant", f64::from(config.realtime.sensor_rate)),
        ("position-loop", f64::from(config.rates.position)),
    ]);
    if controller.uses_current_loop() {
        r.insert("torque-loop", f64::from(config.rates.torque));
        if config.runs_current_loop(controller) {
            r.insert("current-loop", f64::from(config.rates.switching));
        }
    } else {
        r.insert("torque-loop", f64::from(config.rates.switching));
    }
    r
}

/// One warning per role whose bare waker, with the role's period and settings, missed more
/// than 5 % of its deadlines.
pub fn judge(
    config: &Config,
    controller: Controller,
    wakers: &BTreeMap<String, WakerFloor>,
) -> Vec<String> {
    let hz = rates(config, controller);
    wakers
        .iter()
        .filter_map(|(name, f)| {
            let d = Deadlines {
                cycles: f.cycles,
                skipped: f.skipped,
                misses: f.misses,
            };
            let rate = d.miss_rate();
            (rate > MAX_FLOOR_MISSES).then(|| {
                format!(
                    "{name} at {:.0} Hz: a bare waker with its settings missed {:.1} % of its deadlines here (p50 lateness {:.1} us); this machine cannot hold that rate, expect a degraded run",
                    hz.get(name.as_str()).copied().unwrap_or(0.0),
                    100.0 * rate,
                    f.lateness.summary().p50 as f64 * 1e-3
                )
            })
        })
        .collect()
}

/// The verdict on a run's timing: held, or degraded and why.
pub fn verdict(t: &Timing, inner: &str) -> String {
    let (Some(r), Some(f)) = (
        t.roles.get(inner),
        t.floor.as_ref().and_then(|f| f.waker_deadlines.get(inner)),
    ) else {
        return "timing: no verdict (no floor measured)".into();
    };
    let own = Deadlines {
        cycles: r.cycles,
        skipped: r.skipped_deadlines,
        misses: r.deadline_misses,
    };
    let ratio = own.miss_rate() / f.miss_rate().max(1e-9);
    if f.miss_rate() > MAX_FLOOR_MISSES {
        return format!(
            "timing: degraded: this machine cannot hold the innermost loop ({inner}) at its rate: its bare waker missed {:.1} % of its deadlines, the loop {:.1} %; {} watchdog trips",
            100.0 * f.miss_rate(),
            100.0 * own.miss_rate(),
            t.watchdog_trips
        );
    }
    if own.miss_rate() <= f.miss_rate() * HELD_RATIO || own.misses == 0 {
        format!(
            "timing: held: the innermost loop ({inner}) missed {:.2} % of its deadlines, {:.1}x its bare waker's {:.2} %",
            100.0 * own.miss_rate(),
            ratio,
            100.0 * f.miss_rate()
        )
    } else {
        format!(
            "timing: degraded: the innermost loop ({inner}) missed {:.2} % of its deadlines, {:.1}x its bare waker's {:.2} % (held means at most {HELD_RATIO}x); {} watchdog trips",
            100.0 * own.miss_rate(),
            ratio,
            100.0 * f.miss_rate(),
            t.watchdog_trips
        )
    }
}
