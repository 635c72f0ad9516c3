//! `gfsclik train`: run one optimizer on the fitness of one scenario (or of a task's training
//! set) and write the best genome, a per-generation JSONL log and a result JSON.
//!
//! Output directory layout (all files replaced atomically at the end of the run, so a crash
//! leaves the previous run's files intact and a Ctrl-C leaves a complete, valid partial run):
//!
//! | file | content |
//! |---|---|
//! | `log.jsonl` | one JSON object per generation (`log.jsonl.partial` while running) |
//! | `best_genome.json` | the best genome, labelled (readable by `simulate --genome`) |
//! | `result.json` | identity, configuration, best fitness and its episode, the anytime curve |

use crate::cli::TrainArgs;
use crate::optimizers;
use crate::progress::Progress;
use crate::report::{num, Table};
use crate::{files, Interrupted};
use anyhow::{bail, Context, Result};
use gfsclik_env::task::{Split, TaskSet};
use gfsclik_optimizer::limits::PLUGIN_CALL_LIMIT;
use gfsclik_optimizer::StopReason;
use gfsclik_study::text::counted;
pub use gfsclik_study::train::{
    result_json, source_text, stop_text, TrainRun, TrainSpec, TrainTarget,
};
use gfsclik_study::StudyError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Runs the optimizer with a progress bar (when `progress`); `on_line` receives every log line
/// as it is produced.
pub fn execute(
    spec: &TrainSpec<'_>,
    progress: bool,
    stop: &AtomicBool,
    mut on_line: impl FnMut(&str) -> Result<(), StudyError>,
) -> Result<TrainRun> {
    // The bar counts closed-loop episodes, like the budget: evaluations × N on a task's set.
    let per_eval = spec.target.episodes_per_evaluation() as u64;
    let mut bar = Progress::new(
        &format!("train {}", spec.plugin.name()),
        spec.budget,
        progress,
    );
    let run = gfsclik_study::train::execute(spec, stop, |record, line| {
        bar.update(
            record.evaluations * per_eval,
            &format!(
                "gen {} best J {}",
                record.generation,
                num(record.best_fitness)
            ),
        );
        on_line(line)
    });
    match run {
        Ok(run) => {
            let spent = if per_eval == 1 {
                format!("{} evaluations", run.outcome.evaluations)
            } else {
                format!(
                    "{} episodes ({} evaluations × {per_eval})",
                    run.outcome.evaluations * per_eval,
                    run.outcome.evaluations
                )
            };
            bar.finish(&format!(
                "{spent}, best J {} ({})",
                num(run.outcome.best_fitness),
                stop_text(run.outcome.stop_reason)
            ));
            Ok(run)
        }
        Err(e) => {
            bar.finish("failed");
            Err(e.into())
        }
    }
}

/// A short table of a run.
pub fn summary_table(spec: &TrainSpec<'_>, run: &TrainRun) -> Table {
    let mut t = Table::default();
    t.row(
        "optimizer",
        &format!("{} ({})", spec.plugin.name(), source_text(spec.plugin)),
    );
    t.row("seed", &spec.seed.to_string());
    match (spec.target, &run.set_evaluation) {
        (TrainTarget::Set(set), Some(e)) => {
            let per_eval = run.episodes_per_evaluation;
            t.row(
                "task",
                &format!("{} (training set: {} instances)", set.task, set.len()),
            );
            t.row(
                "episodes",
                &format!(
                    "{} of budget {} ({} evaluations × {per_eval}) in {} generations ({})",
                    run.outcome.evaluations * per_eval,
                    spec.budget,
                    run.outcome.evaluations,
                    run.outcome.generations,
                    stop_text(run.outcome.stop_reason)
                ),
            );
            t.row(
                "best set J",
                &format!(
                    "{} (plain CLIK: {}; mean J over the training set)",
                    num(run.outcome.best_fitness),
                    num(e.clik_mean_fitness)
                ),
            );
            t.row(
                "median ratios",
                &format!(
                    "effort {}, RMSE {} (to plain CLIK on the same instance)",
                    num(e.median_effort_ratio),
                    num(e.median_rmse_ratio)
                ),
            );
            t.row(
                "lower than CLIK",
                &format!(
                    "effort on {n}/{c}, RMSE on {r}/{c}, J on {j}/{c}",
                    n = e.effort_lower,
                    r = e.rmse_better,
                    j = e.fitness_better,
                    c = e.count
                ),
            );
            t.row(
                "violations",
                &format!(
                    "best genome {}/{c}, plain CLIK {}/{c}",
                    e.violations,
                    e.clik_violations,
                    c = e.count
                ),
            );
        }
        _ => {
            t.row("scenario", &spec.target.to_string());
            t.row(
                "evaluations",
                &format!(
                    "{} of budget {} in {} generations ({})",
                    run.outcome.evaluations,
                    spec.budget,
                    run.outcome.generations,
                    stop_text(run.outcome.stop_reason)
                ),
            );
            t.row(
                "best J",
                &format!(
                    "{} (plain CLIK: {})",
                    num(run.outcome.best_fitness),
                    num(run.baseline.fitness)
                ),
            );
            t.row(
                "best effort",
                &format!(
                    "{} N²·m²·s (plain CLIK: {})",
                    num(run.best_episode.effort),
                    num(run.baseline.effort)
                ),
            );
            t.row(
                "best RMSE",
                &format!(
                    "{} m (plain CLIK: {} m)",
                    num(run.best_episode.rmse),
                    num(run.baseline.rmse)
                ),
            );
        }
    }
    t.row(
        "wall time",
        &format!(
            "{} s on {}",
            num(run.wall_s),
            counted(rayon::current_num_threads(), "thread")
        ),
    );
    t
}

/// The files of a run in `dir` (log, best genome, result — the result last), with their bytes.
pub fn output_files(
    dir: &Path,
    spec: &TrainSpec<'_>,
    run: &TrainRun,
) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    let mut log = run.log.join("\n");
    log.push('\n');
    let mut result = serde_json::to_string_pretty(&result_json(spec, run)?)?;
    result.push('\n');
    Ok(vec![
        (dir.join("log.jsonl"), log.into_bytes()),
        (
            dir.join("best_genome.json"),
            run.genome.to_json().into_bytes(),
        ),
        (dir.join("result.json"), result.into_bytes()),
    ])
}

/// The files of a run, written into `dir` together at the end.
pub fn write_outputs(dir: &Path, spec: &TrainSpec<'_>, run: &TrainRun) -> Result<()> {
    let outputs = output_files(dir, spec, run)?;
    let refs: Vec<(&Path, &[u8])> = outputs
        .iter()
        .map(|(p, b)| (p.as_path(), b.as_slice()))
        .collect();
    Ok(files::write_all_atomic(&refs)?)
}

/// Creates the output directory if needed and checks it is a directory.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("--out `{}` exists and is not a directory", dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory `{}`", dir.display()))
}

/// What train says on the first Ctrl-C.
pub const TRAIN_INTERRUPT: &str =
    "interrupted: finishing the current generation and writing a partial result (Ctrl-C again to abort)";

/// A file being written that must not outlive the command: removed when dropped (an error or
/// a panic) and by the Ctrl-C handler before a second Ctrl-C exits.
static IN_PROGRESS: std::sync::Mutex<Option<PathBuf>> = std::sync::Mutex::new(None);

/// Removes the file registered in [`IN_PROGRESS`] when dropped.
struct InProgress;

impl InProgress {
    fn register(path: &std::path::Path) -> Self {
        *IN_PROGRESS
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(path.to_path_buf());
        Self
    }
}

fn remove_in_progress() {
    let taken = IN_PROGRESS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .take();
    if let Some(path) = taken {
        let _ = std::fs::remove_file(path);
    }
}

impl Drop for InProgress {
    fn drop(&mut self) {
        remove_in_progress();
    }
}

/// What to say at the first Ctrl-C: `message` (what the command will still do), unless a plugin
/// call has been running for a second or more, which must return first: then that call, how
/// long it has run, and past [`PLUGIN_CALL_LIMIT`] that it is not responding (no promise of
/// a result that may never come).
pub fn interrupt_message(message: &str) -> String {
    let calls = gfsclik_optimizer::host::calls_in_progress();
    let Some(call) = calls
        .first()
        .filter(|c| c.elapsed >= Duration::from_secs(1))
    else {
        return message.to_string();
    };
    let (name, function, secs) = (&call.optimizer, call.call, call.elapsed.as_secs());
    let limit = PLUGIN_CALL_LIMIT.as_secs();
    if call.elapsed >= PLUGIN_CALL_LIMIT {
        format!(
            "interrupted: optimizer `{name}`'s `{function}` has not returned for {secs} s, more \
             than the {limit} s a plugin call may take (docs/LIMITS.md): it is not responding, \
             and nothing more can be written until it returns (Ctrl-C again to abort)"
        )
    } else {
        format!(
            "interrupted: waiting for optimizer `{name}`'s `{function}`, running for {secs} s; \
             a call that does not return within {limit} s is not responding (Ctrl-C again to \
             abort)"
        )
    }
}

/// Installs the Ctrl-C handler: the first Ctrl-C raises `stop` and prints `message` (what the
/// command will still do, e.g. [`TRAIN_INTERRUPT`]) or, while a plugin call is still running,
/// [`interrupt_message`]; a second one removes any file in progress and exits at once.
pub fn install_ctrlc(stop: &'static AtomicBool, message: &'static str) {
    let result = ctrlc::set_handler(move || {
        if stop.swap(true, std::sync::atomic::Ordering::SeqCst) {
            remove_in_progress();
            eprintln!("\ninterrupted again: exiting without writing results");
            std::process::exit(130);
        }
        eprintln!("\n{}", interrupt_message(message));
    });
    if let Err(e) = result {
        eprintln!("warning: cannot install the Ctrl-C handler: {e}");
    }
}

/// The stop flag shared with the Ctrl-C handler.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Runs the command and returns what goes to stdout.
pub fn run(args: &TrainArgs) -> Result<String> {
    if args.budget == 0 {
        bail!("--budget 0: expected at least 1 closed-loop episode");
    }
    gfsclik_study::limits::check_budget("--budget", i128::from(args.budget))?;
    let cfg = files::load_config(args.config.as_deref())?;
    let given = args
        .optimizer_config
        .as_deref()
        .map(optimizers::load_optimizer_config)
        .transpose()?;
    let plugin = &optimizers::resolve(&args.optimizer, &args.plugin)?;
    let optimizer_config =
        optimizers::effective_config(&plugin.default_config_json()?, given.as_ref())?;
    let set = args
        .task
        .map(|task| {
            TaskSet::build(&cfg, task, Split::Train)
                .with_context(|| format!("cannot build the training set of task `{task}`"))
        })
        .transpose()?;
    if let Some(set) = &set {
        // Refused before anything is written (the study refuses it too).
        if args.budget < set.len() as u64 {
            bail!(
                "--budget {}: expected at least {n} closed-loop episodes, one evaluation on the \
                 {n} training instances of task `{}`",
                args.budget,
                set.task,
                n = set.len()
            );
        }
    }
    prepare_out_dir(&args.out)?;
    let spec = TrainSpec {
        cfg: &cfg,
        target: match &set {
            Some(set) => TrainTarget::Set(set),
            None => TrainTarget::Scenario(&args.scenario),
        },
        plugin,
        optimizer_config,
        seed: args.seed,
        budget: args.budget,
    };
    let partial_path: PathBuf = args.out.join("log.jsonl.partial");
    let mut partial = std::fs::File::create(&partial_path)
        .with_context(|| format!("cannot create `{}`", partial_path.display()))?;
    // Removed on every way out of this function, a failure included.
    let _in_progress = InProgress::register(&partial_path);
    install_ctrlc(&STOP, TRAIN_INTERRUPT);
    let run = execute(&spec, !args.no_progress, &STOP, |line| {
        writeln!(partial, "{line}")
            .and_then(|()| partial.flush())
            .map_err(|e| StudyError::io("write", &partial_path, e))
    });
    drop(partial);
    let run = run.context("no result was written")?;
    write_outputs(&args.out, &spec, &run)?;
    remove_in_progress();
    let text = if args.json {
        let mut s = serde_json::to_string_pretty(&result_json(&spec, &run)?)?;
        s.push('\n');
        s
    } else {
        let mut t = summary_table(&spec, &run);
        t.row("output", &args.out.display().to_string());
        t.render()
    };
    if run.outcome.stop_reason == StopReason::Interrupted {
        return Err(Interrupted { output: text }.into());
    }
    Ok(text)
}
