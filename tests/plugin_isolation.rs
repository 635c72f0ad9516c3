//! What a plugin library can and cannot do to the host: a library on `GFSCLIK_PLUGIN_PATH`
//! that is not a plugin (whose initializer even aborts) is never loaded for a bundled
//! optimizer; a plugin's identity (a content hash of its file) is part of its run keys; and in
//! a study a plugin run that fails, aborts or hangs costs only itself — recorded as failed,
//! the other runs go on, the board is written, and the exit status counts the failures. The C
//! plugins are compiled by the test with `cc` (skipped, with a message, without one).

#![allow(clippy::unwrap_used)]

mod common;

use common::{gfsclik_env, plugin, random_c_source, read_json, text, write_study};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const BUNDLED_STUDY: &str = r#"
name = "bundled"
out = "results"
seeds = 1
budget = 20
monte_carlo = 2

[[optimizers]]
id = "ga"
config = { population_size = 10 }

[[optimizers]]
id = "random"
"#;

/// The name the well-behaved build of `random_c.c` gets.
const GOOD_C: &str = "-DPLUGIN_NAME=\"good_c\"";

/// Builds the C random search (`random_c.c`, in the variant `defines` choose) into
/// `<dir>/lib<stem>.so`.
fn build_random_c(stem: &str, defines: &[&str], dir: &Path) -> PathBuf {
    plugin::build_c(&random_c_source(), stem, defines, dir)
}

#[test]
fn a_broken_library_on_the_search_path_does_not_touch_bundled_optimizers() {
    if !plugin::cc_available(
        "a_broken_library_on_the_search_path_does_not_touch_bundled_optimizers",
    ) {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let plugins = tmp.path().join("plugins");
    fs::create_dir(&plugins).unwrap();
    plugin::build_c_plugin("abort_on_load", "abort_on_load", &[], &plugins);
    let env = [("GFSCLIK_PLUGIN_PATH", plugins.to_str().unwrap())];
    // `train` of a bundled optimizer loads nothing from the path.
    let o = gfsclik_env(
        &[
            "train",
            "--optimizer",
            "ga",
            "--budget",
            "20",
            "--out",
            "run",
            "--no-progress",
        ],
        tmp.path(),
        &env,
    );
    assert!(o.status.success(), "train: {}", text(&o.stderr));
    assert!(tmp.path().join("run/result.json").exists());
    // Neither does a study of bundled entries (loading, every run, the board).
    write_study(tmp.path(), BUNDLED_STUDY);
    let o = gfsclik_env(
        &["bench", "--config", "study.toml", "--no-progress"],
        tmp.path(),
        &env,
    );
    assert!(o.status.success(), "bench: {}", text(&o.stderr));
    assert_eq!(common::records(&tmp.path().join("results")).len(), 2);
    // Listing the optimizers is what scans the path: there the library is loaded (and kills
    // the process, which is the library's doing).
    let o = gfsclik_env(&["optimizers"], tmp.path(), &env);
    assert!(!o.status.success());
}

#[test]
fn a_rebuilt_plugin_library_gets_new_run_keys() {
    if !plugin::cc_available("a_rebuilt_plugin_library_gets_new_run_keys") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let lib = tmp.path().join("lib");
    fs::create_dir(&lib).unwrap();
    build_random_c("good_c", &[GOOD_C, "-DVARIANT=1"], &lib);
    let study = r#"
name = "rebuilt"
out = "results"
seeds = 1
budget = 8
monte_carlo = 2

[[optimizers]]
id = "good"
plugin = "lib/libgood_c.so"
"#;
    write_study(tmp.path(), study);
    let bench = || {
        let o = gfsclik_env(
            &["bench", "--config", "study.toml", "--no-progress"],
            tmp.path(),
            &[],
        );
        assert!(o.status.success(), "bench: {}", text(&o.stderr));
        (text(&o.stdout), text(&o.stderr))
    };
    let (first, _) = bench();
    assert!(first.contains("1 run(s) done now"), "{first}");
    // The same library again: resumed, nothing runs.
    let (again, _) = bench();
    assert!(again.contains("0 run(s) done now"), "{again}");
    let first_key = common::records(&tmp.path().join("results"))[0]["run_key"].clone();
    // Rebuilt at the same path with other code: a new run, the old record is foreign.
    build_random_c("good_c", &[GOOD_C, "-DVARIANT=2"], &lib);
    let (rebuilt, err) = bench();
    assert!(rebuilt.contains("1 run(s) done now"), "{rebuilt}");
    assert!(err.contains("belong to no run of this study"), "{err}");
    let records = common::records(&tmp.path().join("results"));
    assert_eq!(records.len(), 2);
    assert_eq!(records[0]["run_key"], first_key);
    assert_ne!(records[1]["run_key"], first_key);
}

#[test]
fn failing_hanging_and_aborting_plugin_runs_cost_only_themselves() {
    if !plugin::cc_available("failing_hanging_and_aborting_plugin_runs_cost_only_themselves") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let lib = tmp.path().join("lib");
    fs::create_dir(&lib).unwrap();
    build_random_c("good_c", &[GOOD_C, "-DVARIANT=1"], &lib);
    build_random_c(
        "hang_c",
        &["-DPLUGIN_NAME=\"hang_c\"", "-DHANG_IN_ASK"],
        &lib,
    );
    build_random_c(
        "abort_c",
        &["-DPLUGIN_NAME=\"abort_c\"", "-DABORT_IN_ASK"],
        &lib,
    );
    build_random_c(
        "null_status_c",
        &["-DPLUGIN_NAME=\"null_status_c\"", "-DNULL_STATUS"],
        &lib,
    );
    let study = r#"
name = "isolation"
out = "results"
seeds = 1
budget = 20
monte_carlo = 2

[[optimizers]]
id = "ga"
config = { population_size = 10 }

[[optimizers]]
id = "hang"
plugin = "lib/libhang_c.so"

[[optimizers]]
id = "good"
plugin = "lib/libgood_c.so"

[[optimizers]]
id = "abort"
plugin = "lib/libabort_c.so"

[[optimizers]]
id = "null-status"
plugin = "lib/libnull_status_c.so"

[[optimizers]]
id = "random"
"#;
    write_study(tmp.path(), study);
    let bench = |args: &[&str]| {
        let mut all = vec!["bench", "--config", "study.toml", "--no-progress"];
        all.extend_from_slice(args);
        let started = Instant::now();
        let o = gfsclik_env(&all, tmp.path(), &[]);
        (o, started.elapsed())
    };
    let (o, took) = bench(&["--run-timeout", "10"]);
    let err = text(&o.stderr);
    // Three failed runs: the exit status is their count.
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(took < Duration::from_secs(120), "took {took:?}");
    assert!(
        err.contains("3 of 6 run(s) failed"),
        "the message counts the failures: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let res = tmp.path().join("results");
    let all = common::records(&res);
    let records: Vec<&Value> = all
        .iter()
        .filter(|l| l["schema"] == gfsclik_study::record::RECORD_SCHEMA)
        .collect();
    let failures: Vec<&Value> = all
        .iter()
        .filter(|l| l["schema"] == "gfsclik.study.failed/1")
        .collect();
    let ids = |v: &[&Value]| -> Vec<String> {
        v.iter()
            .map(|l| l["optimizer"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(ids(&records), ["ga", "good", "random"]);
    assert_eq!(ids(&failures), ["hang", "abort", "null-status"]);
    let error = |id: &str| {
        failures.iter().find(|f| f["optimizer"] == id).unwrap()["error"]
            .as_str()
            .unwrap()
            .to_string()
    };
    assert!(
        error("hang").contains("per-run time limit of 10 s"),
        "{}",
        error("hang")
    );
    assert!(error("abort").contains("SIGABRT"), "{}", error("abort"));
    assert!(
        error("null-status").contains("status_json fails on purpose"),
        "{}",
        error("null-status")
    );
    for f in &failures {
        assert_eq!(f["seed"], 1);
        assert_eq!(f["task"], "paper");
    }
    // The board is written, the failures shown.
    let board = read_json(&res.join("leaderboard.json"));
    let row = |id: &str| {
        board["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["id"] == id)
            .unwrap()
            .clone()
    };
    assert_eq!(row("good")["runs"], 1);
    assert!(row("good").get("failed").is_none());
    assert_eq!(row("abort")["runs"], 0);
    assert_eq!(row("abort")["failed"][0]["seed"], 1);
    let md = fs::read_to_string(res.join("LEADERBOARD.md")).unwrap();
    assert!(md.contains("**Failed runs** (3"), "{md}");
    assert!(md.contains("`hang` on `train` seed 1"), "{md}");
    // No outcome file of a run is left behind.
    assert!(fs::read_dir(&res).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with(".run-")));
    // A resumed study retries the failed runs only; the records stay as they were.
    let (o, _) = bench(&["--run-timeout", "5"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("resuming: 3 of 6 runs already recorded"),
        "{}",
        text(&o.stderr)
    );
    let again = common::records(&res);
    assert_eq!(again.len(), 6);
    for (a, b) in records.iter().zip(again.iter()) {
        assert_eq!(a, &b, "a resumed study rewrote a record");
    }
    // The report alone reads the failure lines.
    let (o, _) = bench(&["--report-only"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
}

#[test]
fn train_says_which_plugin_call_has_not_returned_at_the_first_ctrl_c() {
    if !plugin::cc_available("train_says_which_plugin_call_has_not_returned_at_the_first_ctrl_c") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let lib = build_random_c(
        "hang_c",
        &["-DPLUGIN_NAME=\"hang_c\"", "-DHANG_IN_ASK"],
        tmp.path(),
    );
    let child = common::command(
        &[
            "train",
            "--optimizer",
            lib.to_str().unwrap(),
            "--budget",
            "20",
            "--out",
            "run",
            "--no-progress",
        ],
        tmp.path(),
    )
    .stdout(std::process::Stdio::piped())
    .stderr(std::process::Stdio::piped())
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let signal = |name: &str| {
        let status = Command::new("kill")
            .args([name, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
    };
    signal("-INT");
    std::thread::sleep(Duration::from_millis(500));
    signal("-INT");
    let o = child.wait_with_output().unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("waiting for optimizer `hang_c`'s `ask`, running for"),
        "{err}"
    );
    assert!(!err.contains("finishing the current generation"), "{err}");
    assert!(!tmp.path().join("run/result.json").exists());
}

#[test]
fn a_bundled_optimizers_run_past_the_time_limit_fails_alone() {
    // Bundled optimizers run in the host (their code is the binary's); the per-run time limit
    // holds for them too: the run stops before its next batch and is recorded as failed, the
    // next run goes on, the board is written, the exit status counts the failures.
    let tmp = tempfile::tempdir().unwrap();
    write_study(
        tmp.path(),
        &BUNDLED_STUDY
            .replace("budget = 20", "budget = 1000000")
            .replace("seeds = 1", "seeds = 2"),
    );
    let started = Instant::now();
    let o = gfsclik_env(
        &[
            "bench",
            "--config",
            "study.toml",
            "--no-progress",
            "--only",
            "ga",
            "--run-timeout",
            "1",
        ],
        tmp.path(),
        &[],
    );
    let took = started.elapsed();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    // A million episodes would take about an hour: each run ended at its limit.
    assert!(took < Duration::from_secs(60), "took {took:?}");
    let lines = common::records(&tmp.path().join("results"));
    assert_eq!(lines.len(), 2, "{lines:?}");
    for (line, seed) in lines.iter().zip([1, 2]) {
        assert_eq!(line["schema"], "gfsclik.study.failed/1");
        assert_eq!(line["optimizer"], "ga");
        assert_eq!(line["seed"], seed);
        let error = line["error"].as_str().unwrap();
        assert!(error.contains("per-run time limit of 1 s"), "{error}");
    }
    assert!(tmp.path().join("results/leaderboard.json").exists());
}

#[test]
fn a_library_whose_create_aborts_or_hangs_is_refused_at_load_without_taking_the_study_down() {
    // Loading a study creates each entry's optimizer to check its configuration; a library
    // whose `create` aborts or never returns does so in the process that checks the study
    // first, and the study is refused with the cause: no panic, no hang, no records.
    if !plugin::cc_available(
        "a_library_whose_create_aborts_or_hangs_is_refused_at_load_without_taking_the_study_down",
    ) {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let lib = tmp.path().join("lib");
    fs::create_dir(&lib).unwrap();
    build_random_c(
        "abort_create_c",
        &["-DPLUGIN_NAME=\"abort_create_c\"", "-DABORT_IN_CREATE"],
        &lib,
    );
    build_random_c(
        "hang_create_c",
        &["-DPLUGIN_NAME=\"hang_create_c\"", "-DHANG_IN_CREATE"],
        &lib,
    );
    for (stem, says) in [
        ("abort_create_c", "SIGABRT"),
        ("hang_create_c", "did not finish within 3 s"),
    ] {
        write_study(
            tmp.path(),
            &format!(
                "{BUNDLED_STUDY}\n[[optimizers]]\nid = \"bad\"\nplugin = \"lib/lib{stem}.so\"\n"
            ),
        );
        let started = Instant::now();
        let o = gfsclik_env(
            &[
                "bench",
                "--config",
                "study.toml",
                "--no-progress",
                "--run-timeout",
                "3",
            ],
            tmp.path(),
            &[],
        );
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{stem}: {err}");
        assert!(err.contains(says), "{stem}: {err}");
        assert!(err.contains("its `create`"), "{stem}: {err}");
        assert!(!err.contains("panicked"), "{stem}: {err}");
        assert!(started.elapsed() < Duration::from_secs(60), "{stem}");
        assert!(!tmp.path().join("results/runs.jsonl").exists(), "{stem}");
    }
}
