//! `gfsclik bench`: run a study's plugin entries (resuming where it stopped) and write its
//! leaderboard; or check that a committed leaderboard is current.

use crate::cli::BenchArgs;
use crate::commands::train::{install_ctrlc, STOP};
use crate::progress::Bars;
use crate::{Interrupted, RunsFailed};
use anyhow::{bail, Context, Result};
use gfsclik_study::limits::{check_run_timeout, DEFAULT_RUN_TIMEOUT_S};
use gfsclik_study::report::{self as board_report, git_provenance};
use gfsclik_study::{
    self as study, leaderboard, EntryKind, Evaluator, Executor, Finished, LoopReport, PlannedRun,
    RunEnd, RunRecord, Study,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What the process of an isolated run writes to `--run-output` (one JSON object).
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum ChildOutcome {
    /// The run's record.
    Record(Box<RunRecord>),
    /// Why it failed.
    Error(String),
}

/// Runs one planned run in this process (the plugin entry's optimizer driven by the study,
/// stopped before a batch when `stop` is raised): a bundled optimizer's run
/// ([`run_here_limited`]), or, in the process of an isolated run, a plugin library's.
fn run_here(
    study: &Study,
    evaluator: &Evaluator<'_>,
    p: &PlannedRun,
    bars: &Bars,
    stop: &AtomicBool,
) -> RunEnd {
    RunEnd::of(study.execute_run(evaluator, p, None, bars, stop))
}

/// Runs a bundled optimizer's run in this process under the per-run time limit: a watcher
/// raises the run's own stop flag at the limit (or at Ctrl-C), which the driver checks before
/// every batch of candidates (a bundled optimizer's calls return within their documented
/// cost: docs/LIMITS.md), and a run that reached the limit fails, whatever phase it was in.
fn run_here_limited(
    study: &Study,
    evaluator: &Evaluator<'_>,
    p: &PlannedRun,
    bars: &Bars,
    timeout: Duration,
) -> RunEnd {
    let stop = AtomicBool::new(false);
    let expired = AtomicBool::new(false);
    let (done, finished) = std::sync::mpsc::channel::<()>();
    let (stop_ref, expired_ref) = (&stop, &expired);
    let end = std::thread::scope(|s| {
        s.spawn(move || {
            let started = Instant::now();
            loop {
                if STOP.load(Ordering::SeqCst) {
                    stop_ref.store(true, Ordering::SeqCst);
                    return;
                }
                let left = timeout.saturating_sub(started.elapsed());
                if left.is_zero() {
                    expired_ref.store(true, Ordering::SeqCst);
                    stop_ref.store(true, Ordering::SeqCst);
                    return;
                }
                // Woken at once when the run ends (the sender is dropped).
                match finished.recv_timeout(left.min(Duration::from_millis(20))) {
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                    _ => return,
                }
            }
        });
        let end = run_here(study, evaluator, p, bars, &stop);
        drop(done);
        end
    });
    if expired.load(Ordering::SeqCst) && !STOP.load(Ordering::SeqCst) {
        return RunEnd::Failed(study::run::time_limit_stop(timeout.as_secs()));
    }
    end
}

/// `--run-one KEY --run-output FILE`: the process of an isolated run. Runs the planned run
/// `key` and writes its record or its error to `output` (atomically); Ctrl-C ends it unrecorded.
fn run_one(args: &BenchArgs, study: &Study, key: &str, output: &Path) -> Result<String> {
    crate::set_threads(args.threads)?;
    let plan = study.plan()?;
    let Some(p) = plan.iter().find(|p| p.run_key == key) else {
        bail!(
            "no planned run of `{}` has the key {key} (the study file or a plugin library changed since the study started)",
            args.config.display()
        );
    };
    let evaluator = Evaluator::new(study);
    let bars = Bars::new(!args.no_progress);
    let outcome = match run_here(study, &evaluator, p, &bars, &STOP) {
        RunEnd::Done { record, .. } => ChildOutcome::Record(record),
        RunEnd::Failed(error) => ChildOutcome::Error(error),
        RunEnd::Interrupted => {
            return Err(Interrupted {
                output: String::new(),
            }
            .into())
        }
    };
    let text = serde_json::to_string(&outcome)?;
    gfsclik_study::files::write_all_atomic(&[(output, text.as_bytes())])?;
    Ok(String::new())
}

/// Runs one planned run of a plugin library in a process of its own (this binary with the
/// hidden `--run-one`), so that the plugin's abort, segfault or endless loop ends that run
/// only: a crash, an exit without an outcome, or a run still going after `timeout` is a
/// failure; Ctrl-C ends the process and the run is not recorded.
fn run_isolated(
    args: &BenchArgs,
    study: &Study,
    p: &PlannedRun,
    timeout: Duration,
) -> Result<RunEnd> {
    let output = study.out.join(format!(".run-{}.json", p.run_key));
    let _ = std::fs::remove_file(&output);
    let exe = std::env::current_exe().context("cannot find this program to run a plugin run")?;
    let mut command = Command::new(exe);
    command
        .arg("bench")
        .arg("--config")
        .arg(&args.config)
        .arg("--out")
        .arg(&study.out)
        .arg("--run-one")
        .arg(&p.run_key)
        .arg("--run-output")
        .arg(&output)
        .stdin(Stdio::null());
    if let Some(threads) = args.threads {
        command.arg("--threads").arg(threads.to_string());
    }
    if args.no_progress {
        command.arg("--no-progress");
    }
    let mut child = command
        .spawn()
        .context("cannot start the process of a plugin run")?;
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().context("cannot wait for a plugin run")? {
            break Some(status);
        }
        if STOP.load(Ordering::SeqCst) {
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_file(&output);
            return Ok(RunEnd::Interrupted);
        }
        if started.elapsed() >= timeout {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let written = output
        .exists()
        .then(|| {
            gfsclik_study::files::read_capped(
                &output,
                "run outcome",
                gfsclik_study::files::MAX_RECORDS_BYTES,
            )
        })
        .transpose();
    let _ = std::fs::remove_file(&output);
    let Some(status) = status else {
        return Ok(RunEnd::Failed(study::run::time_limit_failure(
            timeout.as_secs(),
        )));
    };
    if status.code() == Some(130) || STOP.load(Ordering::SeqCst) {
        return Ok(RunEnd::Interrupted);
    }
    let failed_process = || {
        use std::os::unix::process::ExitStatusExt;
        study::run::process_failure(status.signal(), status.code())
    };
    let text = match written {
        Ok(Some(text)) if status.success() => text,
        Ok(_) => return Ok(RunEnd::Failed(failed_process())),
        Err(e) => {
            return Ok(RunEnd::Failed(format!(
                "{}: {}",
                failed_process(),
                e.chain()
            )))
        }
    };
    match serde_json::from_str::<ChildOutcome>(&text) {
        Ok(ChildOutcome::Record(record)) if record.run_key == p.run_key => Ok(RunEnd::Done {
            record,
            files: Vec::new(),
        }),
        Ok(ChildOutcome::Record(record)) => Ok(RunEnd::Failed(format!(
            "the run's process returned the record of run {} (a bug)",
            record.run_key
        ))),
        Ok(ChildOutcome::Error(error)) => Ok(RunEnd::Failed(error)),
        Err(e) => Ok(RunEnd::Failed(format!(
            "the run's process wrote an unreadable outcome: {e}"
        ))),
    }
}

/// Where `gfsclik bench` executes a run: a bundled optimizer's in this process
/// ([`run_here_limited`]), a plugin library's in a process of its own ([`run_isolated`]), one
/// after the other, each under the per-run time limit.
struct CliExecutor<'a> {
    args: &'a BenchArgs,
    study: &'a Study,
    evaluator: &'a Evaluator<'a>,
    bars: &'a Bars,
    timeout: Duration,
    queue: std::collections::VecDeque<PlannedRun>,
    total: usize,
    started: usize,
}

impl Executor for CliExecutor<'_> {
    fn start(&mut self, runs: &[PlannedRun]) -> study::Result<()> {
        self.queue = runs.iter().cloned().collect();
        self.total = runs.len();
        Ok(())
    }

    fn next(&mut self) -> study::Result<Option<Finished>> {
        if STOP.load(Ordering::SeqCst) {
            return Ok(self.queue.pop_front().map(|p| Finished {
                run_key: p.run_key,
                end: RunEnd::Interrupted,
                seconds: 0.0,
            }));
        }
        let Some(p) = self.queue.pop_front() else {
            return Ok(None);
        };
        self.started += 1;
        if !self.args.no_progress {
            eprintln!(
                "[{}/{}] {} on {} seed {}",
                self.started, self.total, p.optimizer, p.scenario, p.seed
            );
        }
        let entry = self
            .study
            .entry(&p.optimizer)
            .ok_or_else(|| study::StudyError::invalid("the plan names no entry (a bug)"))?;
        let began = Instant::now();
        let end = if entry.plugin_identity.is_some() {
            run_isolated(self.args, self.study, &p, self.timeout)
                .map_err(|e| study::StudyError::invalid(format!("{e:#}")))?
        } else {
            run_here_limited(self.study, self.evaluator, &p, self.bars, self.timeout)
        };
        Ok(Some(Finished {
            run_key: p.run_key,
            end,
            seconds: began.elapsed().as_secs_f64(),
        }))
    }
}

/// Loads the study once in a process of its own (this binary with the hidden
/// `--probe-load`) before this process does. Loading opens the plugin libraries the study
/// names (and, for a name that is not bundled, every library on `GFSCLIK_PLUGIN_PATH`) and
/// creates each entry's optimizer to check its configuration: a library whose initializer or
/// `create` aborts, crashes or never returns ends that process, and the study is refused with
/// the cause, instead of taking this one down. An ordinary load error is left to this
/// process's own load, which reports it.
fn probe_load(args: &BenchArgs, run_timeout: Duration) -> Result<()> {
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    let exe = std::env::current_exe().context("cannot find this program to check the study")?;
    let mut child = Command::new(exe)
        .arg("bench")
        .arg("--config")
        .arg(&args.config)
        .arg("--probe-load")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .context("cannot start the process that checks the study")?;
    // Its messages (a crashing library's last words), at most 4 KiB kept; read as they come so
    // that a full pipe never blocks it.
    let mut pipe = child.stderr.take().context("no stderr pipe (a bug)")?;
    let reader = std::thread::spawn(move || {
        let (mut kept, mut buf) = (Vec::new(), [0u8; 4096]);
        while let Ok(n @ 1..) = pipe.read(&mut buf) {
            let room = 4096usize.saturating_sub(kept.len());
            kept.extend_from_slice(&buf[..n.min(room)]);
        }
        String::from_utf8_lossy(&kept).trim().to_string()
    });
    // The per-run limit when it is shorter (a study whose runs may take 5 s may load in 5).
    let limit = run_timeout.min(Duration::from_secs(gfsclik_study::limits::LOAD_TIMEOUT_S));
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child
            .try_wait()
            .context("cannot wait for the study check")?
        {
            break Some(status);
        }
        if started.elapsed() >= limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let said = reader.join().unwrap_or_default();
    let said = if said.is_empty() {
        String::new()
    } else {
        format!("; it said: {said}")
    };
    let libraries = "a plugin library it names (or, for an optimizer name that is not bundled,                      one on GFSCLIK_PLUGIN_PATH)";
    match status {
        None => bail!(
            "loading `{}` did not finish within {} s (docs/LIMITS.md): {libraries} never              returned from its initializer or its `create`{said}",
            args.config.display(),
            limit.as_secs()
        ),
        Some(status) => match status.signal() {
            Some(signal) => bail!(
                "loading `{}` crashed the process that checks it ({}): {libraries} aborted or                  crashed in its initializer or its `create`{said}",
                args.config.display(),
                study::run::signal_name(signal)
            ),
            None => Ok(()),
        },
    }
}

/// Loads the study with `--out` applied (checked first by [`probe_load`]).
fn load(args: &BenchArgs, run_timeout: Duration) -> Result<Study> {
    probe_load(args, run_timeout)?;
    let mut study = Study::load(&args.config)?;
    for warning in &study.warnings {
        eprintln!("warning: {warning}");
    }
    if let Some(out) = &args.out {
        study.out.clone_from(out);
    }
    for id in &args.only {
        if study.entry(id).is_none() {
            bail!(
                "--only {id}: no such entry; expected one of {}",
                study
                    .entries
                    .iter()
                    .map(|e| e.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    Ok(study)
}

/// Runs the command and returns what goes to stdout.
pub fn run(args: &BenchArgs) -> Result<String> {
    if args.probe_load {
        Study::load(&args.config)?;
        return Ok(String::new());
    }
    if let (Some(key), Some(output)) = (&args.run_one, &args.run_output) {
        let mut study = Study::load(&args.config)?;
        if let Some(out) = &args.out {
            study.out.clone_from(out);
        }
        return run_one(args, &study, key, output);
    }
    let timeout = Duration::from_secs(match args.run_timeout {
        Some(s) => check_run_timeout("--run-timeout", i128::from(s))?,
        None => DEFAULT_RUN_TIMEOUT_S,
    });
    let study = load(args, timeout)?;
    if args.check {
        return Ok(leaderboard::check(&study)?);
    }
    if args.report_only {
        // Nothing to report from: an error, before the output directory is made or written.
        study.require_records()?;
    }
    std::fs::create_dir_all(&study.out)
        .with_context(|| format!("cannot create output directory `{}`", study.out.display()))?;
    // One writer per output directory, until this function returns.
    let _lock = gfsclik_study::lock::StudyLock::acquire(&study.out)?;
    let mut file = study.open_records()?;
    let foreign = study::foreign_records(&study, &file)?;
    if foreign > 0 {
        eprintln!(
            "note: {foreign} record(s) in `{}` belong to no run of this study (an older study file?): kept, but left off the board",
            file.path().display()
        );
    }
    let progress = !args.no_progress;
    let bars = Bars::new(progress);
    let evaluator = Evaluator::new(&study);
    let plan = study.plan()?;
    let selected = |id: &str| args.only.is_empty() || args.only.iter().any(|o| o == id);
    let mut report = LoopReport::default();
    let mut skipped_python = 0usize;
    let mut plugin_total = 0usize;
    if !args.report_only {
        let completed = study.complete_records(&evaluator, &mut file, &selected, &bars)?;
        if completed > 0 {
            eprintln!(
                "completed {completed} record(s) with their zero-shot evaluation on `{}`",
                study.zero_shot.map_or_else(String::new, |t| t.to_string())
            );
        }
        // This front end runs the plugin entries; the others are left for the Python one.
        let (plugin_runs, other): (Vec<_>, Vec<_>) = study
            .pending(&file, &selected)?
            .into_iter()
            .partition(|p| p.kind == EntryKind::Plugin);
        plugin_total = plugin_runs.len();
        skipped_python = other.len();
        let done = plan
            .iter()
            .filter(|p| file.get(&p.run_key).is_some())
            .count();
        if done > 0 {
            eprintln!("resuming: {done} of {} runs already recorded", plan.len());
        }
        install_ctrlc(
            &STOP,
            "interrupted: the current run stops and is not recorded (finished runs are); the \
             board is written, and the same command resumes (Ctrl-C again to abort)",
        );
        let mut executor = CliExecutor {
            args,
            study: &study,
            evaluator: &evaluator,
            bars: &bars,
            timeout,
            queue: Default::default(),
            total: 0,
            started: 0,
        };
        report = study.run_pending(&mut file, &plugin_runs, &mut executor, &mut |line| {
            if progress || line.contains("run failed: ") {
                eprintln!("{line}");
            }
        })?;
    }
    let board = leaderboard::build(&study, &file, &evaluator, git_provenance(&study))?;
    board_report::write(&study, &board)?;
    let mut text = board_report::board_text(&board);
    text.push_str(&format!(
        "\n{} run(s) done now; records, leaderboard.json, LEADERBOARD.md and the figures in `{}`\n",
        report.ran,
        study.out.display()
    ));
    if skipped_python > 0 {
        text.push_str(&format!(
            "{skipped_python} run(s) of sb3/python entries left for `python -m gfsclik.bench --config {}`\n",
            args.config.display()
        ));
    }
    if report.interrupted {
        return Err(Interrupted { output: text }.into());
    }
    if !report.failed.is_empty() {
        return Err(RunsFailed {
            output: text,
            failed: report.failed.len(),
            planned: plugin_total,
        }
        .into());
    }
    if let Some(other) = &args.compare {
        text.push_str(&study::compare_outputs(&study, other)?);
    }
    Ok(text)
}
