//! The fjstack supervisor as a library: the offline simulator, the report, the criteria of
//! MODEL.md section 8, plots and telemetry. The `supervisor` binary is a thin CLI over it.

pub mod bench;
pub mod child;
pub mod cli;
pub mod criteria;
pub mod ending;
pub mod feasibility;
pub mod live;
pub mod liveness;
pub mod monitor;
pub mod outcome;
pub mod outputs;
pub mod plots;
pub mod procfs;
pub mod progress;
pub mod recording;
pub mod report;
pub mod review;
pub mod run;
pub mod signals;
pub mod sim;
pub mod simulate;
pub mod stack;
pub mod stacks;
pub mod summary;
pub mod sweep;
