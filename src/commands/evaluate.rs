//! `gfsclik evaluate`: a genome against plain CLIK on single scenarios and the Monte Carlo set.

use crate::cli::{EvalTarget, EvaluateArgs};
use crate::files;
use crate::progress::Bars;
use crate::report::num;
use anyhow::Result;
use gfsclik_env::episode::EpisodeResult;
use gfsclik_study::comparison::{self, Comparison, MonteCarloSummary};
use serde_json::json;

/// Runs the command and returns what goes to stdout.
pub fn run(args: &EvaluateArgs) -> Result<String> {
    let cfg = files::load_config(args.config.as_deref())?;
    let genome = files::load_genome(&args.genome)?;
    crate::set_threads(args.threads)?;
    let targets = if args.scenario.is_empty() {
        vec![
            EvalTarget::One(gfsclik_env::scenario::ScenarioId::Train),
            EvalTarget::One(gfsclik_env::scenario::ScenarioId::Test),
            EvalTarget::MonteCarlo,
        ]
    } else {
        args.scenario.clone()
    };
    let mut singles = Vec::new();
    let mut mc = None;
    for t in &targets {
        match t {
            EvalTarget::One(id) => singles.push(comparison::compare(&cfg, &genome, id, false)?),
            EvalTarget::MonteCarlo => {
                let bars = Bars::new(!args.no_progress);
                mc = Some(comparison::monte_carlo(&cfg, &genome, &bars)?);
            }
        }
    }
    if args.json {
        let mut s = serde_json::to_string_pretty(&json!({
            "genome": args.genome.display().to_string(),
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "scenarios": singles,
            "monte_carlo": mc,
        }))?;
        s.push('\n');
        return Ok(s);
    }
    let mut out = String::new();
    if !singles.is_empty() {
        out.push_str(&comparison_table(&singles));
    }
    if let Some(mc) = &mc {
        if !out.is_empty() {
            out.push('\n');
        }
        out.push_str(&monte_carlo_table(mc));
    }
    Ok(out)
}

/// How a joint-limit outcome reads in a table.
pub fn joint_text(r: &EpisodeResult) -> String {
    match &r.joint_limit {
        None => "none".to_string(),
        Some(v) => {
            let side = if v.angle_rad > v.limits_rad[1] {
                format!("> {}", num(v.limits_rad[1]))
            } else {
                format!("< {}", num(v.limits_rad[0]))
            };
            format!("θ{} {side} at {} s", v.joint, num(v.time_s))
        }
    }
}

/// Plain CLIK vs GFS on each scenario, one row per scenario and controller.
pub fn comparison_table(rows: &[Comparison]) -> String {
    let mut out = format!(
        "{:<10} {:<10} {:>12} {:>10} {:>14}  {}\n",
        "scenario", "controller", "effort", "RMSE (m)", "J", "joint-limit violation"
    );
    for c in rows {
        for (name, r) in [("clik", &c.clik), ("gfs", &c.gfs)] {
            out.push_str(&format!(
                "{:<10} {:<10} {:>12} {:>10} {:>14}  {}\n",
                c.scenario,
                name,
                num(r.effort),
                num(r.rmse),
                num(r.fitness),
                joint_text(r)
            ));
        }
    }
    out
}

/// The Monte Carlo counts.
pub fn monte_carlo_table(mc: &MonteCarloSummary) -> String {
    format!(
        "Monte Carlo: {n} trajectories (seed {seed})\n\
         GFS effort lower than plain CLIK   {el}/{n}\n\
         GFS RMSE lower than plain CLIK     {rb}/{n}\n\
         GFS fitness J lower                {fb}/{n}\n\
         joint-limit violations             clik {cj}/{n}, gfs {gj}/{n}\n\
         tracking-limit violations          clik {ct}/{n}, gfs {gt}/{n}\n\
         median effort                      clik {cme}, gfs {gme}\n\
         median RMSE (m)                    clik {cmr}, gfs {gmr}\n",
        n = mc.count,
        seed = mc.seed,
        el = mc.effort_lower,
        rb = mc.rmse_better,
        fb = mc.fitness_better,
        cj = mc.clik_joint_limit_violations,
        gj = mc.gfs_joint_limit_violations,
        ct = mc.clik_tracking_violations,
        gt = mc.gfs_tracking_violations,
        cme = num(mc.clik_median_effort),
        gme = num(mc.gfs_median_effort),
        cmr = num(mc.clik_median_rmse),
        gmr = num(mc.gfs_median_rmse),
    )
}
