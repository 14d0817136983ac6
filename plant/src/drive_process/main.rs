//! The drive process: an emulated servo drive in the plant's place (see `run.rs`).

mod lockstep;
mod realtime;
mod run;

// Counts allocations after start-up (for the allocation test); otherwise the system's.
#[global_allocator]
static ALLOC: fjstack_runtime::alloc_count::CountingAlloc =
    fjstack_runtime::alloc_count::CountingAlloc;

fn main() -> std::process::ExitCode {
    fjstack_runtime::process::exit_code("drive", run::run())
}
