//! Zero-shot transfer to another task: the genome solutions of one or more studies (their
//! `runs.jsonl`), trained on whatever task, scored without retraining on the held-out set of
//! `--target` (default `conveyor`) against plain CLIK — the paper's claim that a GFS adapts to
//! a conveyor belt "without any additional training or manual tuning" (§4), measured.
//!
//! Every run is scored by the one set comparison (`gfsclik_study::task::evaluate_genome`, the
//! same as `gfsclik evaluate --task`); runs are grouped by (optimizer, training task) and each
//! group reports the median over its runs of the set's mean J and median effort / RMSE ratios,
//! and the instances won and violated summed over its runs.
//!
//! ```sh
//! cargo run --release -p gfsclik-study --example zero_shot -- \
//!     --runs leaderboard/runs.jsonl --runs target/study-conveyor/runs.jsonl \
//!     --optimizers ga,cmaes --out target/zero_shot.json
//! ```

use gfsclik_env::config::Config;
use gfsclik_env::genome::Genome;
use gfsclik_env::task::{Split, TaskName, TaskSet};
use gfsclik_study::stats::median;
use gfsclik_study::task::{evaluate_genome, SetEvaluation};
use serde_json::{json, Value};
use std::collections::BTreeMap;

fn usage() -> ! {
    eprintln!(
        "usage: zero_shot --runs runs.jsonl [--runs ...] [--optimizers a,b] [--target TASK] [--out F.json]"
    );
    std::process::exit(2)
}

fn fail(msg: String) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(1)
}

/// A J: four decimals, or three significant digits in e-notation once a penalty is in it.
fn fmt_j(j: f64) -> String {
    if j.abs() >= 1e5 {
        format!("{j:.3e}")
    } else {
        format!("{j:.4}")
    }
}

fn main() {
    let mut runs: Vec<String> = Vec::new();
    let mut optimizers: Option<Vec<String>> = None;
    let mut target = TaskName::Conveyor;
    let mut out: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--runs" => runs.push(val()),
            "--optimizers" => optimizers = Some(val().split(',').map(str::to_string).collect()),
            "--target" => target = val().parse().unwrap_or_else(|e| fail(format!("{e}"))),
            "--out" => out = Some(val()),
            _ => usage(),
        }
    }
    if runs.is_empty() {
        usage()
    }
    // (optimizer, training task) → (seed, genome), in file order.
    let mut groups: BTreeMap<(String, String), Vec<(u64, Genome)>> = BTreeMap::new();
    for file in &runs {
        let text = std::fs::read_to_string(file)
            .unwrap_or_else(|e| fail(format!("cannot read {file}: {e}")));
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let v: Value = serde_json::from_str(line)
                .unwrap_or_else(|e| fail(format!("{file}:{}: not a JSON record: {e}", n + 1)));
            let opt = v["optimizer"].as_str().unwrap_or("?").to_string();
            if optimizers.as_ref().is_some_and(|o| !o.contains(&opt)) {
                continue;
            }
            let Some(raw) = v["solution"]["genome_raw"].as_array() else {
                continue; // a policy: evaluated by the runner that trained it, not here
            };
            let raw: Vec<f64> = raw.iter().filter_map(Value::as_f64).collect();
            let genome =
                Genome::from_raw(&raw).unwrap_or_else(|e| fail(format!("{file}:{}: {e}", n + 1)));
            let task = v["task"].as_str().unwrap_or("paper").to_string();
            let seed = v["seed"].as_u64().unwrap_or(0);
            groups.entry((opt, task)).or_default().push((seed, genome));
        }
    }
    let cfg = Config::default();
    let held = TaskSet::build(&cfg, target, Split::Heldout)
        .unwrap_or_else(|e| fail(format!("cannot build the {target} held-out set: {e}")));
    let n = held.len();
    let clik_j = held.instances.iter().map(|i| i.clik.fitness).sum::<f64>() / n as f64;
    println!("zero-shot to the {target} held-out set ({n} instances; plain CLIK mean J {clik_j:.4}, no violation)");
    println!(
        "{:<14} {:<15} {:>4} {:>10} {:>8} {:>8} {:>11} {:>11} {:>11} {:>9}",
        "optimizer",
        "trained on",
        "runs",
        "mean J",
        "effort×",
        "RMSE×",
        "effort <",
        "RMSE <",
        "violations",
        "runs viol"
    );
    let mut rows = Vec::new();
    for ((opt, task), members) in &groups {
        let evals: Vec<(u64, SetEvaluation)> = members
            .iter()
            .map(|(seed, g)| {
                let (_, e) = evaluate_genome(&held, g)
                    .unwrap_or_else(|e| fail(format!("{opt} on {task} seed {seed}: {e}")));
                (*seed, e)
            })
            .collect();
        let med = |f: fn(&SetEvaluation) -> f64| {
            median(&evals.iter().map(|(_, e)| f(e)).collect::<Vec<_>>()).unwrap_or(f64::NAN)
        };
        let sum = |f: fn(&SetEvaluation) -> usize| evals.iter().map(|(_, e)| f(e)).sum::<usize>();
        let total = n * evals.len();
        let row = json!({
            "optimizer": opt,
            "trained_on": task,
            "runs": evals.len(),
            "median_mean_fitness": med(|e| e.mean_fitness),
            "median_effort_ratio": med(|e| e.median_effort_ratio),
            "median_rmse_ratio": med(|e| e.median_rmse_ratio),
            "effort_lower": sum(|e| e.effort_lower),
            "rmse_better": sum(|e| e.rmse_better),
            "violations": sum(|e| e.violations),
            "runs_with_violations": evals.iter().filter(|(_, e)| e.violations > 0).count(),
            "instances": total,
            "per_run": evals.iter().map(|(s, e)| json!({"seed": s, "evaluation": e})).collect::<Vec<_>>(),
        });
        println!(
            "{:<14} {:<15} {:>4} {:>10} {:>8.3} {:>8.3} {:>11} {:>11} {:>11} {:>9}",
            opt,
            task,
            evals.len(),
            fmt_j(row["median_mean_fitness"].as_f64().unwrap_or(f64::NAN)),
            row["median_effort_ratio"].as_f64().unwrap_or(f64::NAN),
            row["median_rmse_ratio"].as_f64().unwrap_or(f64::NAN),
            format!("{}/{total}", row["effort_lower"]),
            format!("{}/{total}", row["rmse_better"]),
            format!("{}/{total}", row["violations"]),
            format!("{}/{}", row["runs_with_violations"], evals.len()),
        );
        rows.push(row);
    }
    if let Some(out) = out {
        let doc = json!({
            "target": target,
            "heldout_count": n,
            "clik_mean_fitness": clik_j,
            "runs": runs,
            "groups": rows,
        });
        let text = serde_json::to_string_pretty(&doc).unwrap_or_else(|e| fail(format!("{e}")));
        let tmp = format!("{out}.tmp");
        std::fs::write(&tmp, text + "\n")
            .and_then(|()| std::fs::rename(&tmp, &out))
            .unwrap_or_else(|e| fail(format!("cannot write {out}: {e}")));
        println!("wrote {out}");
    }
}
