//! `gfsclik scenarios`: the scenarios that `simulate --scenario` accepts.

use crate::cli::ScenariosArgs;
use crate::files;
use anyhow::{Context, Result};
use gfsclik_env::arm::ArmParams;
use gfsclik_env::config::Config;
use gfsclik_env::scenario::{Scenario, ScenarioId};
use gfsclik_env::task::{self, Split, TaskName};
use rayon::prelude::*;
use serde_json::{json, Value};
use std::fmt::Write;

/// Runs the command and returns what goes to stdout.
pub fn run(args: &ScenariosArgs) -> Result<String> {
    let cfg = files::load_config(args.config.as_deref())?;
    match args.task {
        Some(task) if task != TaskName::Paper => task_instances(args, &cfg, task),
        _ => paper_scenarios(args, &cfg),
    }
}

/// The paper's scenarios and the Monte Carlo set.
fn paper_scenarios(args: &ScenariosArgs, cfg: &Config) -> Result<String> {
    let mc = &cfg.monte_carlo;
    let shown_mc = if args.all {
        mc.count
    } else {
        args.limit.min(mc.count)
    };
    let ids: Vec<ScenarioId> = [ScenarioId::Train, ScenarioId::Test]
        .into_iter()
        .chain((0..shown_mc).map(ScenarioId::MonteCarlo))
        .collect();
    let scenarios = build(cfg, &ids)?;

    if args.json {
        let list: Vec<Value> = scenarios.iter().map(|s| describe(s, &cfg.arm)).collect();
        let value = json!({
            "monte_carlo_count": mc.count,
            "monte_carlo_seed": mc.seed,
            "monte_carlo_listed": shown_mc,
            "scenarios": list,
        });
        let mut text = serde_json::to_string_pretty(&value)?;
        text.push('\n');
        return Ok(text);
    }

    let mut out = String::new();
    let _ = writeln!(
        out,
        "Scenarios for `gfsclik simulate --scenario ID`: train, test and mc:0 … mc:{} \
         ({} Monte Carlo scenarios from seed {}).",
        mc.count - 1,
        mc.count,
        mc.seed
    );
    let _ = writeln!(
        out,
        "Task instances are scenarios too: <task>/<split>:<index>, e.g. paths/heldout:3 \
         (`gfsclik scenarios --task NAME`, `gfsclik tasks`)."
    );
    out.push_str(&table(&scenarios, cfg));
    if shown_mc < mc.count {
        let _ = writeln!(
            out,
            "… and {} more Monte Carlo scenarios (use --all to list every one).",
            mc.count - shown_mc
        );
    }
    Ok(out)
}

/// The instances of a generated task's two sets.
fn task_instances(args: &ScenariosArgs, cfg: &Config, task: TaskName) -> Result<String> {
    let counts = [Split::Train, Split::Heldout].map(|s| task::instance_count(cfg, task, s));
    let shown = counts.map(|n| if args.all { n } else { args.limit.min(n) });
    let ids: Vec<ScenarioId> = [Split::Train, Split::Heldout]
        .into_iter()
        .zip(shown)
        .flat_map(|(split, n)| (0..n).map(move |index| ScenarioId::Instance { task, split, index }))
        .collect();
    let scenarios = build(cfg, &ids)?;
    if args.json {
        let list: Vec<Value> = scenarios.iter().map(|s| describe(s, &cfg.arm)).collect();
        let value = json!({
            "task": task,
            "train_count": counts[0],
            "heldout_count": counts[1],
            "train_listed": shown[0],
            "heldout_listed": shown[1],
            "scenarios": list,
        });
        let mut text = serde_json::to_string_pretty(&value)?;
        text.push('\n');
        return Ok(text);
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Instances of task `{task}` for `gfsclik simulate --scenario ID`: {task}/train:0 … \
         {task}/train:{} and {task}/heldout:0 … {task}/heldout:{}{}.",
        counts[0] - 1,
        counts[1] - 1,
        if task == TaskName::Conveyor {
            " (conveyor motions only: pick and place are where the object changes hands)"
        } else {
            " (the last is the paper's `test` path under the task's rules)"
        },
    );
    out.push_str(&table(&scenarios, cfg));
    if shown[0] < counts[0] || shown[1] < counts[1] {
        let _ = writeln!(
            out,
            "… and {} more instances (use --all to list every one).",
            counts[0] + counts[1] - shown[0] - shown[1]
        );
    }
    Ok(out)
}

/// Builds every scenario of `ids` (in parallel: a task instance runs plain CLIK on its
/// candidates), in order.
fn build(cfg: &Config, ids: &[ScenarioId]) -> Result<Vec<Scenario>> {
    ids.par_iter()
        .map(|id| {
            id.build(cfg)
                .with_context(|| format!("cannot build scenario `{id}`"))
        })
        .collect()
}

/// The table of `scenarios`, after a line on units.
fn table(scenarios: &[Scenario], cfg: &Config) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Positions in m, angles in rad; the arm starts at rest at q0, its end effector at x0.\n"
    );
    let header = [
        "name",
        "duration",
        "start pose q0",
        "x0",
        "pick",
        "place",
        "path length",
    ];
    let rows: Vec<[String; 7]> = scenarios
        .iter()
        .map(|s| {
            let x0 = s.start_end_effector(&cfg.arm);
            let (pick, place) = (s.trajectory.pick_point(), s.trajectory.place_point());
            [
                s.name.clone(),
                format!("{:.3} s", s.trajectory.duration_s),
                format!(
                    "[{:.4}, {:.4}, {:.4}]",
                    s.q0_rad[0], s.q0_rad[1], s.q0_rad[2]
                ),
                format!("({:.3}, {:.3})", x0.x, x0.y),
                format!("({:.3}, {:.3})", pick.x, pick.y),
                format!("({:.3}, {:.3})", place.x, place.y),
                format!("{:.3} m", s.trajectory.length_m()),
            ]
        })
        .collect();
    let mut widths = header.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: &[&str]| {
        let mut s = String::new();
        for (i, (cell, w)) in cells.iter().zip(widths).enumerate() {
            if i + 1 == cells.len() {
                s.push_str(cell);
            } else {
                s.push_str(cell);
                s.push_str(&" ".repeat(w - cell.chars().count() + 2));
            }
        }
        s.push('\n');
        s
    };
    out.push_str(&line(&header));
    for row in &rows {
        let cells: Vec<&str> = row.iter().map(String::as_str).collect();
        out.push_str(&line(&cells));
    }
    out
}

/// One scenario as JSON: the scenario itself plus derived points.
fn describe(s: &Scenario, arm: &ArmParams) -> Value {
    let x0 = s.start_end_effector(arm);
    let (pick, place) = (s.trajectory.pick_point(), s.trajectory.place_point());
    let mut v = json!({
        "name": s.name,
        "q0_rad": s.q0_rad,
        "start_end_effector_m": [x0.x, x0.y],
        "pick_m": [pick.x, pick.y],
        "place_m": [place.x, place.y],
        "duration_s": s.trajectory.duration_s,
        "path_length_m": s.trajectory.length_m(),
        "waypoints_m": s.trajectory.waypoints_m,
        "plant": s.plant,
    });
    if let (Some(limit), Some(obj)) = (s.rmse_limit_m, v.as_object_mut()) {
        obj.insert("rmse_limit_m".into(), json!(limit));
    }
    if let (Some(belt), Some(obj)) = (&s.trajectory.belt, v.as_object_mut()) {
        obj.insert("belt".into(), json!(belt));
    }
    v
}
