//! The plant process: the emulated robot, motors and inverters (see `run.rs`).

mod live;
mod lockstep;
mod realtime;
mod run;

fn main() -> std::process::ExitCode {
    fjstack_runtime::process::exit_code("plant", run::run())
}
