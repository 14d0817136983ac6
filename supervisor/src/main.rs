//! `supervisor`: parse, validate, run. Usage errors exit with 2 and one line on stderr.

use anyhow::Result;
use clap::{CommandFactory, Parser};
use fjstack_supervisor::cli::{Cli, Command, UsageError};
use fjstack_supervisor::{simulate, summary};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            let text = e.to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: bad arguments"));
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) if e.downcast_ref::<UsageError>().is_some() => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Sim(args) => {
            let plan = simulate::plan(&args)?;
            let report = simulate::execute(&plan)?;
            done(&plan.out, args.json, || summary::render(&report))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => {
            let plan = fjstack_supervisor::run::plan(&args)?;
            fjstack_supervisor::signals::catch();
            let (report, code) = fjstack_supervisor::run::execute(&plan)?;
            done(&plan.out, args.json, || summary::render(&report))?;
            Ok(ExitCode::from(code))
        }
        Command::Sweep(args) => {
            fjstack_supervisor::sweep::run(&args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(args) => {
            let config =
                fjstack_supervisor::cli::load_config(args.config.as_deref(), args.profile)?;
            let report = fjstack_supervisor::bench::execute(&config, &args.out)?;
            done(&args.out, args.json, || report)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Report(args) => {
            let text = match &args.other {
                None => fjstack_supervisor::review::single(&args.dir)?,
                Some(b) => fjstack_supervisor::review::compare(&args.dir, b)?,
            };
            print!("{text}");
            Ok(ExitCode::SUCCESS)
        }
        Command::Completions(args) => {
            let mut cmd = Cli::command();
            clap_complete::generate(args.shell, &mut cmd, "supervisor", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
        Command::Man => {
            clap_mangen::Man::new(Cli::command()).render(&mut std::io::stdout())?;
            Ok(ExitCode::SUCCESS)
        }
        Command::CheckConfig(args) => {
            let config = fjstack_supervisor::cli::load_config(Some(&args.file), args.profile)?;
            print!("{}", config.to_toml());
            Ok(ExitCode::SUCCESS)
        }
        Command::Clean => {
            print!("{}", fjstack_supervisor::stacks::clean_command());
            Ok(ExitCode::SUCCESS)
        }
        Command::Ps => {
            print!("{}", fjstack_supervisor::stacks::ps_command());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// After a run: the report itself on stdout (`--json`), or the summary and where the report is.
fn done(out: &std::path::Path, json: bool, summary: impl FnOnce() -> String) -> Result<()> {
    let path = out.join("report.json");
    if json {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
        println!("{}", text.trim_end());
    } else {
        print!("{}", summary());
        println!("report: {}", path.display());
    }
    Ok(())
}
