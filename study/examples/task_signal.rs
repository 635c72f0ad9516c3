//! Signal of the benchmark tasks: how well a genome's training-set J ranks genomes like its
//! held-out J (Spearman's ρ over the same genomes), for every task. A task whose training J
//! does not predict held-out J measures overfitting, not optimization.
//!
//! Genomes: `--random N` uniform in the normalized space (seeded), the 25 constant-gain
//! schedules (every FIS1 rule → label a, every FIS2 rule → label b, neutral vertices), and the
//! solutions in `--runs FILE` (a study's `runs.jsonl`, e.g. the committed board's), if given.
//!
//! ```sh
//! cargo run --release -p gfsclik-study --example task_signal -- --random 75 \
//!     --runs leaderboard/runs.jsonl --out target/task_signal.json
//! ```

use gfsclik_env::config::Config;
use gfsclik_env::genome::{decode_normalized, Genome, GENOME_LEN};
use gfsclik_env::task::{Split, TaskName, TaskSet};
use gfsclik_study::stats::spearman;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use std::time::Instant;

fn usage() -> ! {
    eprintln!("usage: task_signal [--random N] [--seed S] [--runs runs.jsonl]... [--tasks a,b] [--out F.json]");
    std::process::exit(2)
}

fn main() {
    let mut random = 75usize;
    let mut seed = 7u64;
    let mut runs: Vec<String> = Vec::new();
    let mut tasks: Vec<TaskName> = TaskName::ALL.to_vec();
    let mut out: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--random" => random = val().parse().unwrap_or_else(|_| usage()),
            "--seed" => seed = val().parse().unwrap_or_else(|_| usage()),
            "--runs" => runs.push(val()),
            "--tasks" => {
                tasks = val()
                    .split(',')
                    .map(|t| {
                        t.parse().unwrap_or_else(|e| {
                            eprintln!("{e}");
                            usage()
                        })
                    })
                    .collect()
            }
            "--out" => out = Some(val()),
            _ => usage(),
        }
    }
    let mut genomes: Vec<(String, Genome)> = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for i in 0..random {
        let x: Vec<f64> = (0..GENOME_LEN).map(|_| rng.gen_range(-1.0..=1.0)).collect();
        let raw = decode_normalized(&x).expect("a normalized vector decodes");
        genomes.push((
            format!("random:{i}"),
            Genome::from_raw(&raw).expect("valid"),
        ));
    }
    for a in 1..=5 {
        for b in 1..=5 {
            let mut raw = Genome::neutral().raw().to_vec();
            for (k, g) in raw.iter_mut().enumerate().skip(12) {
                *g = if k < 37 { a as f64 } else { b as f64 };
            }
            genomes.push((
                format!("constant:{a}{b}"),
                Genome::from_raw(&raw).expect("valid"),
            ));
        }
    }
    for file in &runs {
        let text = std::fs::read_to_string(file).unwrap_or_else(|e| {
            eprintln!("cannot read {file}: {e}");
            std::process::exit(1)
        });
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let v: Value = serde_json::from_str(line).expect("a JSON record per line");
            if let Some(raw) = v["solution"]["genome_raw"].as_array() {
                let raw: Vec<f64> = raw.iter().filter_map(Value::as_f64).collect();
                let name = format!(
                    "{}:{}:seed{}",
                    v["optimizer"].as_str().unwrap_or("?"),
                    v["task"].as_str().unwrap_or("paper"),
                    v["seed"]
                );
                genomes.push((name, Genome::from_raw(&raw).expect("a valid genome")));
            }
        }
    }
    let only: Vec<Genome> = genomes.iter().map(|(_, g)| g.clone()).collect();
    let cfg = Config::default();
    let mut results = Vec::new();
    println!(
        "{} genomes ({random} random, 25 constant-gain, {} solutions)",
        only.len(),
        only.len() - random - 25
    );
    println!(
        "{:<16} {:>9} {:>9} {:>10} {:>8}",
        "task", "train N", "held N", "spearman", "time s"
    );
    for task in tasks {
        let t0 = Instant::now();
        let train = TaskSet::build(&cfg, task, Split::Train).expect("training set");
        let held = TaskSet::build(&cfg, task, Split::Heldout).expect("held-out set");
        let jt = train.fitness_of(&only);
        let jh = held.fitness_of(&only);
        let rho = spearman(&jt, &jh);
        let secs = t0.elapsed().as_secs_f64();
        println!(
            "{:<16} {:>9} {:>9} {:>10} {:>8.1}",
            task.as_str(),
            train.len(),
            held.len(),
            rho.map_or("–".into(), |r| format!("{r:.3}")),
            secs
        );
        results.push(json!({
            "task": task,
            "train_count": train.len(),
            "heldout_count": held.len(),
            "spearman": rho,
            "genomes": genomes.iter().zip(jt.iter().zip(&jh)).map(|((n, _), (a, b))| json!({"name": n, "train_j": a, "heldout_j": b})).collect::<Vec<_>>(),
            "seconds": secs,
        }));
    }
    if let Some(out) = out {
        let doc = json!({"random": random, "seed": seed, "runs": runs, "tasks": results});
        std::fs::write(&out, serde_json::to_string_pretty(&doc).expect("JSON")).expect("write");
        println!("wrote {out}");
    }
}
