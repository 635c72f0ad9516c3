//! End-to-end tests of the benchmark tasks on the command line: `gfsclik tasks`, `train --task`,
//! `evaluate --task` (with its figure), task instances as scenarios, and refused task settings.

#![allow(clippy::unwrap_used)]
// Numbers printed by one command are compared with those of another: bit-identical by contract.
#![allow(clippy::float_cmp)]

mod common;

use common::{fails, ok, read_json, text};
use gfsclik_env::config::Config;
use gfsclik_env::task::TaskName;
use serde_json::Value;
use std::fs;
use std::path::Path;

/// Small sets, so that every test builds them in well under a second.
const SMALL: &str = "\
[monte_carlo]
count = 3

[tasks.paths]
train_count = 3
heldout_count = 4

[tasks.paths-accurate]
train_count = 2
heldout_count = 2

[tasks.payload]
train_count = 2
heldout_count = 3

[tasks.conveyor]
train_count = 2
heldout_count = 3

[tasks.noisy]
train_count = 2
heldout_count = 2

[tasks.saturated]
train_count = 2
heldout_count = 2

[tasks.disturbed]
train_count = 2
heldout_count = 2
";

fn json(args: &[&str], cwd: &Path) -> Value {
    serde_json::from_str(&ok(args, cwd)).unwrap()
}

/// A temporary directory holding `small.toml` (the sets above) and the neutral genome.
fn workdir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("small.toml"), SMALL).unwrap();
    let neutral = ok(&["genome"], dir.path());
    fs::write(dir.path().join("neutral.json"), neutral).unwrap();
    let random = ok(&["genome", "--random", "3"], dir.path());
    fs::write(dir.path().join("random.json"), random).unwrap();
    dir
}

fn small_config() -> Config {
    toml::from_str(SMALL).unwrap()
}

#[test]
fn tasks_lists_every_task_with_its_sets() {
    let dir = workdir();
    let v = json(&["tasks", "--json", "--config", "small.toml"], dir.path());
    assert_eq!(v["env_version"], gfsclik_env::ENV_VERSION);
    assert_eq!(v["path_generator"]["count"], 3);
    let tasks = v["tasks"].as_array().unwrap();
    let names: Vec<&str> = tasks.iter().map(|t| t["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "paper",
            "paths",
            "paths-accurate",
            "payload",
            "conveyor",
            "noisy",
            "saturated",
            "disturbed"
        ]
    );
    let cfg = small_config();
    // (The held-out sets of conveyor and the tasks with effects have no paper `test` at
    // their end.)
    let counts = [
        (1, 4),
        (3, 5),
        (2, 3),
        (2, 4),
        (2, 3),
        (2, 2),
        (2, 2),
        (2, 2),
    ];
    for (t, (train, heldout)) in tasks.iter().zip(counts) {
        let task: TaskName = t["name"].as_str().unwrap().parse().unwrap();
        assert!(!t["description"].as_str().unwrap().is_empty());
        assert_eq!(
            t["definition_hash"],
            gfsclik_study::task::definition_hash(&cfg, task).unwrap()
        );
        let keys: &[&str] = if task.has_ood() {
            &["train", "heldout", "heldout_ood"]
        } else {
            assert!(t.get("heldout_ood").is_none());
            &["train", "heldout"]
        };
        for (&key, n) in keys.iter().zip([train, heldout, heldout]) {
            let s = &t[key];
            assert_eq!(s["count"], n, "{task}/{key}");
            let attempts = s["attempts"].as_u64().unwrap();
            assert!(attempts >= n, "{task}/{key}: {attempts} candidates");
            let rate = s["rejection_rate"].as_f64().unwrap();
            assert_eq!(rate, 1.0 - n as f64 / attempts as f64);
            assert!(s["clik_mean_fitness"].as_f64().unwrap() > 0.0);
            assert!(s["first"].is_string() && s["last"].is_string());
            let split = key.replace('_', "-");
            // Plain CLIK's violations are counted, never filtered away.
            assert!(s["clik_violations"].as_u64().unwrap() <= n, "{task}/{key}");
            if task.has_ood() {
                assert_eq!(s["first"], format!("{task}/{split}:0"));
            } else if task != TaskName::Paper {
                assert_eq!(s["first"], format!("{task}/{key}:0"));
            }
        }
    }
    let p = &tasks[1]["parameters"];
    assert_eq!(p["tasks.paths.train_count"], 3);
    assert_eq!(p["tasks.paths.heldout_count"], 4);
    assert_eq!(p["tasks.seed"], 2025);
    assert_eq!(
        tasks[2]["parameters"]["tasks.paths-accurate.rmse_ratio"],
        1.0
    );
    assert_eq!(tasks[3]["parameters"]["tasks.payload.mass_error"], 0.1);
    assert_eq!(tasks[0]["parameters"]["monte_carlo.count"], 3);
    assert_eq!(tasks[0]["heldout"]["last"], "mc:2");
    assert_eq!(tasks[1]["heldout"]["last"], "paths/heldout:4");

    // The table says the same, and --task selects.
    let table = ok(
        &["tasks", "--config", "small.toml", "--task", "payload"],
        dir.path(),
    );
    assert!(table.contains("payload — "), "{table}");
    assert!(!table.contains("paths — "), "{table}");
    assert!(table.contains("tasks.payload.train_count = 2"), "{table}");
    assert!(table.contains("2 instances: payload/train:0 … payload/train:1"));
    assert!(table.contains(tasks[3]["definition_hash"].as_str().unwrap()));
    let help = ok(&["tasks", "--help"], dir.path());
    for needle in ["paths-accurate", "rejection", "train_count = 32", "--json"] {
        assert!(help.contains(needle), "no `{needle}` in tasks --help");
    }
}

#[test]
fn bad_task_settings_and_names_are_refused_with_the_value() {
    let dir = workdir();
    let cases = [
        (
            "[tasks.paths]\ntrain_count = 0\n",
            "tasks.paths.train_count",
            "0",
        ),
        (
            "[tasks.payload]\npayload_kg = [0.5, 0.1]\n",
            "tasks.payload.payload_kg",
            "[0.5, 0.1]",
        ),
        (
            "[tasks.payload]\npayload_kg = [-0.2, 0.1]\n",
            "tasks.payload.payload_kg",
            "-0.2",
        ),
        (
            "[tasks.paths-accurate]\nrmse_ratio = 0.0\n",
            "tasks.paths-accurate.rmse_ratio",
            "0",
        ),
        (
            "[tasks.paths-accurate]\nrmse_ratio = -0.5\n",
            "tasks.paths-accurate.rmse_ratio",
            "-0.5",
        ),
    ];
    fs::write(dir.path().join("g.json"), ok(&["genome"], dir.path())).unwrap();
    for (i, (toml, name, value)) in cases.iter().enumerate() {
        let file = format!("bad{i}.toml");
        fs::write(dir.path().join(&file), toml).unwrap();
        for args in [
            vec!["tasks", "--config", &file],
            vec![
                "train", "--task", "paths", "--config", &file, "--out", "o", "--budget", "50",
            ],
            vec![
                "evaluate", "--task", "paths", "--genome", "g.json", "--config", &file,
            ],
        ] {
            let err = fails(&args, dir.path());
            assert!(err.contains(name) && err.contains(value), "{args:?}: {err}");
        }
    }
    assert!(
        !dir.path().join("o").exists(),
        "train wrote before refusing"
    );
    // Bad task names, named.
    for args in [
        vec!["tasks", "--task", "path"],
        vec!["train", "--task", "path", "--out", "o"],
        vec!["evaluate", "--task", "path", "--genome", "g.json"],
        vec!["scenarios", "--task", "path"],
    ] {
        let err = fails(&args, dir.path());
        assert!(
            err.contains("`path`") && err.contains("paths-accurate"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn the_conveyor_task_is_listed_simulated_and_evaluated_zero_shot() {
    let dir = workdir();
    let p = dir.path();
    let v = json(
        &[
            "tasks",
            "--json",
            "--config",
            "small.toml",
            "--task",
            "conveyor",
        ],
        p,
    );
    let t = &v["tasks"][0];
    assert_eq!(t["name"], "conveyor");
    assert_eq!(t["parameters"]["tasks.conveyor.speed_mps"][1], 0.25);
    assert_eq!(t["heldout"]["last"], "conveyor/heldout:2");
    // Any genome (here a random one, trained on nothing) is evaluated on the held-out
    // conveyor set; its per-instance numbers are those of `simulate` on the instance's id.
    let base = [
        "evaluate",
        "--task",
        "conveyor",
        "--config",
        "small.toml",
        "--genome",
    ];
    let mut args = base.to_vec();
    args.extend(["random.json", "--json"]);
    let r = json(&args, p);
    assert_eq!(r["task"], "conveyor");
    assert_eq!(
        r["task_hash"],
        gfsclik_study::task::definition_hash(&small_config(), TaskName::Conveyor).unwrap()
    );
    assert_eq!(r["heldout"]["count"], 3);
    let inst = &r["heldout"]["instances"][2];
    assert_eq!(inst["name"], "conveyor/heldout:2");
    let sim = json(
        &[
            "simulate",
            "--scenario",
            "conveyor/heldout:2",
            "--controller",
            "gfs",
            "--genome",
            "random.json",
            "--config",
            "small.toml",
            "--json",
        ],
        p,
    );
    assert_eq!(sim["effort"], inst["gfs"]["effort"]);
    assert_eq!(sim["fitness"], inst["gfs"]["fitness"]);
    // The neutral genome is plain CLIK there too.
    let mut args = base.to_vec();
    args.extend(["neutral.json", "--json"]);
    let n = json(&args, p);
    let ratio = n["heldout"]["median_effort_ratio"].as_f64().unwrap();
    assert!((ratio - 1.0).abs() < 1e-9, "{ratio}");
    // The figure of the held-out set draws.
    let mut args = base.to_vec();
    args.extend(["random.json", "--plot", "conveyor.png"]);
    assert!(ok(&args, p).contains("plot: conveyor.png"));
    // No `test` instance at the end, and bad belt settings are refused with the value.
    let err = fails(
        &[
            "simulate",
            "--scenario",
            "conveyor/heldout:3",
            "--controller",
            "clik",
            "--config",
            "small.toml",
        ],
        p,
    );
    assert!(
        err.contains("conveyor/heldout:3") && err.contains("0..3"),
        "{err}"
    );
    for (toml, name, value) in [
        (
            "[tasks.conveyor]
speed_mps = [-0.1, 0.2]
",
            "tasks.conveyor.speed_mps",
            "[-0.1, 0.2]",
        ),
        (
            "[tasks.conveyor]
meet_radius_m = [0.4, 1.5]
",
            "tasks.conveyor.meet_radius_m",
            "[0.4, 1.5]",
        ),
        (
            "[tasks.conveyor]
meet_s = [1.0, 9.0]
",
            "tasks.conveyor.meet_s",
            "[1, 9]",
        ),
        (
            "[tasks.conveyor]
object_kg = [0.1, 0.2, 0.3]
",
            "object_kg",
            "invalid length 3",
        ),
    ] {
        fs::write(p.join("bad.toml"), toml).unwrap();
        for args in [
            vec!["tasks", "--config", "bad.toml", "--task", "conveyor"],
            vec![
                "evaluate",
                "--task",
                "conveyor",
                "--genome",
                "neutral.json",
                "--config",
                "bad.toml",
            ],
        ] {
            let err = fails(&args, p);
            assert!(err.contains(name) && err.contains(value), "{args:?}: {err}");
        }
    }
}

#[test]
fn train_on_a_task_counts_episodes_and_records_the_task() {
    let dir = workdir();
    let p = dir.path();
    // 3 training instances: a budget of 40 episodes is 13 evaluations (39 episodes).
    let out = ok(
        &[
            "train",
            "--task",
            "paths",
            "--config",
            "small.toml",
            "--optimizer",
            "random",
            "--budget",
            "40",
            "--out",
            "run",
            "--no-progress",
        ],
        p,
    );
    for needle in [
        "paths (training set: 3 instances)",
        "39 of budget 40 (13 evaluations × 3)",
        "best set J",
        "median ratios",
    ] {
        assert!(out.contains(needle), "no `{needle}` in:\n{out}");
    }
    let r = read_json(&p.join("run/result.json"));
    assert_eq!(r["task"], "paths");
    assert_eq!(
        r["task_hash"],
        gfsclik_study::task::definition_hash(&small_config(), TaskName::Paths).unwrap()
    );
    assert_eq!(r["episodes_per_evaluation"], 3);
    assert_eq!(r["evaluations"], 13);
    assert_eq!(r["episodes"], 39);
    assert_eq!(r["budget"], 40);
    assert_eq!(r["train_set"]["count"], 3);
    assert_eq!(r["train_set"]["mean_fitness"], r["best_fitness"]);
    // Every log line counts episodes = evaluations × N.
    for line in fs::read_to_string(p.join("run/log.jsonl")).unwrap().lines() {
        let v: Value = serde_json::from_str(line).unwrap();
        assert_eq!(
            v["episodes"].as_u64().unwrap(),
            3 * v["evaluations"].as_u64().unwrap()
        );
    }
    // The best genome's set fitness is what `evaluate --task` reports on the training set.
    let e = json(
        &[
            "evaluate",
            "--task",
            "paths",
            "--config",
            "small.toml",
            "--genome",
            "run/best_genome.json",
            "--json",
        ],
        p,
    );
    assert_eq!(e["train"]["mean_fitness"], r["best_fitness"]);

    // A budget below one evaluation (N episodes) is refused with the value; nothing written.
    let err = fails(
        &[
            "train",
            "--task",
            "paths",
            "--config",
            "small.toml",
            "--budget",
            "2",
            "--out",
            "short",
        ],
        p,
    );
    assert!(
        err.contains("--budget 2") && err.contains("at least 3"),
        "{err}"
    );
    assert!(!p.join("short").exists());
    // --task and --scenario exclude each other.
    let err = fails(
        &[
            "train",
            "--task",
            "paths",
            "--scenario",
            "test",
            "--out",
            "x",
        ],
        p,
    );
    assert!(
        err.contains("--task") && err.contains("--scenario"),
        "{err}"
    );
    let help = ok(&["train", "--help"], p);
    assert!(help.contains("evaluations × N"), "{help}");
}

#[test]
fn evaluate_on_a_task_reports_both_sets_and_draws_the_held_out_set() {
    let dir = workdir();
    let p = dir.path();
    let base = [
        "evaluate",
        "--task",
        "payload",
        "--config",
        "small.toml",
        "--genome",
    ];
    // The neutral genome is plain CLIK: every ratio 1, no wins.
    let mut args = base.to_vec();
    args.extend(["neutral.json", "--json"]);
    let v = json(&args, p);
    assert_eq!(v["task"], "payload");
    assert_eq!(
        v["task_hash"],
        gfsclik_study::task::definition_hash(&small_config(), TaskName::Payload).unwrap()
    );
    for (key, n) in [("train", 2), ("heldout", 4)] {
        let s = &v[key];
        assert_eq!(s["split"], key);
        assert_eq!(s["count"], n);
        for field in [
            "mean_fitness",
            "clik_mean_fitness",
            "median_effort_ratio",
            "median_rmse_ratio",
            "effort_lower",
            "rmse_better",
            "fitness_better",
            "violations",
            "clik_violations",
        ] {
            assert!(!s[field].is_null(), "no {key}.{field}");
        }
        let ratio = s["median_effort_ratio"].as_f64().unwrap();
        assert!((ratio - 1.0).abs() < 1e-9, "{key}: {ratio}");
        assert_eq!(s["fitness_better"], 0);
        let instances = s["instances"].as_array().unwrap();
        assert_eq!(instances.len(), n);
        assert_eq!(instances[0]["name"], format!("payload/{key}:0"));
    }

    // A random genome: the table, and the figure of the held-out set.
    let mut args = base.to_vec();
    args.extend(["random.json", "--plot", "held.png"]);
    let table = ok(&args, p);
    for needle in [
        "Task payload",
        "heldout",
        "median effort ratio gfs/clik",
        "violations, clik",
        "plot: held.png",
    ] {
        assert!(table.contains(needle), "no `{needle}` in:\n{table}");
    }
    let png = image::open(p.join("held.png")).unwrap();
    assert!(png.width() >= 1000 && png.height() >= 800);
    let mut args = base.to_vec();
    args.extend(["random.json", "--json"]);
    let r = json(&args, p);
    // Its per-instance numbers are those of `simulate` on the instance's scenario id.
    let inst = &r["heldout"]["instances"][1];
    let sim = json(
        &[
            "simulate",
            "--scenario",
            inst["name"].as_str().unwrap(),
            "--controller",
            "gfs",
            "--genome",
            "random.json",
            "--config",
            "small.toml",
            "--json",
        ],
        p,
    );
    assert_eq!(sim["effort"], inst["gfs"]["effort"]);
    assert_eq!(sim["fitness"], inst["gfs"]["fitness"]);

    // Refused: --task with --scenario, --plot without --task, a bad plot extension.
    let err = fails(
        &[
            "evaluate",
            "--task",
            "paths",
            "--scenario",
            "test",
            "--genome",
            "neutral.json",
        ],
        p,
    );
    assert!(
        err.contains("--task") && err.contains("--scenario"),
        "{err}"
    );
    let err = fails(
        &["evaluate", "--genome", "neutral.json", "--plot", "x.png"],
        p,
    );
    assert!(err.contains("--task"), "{err}");
    let mut args = base.to_vec();
    args.extend(["neutral.json", "--plot", "x.jpg"]);
    let err = fails(&args, p);
    assert!(err.contains("x.jpg"), "{err}");
    assert!(!p.join("x.jpg").exists() && !p.join("x.png").exists());
}

#[test]
fn task_instances_are_scenarios() {
    let dir = workdir();
    let p = dir.path();
    let help = ok(&["scenarios", "--help"], p);
    assert!(help.contains("<task>/<split>:<index>"), "{help}");
    assert!(help.contains("paths/heldout:3"), "{help}");
    let listing = ok(&["scenarios"], p);
    assert!(listing.contains("paths/heldout:3"), "{listing}");
    let v = json(
        &[
            "scenarios",
            "--task",
            "paths-accurate",
            "--config",
            "small.toml",
            "--all",
            "--json",
        ],
        p,
    );
    assert_eq!(v["train_count"], 2);
    assert_eq!(v["heldout_count"], 3);
    let list = v["scenarios"].as_array().unwrap();
    assert_eq!(list.len(), 5);
    assert_eq!(list[4]["name"], "paths-accurate/heldout:2");
    assert!(list
        .iter()
        .all(|s| s["rmse_limit_m"].as_f64().unwrap() > 0.0));
    let sim = json(
        &[
            "simulate",
            "--scenario",
            "paths/heldout:3",
            "--controller",
            "clik",
            "--config",
            "small.toml",
            "--json",
        ],
        p,
    );
    assert_eq!(sim["scenario"], "paths/heldout:3");
    // Out of range: the range is named; a bad form lists the forms.
    let err = fails(
        &[
            "simulate",
            "--scenario",
            "paths/heldout:5",
            "--controller",
            "clik",
            "--config",
            "small.toml",
        ],
        p,
    );
    assert!(
        err.contains("paths/heldout:5") && err.contains("0..5"),
        "{err}"
    );
    let err = fails(
        &[
            "simulate",
            "--scenario",
            "paths/test:1",
            "--controller",
            "clik",
        ],
        p,
    );
    assert!(err.contains("<task>/<split>:<index>"), "{err}");
}

/// The thread bound holds in every command (not only those with `--threads`), with one message,
/// before any command starts a thread.
#[test]
fn every_command_refuses_a_thread_count_past_the_bound() {
    let dir = workdir();
    let commands: [&[&str]; 7] = [
        &["tasks", "--config", "small.toml"],
        &["scenarios", "--task", "paths", "--config", "small.toml"],
        &["scenarios"],
        &["simulate", "--scenario", "train", "--controller", "clik"],
        &["config"],
        &["genome"],
        &["optimizers"],
    ];
    for value in ["300", "100000", "many"] {
        for args in commands {
            let out = common::gfsclik_env(args, dir.path(), &[("RAYON_NUM_THREADS", value)]);
            assert!(!out.status.success(), "{args:?} with {value} threads ran");
            assert_eq!(
                text(&out.stderr).trim(),
                format!("error: `RAYON_NUM_THREADS` = {value}: expected an integer in 1..=256"),
                "{args:?}"
            );
        }
    }
    // Inside the bound (and rayon's default, 0) every command runs as before.
    for value in ["256", "1", "0", ""] {
        let out = common::gfsclik_env(
            &["tasks", "--config", "small.toml"],
            dir.path(),
            &[("RAYON_NUM_THREADS", value)],
        );
        assert!(out.status.success(), "{value}: {}", text(&out.stderr));
    }
}

#[test]
fn the_tasks_with_effects_are_listed_with_their_ranges_and_simulated() {
    let dir = workdir();
    let p = dir.path();
    let v = json(
        &[
            "tasks",
            "--json",
            "--config",
            "small.toml",
            "--task",
            "noisy",
            "--task",
            "saturated",
            "--task",
            "disturbed",
        ],
        p,
    );
    let tasks = v["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 3);
    let noisy = &tasks[0]["parameters"];
    assert_eq!(noisy["tasks.noisy.ranges.encoder_bits"][0], 16);
    assert_eq!(noisy["tasks.noisy.ood.q_noise_rad"][1], 1.5e-4);
    let sat = &tasks[1]["parameters"];
    assert_eq!(sat["tasks.saturated.ranges.limit_factor"][0], 1.5);
    assert_eq!(sat["tasks.saturated.ood.limit_factor"][1], 1.4);
    let dist = &tasks[2]["parameters"];
    assert_eq!(dist["tasks.disturbed.ranges.delay_steps"][1], 3);
    assert_eq!(dist["tasks.disturbed.ood.impulse_n"][1], 20.0);
    for t in tasks {
        assert_eq!(t["heldout_ood"]["count"], 2);
    }
    // The text listing names the ranges and the third set.
    let text = ok(&["tasks", "--config", "small.toml", "--task", "noisy"], p);
    assert!(
        text.contains("tasks.noisy.ood.encoder_bits = [13,14]"),
        "{text}"
    );
    assert!(text.contains("held-out (ood)") && text.contains("noisy/heldout-ood:0"));
    // One instance of each split simulates; the JSON is that of the instance's own episode.
    for id in [
        "noisy/heldout:1",
        "noisy/heldout-ood:1",
        "saturated/train:0",
        "disturbed/heldout-ood:0",
    ] {
        let sim = json(
            &[
                "simulate",
                "--scenario",
                id,
                "--controller",
                "clik",
                "--config",
                "small.toml",
                "--json",
            ],
            p,
        );
        assert_eq!(sim["scenario"], id);
        assert!(sim["effort"].as_f64().unwrap() > 0.0);
        let again = json(
            &[
                "simulate",
                "--scenario",
                id,
                "--controller",
                "clik",
                "--config",
                "small.toml",
                "--json",
            ],
            p,
        );
        assert_eq!(sim, again, "{id} is not seeded");
    }
    // The default sets: `noisy/heldout:3` exists without a config.
    let sim = json(
        &[
            "simulate",
            "--scenario",
            "noisy/heldout:3",
            "--controller",
            "clik",
            "--json",
        ],
        p,
    );
    assert_eq!(sim["scenario"], "noisy/heldout:3");
    // No `heldout-ood` on the tasks without ranges to leave; out-of-range indices name the range.
    let err = fails(
        &[
            "simulate",
            "--scenario",
            "paths/heldout-ood:0",
            "--controller",
            "clik",
        ],
        p,
    );
    assert!(
        err.contains("heldout-ood") && err.contains("noisy"),
        "{err}"
    );
    let err = fails(
        &[
            "simulate",
            "--scenario",
            "noisy/heldout-ood:2",
            "--controller",
            "clik",
            "--config",
            "small.toml",
        ],
        p,
    );
    assert!(err.contains("0..2"), "{err}");
    // A bad range is refused with its key and value.
    fs::write(
        p.join("bad.toml"),
        "[tasks.noisy.ranges]\nq_noise_rad = [0.0, 1.0]\nencoder_bits = [16, 20]\nviscous_nms = [0.0, 0.05]\ncoulomb_nm = [0.0, 0.05]\n",
    )
    .unwrap();
    let err = fails(&["tasks", "--config", "bad.toml", "--task", "noisy"], p);
    assert!(
        err.contains("tasks.noisy.ranges.q_noise_rad") && err.contains("[0, 1]"),
        "{err}"
    );
}

#[test]
fn tasks_headroom_measures_tuned_constant_gains_and_the_oracle() {
    let dir = workdir();
    let p = dir.path();
    let v = json(
        &[
            "tasks",
            "--json",
            "--config",
            "small.toml",
            "--task",
            "disturbed",
            "--headroom",
            "--headroom-instances",
            "1",
        ],
        p,
    );
    let h = &v["tasks"][0]["headroom"];
    assert_eq!(h["tuning_episodes"], 49 * 2);
    let grid: Vec<f64> = serde_json::from_value(h["grid"].clone()).unwrap();
    let pair: [f64; 2] = serde_json::from_value(h["tuned_pair"].clone()).unwrap();
    assert!(grid.contains(&pair[0]) && grid.contains(&pair[1]));
    let sets = h["sets"].as_array().unwrap();
    let splits: Vec<&str> = sets.iter().map(|s| s["split"].as_str().unwrap()).collect();
    assert_eq!(splits, ["heldout", "heldout-ood"]);
    for s in sets {
        assert_eq!(s["count"], 1);
        assert_eq!(s["clik"]["fitness_ratio"], 1.0);
        let j = |k: &str| s[k]["mean_fitness"].as_f64().unwrap();
        assert!(j("oracle") <= j("tuned") && j("oracle") <= j("clik"));
    }
    // Without the flag the listing has no headroom (and costs nothing more).
    let v = json(
        &[
            "tasks",
            "--json",
            "--config",
            "small.toml",
            "--task",
            "disturbed",
        ],
        p,
    );
    assert!(v["tasks"][0].get("headroom").is_none());
    let err = fails(&["tasks", "--headroom-instances", "3"], p);
    assert!(err.contains("--headroom"), "{err}");
}
