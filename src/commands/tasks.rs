//! `gfsclik tasks`: the benchmark tasks, their parameters and both sets of each (instance
//! counts, candidates drawn, plain CLIK's set fitness and violations), built under the config.

use crate::cli::TasksArgs;
use crate::files;
use crate::report::num;
use anyhow::{Context, Result};
use gfsclik_env::config::Config;
use gfsclik_env::task::{SetSizes, Split, TaskName, TaskSet};
use gfsclik_study::headroom::{self, Headroom};
use gfsclik_study::task::definition_hash;
use serde::Serialize;
use serde_json::{json, Map, Value};
use std::fmt::Write;

/// The config keys that parametrize `task` (beyond the path family `monte_carlo` and the rest
/// of the environment, which every task shares), with their values under `cfg`.
pub fn parameters(cfg: &Config, task: TaskName) -> Vec<(&'static str, Value)> {
    let t = &cfg.tasks;
    let generated = |[train, heldout]: [&'static str; 2], s: SetSizes| {
        vec![
            ("tasks.seed", json!(t.seed)),
            ("tasks.max_attempts", json!(t.max_attempts)),
            (train, json!(s.train_count)),
            (heldout, json!(s.heldout_count)),
        ]
    };
    match task {
        TaskName::Paper => vec![
            ("monte_carlo.count", json!(cfg.monte_carlo.count)),
            ("monte_carlo.seed", json!(cfg.monte_carlo.seed)),
        ],
        TaskName::Paths => generated(
            ["tasks.paths.train_count", "tasks.paths.heldout_count"],
            t.paths.sizes,
        ),
        TaskName::PathsAccurate => {
            let mut v = generated(
                [
                    "tasks.paths-accurate.train_count",
                    "tasks.paths-accurate.heldout_count",
                ],
                t.paths_accurate.sizes,
            );
            v.push((
                "tasks.paths-accurate.rmse_ratio",
                json!(t.paths_accurate.rmse_ratio),
            ));
            v
        }
        TaskName::Payload => {
            let mut v = generated(
                ["tasks.payload.train_count", "tasks.payload.heldout_count"],
                t.payload.sizes,
            );
            v.push(("tasks.payload.payload_kg", json!(t.payload.payload_kg)));
            v.push(("tasks.payload.mass_error", json!(t.payload.mass_error)));
            v
        }
        TaskName::Conveyor => {
            let c = &t.conveyor;
            let mut v = generated(
                ["tasks.conveyor.train_count", "tasks.conveyor.heldout_count"],
                c.sizes,
            );
            v.extend([
                ("tasks.conveyor.speed_mps", json!(c.speed_mps)),
                ("tasks.conveyor.meet_radius_m", json!(c.meet_radius_m)),
                ("tasks.conveyor.meet_angle_rad", json!(c.meet_angle_rad)),
                ("tasks.conveyor.meet_s", json!(c.meet_s)),
                ("tasks.conveyor.dwell_s", json!(c.dwell_s)),
                ("tasks.conveyor.duration_s", json!(c.duration_s)),
                ("tasks.conveyor.place_fraction", json!(c.place_fraction)),
                ("tasks.conveyor.object_kg", json!(c.object_kg)),
            ]);
            v
        }
        TaskName::Noisy => {
            let n = &t.noisy;
            let mut v = generated(
                ["tasks.noisy.train_count", "tasks.noisy.heldout_count"],
                n.sizes,
            );
            for (set, r) in [("ranges", &n.ranges), ("ood", &n.ood)] {
                let k = |key: &'static str| -> &'static str {
                    match (set, key) {
                        ("ranges", "q") => "tasks.noisy.ranges.q_noise_rad",
                        ("ranges", "b") => "tasks.noisy.ranges.encoder_bits",
                        ("ranges", "v") => "tasks.noisy.ranges.viscous_nms",
                        ("ranges", _) => "tasks.noisy.ranges.coulomb_nm",
                        (_, "q") => "tasks.noisy.ood.q_noise_rad",
                        (_, "b") => "tasks.noisy.ood.encoder_bits",
                        (_, "v") => "tasks.noisy.ood.viscous_nms",
                        _ => "tasks.noisy.ood.coulomb_nm",
                    }
                };
                v.extend([
                    (k("q"), json!(r.q_noise_rad)),
                    (k("b"), json!(r.encoder_bits)),
                    (k("v"), json!(r.viscous_nms)),
                    (k("c"), json!(r.coulomb_nm)),
                ]);
            }
            v
        }
        TaskName::Saturated => {
            let n = &t.saturated;
            let mut v = generated(
                [
                    "tasks.saturated.train_count",
                    "tasks.saturated.heldout_count",
                ],
                n.sizes,
            );
            v.extend([
                (
                    "tasks.saturated.ranges.limit_factor",
                    json!(n.ranges.limit_factor),
                ),
                (
                    "tasks.saturated.ranges.payload_kg",
                    json!(n.ranges.payload_kg),
                ),
                (
                    "tasks.saturated.ranges.mass_error",
                    json!(n.ranges.mass_error),
                ),
                (
                    "tasks.saturated.ood.limit_factor",
                    json!(n.ood.limit_factor),
                ),
                ("tasks.saturated.ood.payload_kg", json!(n.ood.payload_kg)),
                ("tasks.saturated.ood.mass_error", json!(n.ood.mass_error)),
            ]);
            v
        }
        TaskName::Disturbed => {
            let n = &t.disturbed;
            let mut v = generated(
                [
                    "tasks.disturbed.train_count",
                    "tasks.disturbed.heldout_count",
                ],
                n.sizes,
            );
            v.extend([
                (
                    "tasks.disturbed.ranges.impulse_n",
                    json!(n.ranges.impulse_n),
                ),
                (
                    "tasks.disturbed.ranges.impulse_s",
                    json!(n.ranges.impulse_s),
                ),
                ("tasks.disturbed.ranges.step_n", json!(n.ranges.step_n)),
                (
                    "tasks.disturbed.ranges.delay_steps",
                    json!(n.ranges.delay_steps),
                ),
                ("tasks.disturbed.ood.impulse_n", json!(n.ood.impulse_n)),
                ("tasks.disturbed.ood.impulse_s", json!(n.ood.impulse_s)),
                ("tasks.disturbed.ood.step_n", json!(n.ood.step_n)),
                ("tasks.disturbed.ood.delay_steps", json!(n.ood.delay_steps)),
            ]);
            v
        }
    }
}

/// One built set, as the listing shows it.
#[derive(Debug, Serialize)]
pub struct SetInfo {
    /// Instances.
    pub count: usize,
    /// The first instance's name (a scenario id).
    pub first: String,
    /// The last instance's name.
    pub last: String,
    /// Candidates drawn to generate the set.
    pub attempts: usize,
    /// 1 − count / attempts.
    pub rejection_rate: f64,
    /// Plain CLIK's set fitness (mean J).
    pub clik_mean_fitness: f64,
    /// Instances on which plain CLIK incurs a penalty.
    pub clik_violations: usize,
}

impl SetInfo {
    fn of(set: &TaskSet) -> Self {
        let names = set.names();
        Self {
            count: set.len(),
            first: names.first().cloned().unwrap_or_default(),
            last: names.last().cloned().unwrap_or_default(),
            attempts: set.attempts,
            rejection_rate: 1.0 - set.len() as f64 / set.attempts.max(1) as f64,
            clik_mean_fitness: set.clik_fitness(),
            clik_violations: set
                .instances
                .iter()
                .filter(|i| i.clik.joint_limit_violated || i.clik.tracking_limit_exceeded)
                .count(),
        }
    }
}

/// One task as the listing shows it.
#[derive(Debug, Serialize)]
pub struct TaskInfo {
    /// The task.
    pub name: TaskName,
    /// What it measures.
    pub description: &'static str,
    /// Its config keys and values ([`parameters`]).
    pub parameters: Map<String, Value>,
    /// [`definition_hash`] under the config.
    pub definition_hash: String,
    /// The training set.
    pub train: SetInfo,
    /// The held-out set.
    pub heldout: SetInfo,
    /// The held-out set drawn outside the training ranges (`noisy`, `saturated`,
    /// `disturbed` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heldout_ood: Option<SetInfo>,
    /// The headroom for constant gains (with `--headroom` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub headroom: Option<Headroom>,
}

/// Every task of `tasks` with both sets built under `cfg`.
pub fn describe(cfg: &Config, tasks: &[TaskName]) -> Result<Vec<TaskInfo>> {
    tasks
        .iter()
        .map(|&task| {
            let build = |split: Split| {
                TaskSet::build(cfg, task, split)
                    .with_context(|| format!("cannot build the {split} set of task `{task}`"))
            };
            Ok(TaskInfo {
                name: task,
                description: task.description(),
                parameters: parameters(cfg, task)
                    .into_iter()
                    .map(|(k, v)| (k.to_string(), v))
                    .collect(),
                definition_hash: definition_hash(cfg, task)?,
                train: SetInfo::of(&build(Split::Train)?),
                heldout: SetInfo::of(&build(Split::Heldout)?),
                heldout_ood: if task.has_ood() {
                    Some(SetInfo::of(&build(Split::HeldoutOod)?))
                } else {
                    None
                },
                headroom: None,
            })
        })
        .collect()
}

/// Runs the command and returns what goes to stdout.
pub fn run(args: &TasksArgs) -> Result<String> {
    let cfg = files::load_config(args.config.as_deref())?;
    let tasks: Vec<TaskName> = if args.task.is_empty() {
        TaskName::ALL.to_vec()
    } else {
        TaskName::ALL
            .into_iter()
            .filter(|t| args.task.contains(t))
            .collect()
    };
    let mut list = describe(&cfg, &tasks)?;
    if args.headroom {
        for t in &mut list {
            t.headroom = Some(
                headroom::measure(&cfg, t.name, args.headroom_instances)
                    .with_context(|| format!("cannot measure the headroom of `{}`", t.name))?,
            );
        }
    }
    if args.json {
        let mut text = serde_json::to_string_pretty(&json!({
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "path_generator": cfg.monte_carlo,
            "tasks": list,
        }))?;
        text.push('\n');
        return Ok(text);
    }
    let mut out = String::from(
        "Benchmark tasks (`gfsclik train --task NAME`, `gfsclik evaluate --task NAME --genome F`).\n\
         A set's fitness is the mean J over its instances; one evaluation on N instances costs N \
         episodes.\n\
         Generated instances come from the `monte_carlo` path family with their own streams; a \
         candidate is refused only on\ngeometric grounds (its path leaves the workspace, its \
         chord is too short, no start pose keeps the joint margin;\nrejected = candidates drawn \
         − instances), never on plain CLIK's result; `noisy`, `saturated` and `disturbed`\nadd \
         a `heldout-ood` set drawn outside their training ranges (`ranges` draws the training and held-out sets, `ood` \
         the other).\n",
    );
    for t in &list {
        let _ = writeln!(out, "\n{} — {}", t.name, t.description);
        let params: Vec<String> = parameters(&cfg, t.name)
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        let _ = writeln!(out, "  parameters       {}", params.join(", "));
        let sets = [
            Some(("training set", &t.train)),
            Some(("held-out set", &t.heldout)),
            t.heldout_ood.as_ref().map(|s| ("held-out (ood)", s)),
        ];
        for (label, s) in sets.into_iter().flatten() {
            let range = if s.count == 1 {
                s.first.clone()
            } else {
                format!("{} … {}", s.first, s.last)
            };
            let _ = writeln!(
                out,
                "  {label:<16} {}: {range}\n  {:<16} {} drawn ({:.1} % rejected); plain CLIK: \
                 J {}, a limit violated on {}/{}",
                plural(s.count, "instance"),
                "",
                plural(s.attempts, "candidate"),
                100.0 * s.rejection_rate,
                num(s.clik_mean_fitness),
                s.clik_violations,
                s.count,
            );
        }
        let _ = writeln!(out, "  definition hash  {}", t.definition_hash);
        if let Some(h) = &t.headroom {
            out.push_str(&headroom_text(h));
        }
    }
    Ok(out)
}

/// The headroom table of one task.
fn headroom_text(h: &Headroom) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  headroom         tuned pair (m_p, m_d) = ({}, {}) on the training set ({} episodes; \
         mean J {} against plain CLIK's {})",
        num(h.tuned_pair[0]),
        num(h.tuned_pair[1]),
        h.tuning_episodes,
        num(h.train_fitness[0]),
        num(h.train_fitness[1]),
    );
    for s in &h.sets {
        let _ = writeln!(
            out,
            "    {} (first {}): {:<12} {:>9} {:>12} {:>10} {:>10}",
            s.split, s.count, "", "J ratio", "effort ratio", "RMSE ratio", "violations"
        );
        for (label, r) in [
            ("plain CLIK", &s.clik),
            ("tuned constant", &s.tuned),
            ("oracle", &s.oracle),
        ] {
            let ratio = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.4}"));
            let _ = writeln!(
                out,
                "      {label:<28} {:>9.4} {:>12} {:>10} {:>5}/{:<4}",
                r.fitness_ratio,
                ratio(r.clean_effort_ratio),
                ratio(r.clean_rmse_ratio),
                r.violations,
                s.count
            );
        }
    }
    out
}

/// `n thing` or `n things`.
fn plural(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}
