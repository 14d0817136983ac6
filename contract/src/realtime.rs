//! Real-time settings per role (DESIGN.md section 5), part of the configuration.
//!
//! The defaults are chosen for a 2-vCPU VM without PREEMPT_RT (machine.md): at most one
//! process may spin, a sleep/wake costs 20-25 us of CPU, and host stalls of several ms happen
//! whatever is set. The plant and the current loop run at the switching rate with the hybrid
//! The plant is the one spinner (CPU 1): it integrates to the present and applies a command the
//! moment it arrives. It spins under the default policy, not SCHED_FIFO: a FIFO spinner is
//! throttled for 50 ms every second (sched_rt_runtime_us = 950000), which measured as 3000
//! skipped periods in 4 s against 135 for the same loop under SCHED_OTHER on its own core. The innermost control loop (current loop, or the ERF torque loop) uses
//! the hybrid wait on CPU 0 with a margin above this VM's typical wake-up latency (~40 us);
//! the torque and position loops sleep on CPU 0 at higher priorities than the hybrid loop, so
//! that their wake-ups preempt its spin.

use serde::{Deserialize, Serialize};

/// How a loop waits for its next deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// clock_nanosleep to the absolute deadline.
    Sleep,
    /// Sleep to the deadline minus `margin`, then spin.
    Hybrid,
    /// Spin on the clock (one spinner per 2 cores at most).
    Spin,
}

/// Real-time settings of one role.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RoleRealtime {
    /// Wait strategy.
    pub wait: WaitStrategy,
    /// SCHED_FIFO priority 1-99; 0 leaves the default policy.
    pub priority: u8,
    /// CPU to pin to; -1 leaves the affinity alone.
    pub cpu: i32,
    /// Spin margin of the hybrid wait (us).
    pub margin_us: f64,
    /// Phase offset of the role's deadlines within its period (us).
    pub phase_us: f64,
}

/// Real-time settings of the stack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RealtimeParams {
    /// The plant process.
    pub plant: RoleRealtime,
    /// The position loop.
    pub position: RoleRealtime,
    /// The torque loop.
    pub torque: RoleRealtime,
    /// The current loop.
    pub current: RoleRealtime,
    /// Rate at which the plant integrates to the present and publishes sensor samples (Hz).
    pub sensor_rate: u32,
    /// Inverter watchdog: switching periods without a fresh command before all switches
    /// open (MODEL.md 12: 2 was best; 0 disables the watchdog).
    pub watchdog_periods: u32,
    /// Lock all memory (mlockall) in every role.
    pub mlockall: bool,
    /// Fail instead of going on when a setting is refused.
    pub required: bool,
    /// Hold /dev/cpu_dma_latency at 0 while the stack runs.
    pub cpu_dma_latency: bool,
    /// Record latency histograms in every role (off: to measure what measuring costs).
    pub stats: bool,
    /// Seconds of the machine's floor (bare wakers) measured in a real-time run, half before
    /// the stack starts and half after it ends: the misses of a 20-kHz waker in 1 s are a few
    /// dozen, so ratios to them are coarse; more seconds make them finer.
    pub floor_s: f64,
}

impl Default for RealtimeParams {
    fn default() -> Self {
        let role = |wait, priority, cpu, phase_us| RoleRealtime {
            wait,
            priority,
            cpu,
            margin_us: 20.0,
            phase_us,
        };
        Self {
            // Measured on the 2-vCPU development VM (README, "Real-time settings per role"):
            // the innermost loop owns CPU 1 and spins there at the default policy, alone, so
            // nothing of the stack preempts it; the plant, the position loop and the torque
            // loop share CPU 0. The plant sleeps to 25 us before its tick and spins the rest
            // at FIFO 78, so its samples come on time whatever the loops do; because it dates
            // every command by its publication stamp, it does not have to watch for them.
            // Phases (the way EtherCAT masters shift the sync point): the plant samples at 0
            // and every 50 us; the innermost loop wakes 10 us later on the fresh sample; the
            // position loop is due at 5 us (its wake-up costs CPU 0 about 20 us, so it runs
            // at about 25 us on the sample of 0); the torque loop is due at 32 us and runs at
            // about 52 us on the position loop's fresh output; the innermost loop's wake at
            // 60 us takes the torque loop's output: about 60 us from sample to actuation.
            plant: RoleRealtime {
                margin_us: 25.0,
                ..role(WaitStrategy::Hybrid, 78, 0, 0.0)
            },
            position: role(WaitStrategy::Sleep, 76, 0, 5.0),
            torque: role(WaitStrategy::Sleep, 75, 0, 32.0),
            current: role(WaitStrategy::Spin, 0, 1, 10.0),
            sensor_rate: 20_000,
            watchdog_periods: 2,
            mlockall: true,
            required: false,
            cpu_dma_latency: true,
            stats: true,
            floor_s: 1.0,
        }
    }
}
