//! The runtime shared by every role: injected clocks and the multi-rate schedule that the
//! offline and lockstep clocks share (DESIGN.md section 2).

pub mod clock;
pub mod schedule;

pub use clock::{Clock, MonotonicClock, SimClock};
pub use schedule::{Mailbox, Schedule};
