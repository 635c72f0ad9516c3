//! Controller sheets: the picture of what a genome does ([`plot::render_controller_sheet`]:
//! the paper's Fig. 2, the rule grids and the control surfaces with the operating points of
//! its episodes), for `gfsclik export --plot`, `Genome.plot()` in Python and the leaderboard,
//! which links one sheet per genome-producing entry, drawn from the entry's median run
//! (`leaderboard/controllers/<entry>.png`).

use super::plot::{self, ControllerPlotInput, OperatingPoints, PlotFormat};
use crate::error::{Result, ResultExt};
use crate::record::{RecordFile, RunRecord, Solution};
use crate::spec::Study;
use gfsclik_env::config::Config;
use gfsclik_env::control::FuzzyScheduler;
use gfsclik_env::episode::{self, PreparedScenario};
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::task::TaskName;
use std::path::PathBuf;

/// The directory of the controller sheets inside a study's output directory.
pub const CONTROLLERS_DIR: &str = "controllers";

/// The operating points of one episode, labelled for the legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Visits {
    /// Legend label, e.g. "training (train)".
    pub label: String,
    /// `[e, ė]` at every control step.
    pub points: Vec<[f64; 2]>,
}

/// The FIS inputs `[e, ė]` at every control step of the GFS-CLIK episode of `genome` on
/// scenario `id` under `cfg` (the episode is simulated with its trace).
pub fn operating_points(cfg: &Config, genome: &Genome, id: &ScenarioId) -> Result<Vec<[f64; 2]>> {
    let scenario = id.build(cfg)?;
    let prepared = PreparedScenario::new(cfg, &scenario)
        .with_context(|| format!("cannot prepare scenario `{id}`"))?;
    let mut scheduler = FuzzyScheduler::new(genome.clone(), cfg.scheduler.gain_scale);
    let result = episode::run(&prepared, &mut scheduler, true);
    Ok(prepared.fis_inputs_of_trace(result.trace.as_deref().unwrap_or_default()))
}

/// The operating points of `genome` on each of `scenarios` (`(label, id)`), simulated in turn.
pub fn visits(
    cfg: &Config,
    genome: &Genome,
    scenarios: &[(&str, &ScenarioId)],
) -> Result<Vec<Visits>> {
    scenarios
        .iter()
        .map(|&(label, id)| {
            Ok(Visits {
                label: label.to_string(),
                points: operating_points(cfg, genome, id)?,
            })
        })
        .collect()
}

/// The legend label of the episode on `id`: "training episode (train)", "testing episode
/// (test)", else "episode on <id>".
pub fn scenario_label(id: &ScenarioId) -> String {
    match id {
        ScenarioId::Train => format!("training episode ({id})"),
        ScenarioId::Test => format!("testing episode ({id})"),
        _ => format!("episode on {id}"),
    }
}

/// The scenarios a sheet shows by default, with their labels: the training and the testing
/// scenario.
pub fn default_scenarios() -> [(String, ScenarioId); 2] {
    [ScenarioId::Train, ScenarioId::Test].map(|id| (scenario_label(&id), id))
}

/// The controller sheet of `genome` in `format`, titled `name`, with the operating points of
/// its episodes on `scenarios` (`(label, id)`, at most 4; none for a sheet without them).
pub fn render_sheet(
    format: PlotFormat,
    cfg: &Config,
    genome: &Genome,
    name: &str,
    scenarios: &[(&str, &ScenarioId)],
) -> Result<Vec<u8>> {
    let visits = visits(cfg, genome, scenarios)?;
    let sets: Vec<OperatingPoints<'_>> = visits
        .iter()
        .map(|v| OperatingPoints {
            label: &v.label,
            points: &v.points,
        })
        .collect();
    plot::render_controller_sheet(
        format,
        &ControllerPlotInput {
            genome,
            gain_scale: cfg.scheduler.gain_scale,
            name,
            visits: &sets,
        },
    )
}

/// The leaderboard's sheet of entry `entry`: its path relative to the study's output
/// directory (`controllers/<entry>.png`) and its PNG bytes, drawn from `genome` (the median
/// run's) under the study's `cfg`, with the operating points on `scenarios`. The caller writes
/// it (with the board's other files, atomically) and links it.
pub fn controller_sheet(
    entry: &str,
    genome: &Genome,
    cfg: &Config,
    scenarios: &[(&str, &ScenarioId)],
) -> Result<(PathBuf, Vec<u8>)> {
    let name = format!("entry `{entry}` (its median run)");
    let bytes = render_sheet(PlotFormat::Png, cfg, genome, &name, scenarios)
        .with_context(|| format!("cannot draw the controller sheet of `{entry}`"))?;
    Ok((sheet_path(entry), bytes))
}

/// `controllers/<entry>.png` (entry ids are letters, digits, `-`, `_` and `.` only).
pub fn sheet_path(entry: &str) -> PathBuf {
    PathBuf::from(CONTROLLERS_DIR).join(format!("{entry}.png"))
}

/// The median run of `records` by training J, with its genome: with an even number of runs
/// the lower of the two middle ones; ties go to the lower seed. `Ok(None)` when no record has
/// a genome solution (an RL policy); an error, naming the run, when its genome is invalid.
pub fn median_genome_run<'a>(records: &[&'a RunRecord]) -> Result<Option<(&'a RunRecord, Genome)>> {
    let mut runs: Vec<(&RunRecord, &Vec<f64>)> = records
        .iter()
        .filter_map(|r| match &r.solution {
            Solution::Genome { genome_raw } => Some((*r, genome_raw)),
            Solution::Policy { .. } => None,
        })
        .collect();
    runs.sort_by(|a, b| {
        a.0.evaluation
            .train_set
            .mean_fitness
            .total_cmp(&b.0.evaluation.train_set.mean_fitness)
            .then(a.0.seed.cmp(&b.0.seed))
    });
    let Some(last) = runs.len().checked_sub(1) else {
        return Ok(None);
    };
    let (record, raw) = runs[last / 2];
    let genome = Genome::from_raw(raw).with_context(|| {
        format!(
            "the genome of run {} (`{}`, seed {}) in the records",
            record.run_key, record.optimizer, record.seed
        )
    })?;
    Ok(Some((record, genome)))
}

/// One sheet of a board.
#[derive(Debug, Clone)]
pub struct BoardSheet {
    /// Entry id.
    pub entry: String,
    /// Training scenario of the row.
    pub scenario: String,
    /// Seed of the median run drawn.
    pub seed: u64,
    /// Path relative to the output directory.
    pub path: PathBuf,
    /// PNG bytes.
    pub png: Vec<u8>,
}

/// The sheets of a study's board: one per genome-producing entry (its median run on the first
/// training scenario), drawn with the operating points on that scenario and the testing one.
pub fn board_sheets(study: &Study, file: &RecordFile) -> Result<Vec<BoardSheet>> {
    let mut out = Vec::new();
    // One sheet per entry and task: the `paper` task's on its first training scenario.
    let mut targets = study.targets();
    targets.dedup_by_key(|t| t.task);
    for target in &targets {
        let [train_ids, heldout_ids] = study.instance_ids(target);
        let Some(train_id) = train_ids.first() else {
            continue;
        };
        // The paper's testing path where the held-out set has it (not on `conveyor`).
        let test_id = gfsclik_env::task::test_index(&study.config, target.task)
            .and_then(|i| heldout_ids.get(i));
        for entry in &study.entries {
            let mut records = Vec::new();
            for &seed in &study.seeds {
                if let Some(r) = file.get(&study.run_key(entry, target, seed)?) {
                    records.push(r);
                }
            }
            let Some((record, genome)) = median_genome_run(&records)? else {
                continue;
            };
            let name = if target.task == TaskName::Paper {
                entry.id.clone()
            } else {
                format!("{}-{}", entry.id, target.task)
            };
            let train = format!("training episode ({train_id})");
            let mut episodes = vec![(train, train_id)];
            if let Some(test_id) = test_id {
                episodes.push((format!("testing episode ({test_id})"), test_id));
            }
            let labelled: Vec<(&str, &ScenarioId)> =
                episodes.iter().map(|(l, id)| (l.as_str(), *id)).collect();
            let (path, png) = controller_sheet(&name, &genome, &study.config, &labelled)?;
            out.push(BoardSheet {
                entry: name,
                scenario: target.to_string(),
                seed: record.seed,
                path,
                png,
            });
        }
    }
    Ok(out)
}

/// The board's Markdown section linking the sheets (empty without sheets).
pub fn sheets_markdown(sheets: &[BoardSheet]) -> String {
    if sheets.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "## Controllers\n\nWhat each optimizer learned: the membership functions (the paper's Fig. 2), the rule tables and the control surfaces of the genome of its median run (by train J), with the operating points of its training and testing episodes.\n\n",
    );
    for s in sheets {
        md.push_str(&format!(
            "- **{}**: [controller sheet]({CONTROLLERS_DIR}/{}.png) (seed {}, trained on `{}`)\n",
            s.entry, s.entry, s.seed, s.scenario
        ));
    }
    md.push('\n');
    md
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::record::{EpisodeMetrics, Evaluation, Timing};
    use gfsclik_optimizer::StopReason;
    use serde_json::Value;

    fn record(seed: u64, train_j: f64, solution: Solution) -> RunRecord {
        let m = EpisodeMetrics {
            fitness: train_j,
            effort: train_j,
            rmse: 0.01,
            joint_limit_violated: false,
            tracking_limit_exceeded: false,
        };
        RunRecord {
            schema: String::new(),
            study: "s".into(),
            run_key: format!("k{seed}"),
            optimizer: "x".into(),
            kind: "plugin".into(),
            entry: Value::Null,
            optimizer_config: Value::Null,
            task: TaskName::Paper,
            task_hash: String::new(),
            scenario: "train".into(),
            seed,
            budget: 10,
            episodes: 10,
            stop_reason: StopReason::BudgetExhausted,
            gfsclik_version: String::new(),
            env_version: String::new(),
            fitness_version: String::new(),
            curve: vec![(10, train_j)],
            solution,
            evaluation: Evaluation {
                train: Some(m),
                test: Some(m),
                monte_carlo: None,
                train_set: set(train_j),
                heldout: set(train_j),
                zero_shot: None,
                instances: crate::record::RunInstances {
                    train_set: crate::record::InstanceResults::of(&[m]),
                    heldout: crate::record::InstanceResults::of(&[m]),
                    zero_shot: None,
                },
            },
            extra: Value::Null,
            timing: Timing {
                wall_s: 1.0,
                evaluation_s: 1.0,
                threads: 1,
                setup_s: None,
            },
        }
    }

    fn set(j: f64) -> crate::task::SetEvaluation {
        crate::task::SetEvaluation {
            task: TaskName::Paper,
            split: gfsclik_env::task::Split::Train,
            count: 1,
            mean_fitness: j,
            clik_mean_fitness: j,
            median_effort_ratio: 1.0,
            median_rmse_ratio: 1.0,
            effort_lower: 0,
            rmse_better: 0,
            fitness_better: 0,
            violations: 0,
            clik_violations: 0,
        }
    }

    /// The neutral genome with σ1 = `a`, to tell runs apart.
    fn genome(a: f64) -> Solution {
        let mut raw = Genome::neutral().to_raw();
        raw[0] = a;
        Solution::Genome {
            genome_raw: raw.to_vec(),
        }
    }

    #[test]
    fn median_run_is_the_lower_middle_by_train_j() {
        let recs = [
            record(1, 72.0, genome(0.1)),
            record(2, 70.0, genome(0.2)),
            record(3, 74.0, genome(0.3)),
            record(4, 71.0, genome(0.4)),
        ];
        let refs: Vec<&RunRecord> = recs.iter().collect();
        // Sorted: 70 (2), 71 (4), 72 (1), 74 (3): the lower middle is seed 4.
        let (r, g) = median_genome_run(&refs).unwrap().unwrap();
        assert_eq!(r.seed, 4);
        assert_eq!(g.to_raw()[0].to_bits(), 0.4_f64.to_bits());
        // Odd count: the middle one.
        let (r, _) = median_genome_run(&refs[..3]).unwrap().unwrap();
        assert_eq!(r.seed, 1);
        // Ties go to the lower seed.
        let tied = [record(5, 70.0, genome(0.1)), record(3, 70.0, genome(0.2))];
        let refs: Vec<&RunRecord> = tied.iter().collect();
        assert_eq!(median_genome_run(&refs).unwrap().unwrap().0.seed, 3);
        assert!(median_genome_run(&[]).unwrap().is_none());
        // An invalid recorded genome is an error naming the run.
        let bad = [record(7, 70.0, genome(0.9))];
        let refs: Vec<&RunRecord> = bad.iter().collect();
        let msg = median_genome_run(&refs).unwrap_err().chain();
        assert!(msg.contains("k7") && msg.contains("σ1"), "{msg}");
    }

    #[test]
    fn policies_have_no_sheet() {
        let policy = Solution::Policy {
            algorithm: "PPO".into(),
            env: "GfsClikSchedule-v0".into(),
            decision_interval_steps: 50,
            path: None,
        };
        let recs = [record(1, 72.0, policy)];
        let refs: Vec<&RunRecord> = recs.iter().collect();
        assert!(median_genome_run(&refs).unwrap().is_none());
    }

    #[test]
    fn sheet_path_and_links() {
        assert_eq!(sheet_path("ga"), PathBuf::from("controllers/ga.png"));
        let sheet = BoardSheet {
            entry: "cmaes".into(),
            scenario: "train".into(),
            seed: 3,
            path: sheet_path("cmaes"),
            png: Vec::new(),
        };
        let md = sheets_markdown(&[sheet]);
        assert!(
            md.contains("[controller sheet](controllers/cmaes.png)"),
            "{md}"
        );
        assert!(md.contains("seed 3"), "{md}");
        assert!(sheets_markdown(&[]).is_empty());
    }

    #[test]
    fn sheet_of_a_genome_with_its_episodes() {
        let cfg = Config::default();
        let [train, _] = default_scenarios();
        let g = Genome::neutral();
        let (path, png) = controller_sheet("ga", &g, &cfg, &[(&train.0, &train.1)]).unwrap();
        assert_eq!(path, sheet_path("ga"));
        assert!(png.starts_with(b"\x89PNG"));
        let points = operating_points(&cfg, &g, &ScenarioId::Train).unwrap();
        // The training path starts 5.6 cm from the arm: e = 0.056 / 0.2 m.
        assert!((points[0][0] - 0.28).abs() < 0.01, "{:?}", points[0]);
    }
}
