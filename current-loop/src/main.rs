//! The current-loop process: a thin adapter around [`CurrentRole`], the sliding-mode current
//! law (see `run.rs`).

mod run;

// Counts allocations after start-up (for the allocation test); otherwise the system's.
#[global_allocator]
static ALLOC: fjstack_runtime::alloc_count::CountingAlloc =
    fjstack_runtime::alloc_count::CountingAlloc;

fn main() -> std::process::ExitCode {
    fjstack_runtime::process::exit_code(
        "current-loop",
        run::run::<fjstack_current_loop::CurrentRole>(),
    )
}
