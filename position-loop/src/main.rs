//! The position-loop process: a thin adapter around [`PositionRole`] (see `run.rs`).

mod run;

fn main() -> std::process::ExitCode {
    fjstack_runtime::process::exit_code("position-loop", run::run())
}
