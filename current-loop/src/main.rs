//! The current-loop process: a thin adapter around [`CurrentRole`] (see `run.rs`).

mod run;

fn main() -> std::process::ExitCode {
    fjstack_runtime::process::exit_code("current-loop", run::run())
}
