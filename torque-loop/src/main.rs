//! The torque-loop process: a thin adapter around [`TorqueRole`] (see `run.rs`).

mod run;

fn main() -> std::process::ExitCode {
    fjstack_runtime::process::exit_code("torque-loop", run::run())
}
