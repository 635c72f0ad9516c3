//! Everything a study would refuse once a run starts is refused by `Study::load` (and so by
//! `gfsclik bench --check` and `python -m gfsclik.bench`), naming the key as written:
//! `decision_interval_ms`, SB3 seeds, a budget below one evaluation of a training set, conveyor
//! settings no motion satisfies, and sets whose references would not fit in memory.

#![allow(clippy::unwrap_used)]

use gfsclik_env::config::Config;
use gfsclik_env::task::{Split, TaskName, TaskSet};
use gfsclik_study::Study;
use std::path::Path;
use std::time::{Duration, Instant};

const SB3: &str = "[[optimizers]]\nid = \"ppo\"\nkind = \"sb3\"\nalgorithm = \"PPO\"\nenv = \"GfsClikSchedule-v0\"\n";
const GA: &str = "[[optimizers]]\nid = \"ga\"\n";

fn load(text: &str) -> Result<Study, String> {
    Study::from_toml(Path::new("dir/s.toml"), text).map_err(|e| e.chain())
}

fn refused(text: &str) -> String {
    let e = load(text).unwrap_err();
    assert!(!e.contains(" { "), "a Debug dump in the message: {e}");
    e
}

fn sb3_study(interval: &str, extra: &str) -> String {
    format!("seeds = 1\nbudget = 10\nmonte_carlo = 0\n{extra}\n{SB3}decision_interval_ms = {interval}\n")
}

#[test]
fn decision_interval_ms_is_finite_bounded_and_a_multiple_of_dt_at_load() {
    // (as written in TOML, as the message shows the value, what it says is expected)
    for (interval, shown, needle) in [
        ("1e300", "1e+300", "at most 100000000"),
        ("1e9", "1000000000.0", "at most 100000000"),
        ("-50", "-50", "a positive number of milliseconds"),
        (
            "1.5",
            "1.5",
            "a positive multiple of the control step `simulation.dt_s` = 1 ms",
        ),
        ("0.25", "0.25", "a positive multiple"),
        (
            "2000000",
            "2000000",
            "at most 1000000 control steps of 1 ms",
        ),
    ] {
        let e = refused(&sb3_study(interval, ""));
        assert!(
            e.contains(&format!("`decision_interval_ms` = {shown}")) && e.contains(needle),
            "{interval}: {e}"
        );
    }
    let e = refused(&sb3_study("3", "[config.simulation]\ndt_s = 0.002"));
    assert!(
        e.contains("`decision_interval_ms` = 3") && e.contains("= 2 ms"),
        "{e}"
    );
    load(&sb3_study("50", "")).unwrap();
    load(&sb3_study("4", "[config.simulation]\ndt_s = 0.002")).unwrap();
}

#[test]
fn sb3_seeds_above_2_to_the_32_are_refused_at_load() {
    let big = "seeds = [1, 4294967296]\nbudget = 10\nmonte_carlo = 0\n";
    let e = refused(&format!("{big}{SB3}decision_interval_ms = 50\n"));
    assert!(
        e.contains("`seeds` holds 4294967296") && e.contains("4294967295") && e.contains("`ppo`"),
        "{e}"
    );
    // A plugin's seeds are 64-bit.
    load(&format!("{big}{GA}")).unwrap();
    load(&format!(
        "seeds = [4294967295]\nbudget = 10\nmonte_carlo = 0\n{SB3}decision_interval_ms = 50\n"
    ))
    .unwrap();
}

#[test]
fn a_budget_below_one_evaluation_of_a_training_set_is_refused_at_load() {
    let study = |budget: u64, tasks: &str| {
        format!("seeds = 1\nbudget = {budget}\nmonte_carlo = 0\ntasks = {tasks}\n{GA}")
    };
    // The later task's training set is the larger: refused before the first task runs.
    let e = refused(&format!(
        "{}[config.tasks.payload]\ntrain_count = 40\n",
        study(20, "[\"paper\", \"paths\", \"payload\"]")
    ));
    assert!(
        e.contains("`budget` = 20")
            && e.contains("at least 40 closed-loop episodes")
            && e.contains("`tasks.payload.train_count` = 40"),
        "{e}"
    );
    load(&study(16, "[\"paper\", \"paths\"]")).unwrap();
    // A python ask/tell entry evaluates genomes on the set too.
    let e = refused(
        "seeds = 1\nbudget = 15\nmonte_carlo = 0\ntasks = [\"paths\"]\n[[optimizers]]\nid = \"p\"\nkind = \"python\"\nfactory = \"m:f\"\n",
    );
    assert!(
        e.contains("`budget` = 15") && e.contains("optimizer `p`"),
        "{e}"
    );
}

fn conveyor_study(settings: &str) -> String {
    format!(
        "seeds = 1\nbudget = 10\nmonte_carlo = 0\ntasks = [\"conveyor\"]\n{GA}\n[config.tasks.conveyor]\ntrain_count = 2\nheldout_count = 2\n{settings}\n"
    )
}

#[test]
fn conveyor_settings_that_would_fail_when_the_set_is_built_are_refused_at_load() {
    let e = refused(&conveyor_study("meet_radius_m = [0.0, 0.0]"));
    assert!(
        e.contains("`tasks.conveyor.meet_radius_m` = [0, 0]")
            && e.contains("`monte_carlo.path_radius_m` = [0.15, 0.85]"),
        "{e}"
    );
    for (settings, needle) in [
        ("speed_mps = [2.0, 2.0]", "speed_mps = [2, 2]"),
        ("duration_s = [1000.0, 1000.0]", "duration_s = [1000, 1000]"),
    ] {
        let e = refused(&conveyor_study(settings));
        assert!(
            e.contains("`tasks.conveyor`")
                && e.contains(needle)
                && e.contains("100 draws, `tasks.max_attempts`"),
            "{settings}: {e}"
        );
    }
    // As the zero-shot task too.
    let e = refused(&format!(
        "seeds = 1\nbudget = 10\nmonte_carlo = 0\ntasks = [\"paper\"]\nzero_shot = \"conveyor\"\n{GA}\n[config.tasks.conveyor]\nspeed_mps = [2.0, 2.0]\n"
    ));
    assert!(e.contains("speed_mps = [2, 2]"), "{e}");
    load(&conveyor_study("speed_mps = [0.1, 0.3]")).unwrap();
}

#[test]
fn a_task_set_too_large_for_memory_is_refused_with_the_estimate() {
    let text = "seeds = 1\nbudget = 400\nmonte_carlo = 0\ntasks = [\"paths\"]\n[[optimizers]]\nid = \"ga\"\n[config.simulation]\ndt_s = 1e-5\n[config.monte_carlo]\nduration_s = [4.0, 100.0]\n";
    let e = refused(text);
    assert!(
        e.contains("`simulation.dt_s` = 1e-5 with episodes of up to 100 s")
            && e.contains("the 16 instances of the paths/train set would take about 7.2 GiB")
            && e.contains("within 4 GiB"),
        "{e}"
    );
    // The core refuses the set before allocating it, whoever builds it.
    let mut cfg = Config::default();
    cfg.simulation.dt_s = 1e-5;
    cfg.monte_carlo.duration_s = [4.0, 100.0];
    let start = Instant::now();
    let e = TaskSet::build(&cfg, TaskName::Paths, Split::Heldout)
        .unwrap_err()
        .to_string();
    assert!(e.contains("GiB of references"), "{e}");
    assert!(start.elapsed() < Duration::from_secs(5));
    // The defaults and the committed board's sets are far below the bound.
    let sets = gfsclik_env::task::estimated_set_bytes(
        &Config::default(),
        &gfsclik_env::task::ids(&Config::default(), TaskName::Paths, Split::Heldout),
    );
    assert!(sets < 1e8, "{sets}");
}
