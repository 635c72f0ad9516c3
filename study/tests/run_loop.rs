//! The one study loop (`Study::run_pending`): the records do not depend on the executor, and
//! whatever an executor hands back is checked before anything is written — a record of another
//! run, study or version, a file outside the output directory, a run that is not pending. A
//! failure is a failure line; an interrupt stops the loop with the finished runs recorded.

#![allow(clippy::unwrap_used)]

use gfsclik_study::progress::Silent;
use gfsclik_study::record::RecordFile;
use gfsclik_study::{
    Evaluator, Executor, Finished, InProcess, PlannedRun, RunEnd, RunFile, RunRecord, Study,
};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

const STUDY: &str = r#"
name = "loop"
seeds = 2
budget = 20
monte_carlo = 2

[[optimizers]]
id = "random"
kind = "plugin"
plugin = "random"

[[optimizers]]
id = "ga"
kind = "plugin"
plugin = "ga"

"#;

fn study(out: &Path) -> Study {
    let mut s = Study::from_toml(Path::new("loop.toml"), STUDY).unwrap();
    s.out = out.to_path_buf();
    s
}

/// Hands back the given ends, in the given order, whatever runs it is started with.
struct Scripted(VecDeque<Finished>);

impl Executor for Scripted {
    fn start(&mut self, _runs: &[PlannedRun]) -> gfsclik_study::Result<()> {
        Ok(())
    }
    fn next(&mut self) -> gfsclik_study::Result<Option<Finished>> {
        Ok(self.0.pop_front())
    }
}

fn done(run_key: &str, record: RunRecord, files: Vec<RunFile>) -> Finished {
    Finished {
        run_key: run_key.to_string(),
        end: RunEnd::Done {
            record: Box::new(record),
            files,
        },
        seconds: 0.0,
    }
}

/// The plan, and the record of its first run executed here (nothing recorded).
fn first_record(study: &Study) -> (Vec<PlannedRun>, RunRecord) {
    let evaluator = Evaluator::new(study);
    let stop = AtomicBool::new(false);
    let plan = study.plan().unwrap();
    let record = study
        .execute_run(&evaluator, &plan[0], None, &Silent, &stop)
        .unwrap()
        .unwrap();
    (plan, record)
}

/// Every run of the study executed in this process, in plan order: the records.
fn in_process(study: &Study) -> Vec<RunRecord> {
    let evaluator = Evaluator::new(study);
    let stop = AtomicBool::new(false);
    let mut ex = InProcess::new(study, &evaluator, None, &Silent, &stop);
    let mut file = RecordFile::open(&study.out).unwrap();
    let todo = study.pending(&file, &|_| true).unwrap();
    let mut lines = Vec::new();
    let report = study
        .run_pending(&mut file, &todo, &mut ex, &mut |l| {
            lines.push(l.to_string())
        })
        .unwrap();
    assert_eq!(report.ran, 4);
    assert!(report.failed.is_empty() && !report.interrupted);
    assert_eq!(lines.len(), 4);
    assert!(lines[3].starts_with("[4/4] done: "), "{lines:?}");
    file.records()
        .iter()
        .map(RunRecord::without_timing)
        .collect()
}

#[test]
fn records_do_not_depend_on_the_executor_or_its_order() {
    let a = tempfile::tempdir().unwrap();
    let s = study(a.path());
    let serial = in_process(&s);
    // The same runs, executed elsewhere (here: made first, then handed back in reverse order
    // by another executor): the loop records the same records.
    let b = tempfile::tempdir().unwrap();
    let t = study(b.path());
    let evaluator = Evaluator::new(&t);
    let stop = AtomicBool::new(false);
    let plan = t.plan().unwrap();
    let mut ends: Vec<Finished> = plan
        .iter()
        .map(|p| {
            let record = t
                .execute_run(&evaluator, p, None, &Silent, &stop)
                .unwrap()
                .unwrap();
            done(&p.run_key, record, Vec::new())
        })
        .collect();
    ends.reverse();
    let mut file = RecordFile::open(b.path()).unwrap();
    let report = t
        .run_pending(&mut file, &plan, &mut Scripted(ends.into()), &mut |_| {})
        .unwrap();
    assert_eq!(report.ran, 4);
    let mut other: Vec<RunRecord> = file
        .records()
        .iter()
        .map(RunRecord::without_timing)
        .collect();
    let mut mine = serial.clone();
    mine.sort_by(|x, y| x.run_key.cmp(&y.run_key));
    other.sort_by(|x, y| x.run_key.cmp(&y.run_key));
    assert_eq!(mine, other);
    // Nothing is left to do: a resumed loop runs nothing.
    assert!(t.pending(&file, &|_| true).unwrap().is_empty());
}

#[test]
fn what_an_executor_hands_back_is_checked_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let s = study(dir.path());
    let (plan, good) = first_record(&s);
    let tamper = |f: &dyn Fn(&mut RunRecord)| {
        let mut r = good.clone();
        f(&mut r);
        r
    };
    let cases: Vec<(Finished, &str)> = vec![
        (
            done(&plan[0].run_key, tamper(&|r| r.seed = 99), Vec::new()),
            "`seed` = 99: expected",
        ),
        (
            done(
                &plan[0].run_key,
                tamper(&|r| r.study = "other".into()),
                Vec::new(),
            ),
            "`study` = \"other\"",
        ),
        (
            done(
                &plan[0].run_key,
                tamper(&|r| r.gfsclik_version = "0.0.0".into()),
                Vec::new(),
            ),
            "`gfsclik_version` = \"0.0.0\"",
        ),
        // The record of another planned run, handed back under this run's key.
        (
            done(&plan[1].run_key, good.clone(), Vec::new()),
            "`run_key` =",
        ),
        (
            done("0123456789abcdef", good.clone(), Vec::new()),
            "not a pending run of this study",
        ),
        (
            done(
                &plan[0].run_key,
                good.clone(),
                vec![RunFile {
                    path: PathBuf::from("../escape.zip"),
                    bytes: b"x".to_vec(),
                }],
            ),
            "expected a path relative to the output directory",
        ),
        (
            done(
                &plan[0].run_key,
                good.clone(),
                vec![RunFile {
                    path: PathBuf::from("/tmp/abs.zip"),
                    bytes: b"x".to_vec(),
                }],
            ),
            "expected a path relative to the output directory",
        ),
    ];
    for (end, expected) in cases {
        let mut file = RecordFile::open(dir.path()).unwrap();
        let e = s
            .run_pending(
                &mut file,
                &plan,
                &mut Scripted(vec![end].into()),
                &mut |_| {},
            )
            .unwrap_err()
            .chain();
        assert!(e.contains(expected), "{e}\nexpected: {expected}");
        assert!(!dir.path().join(RecordFile::NAME).exists(), "{e}");
    }
    assert!(!dir.path().join("escape.zip").exists());
    // A good record with its file: both written.
    let mut file = RecordFile::open(dir.path()).unwrap();
    let end = done(
        &plan[0].run_key,
        good.clone(),
        vec![RunFile {
            path: PathBuf::from("policies/p.zip"),
            bytes: b"policy".to_vec(),
        }],
    );
    let report = s
        .run_pending(
            &mut file,
            &plan,
            &mut Scripted(vec![end].into()),
            &mut |_| {},
        )
        .unwrap();
    assert_eq!(report.ran, 1);
    assert_eq!(
        std::fs::read(dir.path().join("policies/p.zip")).unwrap(),
        b"policy"
    );
    assert_eq!(RecordFile::open(dir.path()).unwrap().records().len(), 1);
}

#[test]
fn failures_are_recorded_and_an_interrupt_stops_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let s = study(dir.path());
    let (plan, good) = first_record(&s);
    let ends = vec![
        done(&plan[0].run_key, good, Vec::new()),
        Finished {
            run_key: plan[1].run_key.clone(),
            end: RunEnd::Failed("the plugin said no".into()),
            seconds: 1.0,
        },
        Finished {
            run_key: String::new(),
            end: RunEnd::Interrupted,
            seconds: 0.0,
        },
        // Never reached.
        Finished {
            run_key: plan[2].run_key.clone(),
            end: RunEnd::Failed("after the interrupt".into()),
            seconds: 0.0,
        },
    ];
    let mut file = RecordFile::open(dir.path()).unwrap();
    let mut lines = Vec::new();
    let report = s
        .run_pending(&mut file, &plan, &mut Scripted(ends.into()), &mut |l| {
            lines.push(l.to_string())
        })
        .unwrap();
    assert_eq!(report.ran, 1);
    assert!(report.interrupted);
    assert_eq!(report.failed.len(), 1);
    assert_eq!(report.failed[0].error, "the plugin said no");
    assert!(
        lines[1].starts_with("[2/4] run failed: random on train seed 2: the plugin said no"),
        "{lines:?}"
    );
    let file = RecordFile::open(dir.path()).unwrap();
    assert_eq!(file.records().len(), 1);
    assert_eq!(file.failures().len(), 1);
    // The failed run and the two never run are pending again.
    assert_eq!(s.pending(&file, &|_| true).unwrap().len(), 3);
}

#[test]
fn an_in_process_executor_without_a_foreign_runner_fails_other_kinds_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "{STUDY}\n[[optimizers]]\nid = \"pycma\"\nkind = \"python\"\nfactory = \"gfsclik.bench.optimizers:PyCma\"\n"
    );
    let mut s = Study::from_toml(Path::new("loop.toml"), &text).unwrap();
    s.out = dir.path().to_path_buf();
    let evaluator = Evaluator::new(&s);
    let stop = AtomicBool::new(false);
    let run = s
        .plan()
        .unwrap()
        .into_iter()
        .find(|p| p.optimizer == "pycma")
        .unwrap();
    let e = s
        .execute_run(&evaluator, &run, None, &Silent, &stop)
        .unwrap_err()
        .chain();
    assert!(e.contains("`pycma` is a python entry"), "{e}");
    assert!(e.contains("python -m gfsclik.bench"), "{e}");
}

#[test]
fn a_stopped_evaluator_interrupts_the_run_and_records_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = study(dir.path());
    let (plan, record) = first_record(&s);
    let never = AtomicBool::new(false);
    let stopped = AtomicBool::new(true);
    // Unstopped, `until` evaluates as `new` does (timing aside).
    let same = s
        .execute_run(
            &Evaluator::until(&s, &never),
            &plan[0],
            None,
            &Silent,
            &never,
        )
        .unwrap()
        .unwrap();
    assert_eq!(same.without_timing(), record.without_timing());
    // Stopped, the sets are not built and nothing is scored: an interrupt, not a failure.
    let evaluator = Evaluator::until(&s, &stopped);
    let result = s.execute_run(&evaluator, &plan[0], None, &Silent, &never);
    let e = result.as_ref().unwrap_err();
    assert!(e.is_interrupted(), "{}", e.chain());
    assert!(matches!(RunEnd::of(result), RunEnd::Interrupted));
    let target = plan[0].target;
    assert!(evaluator.sets(&target).unwrap_err().is_interrupted());
    // In the loop it stops the study with nothing recorded.
    let mut file = RecordFile::open(dir.path()).unwrap();
    let mut ex = InProcess::new(&s, &evaluator, None, &Silent, &never);
    let report = s
        .run_pending(&mut file, &plan, &mut ex, &mut |_| {})
        .unwrap();
    assert!(report.interrupted && report.ran == 0 && report.failed.is_empty());
    assert!(!dir.path().join(RecordFile::NAME).exists());
}
