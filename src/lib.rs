//! `gfsclik`: the command-line front end of the gfsclik reproduction, as a library (the binary
//! `src/main.rs` only calls [`run_cli`]). Argument parsing, commands, progress bars, Ctrl-C,
//! text tables and writing each command's output files; the model is the `gfsclik-env` crate,
//! objectives, comparisons, training runs, studies and figures the `gfsclik-study` crate.

pub mod cli;
pub mod commands;
pub mod optimizers;
pub mod progress;
pub mod report;
pub mod trace;

pub use gfsclik_study::files;
pub use gfsclik_study::report::plot;

use std::io::Write;
use std::process::ExitCode;

/// Runs the command line `cli` and returns the process exit code.
pub fn run_cli(cli: &cli::Cli) -> ExitCode {
    // The thread bound holds in every command, before any of them starts a thread.
    if let Err(err) = set_threads(cli.command.threads()) {
        eprintln!("error: {err:#}");
        return ExitCode::FAILURE;
    }
    let result = match &cli.command {
        cli::Command::Simulate(args) => commands::simulate::run(args),
        cli::Command::Scenarios(args) => commands::scenarios::run(args),
        cli::Command::Tasks(args) => commands::tasks::run(args),
        cli::Command::Config(args) => commands::config::run(args),
        cli::Command::Genome(args) => commands::genome::run(args),
        cli::Command::Export(args) => commands::export::run(args),
        cli::Command::Train(args) => commands::train::run(args),
        cli::Command::Evaluate(args) => commands::evaluate::run(args),
        cli::Command::Reproduce(args) => commands::reproduce::run(args),
        cli::Command::Optimizers(args) => commands::optimizers::run(args),
        cli::Command::Bench(args) => commands::bench::run(args),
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
        Err(err) => match err.downcast::<Interrupted>() {
            Ok(interrupted) => {
                print!("{}", interrupted.output);
                let _ = std::io::stdout().flush();
                eprintln!("interrupted: a partial result was written");
                ExitCode::from(130)
            }
            Err(err) => match err.downcast::<RunsFailed>() {
                Ok(failed) => {
                    print!("{}", failed.output);
                    let _ = std::io::stdout().flush();
                    eprintln!("error: {failed}");
                    ExitCode::from(failed.exit_status())
                }
                Err(err) => {
                    eprintln!("error: {err:#}");
                    ExitCode::FAILURE
                }
            },
        },
    }
}

/// A long run stopped by Ctrl-C after writing a valid partial result: `output` goes to stdout
/// and the process exits with status 130, as shells expect after SIGINT.
#[derive(Debug)]
pub struct Interrupted {
    /// The report of the partial run.
    pub output: String,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// Runs of a study failed while the others went on and the board was written: `output` goes
/// to stdout and the exit status is the number of failed runs, at most
/// [`RunsFailed::MAX_STATUS`].
#[derive(Debug)]
pub struct RunsFailed {
    /// The report of the study.
    pub output: String,
    /// Runs that failed.
    pub failed: usize,
    /// Runs attempted.
    pub planned: usize,
}

impl RunsFailed {
    /// The largest exit status: 100 or more failed runs.
    pub const MAX_STATUS: u8 = 100;

    /// The exit status: the number of failed runs, at most [`Self::MAX_STATUS`].
    pub fn exit_status(&self) -> u8 {
        u8::try_from(self.failed.min(usize::from(Self::MAX_STATUS))).unwrap_or(Self::MAX_STATUS)
    }
}

impl std::fmt::Display for RunsFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} of {} run(s) failed (recorded as failed in runs.jsonl and shown on the board; \
             the others are recorded, and the same command retries the failed ones); exit \
             status {}",
            self.failed,
            self.planned,
            self.exit_status()
        )
    }
}

impl std::error::Error for RunsFailed {}

/// Applies the one thread rule (`gfsclik_study::limits::init_threads`) before a command runs:
/// `--threads` when the command has it, else `RAYON_NUM_THREADS`, checked against
/// 1..=`gfsclik_study::limits::MAX_THREADS` before any thread starts, in every command.
pub fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if threads == Some(0) {
        anyhow::bail!("--threads 0: expected at least 1");
    }
    gfsclik_study::limits::init_threads(threads)?;
    Ok(())
}
