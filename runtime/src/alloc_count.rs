//! A counting global allocator for the role processes, so that a test can prove the real
//! process cycle (waker, ports, mailboxes, law, statistics) allocates nothing after start-up
//! but iceoryx2's one allocation per loan (iceoryx2.md, upstream issue 101). Counting is
//! armed when the run begins and disarmed when the loop ends; armed, it costs one relaxed
//! atomic add per allocation, and nothing else on the hot path.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};

/// The system allocator, counting while armed. Install with `#[global_allocator]`.
pub struct CountingAlloc;

static ARMED: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);
static PUBLISHES: AtomicU64 = AtomicU64::new(0);

#[inline]
fn count() {
    if ARMED.load(Relaxed) {
        ALLOCS.fetch_add(1, Relaxed);
    }
}

// SAFETY: every call defers to the system allocator with the same arguments; only counts.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

/// Starts (true) or stops (false) counting.
pub fn arm(on: bool) {
    ARMED.store(on, Relaxed);
}

/// Notes a publish (one iceoryx2 loan) while armed.
#[inline]
pub fn note_publish() {
    if ARMED.load(Relaxed) {
        PUBLISHES.fetch_add(1, Relaxed);
    }
}

/// Allocations and publishes counted while armed.
pub fn counts() -> (u64, u64) {
    (ALLOCS.load(Relaxed), PUBLISHES.load(Relaxed))
}
