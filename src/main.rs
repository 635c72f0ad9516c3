//! `gfsclik`: the command-line front end of the gfsclik reproduction. Argument parsing, progress
//! and files only; every computation lives in the `gfsclik-env` crate.

mod cli;
mod commands;
mod files;
mod plot;
mod report;
mod trace;

use clap::Parser;
use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    let result = match &cli.command {
        cli::Command::Simulate(args) => commands::simulate::run(args),
        cli::Command::Scenarios(args) => commands::scenarios::run(args),
        cli::Command::Config(args) => commands::config::run(args),
        cli::Command::Genome(args) => commands::genome::run(args),
        cli::Command::Export(args) => commands::export::run(args),
    };
    match result {
        Ok(text) => {
            let mut out = std::io::stdout().lock();
            match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
                Ok(()) => ExitCode::SUCCESS,
                // A closed pipe (`gfsclik scenarios --all | head`) is not an error.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: cannot write to stdout: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
