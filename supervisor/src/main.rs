//! `supervisor`: parse, validate, run. Usage errors exit with 2 and one line on stderr.

use anyhow::Result;
use clap::Parser;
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
            print!("{}", summary::render(&report));
            println!("report: {}", plan.out.join("report.json").display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => {
            let plan = fjstack_supervisor::run::plan(&args)?;
            fjstack_supervisor::signals::catch();
            let (report, code) = fjstack_supervisor::run::execute(&plan)?;
            print!("{}", summary::render(&report));
            println!("report: {}", plan.out.join("report.json").display());
            Ok(ExitCode::from(code))
        }
        Command::Bench(args) => {
            let config =
                fjstack_supervisor::cli::load_config(args.config.as_deref(), args.profile)?;
            let report = fjstack_supervisor::bench::execute(&config, &args.out)?;
            print!("{report}");
            println!("report: {}", args.out.join("report.json").display());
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
