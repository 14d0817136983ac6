//! The runtime shared by every role: injected clocks, the multi-rate schedule that the
//! offline and lockstep clocks share (DESIGN.md section 2), the periodic waker, real-time
//! setup and the iceoryx2 ports.

pub mod alloc_count;
pub mod clock;
pub mod cycles;
pub mod fault;
pub mod floor;
pub mod periodic;
pub mod ports;
pub mod process;
pub mod rt;
pub mod schedule;
pub mod stats;

pub use clock::{monotonic_ns, process_cpu_ns, Clock, MonotonicClock, SimClock};
pub use periodic::{Periodic, WaitStrategy, Wake};
pub use ports::{PortError, Stack};
pub use schedule::{Mailbox, Schedule};
