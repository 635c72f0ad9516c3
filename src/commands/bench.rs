//! `gfsclik bench`: run a study's plugin entries (resuming where it stopped) and write its
//! leaderboard; or check that a committed leaderboard is current.

use crate::cli::BenchArgs;
use crate::commands::train::{install_ctrlc, STOP};
use crate::progress::Bars;
use crate::Interrupted;
use anyhow::{bail, Context, Result};
use gfsclik_study::report::{self as board_report, git_provenance};
use gfsclik_study::{self as study, leaderboard, EntryKind, Evaluator, RecordFile, Study};
use std::sync::atomic::Ordering;

/// Loads the study with `--out` applied.
fn load(args: &BenchArgs) -> Result<Study> {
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
    let study = load(args)?;
    if args.check {
        return Ok(leaderboard::check(&study)?);
    }
    crate::set_threads(args.threads)?;
    std::fs::create_dir_all(&study.out)
        .with_context(|| format!("cannot create output directory `{}`", study.out.display()))?;
    // One writer per output directory, until this function returns.
    let _lock = gfsclik_study::lock::StudyLock::acquire(&study.out)?;
    let mut file = RecordFile::open(&study.out)?;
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
    let mut interrupted = false;
    let mut ran = 0usize;
    let mut skipped_python = 0usize;
    if !args.report_only {
        let todo: Vec<_> = plan
            .iter()
            .filter(|p| selected(&p.optimizer) && file.get(&p.run_key).is_none())
            .collect();
        let completed = study.complete_records(&evaluator, &mut file, &selected, &bars)?;
        if completed > 0 {
            eprintln!(
                "completed {completed} record(s) with their zero-shot evaluation on `{}`",
                study.zero_shot.map_or_else(String::new, |t| t.to_string())
            );
        }
        let (plugin_runs, other): (Vec<_>, Vec<_>) =
            todo.into_iter().partition(|p| p.kind == EntryKind::Plugin);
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
        let started = std::time::Instant::now();
        for (i, p) in plugin_runs.iter().enumerate() {
            let entry = study
                .entry(&p.optimizer)
                .context("plan names no entry (a bug)")?;
            if progress {
                eprintln!(
                    "[{}/{}] {} on {} seed {}",
                    i + 1,
                    plugin_runs.len(),
                    p.optimizer,
                    p.scenario,
                    p.seed
                );
            }
            let run_started = std::time::Instant::now();
            match study.run_plugin(&evaluator, entry, &p.target, p.seed, &bars, &STOP)? {
                Some(record) => {
                    file.append(record)?;
                    ran += 1;
                    if progress {
                        eprintln!(
                            "{}",
                            gfsclik_study::progress::run_done_line(
                                i + 1,
                                plugin_runs.len(),
                                &format!("{} on {} seed {}", p.optimizer, p.scenario, p.seed),
                                run_started.elapsed().as_secs_f64(),
                                started.elapsed().as_secs_f64(),
                            )
                        );
                    }
                }
                None => {
                    interrupted = true;
                    break;
                }
            }
            if STOP.load(Ordering::SeqCst) {
                interrupted = true;
                break;
            }
        }
    }
    let board = leaderboard::build(&study, &file, &evaluator, git_provenance(&study))?;
    board_report::write(&study, &board)?;
    let mut text = board_report::board_text(&board);
    text.push_str(&format!(
        "\n{ran} run(s) done now; records, leaderboard.json, LEADERBOARD.md and the figures in `{}`\n",
        study.out.display()
    ));
    if skipped_python > 0 {
        text.push_str(&format!(
            "{skipped_python} run(s) of sb3/python entries left for `python -m gfsclik.bench --config {}`\n",
            args.config.display()
        ));
    }
    if interrupted {
        return Err(Interrupted { output: text }.into());
    }
    if let Some(other) = &args.compare {
        text.push_str(&study::compare_outputs(&study, other)?);
    }
    Ok(text)
}
