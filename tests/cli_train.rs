//! End-to-end tests of `gfsclik train`, `evaluate`, `reproduce` and `optimizers`: determinism
//! across thread counts, outputs, Ctrl-C, refused plugins and configurations.

#![allow(clippy::unwrap_used)]
// Bit-identical results are the contract under test.
#![allow(clippy::float_cmp)]

mod common;

use common::{gfsclik, gfsclik_env, ok, read_json, text};
use serde_json::Value;
use std::fs;
use std::path::Path;
use std::process::{Command, Output};

/// result.json without its timing, which is the only part allowed to differ between runs.
fn deterministic_result(dir: &Path) -> Value {
    let mut v = read_json(&dir.join("result.json"));
    v.as_object_mut().unwrap().remove("timing");
    v
}

/// log.jsonl without the wall-clock field.
fn deterministic_log(dir: &Path) -> Vec<Value> {
    fs::read_to_string(dir.join("log.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("elapsed_s");
            v
        })
        .collect()
}

fn train(dir: &Path, optimizer: &str, budget: &str, seed: &str, threads: &str) -> Output {
    gfsclik_env(
        &[
            "train",
            "--optimizer",
            optimizer,
            "--budget",
            budget,
            "--seed",
            seed,
            "--out",
            dir.to_str().unwrap(),
            "--no-progress",
        ],
        dir.parent().unwrap(),
        &[("RAYON_NUM_THREADS", threads)],
    )
}

#[test]
fn train_is_bit_identical_whatever_the_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    for optimizer in ["ga", "cmaes", "random"] {
        let a = tmp.path().join(format!("{optimizer}-1"));
        let b = tmp.path().join(format!("{optimizer}-2"));
        for (dir, threads) in [(&a, "1"), (&b, "2")] {
            let out = train(dir, optimizer, "90", "5", threads);
            assert!(out.status.success(), "{optimizer}: {}", text(&out.stderr));
        }
        assert_eq!(
            deterministic_result(&a),
            deterministic_result(&b),
            "{optimizer}"
        );
        assert_eq!(deterministic_log(&a), deterministic_log(&b), "{optimizer}");
        assert_eq!(
            fs::read(a.join("best_genome.json")).unwrap(),
            fs::read(b.join("best_genome.json")).unwrap()
        );
        let threads: Vec<u64> = [&a, &b]
            .iter()
            .map(|d| {
                read_json(&d.join("result.json"))["timing"]["threads"]
                    .as_u64()
                    .unwrap()
            })
            .collect();
        assert_eq!(threads, vec![1, 2], "RAYON_NUM_THREADS is honoured");
    }
    // A different seed gives a different run.
    let c = tmp.path().join("ga-seed6");
    assert!(train(&c, "ga", "90", "6", "2").status.success());
    assert_ne!(
        deterministic_result(&tmp.path().join("ga-1"))["best_genome_raw"],
        deterministic_result(&c)["best_genome_raw"]
    );
}

#[test]
fn train_outputs_are_consistent() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let out = train(&dir, "ga", "58", "1", "2");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let r = read_json(&dir.join("result.json"));
    // 20 initial + 2 × 18 children = 56, then 2 of the next 18: the budget is exact.
    assert_eq!(r["evaluations"], 58);
    assert_eq!(r["generations"], 4);
    assert_eq!(r["stop_reason"], "budget_exhausted");
    assert_eq!(r["optimizer"]["name"], "ga");
    assert_eq!(r["optimizer"]["config"]["population_size"], 20);
    let log = deterministic_log(&dir);
    assert_eq!(log.len(), 4);
    assert_eq!(log[3]["evaluations"], 58);
    // The best fitness is the re-simulated best genome's J, and never rises along the curve.
    let best = r["best_fitness"].as_f64().unwrap();
    assert_eq!(r["best_episode"]["fitness"].as_f64().unwrap(), best);
    let curve: Vec<f64> = r["curve"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p[1].as_f64().unwrap())
        .collect();
    assert!(curve.windows(2).all(|w| w[1] <= w[0]));
    assert_eq!(*curve.last().unwrap(), best);
    assert!(!dir.join("log.jsonl.partial").exists());
    // The genome file is what `simulate` reads, and gives the same J.
    let sim: Value = serde_json::from_str(&ok(
        &[
            "simulate",
            "--scenario",
            "train",
            "--controller",
            "gfs",
            "--genome",
            dir.join("best_genome.json").to_str().unwrap(),
            "--json",
        ],
        tmp.path(),
    ))
    .unwrap();
    assert_eq!(sim["fitness"].as_f64().unwrap(), best);
}

#[test]
fn ga_stops_by_itself_after_its_generations() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("ga.toml");
    fs::write(&cfg, "population_size = 8\ngenerations = 3\n").unwrap();
    let dir = tmp.path().join("run");
    let out = gfsclik(
        &[
            "train",
            "--optimizer-config",
            cfg.to_str().unwrap(),
            "--budget",
            "1000",
            "--out",
            dir.to_str().unwrap(),
            "--no-progress",
            "--json",
        ],
        tmp.path(),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let r: Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    assert_eq!(r["stop_reason"], "optimizer_finished");
    // 8 + 2 generations × (8 − round(0.8) = 7 children).
    assert_eq!(r["evaluations"], 8 + 2 * 7);
}

#[test]
fn bad_optimizer_configs_are_refused_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, body, needle) in [
        ("zero.toml", "population_size = 0\n", "population_size"),
        ("unknown.json", "{\"populaton_size\": 20}", "populaton_size"),
        ("rate.json", "{\"mutation_rate\": 1.5}", "mutation_rate"),
        ("notatable.json", "[1, 2]", "object"),
    ] {
        let cfg = tmp.path().join(name);
        fs::write(&cfg, body).unwrap();
        let dir = tmp.path().join(format!("out-{name}"));
        let out = gfsclik(
            &[
                "train",
                "--optimizer-config",
                cfg.to_str().unwrap(),
                "--budget",
                "40",
                "--out",
                dir.to_str().unwrap(),
                "--no-progress",
            ],
            tmp.path(),
        );
        assert!(!out.status.success(), "{name} accepted");
        let err = text(&out.stderr);
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!dir.join("result.json").exists() && !dir.join("log.jsonl").exists());
        assert!(!dir.join("log.jsonl.partial").exists());
    }
}

#[test]
fn bad_plugins_are_refused_with_the_file_named() {
    let tmp = tempfile::tempdir().unwrap();
    let text_so = tmp.path().join("libnotalib.so");
    fs::write(&text_so, "this is not a shared library").unwrap();
    let missing = tmp.path().join("libmissing.so");
    for path in [&text_so, &missing] {
        let dir = tmp.path().join("out");
        let out = gfsclik(
            &[
                "train",
                "--optimizer",
                path.to_str().unwrap(),
                "--budget",
                "10",
                "--out",
                dir.to_str().unwrap(),
                "--no-progress",
            ],
            tmp.path(),
        );
        assert!(!out.status.success());
        let err = text(&out.stderr);
        assert!(err.contains(path.to_str().unwrap()), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!dir.join("result.json").exists());
    }
    let out = gfsclik(
        &["train", "--optimizer", "nosuch", "--budget", "10"],
        tmp.path(),
    );
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains("nosuch") && err.contains("ga") && err.contains("cmaes"),
        "{err}"
    );
    // A broken file on the search path is a warning, not fatal, for the bundled optimizers.
    let sp = tmp.path().join("plugins");
    fs::create_dir(&sp).unwrap();
    fs::copy(&text_so, sp.join("libbroken.so")).unwrap();
    let out = gfsclik_env(
        &["optimizers"],
        tmp.path(),
        &[("GFSCLIK_PLUGIN_PATH", sp.to_str().unwrap())],
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("libbroken.so"));
}

#[test]
fn optimizers_lists_the_bundled_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let listing = ok(&["optimizers"], tmp.path());
    for name in ["ga", "cmaes", "random"] {
        assert!(listing.lines().any(|l| l.starts_with(name)), "{listing}");
    }
    let v: Value = serde_json::from_str(&ok(&["optimizers", "--json"], tmp.path())).unwrap();
    let list = v["optimizers"].as_array().unwrap();
    assert_eq!(list.len(), 3);
    let ga = list.iter().find(|o| o["name"] == "ga").unwrap();
    assert_eq!(ga["abi_version"], v["host_abi_version"]);
    assert_eq!(ga["default_config"]["population_size"], 20);
    assert_eq!(ga["default_config"]["tournament_size"], 4);
}

#[test]
fn evaluate_the_neutral_genome_equals_plain_clik() {
    let tmp = tempfile::tempdir().unwrap();
    let genome = tmp.path().join("neutral.json");
    fs::write(&genome, ok(&["genome"], tmp.path())).unwrap();
    let cfg = tmp.path().join("mc.toml");
    fs::write(&cfg, "[monte_carlo]\ncount = 6\n").unwrap();
    let v: Value = serde_json::from_str(&ok(
        &[
            "evaluate",
            "--genome",
            genome.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--scenario",
            "test",
            "--scenario",
            "mc",
            "--json",
            "--no-progress",
        ],
        tmp.path(),
    ))
    .unwrap();
    let s = &v["scenarios"][0];
    assert_eq!(s["scenario"], "test");
    assert_eq!(s["clik"]["effort"], s["gfs"]["effort"]);
    let mc = &v["monte_carlo"];
    assert_eq!(mc["count"], 6);
    // Identical controllers: never strictly better.
    assert_eq!(mc["effort_lower"], 0);
    assert_eq!(mc["rmse_better"], 0);
    assert_eq!(mc["runs"].as_array().unwrap().len(), 6);
    let table = ok(
        &[
            "evaluate",
            "--genome",
            genome.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--no-progress",
        ],
        tmp.path(),
    );
    assert!(table.contains("0/6"), "{table}");
}

#[test]
fn reproduce_end_to_end_with_a_tiny_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let ga = tmp.path().join("ga.json");
    fs::write(&ga, "{\"population_size\": 6, \"generations\": 2}").unwrap();
    let cfg = tmp.path().join("env.toml");
    fs::write(&cfg, "[monte_carlo]\ncount = 8\n").unwrap();
    let out_dir = tmp.path().join("repro");
    let out = gfsclik(
        &[
            "reproduce",
            "--seed",
            "3",
            "--optimizer-config",
            ga.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--no-progress",
        ],
        tmp.path(),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    for needle in [
        "NOT Table 2",
        "Training scenario",
        "Testing scenario",
        "73.01",
        "67.69",
        "127/200",
        "/8",
    ] {
        assert!(stdout.contains(needle), "missing {needle}:\n{stdout}");
    }
    let r = read_json(&out_dir.join("reproduce.json"));
    assert_eq!(r["table2"], false);
    assert_eq!(r["ga"]["evaluations"], 6 + 5);
    // The budget is what the GA spends (issue 17: it said one more), and the table says so.
    assert_eq!(r["ga"]["budget"], 6 + 5);
    assert!(
        stdout.contains("11 evaluations in 2 generations (every generation)"),
        "{stdout}"
    );
    assert_eq!(r["monte_carlo"]["count"], 8);
    assert_eq!(r["paper"]["monte_carlo"]["rmse_better"], 127);
    for f in [
        "train/result.json",
        "train/best_genome.json",
        "gfs_controller.json",
        "gfs_controller.fll",
        "fig2_membership.png",
        "fig2_rules_surfaces.png",
        "fig3_4_training.png",
        "fig5_6_testing.png",
        "fig7_monte_carlo.png",
        "convergence.png",
    ] {
        let p = out_dir.join(f);
        assert!(p.exists() && fs::metadata(&p).unwrap().len() > 0, "{f}");
    }
    for f in [
        "fig7_monte_carlo.png",
        "fig2_membership.png",
        "fig2_rules_surfaces.png",
    ] {
        assert!(
            fs::read(out_dir.join(f)).unwrap().starts_with(b"\x89PNG"),
            "{f}"
        );
    }
    assert!(r["files"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f.as_str().unwrap().ends_with("fig2_membership.png")));
    // The GFS numbers in the report are those of the exported genome.
    let sim: Value = serde_json::from_str(&ok(
        &[
            "simulate",
            "--scenario",
            "test",
            "--controller",
            "gfs",
            "--genome",
            out_dir.join("gfs_controller.json").to_str().unwrap(),
            "--json",
        ],
        tmp.path(),
    ))
    .unwrap();
    assert_eq!(sim["effort"], r["testing"]["gfs"]["effort"]);
}

#[cfg(unix)]
#[test]
fn ctrl_c_leaves_a_valid_partial_result() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let child = common::command(
        &[
            "train",
            "--optimizer",
            "random",
            "--budget",
            "100000000",
            "--out",
            dir.to_str().unwrap(),
            "--no-progress",
            "--json",
        ],
        tmp.path(),
    )
    .stdout(std::process::Stdio::piped())
    .stderr(std::process::Stdio::piped())
    .spawn()
    .unwrap();
    let partial = dir.join("log.jsonl.partial");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while fs::read_to_string(&partial)
        .map(|s| s.lines().count())
        .unwrap_or(0)
        < 3
    {
        assert!(
            std::time::Instant::now() < deadline,
            "no progress in the log"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{}", text(&out.stderr));
    let r = read_json(&dir.join("result.json"));
    assert_eq!(r["stop_reason"], "interrupted");
    let evaluations = r["evaluations"].as_u64().unwrap();
    assert!((60..100_000_000).contains(&evaluations));
    assert_eq!(
        deterministic_log(&dir).len() as u64,
        r["generations"].as_u64().unwrap()
    );
    assert!(dir.join("best_genome.json").exists());
    assert!(!partial.exists());
    let printed: Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    assert_eq!(printed["stop_reason"], "interrupted");
}

#[test]
fn ga_beats_random_search_at_equal_budget() {
    // Statistical: 6 seeded pairs at 400 evaluations each on the training scenario; the GA must
    // find the lower J in at least 5 of them, and have the lower median. (Observed in release:
    // GA lower in 5/5 of the first seeds, by 0.01 to 0.09.)
    let tmp = tempfile::tempdir().unwrap();
    let mut wins = 0;
    let mut ga = Vec::new();
    let mut random = Vec::new();
    for seed in 1..=6 {
        let seed = seed.to_string();
        let best = |optimizer: &str| {
            let dir = tmp.path().join(format!("{optimizer}-{seed}"));
            let out = train(&dir, optimizer, "400", &seed, "2");
            assert!(out.status.success(), "{}", text(&out.stderr));
            read_json(&dir.join("result.json"))["best_fitness"]
                .as_f64()
                .unwrap()
        };
        let (g, r) = (best("ga"), best("random"));
        if g < r {
            wins += 1;
        }
        ga.push(g);
        random.push(r);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        0.5 * (v[2] + v[3])
    };
    assert!(
        wins >= 5,
        "GA beat random search in only {wins}/6: GA {ga:?}, random {random:?}"
    );
    assert!(median(&mut ga) < median(&mut random));
}

#[test]
fn bad_arguments_of_the_new_commands_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["train", "--budget", "0", "--out", "o"], "--budget 0"),
        (
            &["train", "--threads", "0", "--budget", "5", "--out", "o"],
            "--threads 0",
        ),
        (
            &[
                "train",
                "--scenario",
                "mc:9999",
                "--budget",
                "5",
                "--out",
                "o",
            ],
            "mc:9999",
        ),
        (&["evaluate", "--genome", "missing.json"], "missing.json"),
        (
            &["evaluate", "--genome", "g.json", "--scenario", "nope"],
            "nope",
        ),
        (
            &["reproduce", "--optimizer-config", "ga.json", "--out", "r"],
            "tournament_size",
        ),
        (
            &["optimizers", "--plugin", "libmissing.so"],
            "libmissing.so",
        ),
    ];
    fs::write(tmp.path().join("g.json"), ok(&["genome"], tmp.path())).unwrap();
    fs::write(tmp.path().join("ga.json"), "{\"tournament_size\": 0}").unwrap();
    for (args, needle) in cases {
        let out = gfsclik(args, tmp.path());
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = text(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    for f in ["o/result.json", "r/reproduce.json", "r/train/result.json"] {
        assert!(!tmp.path().join(f).exists(), "{f} was written");
    }
}

/// Class "unbounded sizes" (issue 12): sizes that aborted, hung or panicked are refused up
/// front, naming the value and the range, and `train` leaves no `log.jsonl.partial` behind.
#[test]
fn unbounded_sizes_are_refused_and_nothing_is_left_behind() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    fs::write(p.join("big.json"), r#"{"population_size": 1000000000}"#).unwrap();
    fs::write(
        p.join("max.json"),
        r#"{"population_size": 9223372036854775807}"#,
    )
    .unwrap();
    fs::write(p.join("batch.json"), r#"{"batch_size": 100000000}"#).unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--optimizer", "ga", "--optimizer-config", "big.json"],
            "population_size = 1000000000",
        ),
        (
            &["--optimizer", "ga", "--optimizer-config", "max.json"],
            "population_size",
        ),
        (
            &["--optimizer", "random", "--optimizer-config", "batch.json"],
            "batch_size = 100000000",
        ),
        (&["--optimizer", "random", "--threads", "100000"], "1..=256"),
        (
            &["--optimizer", "random", "--budget", "1000000000"],
            "1..=100000000",
        ),
    ];
    for (extra, needle) in cases {
        let out_dir = p.join("run");
        let mut args = vec![
            "train",
            "--scenario",
            "train",
            "--seed",
            "1",
            "--no-progress",
        ];
        if !extra.contains(&"--budget") {
            args.extend(["--budget", "40"]);
        }
        args.extend(["--out", out_dir.to_str().unwrap()]);
        args.extend_from_slice(extra);
        let start = std::time::Instant::now();
        let out = gfsclik(&args, p);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
        assert!(
            start.elapsed().as_secs() < 30,
            "{args:?} took {:?}",
            start.elapsed()
        );
        assert!(
            !out_dir.join("log.jsonl.partial").exists(),
            "{args:?} left a partial log"
        );
    }
    let env_threads = gfsclik_env(
        &[
            "train",
            "--optimizer",
            "random",
            "--budget",
            "4",
            "--out",
            "r2",
            "--no-progress",
        ],
        p,
        &[("RAYON_NUM_THREADS", "100000")],
    );
    assert!(
        text(&env_threads.stderr).contains("RAYON_NUM_THREADS"),
        "{}",
        text(&env_threads.stderr)
    );
}
