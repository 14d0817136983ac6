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
            // Phase alignment (the way EtherCAT masters shift the sync point), staggered so
            // that no two loops of CPU 0 are due at once: the plant samples at 0 (and every
            // 50 us), the innermost loop wakes 10 us later on the fresh sample, the position
            // loop at 20 us, the torque loop at 40 us once the position loop's output is out
            // (about 32 us), and the innermost loop's next wake (60 us) takes the torque
            // loop's output. Measured (4-s SME runs): against waking all three together at
            // 10 us the innermost loop's wake lateness p50 falls from ~10 us to 0.1 us, with
            // fewer watchdog trips and equal tracking, for a position-to-actuation latency of
            // ~62 us p50 instead of ~35 us; the torque loop at 40 us instead of 30 us halves
            // its lateness p99 (11-12 us against 20 us) and the position loop's compute time
            // (its 30-us neighbour's timer interrupt no longer lands inside it).
            plant: role(WaitStrategy::Spin, 0, 1, 0.0),
            position: role(WaitStrategy::Sleep, 76, 0, 20.0),
            torque: role(WaitStrategy::Sleep, 75, 0, 40.0),
            current: RoleRealtime {
                margin_us: 40.0,
                ..role(WaitStrategy::Hybrid, 70, 0, 10.0)
            },
            sensor_rate: 20_000,
            watchdog_periods: 2,
            mlockall: true,
            required: false,
            cpu_dma_latency: true,
            stats: true,
        }
    }
}
