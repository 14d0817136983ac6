//! The `current-loop-foc` process: the current loop's role with the classical law,
//! [`FocRole`] (dq PI + space-vector PWM, duty cycles out). Swap it in with
//! `[command] current-loop = ["/path/to/current-loop-foc"]`.

#[path = "run.rs"]
mod run;

// Counts allocations after start-up (for the allocation test); otherwise the system's.
#[global_allocator]
static ALLOC: fjstack_runtime::alloc_count::CountingAlloc =
    fjstack_runtime::alloc_count::CountingAlloc;

fn main() -> std::process::ExitCode {
    fjstack_runtime::process::exit_code(
        "current-loop-foc",
        run::run::<fjstack_current_loop::FocRole>(),
    )
}
