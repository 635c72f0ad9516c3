//! End to end, as a user (and CI) runs them: `bench --check` against the records of the
//! committed board, resume and `--report-only` refusing the same broken record files, a
//! symlinked `runs.jsonl`, study errors found at load, readers that do not block on a FIFO,
//! `config` printing every key, and `reproduce`/`train` writing their output sets whole.

#![allow(clippy::unwrap_used)]

mod common;

use common::{command, fails, gfsclik, ok, plugin, random_c_source, read_json, root, text};
use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A copy of the committed board's record file and board in a fresh directory.
fn board_copy() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for name in ["runs.jsonl", "leaderboard.json"] {
        fs::copy(root().join("leaderboard").join(name), dir.path().join(name)).unwrap();
    }
    dir
}

#[test]
fn check_reads_the_records_of_the_committed_board() {
    // What CI runs.
    let out = ok(
        &["bench", "--config", "studies/leaderboard.toml", "--check"],
        &root(),
    );
    assert!(
        out.contains("is current") && out.contains("runs.jsonl"),
        "{out}"
    );
    let copy = board_copy();
    let out_dir = copy.path().to_str().unwrap();
    let args = [
        "bench",
        "--config",
        "studies/leaderboard.toml",
        "--out",
        out_dir,
        "--check",
    ];
    ok(&args, &root());
    fs::remove_file(copy.path().join("runs.jsonl")).unwrap();
    let err = fails(&args, &root());
    assert!(
        err.contains("runs.jsonl") && err.contains("is missing"),
        "{err}"
    );
    fs::write(copy.path().join("runs.jsonl"), "").unwrap();
    let err = fails(&args, &root());
    let planned = fs::read_to_string(root().join("leaderboard").join("runs.jsonl"))
        .unwrap()
        .lines()
        .count();
    assert!(
        err.contains(&format!(
            "{planned} of the {planned} planned runs have no record"
        )),
        "{err}"
    );
}

#[test]
fn resume_and_report_only_refuse_a_merged_record_file_naming_the_lines() {
    let copy = board_copy();
    let path = copy.path().join("runs.jsonl");
    let original = fs::read_to_string(&path).unwrap();
    let first = original.lines().next().unwrap();
    fs::write(&path, format!("{original}{first}\n")).unwrap();
    let out_dir = copy.path().to_str().unwrap();
    for extra in [
        &["--report-only"][..],
        &["--only", "ga"][..],
        &["--check"][..],
    ] {
        let mut args = vec![
            "bench",
            "--config",
            "studies/leaderboard.toml",
            "--out",
            out_dir,
            "--no-progress",
        ];
        if extra == ["--check"] {
            args.pop();
        }
        args.extend_from_slice(extra);
        let err = fails(&args, &root());
        let second = original.lines().count() + 1;
        assert!(
            err.contains(&format!("line {second} holds a second record of run"))
                && err.contains("first on line 1"),
            "{extra:?}: {err}"
        );
    }
    // Refused, so left as it was.
    assert_eq!(
        fs::read_to_string(&path).unwrap(),
        format!("{original}{first}\n")
    );
}

#[test]
fn report_only_without_records_is_an_error_that_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("study.toml"), TINY.replace("SEEDS", "1")).unwrap();
    let args = [
        "bench",
        "--config",
        "study.toml",
        "--report-only",
        "--no-progress",
    ];
    // No output directory yet: refused, and none is made.
    let err = fails(&args, dir.path());
    assert!(
        err.contains("results/runs.jsonl` is missing")
            && err.contains("run the study first (the same command without --report-only)"),
        "{err}"
    );
    assert!(!dir.path().join("results").exists(), "{err}");
    // An output directory holding a board but no records: the board is left as it was.
    let out = dir.path().join("results");
    fs::create_dir(&out).unwrap();
    fs::write(out.join("leaderboard.json"), "an older board").unwrap();
    let err = fails(&args, dir.path());
    assert!(err.contains("runs.jsonl` is missing"), "{err}");
    assert_eq!(
        common::files_in(&out),
        vec![out.join("leaderboard.json")],
        "{err}"
    );
    assert_eq!(
        fs::read_to_string(out.join("leaderboard.json")).unwrap(),
        "an older board"
    );
    // With the records the report is made.
    ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    ok(&args, dir.path());
}

const TINY: &str = "name = \"tiny\"\nout = \"results\"\nseeds = SEEDS\nbudget = 12\nmonte_carlo = 2\n\n[[optimizers]]\nid = \"ga\"\nconfig = { population_size = 6 }\n";

#[cfg(unix)]
#[test]
fn a_symlinked_record_file_is_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("study.toml");
    fs::write(&study, TINY.replace("SEEDS", "1")).unwrap();
    let args = ["bench", "--config", "study.toml", "--no-progress"];
    ok(&args, dir.path());
    // The records live elsewhere; the output directory links to them.
    let kept = dir.path().join("kept.jsonl");
    let link = dir.path().join("results/runs.jsonl");
    fs::rename(&link, &kept).unwrap();
    std::os::unix::fs::symlink(&kept, &link).unwrap();
    fs::write(&study, TINY.replace("SEEDS", "2")).unwrap();
    let out = ok(&args, dir.path());
    assert!(out.contains("1 run(s) done now"), "{out}");
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(fs::read_to_string(&kept).unwrap().lines().count(), 2);
    ok(&["bench", "--config", "study.toml", "--check"], dir.path());
}

#[test]
fn study_errors_of_a_later_run_are_found_by_check() {
    let dir = tempfile::tempdir().unwrap();
    for (extra, needle) in [
        (
            "[[optimizers]]\nid = \"ppo\"\nkind = \"sb3\"\nalgorithm = \"PPO\"\nenv = \"GfsClikSchedule-v0\"\ndecision_interval_ms = 1e300\n",
            "`decision_interval_ms` = 1e+300 in optimizer `ppo`",
        ),
        (
            "tasks = [\"paths\"]\n",
            "`budget` = 12: expected at least 16 closed-loop episodes",
        ),
    ] {
        // (`tasks` must come before the tables.)
        let text = if extra.starts_with("tasks") {
            format!("{extra}{}", TINY.replace("SEEDS", "1"))
        } else {
            format!("{}{extra}", TINY.replace("SEEDS", "1"))
        };
        fs::write(dir.path().join("s.toml"), text).unwrap();
        let err = fails(&["bench", "--config", "s.toml", "--check"], dir.path());
        assert!(err.contains(needle), "{err}");
        assert!(!dir.path().join("results").exists());
    }
}

#[cfg(unix)]
#[test]
fn a_fifo_given_as_a_document_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("f.toml");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    for args in [
        &[
            "simulate",
            "--scenario",
            "test",
            "--controller",
            "clik",
            "--config",
            "f.toml",
        ][..],
        &["bench", "--config", "f.toml", "--check"][..],
        &["config", "--config", "f.toml"][..],
    ] {
        let mut child = command(args, dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            if start.elapsed() > Duration::from_secs(20) {
                child.kill().unwrap();
                panic!("gfsclik {args:?} blocked on a FIFO");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("is a FIFO (named pipe): expected a regular file"),
            "{err}"
        );
    }
}

#[test]
fn config_prints_the_conveyor_section_with_its_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let toml_text = ok(&["config"], dir.path());
    assert!(toml_text.contains("[tasks.conveyor]"), "{toml_text}");
    for key in [
        "train_count",
        "speed_mps",
        "meet_radius_m",
        "meet_angle_rad",
        "meet_s",
        "dwell_s",
        "duration_s",
        "place_fraction",
        "object_kg",
    ] {
        let section = toml_text.split("[tasks.conveyor]").nth(1).unwrap();
        let section = section.split("\n[").next().unwrap();
        assert!(section.contains(&format!("{key} = ")), "{key}: {section}");
    }
    let parsed: gfsclik_env::config::Config = toml::from_str(&toml_text).unwrap();
    assert_eq!(parsed, gfsclik_env::config::Config::default());
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["config", "--json"], dir.path())).unwrap();
    assert_eq!(
        json["tasks"]["conveyor"]["speed_mps"],
        serde_json::json!([0.05, 0.25])
    );
    // Printed, not part of the configuration's identity: the default still serializes without it.
    let cfg = serde_json::to_value(gfsclik_env::config::Config::default()).unwrap();
    assert!(cfg["tasks"].get("conveyor").is_none());
}

fn reproduce(out: &Path, cwd: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "reproduce",
        "--optimizer-config",
        "ga.json",
        "--config",
        "env.toml",
        "--out",
        out.to_str().unwrap(),
        "--no-progress",
    ];
    args.extend_from_slice(extra);
    gfsclik(&args, cwd)
}

#[test]
fn reproduce_replaces_its_output_set_whole() {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(
        tmp.path().join("ga.json"),
        "{\"population_size\": 6, \"generations\": 2}",
    )
    .unwrap();
    fs::write(tmp.path().join("env.toml"), "[monte_carlo]\ncount = 3\n").unwrap();
    let out = tmp.path().join("r");
    let first = reproduce(&out, tmp.path(), &["--seed", "1"]);
    assert!(first.status.success(), "{}", text(&first.stderr));
    assert!(out.join("fig7_monte_carlo.png").exists());
    let second = reproduce(&out, tmp.path(), &["--seed", "2", "--no-plots"]);
    assert!(second.status.success(), "{}", text(&second.stderr));
    // One run's set: no figure of the first run beside the second's report.
    for f in [
        "fig7_monte_carlo.png",
        "fig2_membership.png",
        "convergence.png",
    ] {
        assert!(!out.join(f).exists(), "{f} of the first run is still there");
    }
    let report = read_json(&out.join("reproduce.json"));
    let result = read_json(&out.join("train/result.json"));
    assert_eq!(report["seed"], 2);
    assert_eq!(result["seed"], 2);
    assert_eq!(report["ga"]["best_fitness"], result["best_fitness"]);
    // The training run's files are listed with the rest of the set.
    let files: Vec<&str> = report["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert!(
        files.iter().any(|f| f.ends_with("train/result.json")),
        "{files:?}"
    );
    // No temporary file is left.
    for entry in fs::read_dir(&out).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp"), "{name}");
    }
}

#[cfg(unix)]
#[test]
fn a_plugin_that_crashes_in_destroy_loses_no_train_result() {
    if !plugin::cc_available("a_plugin_that_crashes_in_destroy_loses_no_train_result") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let lib = plugin::build_c(
        &random_c_source(),
        "random_c_abort",
        &["-DRANDOM_C_ABORT_IN_DESTROY"],
        tmp.path(),
    );
    let out = tmp.path().join("o");
    let run = gfsclik(
        &[
            "train",
            "--optimizer",
            lib.to_str().unwrap(),
            "--budget",
            "8",
            "--out",
            out.to_str().unwrap(),
            "--no-progress",
        ],
        tmp.path(),
    );
    // The process dies in `destroy` (abort), after writing every file.
    assert!(!run.status.success());
    let result = read_json(&out.join("result.json"));
    assert_eq!(result["evaluations"], 8, "{result}");
    assert!(out.join("best_genome.json").exists() && out.join("log.jsonl").exists());
}
