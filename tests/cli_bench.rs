//! End-to-end tests of `gfsclik bench`: study files, resumable records, the leaderboard, the
//! determinism and staleness checks, and the errors, run as a user would.

#![allow(clippy::unwrap_used)]

mod common;

use common::{command, fails, gfsclik, ok, read_json, records, study_dir, write_study};
use serde_json::Value;
use std::fs;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

const STUDY: &str = r#"
name = "tiny"
out = "results"
seeds = 2
budget = 30
monte_carlo = 4

[[optimizers]]
id = "ga"
kind = "plugin"
plugin = "ga"
config = { population_size = 10 }

[[optimizers]]
id = "random"
kind = "plugin"

[[optimizers]]
id = "pycma"
kind = "python"
factory = "gfsclik.bench.optimizers:PyCma"
"#;

#[test]
fn runs_plugins_writes_the_board_and_resumes() {
    let dir = study_dir(STUDY);
    let out = ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    assert!(
        out.contains("plain CLIK") && out.contains("4 run(s) done now"),
        "{out}"
    );
    assert!(out.contains("2 run(s) of sb3/python entries left"), "{out}");
    let res = dir.path().join("results");
    let recs = records(&res);
    assert_eq!(recs.len(), 4);
    for r in &recs {
        assert_eq!(r["schema"], "gfsclik.study.run/3");
        // Every held-out instance's result is kept.
        let inst = &r["evaluation"]["instances"]["heldout"];
        assert_eq!(inst["effort"].as_array().unwrap().len(), 5);
        assert_eq!(inst["limits"].as_str().unwrap().len(), 5);
        assert_eq!(r["task"], "paper");
        // The paper task holds out `test` and the 4 Monte Carlo trajectories.
        assert_eq!(r["evaluation"]["heldout"]["count"], 5);
        assert_eq!(r["budget"], 30);
        assert!(r["episodes"].as_u64().unwrap() <= 30);
        assert_eq!(r["solution"]["genome_raw"].as_array().unwrap().len(), 62);
        assert_eq!(r["evaluation"]["monte_carlo"]["count"], 4);
        assert_eq!(r["env_version"], "1");
        // The re-evaluated training J is the curve's best.
        let best = r["curve"].as_array().unwrap().last().unwrap()[1]
            .as_f64()
            .unwrap();
        assert_eq!(
            r["evaluation"]["train"]["fitness"]
                .as_f64()
                .unwrap()
                .to_bits(),
            best.to_bits()
        );
    }
    let board = read_json(&res.join("leaderboard.json"));
    assert_eq!(board["rows"].as_array().unwrap().len(), 3);
    assert_eq!(board["rows"][0]["runs"], 2);
    assert_eq!(board["rows"][2]["missing_seeds"], serde_json::json!([1, 2]));
    assert!(board["rows"][1]["rank_sum"]["p_value"].as_f64().is_some());
    assert!(board["reported"]["source"]
        .as_str()
        .unwrap()
        .contains("not measured"));
    let md = fs::read_to_string(res.join("LEADERBOARD.md")).unwrap();
    for needle in [
        "config hash",
        "env version",
        "plain CLIK",
        "reported, not measured",
        "Incomplete",
    ] {
        assert!(
            md.contains(needle),
            "LEADERBOARD.md lacks {needle:?}:\n{md}"
        );
    }
    assert!(fs::read_to_string(res.join("convergence-paper.svg"))
        .unwrap()
        .starts_with("<svg"));
    // One controller sheet per entry with genomes (pycma has no runs yet), linked.
    for id in ["ga", "random"] {
        let sheet = res.join("controllers").join(format!("{id}.png"));
        assert!(fs::read(&sheet).unwrap().starts_with(b"\x89PNG"), "{id}");
        assert!(
            md.contains(&format!("[controller sheet](controllers/{id}.png)")),
            "{md}"
        );
    }
    assert!(!res.join("controllers").join("pycma.png").exists());

    // Resuming redoes nothing and keeps the records byte for byte.
    let before = fs::read(res.join("runs.jsonl")).unwrap();
    let again = gfsclik(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    assert!(again.status.success());
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("resuming: 4 of 6 runs already recorded")
    );
    assert_eq!(fs::read(res.join("runs.jsonl")).unwrap(), before);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let dir = study_dir(STUDY);
    ok(
        &[
            "bench",
            "--config",
            "study.toml",
            "--out",
            "one",
            "--threads",
            "1",
            "--no-progress",
        ],
        dir.path(),
    );
    let out = ok(
        &[
            "bench",
            "--config",
            "study.toml",
            "--out",
            "three",
            "--threads",
            "3",
            "--no-progress",
            "--compare",
            "one",
        ],
        dir.path(),
    );
    assert!(out.contains("identical: 4 records"), "{out}");
    // A changed record is caught.
    let path = dir.path().join("one").join("runs.jsonl");
    let text = fs::read_to_string(&path).unwrap();
    let mut first: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    first["evaluation"]["test"]["rmse"] = serde_json::json!(0.5);
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[0] = first.to_string();
    fs::write(&path, lines.join("\n") + "\n").unwrap();
    let err = fails(
        &[
            "bench",
            "--config",
            "study.toml",
            "--out",
            "three",
            "--report-only",
            "--no-progress",
            "--compare",
            "one",
        ],
        dir.path(),
    );
    assert!(
        err.contains("differs") && err.contains("evaluation"),
        "{err}"
    );
}

#[test]
fn check_detects_a_stale_board() {
    let dir = study_dir(&STUDY.replace(
        "[[optimizers]]\nid = \"pycma\"\nkind = \"python\"\nfactory = \"gfsclik.bench.optimizers:PyCma\"\n",
        "",
    ));
    let err = fails(&["bench", "--config", "study.toml", "--check"], dir.path());
    assert!(err.contains("leaderboard.json"), "{err}");
    ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    let out = ok(&["bench", "--config", "study.toml", "--check"], dir.path());
    assert!(out.contains("is current"), "{out}");
    // The description does not change results; the budget does.
    let path = dir.path().join("study.toml");
    let text = fs::read_to_string(&path).unwrap();
    fs::write(&path, format!("description = \"same runs\"\n{text}")).unwrap();
    ok(&["bench", "--config", "study.toml", "--check"], dir.path());
    fs::write(&path, text.replace("budget = 30", "budget = 31")).unwrap();
    let err = fails(&["bench", "--config", "study.toml", "--check"], dir.path());
    assert!(
        err.contains("config hash") && err.contains("regenerate"),
        "{err}"
    );
}

#[test]
fn a_corrupt_record_file_is_reported_and_left_alone() {
    let dir = study_dir(STUDY);
    let res = dir.path().join("results");
    fs::create_dir_all(&res).unwrap();
    fs::write(
        res.join("runs.jsonl"),
        "{\"schema\": \"gfsclik.study.run/1\"}\n",
    )
    .unwrap();
    let err = fails(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    assert!(err.contains("runs.jsonl` line 1"), "{err}");
    assert_eq!(
        fs::read_to_string(res.join("runs.jsonl")).unwrap(),
        "{\"schema\": \"gfsclik.study.run/1\"}\n"
    );
}

#[test]
fn bad_study_files_name_the_bad_value() {
    let cases: &[(&str, &str, &[&str])] = &[
        ("budget = 30", "budget = 0", &["budget", "1..="]),
        ("seeds = 2", "seeds = [3, 3]", &["seed 3 twice"]),
        ("seeds = 2", "sedes = 2", &["unknown key `sedes`"]),
        (
            "kind = \"python\"",
            "kind = \"julia\"",
            &["julia", "plugin"],
        ),
        ("plugin = \"ga\"", "plugin = \"gaa\"", &["gaa"]),
        (
            "population_size = 10",
            "population_size = -3",
            &["population_size"],
        ),
        ("id = \"random\"", "id = \"ga\"", &["`ga`", "unique"]),
        (
            "monte_carlo = 4",
            "monte_carlo = 4\nreference = \"nope\"",
            &["nope", "ga, random"],
        ),
        (
            "monte_carlo = 4",
            "monte_carlo = 4\nscenarios = [\"mc:999\"]",
            &["mc:999"],
        ),
        (
            "factory = \"gfsclik.bench.optimizers:PyCma\"",
            "factory = \"no_colon\"",
            &["module:attribute"],
        ),
    ];
    for (from, to, needles) in cases {
        let text = STUDY.replacen(from, to, 1);
        assert_ne!(text, STUDY, "{from}");
        let dir = study_dir(&text);
        let err = fails(&["bench", "--config", "study.toml"], dir.path());
        for n in *needles {
            assert!(err.contains(n), "{to}: {err} lacks {n}");
        }
        assert!(!dir.path().join("results").exists(), "{to}: wrote output");
    }
    let sb3 = "\n[[optimizers]]\nid = \"ppo\"\nkind = \"sb3\"\nalgorithm = \"PPO\"\nenv = \"GfsClikSchedule-v0\"\n";
    let dir = study_dir(&format!("{STUDY}{sb3}"));
    let err = fails(&["bench", "--config", "study.toml"], dir.path());
    assert!(err.contains("decision_interval_ms"), "{err}");
    let dir = study_dir(&format!("{STUDY}{}", sb3.replace("PPO", "DQN")));
    let err = fails(&["bench", "--config", "study.toml"], dir.path());
    assert!(
        err.contains("DQN") && err.contains("PPO, A2C, SAC, TD3, DDPG"),
        "{err}"
    );
    let err = fails(&["bench", "--config", "missing.toml"], dir.path());
    assert!(err.contains("missing.toml"), "{err}");
    let dir = study_dir(STUDY);
    let err = fails(
        &["bench", "--config", "study.toml", "--only", "zzz"],
        dir.path(),
    );
    assert!(err.contains("--only zzz"), "{err}");
}

#[test]
fn a_killed_study_keeps_whole_records_and_resumes() {
    let dir = study_dir(
        &STUDY
            .replace("seeds = 2", "seeds = 6")
            .replace("budget = 30", "budget = 200")
            .replace("monte_carlo = 4", "monte_carlo = 0"),
    );
    let mut child = command(
        &[
            "bench",
            "--config",
            "study.toml",
            "--no-progress",
            "--only",
            "random",
        ],
        dir.path(),
    )
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    let path = dir.path().join("results").join("runs.jsonl");
    let start = Instant::now();
    loop {
        let n = fs::read_to_string(&path).map_or(0, |t| t.lines().count());
        if n >= 1 || start.elapsed() > Duration::from_secs(120) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let recs = records(&dir.path().join("results"));
    assert!(!recs.is_empty() && recs.len() < 6, "{} records", recs.len());
    let out = gfsclik(
        &[
            "bench",
            "--config",
            "study.toml",
            "--no-progress",
            "--only",
            "random",
        ],
        dir.path(),
    );
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("resuming: {} of", recs.len())),
        "{err}"
    );
    assert_eq!(records(&dir.path().join("results")).len(), 6);
    // No temporary files are left behind by the atomic rewrites that finished.
    let stray: Vec<_> = fs::read_dir(dir.path().join("results"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(".runs.jsonl"))
        .collect();
    assert!(stray.len() <= 1, "{stray:?}");
}

/// Records without their wall-clock figures (the only part that differs between identical
/// runs), by run key.
fn records_by_key(dir: &Path) -> std::collections::BTreeMap<String, Value> {
    records(dir)
        .into_iter()
        .map(|mut r| {
            r.as_object_mut().unwrap().remove("timing");
            (r["run_key"].as_str().unwrap().to_string(), r)
        })
        .collect()
}

#[test]
fn killed_ten_times_at_seeded_random_points_a_study_resumes_to_the_uninterrupted_records() {
    let study = STUDY
        .replace("budget = 30", "budget = 60")
        .replace("monte_carlo = 4", "monte_carlo = 0");
    let args = [
        "bench",
        "--config",
        "study.toml",
        "--no-progress",
        "--only",
        "ga",
        "--only",
        "random",
    ];
    // The uninterrupted run, and when its last record appeared (the board is drawn after).
    let whole = study_dir(&study);
    let quiet = |dir: &Path| {
        command(&args, dir)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let mut child = quiet(whole.path());
    let lines = |dir: &Path| {
        fs::read_to_string(dir.join("results").join("runs.jsonl")).map_or(0, |t| t.lines().count())
    };
    let start = Instant::now();
    while lines(whole.path()) < 4 && start.elapsed() < Duration::from_secs(300) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let runs_time = start.elapsed();
    assert!(child.wait().unwrap().success());
    let expected = records_by_key(&whole.path().join("results"));
    assert_eq!(expected.len(), 4);

    // Ten SIGKILLs at points drawn from a fixed seed (splitmix64) over the time the runs took
    // (start-up, a run, a record's rewrite, the board's files), each on the folder the previous
    // one left; then a resume to the end.
    let dir = study_dir(&study);
    let mut state: u64 = 7;
    let mut kept = Vec::new();
    for _ in 0..10 {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        let u = (z ^ (z >> 31)) as f64 / u64::MAX as f64;
        let mut child = quiet(dir.path());
        std::thread::sleep(runs_time.mul_f64(u));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let path = dir.path().join("results").join("runs.jsonl");
        if path.exists() {
            // Every line whole and every record one of the uninterrupted run's.
            let now = records_by_key(&dir.path().join("results"));
            for (key, r) in &now {
                assert_eq!(Some(r), expected.get(key), "run {key} after a kill");
            }
            kept.push(now.len());
        }
    }
    let out = gfsclik(&args, dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        records_by_key(&dir.path().join("results")),
        expected,
        "records after the kills ({kept:?} kept) and a resume"
    );
    eprintln!("uninterrupted runs {runs_time:?}; records kept after each kill: {kept:?}");
}

#[test]
fn help_explains_the_study_file() {
    let out = ok(&["bench", "--help"], Path::new("."));
    for needle in [
        "[[optimizers]]",
        "budget",
        "closed-loop episodes",
        "runs.jsonl",
        "python -m gfsclik.bench",
        "decision_interval_ms",
        "resumes",
    ] {
        assert!(out.contains(needle), "--help lacks {needle:?}");
    }
    // The schema shown is the study crate's one example (whose keys a study-crate test checks
    // against the parser), and docs/STUDIES.md shows the same text.
    for line in gfsclik_study::spec::STUDY_FILE_EXAMPLE.lines() {
        assert!(out.contains(&format!("  {line}")), "--help lacks {line:?}");
    }
    let docs =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/STUDIES.md")).unwrap();
    assert!(
        docs.contains(&format!(
            "```toml\n{}```",
            gfsclik_study::spec::STUDY_FILE_EXAMPLE
        )),
        "docs/STUDIES.md must show study/src/study_file.toml verbatim in a ```toml block"
    );
}

#[test]
fn the_help_example_config_is_accepted_by_the_ga() {
    let help = ok(&["bench", "--help"], Path::new("."));
    let line = help
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("config = {"))
        .expect("--help shows an entry's `config`");
    let config = line.split('#').next().unwrap_or(line).trim();
    let dir = study_dir(&format!(
        "seeds = 1\nbudget = 1\nmonte_carlo = 0\nout = \"results\"\n\n[[optimizers]]\nid = \"ga\"\n{config}\n"
    ));
    let out = ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    assert!(out.contains("1 run(s) done now"), "{config}: {out}");
}

#[test]
fn a_task_run_trains_on_its_training_set_and_is_scored_on_its_held_out_set() {
    let dir = study_dir(
        r#"
out = "results"
seeds = 1
budget = 21
monte_carlo = 2
tasks = ["paper", "payload", "conveyor"]

[config.tasks.payload]
train_count = 2
heldout_count = 3

[config.tasks.conveyor]
train_count = 2
heldout_count = 3

[[optimizers]]
id = "random"
kind = "plugin"
config = { batch_size = 4 }
"#,
    );
    ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    let res = dir.path().join("results");
    let recs = records(&res);
    assert_eq!(recs.len(), 3);
    let (paper, payload, conveyor) = (&recs[0], &recs[1], &recs[2]);
    // The testing path is the first held-out instance of `paper`, the last of `payload`, and
    // not in the conveyor's held-out set: no `test` there, and "–" on its board.
    assert!(paper["evaluation"]["test"]["fitness"].is_number());
    assert!(payload["evaluation"]["test"]["fitness"].is_number());
    assert!(conveyor["evaluation"].get("test").is_none(), "{conveyor}");
    assert_eq!(conveyor["evaluation"]["heldout"]["count"], 3);
    assert_eq!(paper["task"], "paper");
    assert_eq!(paper["scenario"], "train");
    assert_eq!(payload["task"], "payload");
    assert_eq!(payload["scenario"], "payload/train");
    // Budgets are in episodes: 10 evaluations of 2 episodes fit in 21.
    assert_eq!(payload["episodes"], 20);
    assert_eq!(paper["episodes"], 21);
    let held = &payload["evaluation"]["heldout"];
    assert_eq!(held["count"], 4);
    assert_eq!(held["task"], "payload");
    // Plain CLIK's violations are counted (the sets are not filtered on them).
    assert!(held["clik_violations"].as_u64().unwrap() <= 4);
    assert!(payload["evaluation"].get("train").is_none());
    assert!(payload["evaluation"]["monte_carlo"].is_null());
    assert_ne!(paper["task_hash"], payload["task_hash"]);
    // The training set's J is the curve's best (the best genome, re-evaluated).
    let best = payload["curve"].as_array().unwrap().last().unwrap()[1].clone();
    assert_eq!(payload["evaluation"]["train_set"]["mean_fitness"], best);
    let board = read_json(&res.join("leaderboard.json"));
    let tasks: Vec<_> = board["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["task"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(tasks, ["paper", "payload", "conveyor"]);
    assert_eq!(board["plain_clik"][1]["heldout_count"], 4);
    assert!(board["plain_clik"][1]["test"].is_object());
    assert!(board["plain_clik"][2].get("test").is_none());
    assert!(board["rows"][2]["test_j"].is_null());
    let md = fs::read_to_string(res.join("LEADERBOARD.md")).unwrap();
    let conveyor_md = &md[md.find("## Task `conveyor`").unwrap()..];
    let clik_row = conveyor_md
        .lines()
        .find(|l| l.starts_with("| – | plain CLIK"))
        .unwrap();
    assert!(clik_row.contains("| 0/3 | – | – | – |"), "{clik_row}");
    assert!(
        md.contains("## Task `payload`: trained on `payload/train`"),
        "{md}"
    );
    for f in ["convergence-paper.svg", "convergence-payload.png"] {
        assert!(res.join(f).exists(), "{f} missing");
    }
}

/// The zero-shot evaluation (issue 14): with `zero_shot = "conveyor"` every genome of the
/// other tasks is also scored, untrained, on the conveyor's held-out set; the run keys do not
/// change, so a study that gains the key completes its records in place, to exactly what a
/// fresh run records; the board gains the column and its section.
#[test]
fn zero_shot_scores_other_tasks_genomes_and_completes_older_records() {
    const BASE: &str = r#"
out = "results"
seeds = 1
budget = 12
monte_carlo = 2
tasks = ["paper", "payload", "conveyor"]

[config.tasks.payload]
train_count = 2
heldout_count = 2

[config.tasks.conveyor]
train_count = 2
heldout_count = 3

[[optimizers]]
id = "random"
kind = "plugin"
config = { batch_size = 4 }
"#;
    let with = BASE.replacen("tasks =", "zero_shot = \"conveyor\"\ntasks =", 1);
    let fresh = study_dir(&with);
    ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        fresh.path(),
    );
    let fresh_recs = records(&fresh.path().join("results"));
    assert_eq!(fresh_recs.len(), 3);
    for r in &fresh_recs[..2] {
        let z = &r["evaluation"]["zero_shot"];
        assert_eq!(z["task"], "conveyor", "{r}");
        assert_eq!(z["split"], "heldout");
        assert_eq!(z["count"], 3);
        assert!(z["mean_fitness"].is_number());
    }
    // Not on the zero-shot task itself.
    assert!(fresh_recs[2]["evaluation"].get("zero_shot").is_none());

    // The same study made without the key, then given it: records completed in place.
    let old = study_dir(BASE);
    ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        old.path(),
    );
    let before = records(&old.path().join("results"));
    assert!(before
        .iter()
        .all(|r| r["evaluation"].get("zero_shot").is_none()));
    write_study(old.path(), &with);
    let out = gfsclik(
        &["bench", "--config", "study.toml", "--no-progress"],
        old.path(),
    );
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("completed 2 record(s) with their zero-shot evaluation on `conveyor`"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 run(s) done now"));
    let after = records(&old.path().join("results"));
    let strip = |mut r: Value| {
        r.as_object_mut().unwrap().remove("timing");
        r
    };
    for (a, f) in after.iter().zip(&fresh_recs) {
        assert_eq!(a["run_key"], f["run_key"], "the run keys do not change");
        assert_eq!(strip(a.clone()), strip(f.clone()));
    }
    // A second run finds nothing to complete.
    let again = gfsclik(
        &["bench", "--config", "study.toml", "--no-progress"],
        old.path(),
    );
    assert!(!String::from_utf8_lossy(&again.stderr).contains("completed"));

    let res = old.path().join("results");
    let board = read_json(&res.join("leaderboard.json"));
    assert_eq!(board["zero_shot"]["task"], "conveyor");
    assert_eq!(board["zero_shot"]["heldout_count"], 3);
    assert_eq!(
        board["rows"][1]["zero_shot_j"]["median"],
        after[1]["evaluation"]["zero_shot"]["mean_fitness"]
    );
    assert!(board["rows"][2].get("zero_shot_j").is_none());
    let md = fs::read_to_string(res.join("LEADERBOARD.md")).unwrap();
    let payload_md =
        &md[md.find("## Task `payload`").unwrap()..md.find("## Task `conveyor`").unwrap()];
    assert!(
        payload_md.contains("zero-shot J on `conveyor` |"),
        "{payload_md}"
    );
    let conveyor_md = &md[md.find("## Task `conveyor`").unwrap()..md.find("## Zero-shot").unwrap()];
    assert!(!conveyor_md.contains("zero-shot J"), "{conveyor_md}");
    let section = &md[md.find("## Zero-shot to `conveyor`").unwrap()..];
    assert!(
        section.contains("| `payload` | **random** | 1 |"),
        "{section}"
    );
    assert!(
        section.contains("| `paper` (`train`) | **random** | 1 |"),
        "{section}"
    );
    ok(&["bench", "--config", "study.toml", "--check"], old.path());

    // A bad value is named.
    let bad = study_dir(&BASE.replacen("tasks =", "zero_shot = \"paper\"\ntasks =", 1));
    let err = fails(&["bench", "--config", "study.toml"], bad.path());
    assert!(err.contains("zero_shot") && err.contains("paper"), "{err}");
    let bad = study_dir(&BASE.replacen("tasks =", "zero_shot = \"belt\"\ntasks =", 1));
    let err = fails(&["bench", "--config", "study.toml"], bad.path());
    assert!(err.contains("zero_shot") && err.contains("belt"), "{err}");
}

/// Class "single writer" (issue 12): while another writer holds a study directory's lock, a
/// second `gfsclik bench` on it is refused and writes nothing; once the holder is gone (even
/// killed: the kernel drops the lock) the next one runs.
#[test]
fn single_writer_per_study_directory() {
    let dir = study_dir(
        "name = \"lock\"\nout = \"results\"\nseeds = 1\nbudget = 8\nmonte_carlo = 1\n\
         [[optimizers]]\nid = \"random\"\nconfig = { batch_size = 4 }\n",
    );
    let out = dir.path().join("results");
    fs::create_dir_all(&out).unwrap();
    let held = gfsclik_study::lock::StudyLock::acquire(&out).unwrap();
    let err = fails(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    assert!(
        err.contains("another writer") && err.contains("results"),
        "{err}"
    );
    assert!(!out.join("runs.jsonl").exists());
    drop(held);
    ok(
        &["bench", "--config", "study.toml", "--no-progress"],
        dir.path(),
    );
    assert_eq!(records(&out).len(), 1);
    // `--compare` with a directory that holds no records says so, not "0 records".
    let err = fails(
        &[
            "bench",
            "--config",
            "study.toml",
            "--no-progress",
            "--compare",
            "/nonexistent",
        ],
        dir.path(),
    );
    assert!(
        err.contains("/nonexistent") && err.contains("no `runs.jsonl`"),
        "{err}"
    );
}

#[test]
fn a_logged_study_prints_a_line_per_finished_run_with_an_eta() {
    // stderr is a pipe, as when a board's output goes to a log: no bars, but each finished run
    // says how far the study is and how long the rest will take.
    let dir = study_dir(
        "seeds = 2\nbudget = 10\nmonte_carlo = 0\nout = \"results\"\n\n[[optimizers]]\nid = \"random\"\n",
    );
    let out = gfsclik(&["bench", "--config", "study.toml"], dir.path());
    assert!(out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    let lines: Vec<_> = err
        .lines()
        .filter(|l| l.contains("] done: random on "))
        .collect();
    assert_eq!(lines.len(), 2, "{err}");
    assert!(
        lines[0].starts_with("[1/2] done: random on train seed 1 (run "),
        "{err}"
    );
    assert!(
        lines[0].contains("ETA ") && lines[1].ends_with("ETA 0 ms)"),
        "{err}"
    );
    let quiet = gfsclik(
        &[
            "bench",
            "--config",
            "study.toml",
            "--out",
            "again",
            "--no-progress",
        ],
        dir.path(),
    );
    assert!(!String::from_utf8(quiet.stderr).unwrap().contains("done:"));
}
