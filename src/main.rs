//! The `gfsclik` binary: parses the command line and runs it (everything lives in the library).

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    gfsclik::run_cli(&gfsclik::cli::Cli::parse())
}
