//! `supervisor sweep`: the controller over a parameter envelope, not at one point. A sweep
//! file lays `[base]` over the profile (as `--config` does), varies the keys of `[vary]` over
//! their full cross product, and runs the `[cases]` of every combination offline. Every
//! combination is built and checked before anything runs.

mod exec;
mod plan;

pub use exec::{execute, merge, SweepReport};
pub use plan::{plan, Combination, Shard, SweepPlan};

/// Schema name of `sweep.json`.
pub const SCHEMA: &str = "fjstack.sweep.v1";

use crate::cli::{SweepArgs, UsageError};
use anyhow::Context;

/// The margin plot of `spec` (`A2:KEY_X,KEY_Y`), checked against the sweep's keys.
fn plot_spec<'a>(
    spec: Option<&'a str>,
    keys: &'a [String],
) -> Result<Option<(&'a str, &'a str, &'a str)>, UsageError> {
    let Some(spec) = spec else {
        return Ok((keys.len() >= 2).then(|| ("A2", keys[0].as_str(), keys[1].as_str())));
    };
    let bad = || {
        UsageError::Option(format!(
            "--plot {spec}: expected A<n>:KEY_X,KEY_Y with two varied keys"
        ))
    };
    let (id, axes) = spec.split_once(':').ok_or_else(bad)?;
    let (x, y) = axes.split_once(',').ok_or_else(bad)?;
    if !id.starts_with('A') || !keys.iter().any(|k| k == x) || !keys.iter().any(|k| k == y) {
        return Err(bad());
    }
    Ok(Some((id, x, y)))
}

/// `supervisor sweep`: runs a sweep file (or a shard of it), or merges shard outputs; writes
/// sweep.json, sweep.csv and the margin plot into `--out` and prints the summary.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let report = if args.merge.is_empty() {
        let file = args
            .file
            .as_deref()
            .expect("clap requires FILE without --merge");
        let plan = plan(file, args.profile, args.shard)?;
        plot_spec(args.plot.as_deref(), &plan.keys)?;
        let jobs = args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        execute(&plan, jobs, args.progress)
    } else {
        let parts = args
            .merge
            .iter()
            .map(|d| {
                let p = d.join("sweep.json");
                let text = std::fs::read_to_string(&p)
                    .with_context(|| format!("reading {}", p.display()))?;
                serde_json::from_str::<SweepReport>(&text)
                    .with_context(|| format!("parsing {}", p.display()))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        merge(parts)?
    };
    let plot = plot_spec(args.plot.as_deref(), &report.keys)?;
    let files = exec::write(&args.out, &report, plot)?;
    print!("{}", exec::summary(&report));
    for f in files.iter().filter(|f| f.ends_with(".svg")) {
        println!("plot: {f}");
    }
    println!("sweep: {}", args.out.join("sweep.json").display());
    eprintln!(
        "sweep: {:.1} s of wall time",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
