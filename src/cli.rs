//! Command-line interface: every subcommand, flag and help text (clap derive).

use clap::{Args, Parser, Subcommand, ValueEnum};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::task::TaskName;
use std::path::PathBuf;

const ABOUT: &str =
    "Learned gain scheduling (genetic fuzzy systems) for a redundant 3-DOF arm under CLIK";

const LONG_ABOUT: &str = "\
Learned gain scheduling (genetic fuzzy systems) for a redundant 3-DOF arm under closed-loop \
inverse kinematics (CLIK), reproducing \"Improving Redundant Manipulator Control with Genetic \
Fuzzy Systems\".

A planar 3-DOF arm tracks a pick-and-place path under CLIK with computed torque. Its PD gains are \
either the hand-tuned ones (plain CLIK) or scheduled at every control step by two fuzzy inference \
systems described by a 62-gene genome (GFS). Each run reports the control effort, the tracking \
errors, the constraint violations and the fitness J of the paper's eq. 15.

Examples:
  gfsclik simulate --scenario train --controller clik
  gfsclik simulate --scenario test --controller gfs --genome best.json --plot test.png
  gfsclik scenarios --all --json
  gfsclik tasks
  gfsclik train --task paths --budget 3200 --out runs/paths-ga-1
  gfsclik evaluate --task paths --genome runs/paths-ga-1/best_genome.json --plot paths.png
  gfsclik config > my.toml        # edit, then: gfsclik simulate ... --config my.toml";

/// The `gfsclik` command line.
#[derive(Debug, Parser)]
#[command(name = "gfsclik", version, about = ABOUT, long_about = LONG_ABOUT)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one scenario with plain CLIK or a GFS and print its metrics.
    #[command(long_about = SIMULATE_LONG_ABOUT)]
    Simulate(SimulateArgs),
    /// List the training, testing and Monte Carlo scenarios.
    #[command(long_about = SCENARIOS_LONG_ABOUT)]
    Scenarios(ScenariosArgs),
    /// List the benchmark tasks (paper, paths, paths-accurate, payload, conveyor, noisy,
    /// saturated, disturbed): parameters,
    /// instance
    /// counts of the training and held-out sets, rejection rates, plain CLIK's set fitness.
    #[command(long_about = TASKS_LONG_ABOUT)]
    Tasks(TasksArgs),
    /// Print the full configuration (defaults, or a config file merged over them) as TOML or JSON.
    #[command(long_about = CONFIG_LONG_ABOUT)]
    Config(ConfigArgs),
    /// Print a genome as labelled JSON: the neutral template, a seeded random one, or one decoded
    /// from a normalized vector.
    #[command(long_about = GENOME_LONG_ABOUT)]
    Genome(GenomeArgs),
    /// Export a genome as a fuzzylite FLL document (readable, opens in fuzzylite/pyfuzzylite)
    /// and/or labelled JSON, optionally with the FIS outputs on a grid of inputs.
    #[command(long_about = EXPORT_LONG_ABOUT)]
    Export(ExportArgs),
    /// Optimize the 62 fuzzy parameters with an optimizer (GA, CMA-ES, random search or a
    /// plugin) on one scenario's fitness J, or on a task's training set (--task).
    #[command(long_about = TRAIN_LONG_ABOUT)]
    Train(TrainArgs),
    /// Score a genome against plain CLIK on the training, testing and Monte Carlo scenarios, or
    /// on a task's training and held-out sets (--task).
    #[command(long_about = EVALUATE_LONG_ABOUT)]
    Evaluate(EvaluateArgs),
    /// Reproduce the paper: GA training (Table 2), plain CLIK vs GFS on training and testing,
    /// and the 200-trajectory Monte Carlo, printed beside the paper's figures.
    #[command(long_about = REPRODUCE_LONG_ABOUT)]
    Reproduce(ReproduceArgs),
    /// List the available optimizers: bundled ones and plugins on the search path.
    #[command(long_about = OPTIMIZERS_LONG_ABOUT)]
    Optimizers(OptimizersArgs),
    /// Run a comparison study (optimizers × seeds × scenarios at one budget of episodes) from a
    /// study file and write its leaderboard.
    #[command(long_about = bench_long_about())]
    Bench(BenchArgs),
}

impl Command {
    /// The command's `--threads`, if it has the flag and it was given (the thread rule of
    /// `crate::set_threads` applies to every command, with or without it).
    pub fn threads(&self) -> Option<usize> {
        match self {
            Self::Train(a) => a.threads,
            Self::Evaluate(a) => a.threads,
            Self::Reproduce(a) => a.threads,
            Self::Bench(a) => a.threads,
            Self::Simulate(_)
            | Self::Scenarios(_)
            | Self::Tasks(_)
            | Self::Config(_)
            | Self::Genome(_)
            | Self::Export(_)
            | Self::Optimizers(_) => None,
        }
    }
}

/// `gfsclik bench --help`: the study file's schema is the study crate's one annotated example.
fn bench_long_about() -> String {
    let schema: String = gfsclik_study::spec::STUDY_FILE_EXAMPLE
        .lines()
        .map(|l| format!("  {l}\n"))
        .collect();
    format!("{BENCH_INTRO}\nThe study file (TOML; every key, docs/STUDIES.md):\n{schema}\n{BENCH_OUTRO}")
}

const BENCH_INTRO: &str = "\
Run a comparison study and write its leaderboard. A study is optimizers × seeds × benchmark \
tasks at one budget counted in closed-loop episodes (one GA evaluation of one instance = one \
episode); each run trains on its task's training set, and its best solution is scored against \
plain CLIK on the task's held-out set (on `paper`: the testing scenario and the Monte Carlo set), \
which the board ranks on.

This command runs the `plugin` entries (bundled GA, CMA-ES, random search, or any plugin \
library). `sb3` (stable-baselines3 agents) and `python` (Python ask/tell optimizers such as \
pycma) entries are run by `python -m gfsclik.bench --config FILE`, which runs the plugin entries \
too, with identical results; both write to the same output directory.

Output directory (the study's `out`, or --out):
  runs.jsonl        one JSON record per finished run: entry, effective config, seed, versions, \
anytime curve, best genome, evaluation, wall time. Rewritten atomically after each run; a killed \
study resumes where it stopped (finished runs, found by key, are not redone). A run that \
fails (an error, a crash, or the per-run time limit, --run-timeout) is a failure line there: the \
other runs go on, the board shows it, the exit status is the number of failed runs, and the next \
run of the command retries it. A plugin library's runs execute in a process of their own.
  leaderboard.json  every metric: median and quartiles over seeds, rank-sum test, anytime curves
  LEADERBOARD.md    the board, with provenance (env/fitness version, config hash, commit)
  convergence-<task>.svg / .png   median best training J against episodes, per task
  controllers/      the median run's controller sheet of each genome entry
";

const BENCH_OUTRO: &str = "\
Every random draw comes from the run seed: the same study gives the same records and board \
(except wall times) whatever the thread count. docs/STUDIES.md has a worked example.

Examples:
  gfsclik bench --config studies/ci.toml --out target/study-ci
  gfsclik bench --config studies/leaderboard.toml --only ga --only cmaes
  gfsclik bench --config studies/leaderboard.toml --check
  gfsclik bench --config studies/ci.toml --out target/b --compare target/a";

const GENOME_LONG_ABOUT: &str = "\
Print a genome as labelled JSON (the format `simulate --genome` reads): for each FIS the free \
vertices a, b of e, edot and the output, and the 5×5 rule table with VS…VL labels.

Without options: the neutral genome (symmetric membership functions, every rule M), which gives \
exactly the hand-tuned gains — a template to edit. With --random SEED: a genome drawn uniformly \
from the normalized action space [-1, 1]^62 with that seed. With --normalized FILE: the genome \
that the shared decoder makes of a JSON array of 62 numbers in [-1, 1] (what a gym agent acts).

Examples:
  gfsclik genome > neutral.json
  gfsclik genome --random 7 > random7.json && gfsclik simulate --scenario test --controller gfs --genome random7.json";

const SIMULATE_LONG_ABOUT: &str = "\
Simulate one scenario and print its metrics: control effort ∫τᵀτ dt, RMSE of the end-effector \
position, the largest position and velocity errors, the first joint-limit violation, the \
penalties and the fitness J = effort + Δ_JL + Δ_P + Δ_V (eq. 15).

Optionally writes the per-step trace as CSV (--trace) and a figure like the paper's Fig. 3-6 \
(--plot). Output files are written atomically: on any error nothing is created and an existing \
file is left untouched.

Examples:
  gfsclik simulate --scenario train --controller clik
  gfsclik simulate --scenario test --controller gfs --genome best.json --json
  gfsclik simulate --scenario mc:17 --controller gfs --trace mc17.csv --plot mc17.svg
  gfsclik simulate --scenario paths/heldout:3 --controller clik --json   # a task instance";

const SCENARIOS_LONG_ABOUT: &str = "\
List the scenarios that `simulate --scenario` accepts: `train` and `test` (the paper's start \
poses, with our pick-and-place paths) and the seeded Monte Carlo scenarios `mc:0` … \
`mc:<count-1>` (count and seed from the configuration, default 200 and 2024). For each: start \
pose q0, the end-effector position it puts the arm at, pick and place points, path length and \
duration.

Every instance of a benchmark task is a scenario too, named `<task>/<split>:<index>` with task \
`paths`, `paths-accurate`, `payload`, `conveyor`, `noisy`, `saturated` or `disturbed`, split \
`train` (index 0..train_count, default 16) or `heldout` (index 0..=heldout_count, default 200; \
the last one is the paper's `test` path under the task's rules; `conveyor`, `noisy`, \
`saturated` and `disturbed` have no `test`: index 0..heldout_count), or, for `noisy`, \
`saturated` and `disturbed`, `heldout-ood` (index 0..heldout_count, drawn outside the training \
ranges), e.g. `paths/heldout:3`, `noisy/heldout-ood:3`. `gfsclik tasks` lists the sets; `--task` lists a \
task's instances here (building them costs one plain-CLIK episode per candidate).

Examples:
  gfsclik scenarios
  gfsclik scenarios --all --json
  gfsclik scenarios --task payload --limit 3
  gfsclik simulate --scenario paths/heldout:3 --controller clik";

const TASKS_LONG_ABOUT: &str = "\
List the benchmark tasks. A task is a training set of scenario instances, a held-out set, and \
the fitness over a set: the mean over its instances of each episode's J (eq. 15), so one \
evaluation of a genome on an N-instance set costs N closed-loop episodes.

  paper           train on `train`; held out: `test` and the Monte Carlo `mc:0` … `mc:<count-1>`
  paths           N generated trajectories (default 16); held out: 200 others and `test`
  paths-accurate  as paths, but the position penalty also applies when an episode's RMSE \
exceeds rmse_ratio (default 1) × plain CLIK's RMSE on the same instance
  payload         as paths, each instance with an unknown payload (default 0-0.5 kg) and \
link-mass errors (default ±10 %) in the plant; the controller keeps the nominal model
  conveyor        conveyor pick-and-place: the reference meets a point moving on a belt \
(default 0.05-0.25 m/s) with matched position and velocity, rides with it, and goes on to rest; \
the object is picked from the belt or (the mirror case) placed on it, and its mass (default \
0-0.3 kg) is in the plant only; held out: 200 other motions (no `test`)
  noisy           as paths, with Gaussian noise on the measured angles, encoder quantization \
(16-20 bits/rev, speeds by finite differences) and viscous and Coulomb friction in the plant
  saturated       as paths, with per-joint torque limits (1.5-3x the joint's largest static \
gravity torque), an unknown payload and link-mass errors
  disturbed       as paths, with an impulse (2-10 N) and a step (0.5-2 N) force on the end \
effector and a control delay of 1-3 steps
  (noisy, saturated and disturbed: held out also `heldout-ood`, 200 instances drawn outside the \
training ranges)

Generated instances (every task but paper) are drawn from the Monte Carlo path family \
(`monte_carlo` in the config) with their own seeded streams (`tasks.seed`), disjoint from every \
other set's. A candidate is refused only on geometric grounds no controller changes (its path \
leaves the workspace annulus, its chord is too short, or no start pose keeps the joint margin), \
never on a controller's result, so plain CLIK's violations count like any controller's; the \
listing gives the candidates drawn and the rejection rate. Instance i of a set is the scenario \
`<task>/<split>:<i>` (see `gfsclik scenarios --help`).

For each task: its parameters (config keys; change them in a --config file, e.g. \
`[tasks.paths] train_count = 32`), the instance counts of both sets, the candidates drawn, plain \
CLIK's set fitness and violations on both, and the hash of the task definition that training \
results record. Building the sets runs plain CLIK on every candidate (about a second per \
generated set on 2 cores).

Examples:
  gfsclik tasks
  gfsclik tasks --task paths --json
  gfsclik tasks --config my.toml";

const CONFIG_LONG_ABOUT: &str = "\
Print the full configuration as TOML (or JSON with --json): every key with its default value, \
or with the values of --config FILE merged over the defaults. Every key is optional in a config \
file; unknown keys are errors.

Examples:
  gfsclik config > my.toml
  gfsclik simulate --scenario train --controller clik --config my.toml";

/// Which gain scheduler drives CLIK (the study crate's one rule:
/// `gfsclik_study::controller::Controller`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Controller {
    /// Plain CLIK: the hand-tuned gains K_p⁰, K_d⁰ at every step.
    Clik,
    /// The genetic fuzzy system: K_p = s·u₁·K_p⁰, K_d = s·u₂·K_d⁰ from two FIS (genome), s =
    /// `scheduler.gain_scale` (default 2); without `--genome`, the neutral genome.
    Gfs,
    /// The genetic fuzzy system with the neutral genome (the hand-tuned gains through the FIS).
    Neutral,
}

impl Controller {
    /// The rule behind the name.
    pub fn rule(self) -> gfsclik_study::controller::Controller {
        use gfsclik_study::controller::Controller as Rule;
        match self {
            Self::Clik => Rule::Clik,
            Self::Gfs => Rule::Gfs,
            Self::Neutral => Rule::Neutral,
        }
    }

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        self.rule().name()
    }
}

/// Arguments of `gfsclik simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario: `train`, `test`, `mc:<index>` (Monte Carlo, index in 0..count; count is
    /// `monte_carlo.count` in the configuration, default 200), or an instance of a task's set,
    /// `<task>/<split>:<index>` (e.g. `paths/heldout:3`). See `gfsclik scenarios --help`.
    #[arg(long, value_name = "ID", value_parser = parse_scenario)]
    pub scenario: ScenarioId,

    /// Gain scheduler: `clik` (hand-tuned gains), `gfs` (fuzzy gain scheduling from a genome) or
    /// `neutral` (gfs with the neutral genome).
    #[arg(long, value_enum, value_name = "NAME")]
    pub controller: Controller,

    /// Genome JSON file for `--controller gfs`. Without it, gfs uses the neutral genome (all
    /// membership functions symmetric, every rule "M"), which gives exactly the hand-tuned gains.
    /// Not allowed with `--controller clik` or `neutral`.
    #[arg(long, value_name = "FILE")]
    pub genome: Option<PathBuf>,

    /// Configuration file (.toml or .json); keys not given keep their defaults, unknown keys are
    /// errors. See `gfsclik config` for every key and its default.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Write the per-step trace as CSV: header
    /// `t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3,xd,yd,x,y,kp,kd`, one row per control step
    /// (t in s, q in rad, dq in rad/s, tau in N·m, positions in m, kp and kd the gain
    /// multipliers K_p/K_p⁰ and K_d/K_d⁰).
    #[arg(long, value_name = "FILE.csv")]
    pub trace: Option<PathBuf>,

    /// Draw the workspace path with arm poses, joint angles, torques, position error and gain
    /// multipliers over time. The format follows the extension: `.svg` or `.png`.
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,

    /// Print the metrics as one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `gfsclik scenarios`.
#[derive(Debug, Args)]
pub struct ScenariosArgs {
    /// Configuration file (.toml or .json): the arm and the Monte Carlo generator (count, seed).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// List every Monte Carlo scenario instead of the first few.
    #[arg(long)]
    pub all: bool,

    /// How many Monte Carlo scenarios (or instances of each set of --task) to list without
    /// --all.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub limit: usize,

    /// List the instances of this task's training and held-out sets instead (`paths`,
    /// `paths-accurate`, `payload` or `conveyor`; the `paper` task's are the scenarios listed
    /// without it).
    #[arg(long, value_name = "NAME", value_parser = parse_task)]
    pub task: Option<TaskName>,

    /// Print the list as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `gfsclik tasks`.
#[derive(Debug, Args)]
pub struct TasksArgs {
    /// Configuration file (.toml or .json): the `[tasks]` section and the Monte Carlo generator.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// List only this task (repeatable): `paper`, `paths`, `paths-accurate`, `payload`,
    /// `conveyor`, `noisy`, `saturated` or `disturbed`.
    #[arg(long, value_name = "NAME", value_parser = parse_task)]
    pub task: Vec<TaskName>,

    /// Also measure each task's headroom for constant gains: plain CLIK, the best constant
    /// (K_p, K_d) multiplier pair on the training set (a 7 × 7 grid in [0.25, 2], 49 episodes
    /// per training instance) and the per-instance oracle of the same grid, on the held-out
    /// sets (and `heldout-ood`).
    #[arg(long)]
    pub headroom: bool,

    /// With --headroom: score on the first N instances of each held-out set (default: all;
    /// the oracle costs 49 episodes per instance).
    #[arg(long, value_name = "N", requires = "headroom")]
    pub headroom_instances: Option<usize>,

    /// Print the list as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `gfsclik config`.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// Configuration file (.toml or .json) to merge over the defaults and check before printing.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Print JSON instead of TOML.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `gfsclik genome`.
#[derive(Debug, Args)]
pub struct GenomeArgs {
    /// Draw the genome uniformly from the normalized space [-1, 1]^62 with this seed.
    #[arg(long, value_name = "SEED", conflicts_with = "normalized")]
    pub random: Option<u64>,

    /// Decode a JSON array of 62 numbers in [-1, 1] (the gym action space) into a genome.
    #[arg(long, value_name = "FILE")]
    pub normalized: Option<PathBuf>,
}

const EXPORT_LONG_ABOUT: &str = "\
Export the genome's two fuzzy systems so that people can read them and fuzzylite can open them.

--fll OUT.fll writes one fuzzylite engine (FLL, fuzzylite 6/7 and pyfuzzylite 8): inputs e in \
[0, 1] and edot in [-1, 1] (each with the ten triangles kp_VS…kp_VL of FIS1 and kd_VS…kd_VL of \
FIS2), outputs kp_scale = u1 and kd_scale = u2 in [0, 1], and the rule blocks kp and kd with 25 \
rules each (Mamdani: min, min, max, centroid). Its descriptions record the input normalisation \
(e_norm, edot_norm) and the gain law K_p = s·u1·K_p0, K_d = s·u2·K_d0 with the configuration's \
numbers (--config). --json OUT.json writes the labelled genome (the format `simulate --genome` \
reads). --samples N also writes our FIS outputs (e, edot, u1, u2) on an N×N grid of inputs to \
--samples-out (default: beside the first output, x.fll → x.samples.json), to compare with \
fuzzylite (python_bindings/tests/fll_check.py, docs/EXPORT.md). --plot OUT.png (or .svg) draws \
the controller sheet: the membership functions of both FIS as in the paper's Fig. 2 (the neutral \
genome faint behind), both rule tables as Table 1 (rows edot, columns e) coloured by output label \
with the share of control steps at which each rule fired, and the control surfaces K_p/K_p0 and \
K_d/K_d0 over (e, edot) with the operating points of the genome's episodes on the training and \
testing scenarios of --config.

Files are written atomically: on any error (bad genome or config, bad output path) nothing is \
written.

Examples:
  gfsclik export --genome best.json --fll best.fll
  gfsclik export --genome best.json --fll best.fll --samples 41
  gfsclik export --genome best.json --plot best.png
  python3 python_bindings/tests/fll_check.py best.fll best.samples.json";

/// Arguments of `gfsclik export`.
#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("export_output").args(["fll", "json", "plot"]).required(true).multiple(true))]
pub struct ExportArgs {
    /// Genome JSON file to export (e.g. a training run's best_genome.json).
    #[arg(long, value_name = "FILE")]
    pub genome: PathBuf,

    /// Configuration file (.toml or .json): the input normalisation, gain scale and hand-tuned
    /// gains recorded in the FLL descriptions.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Write the fuzzylite FLL document here (must end in .fll).
    #[arg(long, value_name = "OUT.fll")]
    pub fll: Option<PathBuf>,

    /// Write the labelled genome JSON here (must end in .json).
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,

    /// Draw the controller sheet here (.png or .svg): the membership functions (the paper's
    /// Fig. 2), both rule tables and the control surfaces K_p/K_p0, K_d/K_d0 over (e, edot)
    /// with the operating points of the genome's training and testing episodes.
    #[arg(long, value_name = "OUT.png")]
    pub plot: Option<PathBuf>,

    /// Engine name in the FLL (default: the genome file's stem).
    #[arg(long, value_name = "NAME")]
    pub name: Option<String>,

    /// Samples of fuzzylite's numeric centroid (`defuzzifier: Centroid N`).
    #[arg(long, value_name = "N", default_value_t = 10_000,
          value_parser = clap::value_parser!(u32).range(2..=1_000_000))]
    pub resolution: u32,

    /// Also write our FIS outputs on an N×N grid of (e, edot), both ranges with their ends.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(2..=2000))]
    pub samples: Option<u64>,

    /// Where --samples writes (must end in .json; default beside the first output,
    /// x.fll → x.samples.json).
    #[arg(long, value_name = "OUT.json", requires = "samples")]
    pub samples_out: Option<PathBuf>,
}

const TRAIN_LONG_ABOUT: &str = "\
Optimize the 62 fuzzy parameters (σ1…σ62: 12 membership-function vertices and 50 rule outputs) \
to minimise the fitness J of eq. 15 on one scenario (--scenario), or the set fitness of a \
task's training set (--task: the mean J over its N instances; see `gfsclik tasks`). The \
optimizer asks for a batch of genomes, gfsclik simulates each one as closed-loop GFS-CLIK \
episodes (in parallel, one thread per core or RAYON_NUM_THREADS / --threads) and tells it the \
fitness values.

The budget counts closed-loop episodes. On a scenario one evaluation is one episode; on a \
task's N-instance training set one evaluation costs N episodes, so the optimizer gets \
budget / N evaluations (the budget must cover at least one), and the progress bar counts \
episodes (evaluations × N). The same --seed gives bit-identical results whatever the number of \
threads. Ctrl-C stops after the current generation and writes a \
valid partial result (exit code 130); a second Ctrl-C aborts without writing.

Optimizers: `ga` (the paper's genetic algorithm, Table 2), `cmaes`, `random`, a plugin found on \
the search path GFSCLIK_PLUGIN_PATH (':'-separated directories), or a path to a plugin library. \
See `gfsclik optimizers` and docs/PLUGINS.md. Hyperparameters come from --optimizer-config \
(.toml or .json, keys as printed by `gfsclik optimizers --json`); unknown keys and out-of-range \
values are errors.

Writes into --out: log.jsonl (one JSON object per generation; log.jsonl.partial while running), \
best_genome.json (labelled; `gfsclik simulate --controller gfs --genome` reads it) and \
result.json (identity, configuration, best fitness, its episode, the anytime curve, timing; \
with --task also `task`, `task_hash`, `episodes`, `episodes_per_evaluation` and `train_set`, \
the best genome against plain CLIK on every training instance). On a task the curve and \
log.jsonl count evaluations, and each log line also has `episodes`. All three are replaced together at the end, so an existing run in --out stays intact until the \
new one is complete.

Examples:
  gfsclik train --optimizer ga --seed 1 --out runs/ga-1
  gfsclik train --optimizer cmaes --budget 2000 --seed 1 --out runs/cmaes-1
  gfsclik train --task paths --optimizer cmaes --budget 3200 --out runs/paths-cmaes-1
  gfsclik train --optimizer ./libmy_optimizer.so --optimizer-config my.toml --out runs/mine";

const EVALUATE_LONG_ABOUT: &str = "\
Score a genome (GFS-CLIK) against plain CLIK (hand-tuned gains) on each --scenario: `train`, \
`test`, `mc:<index>`, or `mc` for the whole Monte Carlo set (monte_carlo.count trajectories, \
default 200). For single scenarios it prints effort, RMSE, J and joint-limit violations of both \
controllers; for `mc` how often the GFS has the lower effort (N/200) and the lower RMSE (M/200), \
as in the paper's Monte Carlo study.

With --task NAME (instead of --scenario): the genome and plain CLIK on the task's training set \
and held-out set (see `gfsclik tasks`): the set fitness (mean J) of both, the medians over the \
instances of the genome's effort and RMSE ratios to plain CLIK on the same instance, on how \
many instances the genome has the lower effort, RMSE and J, and how many instances each \
controller violates a limit on. --plot OUT.png|OUT.svg draws the held-out set: per instance \
the genome's effort ratio against its RMSE ratio, plain CLIK at (1, 1).

Examples:
  gfsclik evaluate --genome runs/ga-1/best_genome.json
  gfsclik evaluate --genome best.json --scenario test --scenario mc --json
  gfsclik evaluate --task paths --genome best.json --plot paths-heldout.png";

const REPRODUCE_LONG_ABOUT: &str = "\
Run the paper's whole protocol and print its tables with the paper's figures beside ours:
  1. train the GFS with the GA of Table 2 (population 20, 100 generations, tournament 4, \
scattered crossover 0.8, mutation 0.3, elitism 0.1) on the training scenario;
  2. plain CLIK vs GFS-CLIK on the training and testing scenarios (RMSE, effort, joint-limit \
violations; Fig. 3-6);
  3. the 200-trajectory Monte Carlo study (effort lower in N/200, RMSE better in M/200; Fig. 7).

Writes into --out: the training run (train/), reproduce.json (every number printed), the \
evolved controller (gfs_controller.json, gfs_controller.fll for fuzzylite) and figures \
(fig2_membership: the evolved membership functions as the paper's Fig. 2; \
fig2_rules_surfaces: its rule tables and control surfaces with the visited operating points; \
fig3-6 per scenario and controller, fig7 Monte Carlo, convergence). The files are staged and \
replaced together at the end, reproduce.json last (an earlier run's figures that this run does \
not write are removed): a folder with reproduce.json holds one run's files.

Examples:
  gfsclik reproduce
  gfsclik reproduce --seed 7 --out out/seed7";

const OPTIMIZERS_LONG_ABOUT: &str = "\
List the optimizers `gfsclik train --optimizer NAME` accepts: the bundled ones (ga, cmaes, \
random) and every plugin library found in the directories of GFSCLIK_PLUGIN_PATH \
(':'-separated), plus any --plugin file, with the plugin ABI version and a description. With \
--json, also every optimizer's default configuration.

Examples:
  gfsclik optimizers
  GFSCLIK_PLUGIN_PATH=./plugins gfsclik optimizers --json";

/// Arguments of `gfsclik bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// The study file (TOML); see above.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,

    /// Output directory (default: the study's `out`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Run only this entry (repeatable); the board still shows every entry.
    #[arg(long, value_name = "ID")]
    pub only: Vec<String>,

    /// Do not run anything: rebuild the board from the records there are.
    #[arg(long)]
    pub report_only: bool,

    /// Do not run anything: fail unless the committed board was made by this code (env and
    /// fitness versions) from this study file (config hash) and from its records: every line
    /// of runs.jsonl a valid record of the plan, one per run key, every planned run recorded,
    /// the board's rows those the records give.
    #[arg(long, conflicts_with_all = ["report_only", "compare", "only"])]
    pub check: bool,

    /// After running, fail unless the records and the board equal those in DIR (wall times
    /// and commit aside): the determinism check of CI.
    #[arg(long, value_name = "DIR")]
    pub compare: Option<PathBuf>,

    /// Worker threads for evaluation (default: RAYON_NUM_THREADS, else one per core). Results do
    /// not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,

    /// The per-run time limit of a run of a plugin library (run in a process of its own): a
    /// run still going after this many seconds is ended and recorded as failed (default
    /// 14400, 4 h; at most 2592000, 30 days; docs/LIMITS.md).
    #[arg(long, value_name = "SECONDS")]
    pub run_timeout: Option<u64>,

    /// Do not show progress on stderr.
    #[arg(long)]
    pub no_progress: bool,

    /// Internal: run only the planned run with this key, in this process, and write its
    /// outcome as JSON to --run-output (how a plugin library's run is isolated from the study).
    #[arg(long, hide = true, value_name = "KEY", requires = "run_output")]
    pub run_one: Option<String>,

    /// Internal: where --run-one writes its outcome.
    #[arg(long, hide = true, value_name = "FILE", requires = "run_one")]
    pub run_output: Option<PathBuf>,

    /// Internal: only load the study and exit (how its plugin libraries' loading is checked
    /// in a process of its own before the study runs).
    #[arg(long, hide = true, conflicts_with = "run_one")]
    pub probe_load: bool,
}

/// Arguments of `gfsclik train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Optimizer: a name from `gfsclik optimizers` (ga, cmaes, random, or a plugin on the
    /// search path) or the path of a plugin library.
    #[arg(long, value_name = "NAME|PATH", default_value = "ga")]
    pub optimizer: String,

    /// Load this plugin library too (repeatable); its optimizer can then be named.
    #[arg(long, value_name = "PATH")]
    pub plugin: Vec<PathBuf>,

    /// Optimizer hyperparameters (.toml or .json); keys not given keep their defaults.
    #[arg(long, value_name = "FILE")]
    pub optimizer_config: Option<PathBuf>,

    /// Scenario whose fitness is minimised: `train`, `test`, `mc:<index>` or a task instance
    /// `<task>/<split>:<index>`.
    #[arg(long, value_name = "ID", value_parser = parse_scenario, default_value = "train")]
    pub scenario: ScenarioId,

    /// Minimise the set fitness of this task's training set instead of one scenario: `paper`,
    /// `paths`, `paths-accurate`, `payload` or `conveyor` (see `gfsclik tasks`). Not with
    /// --scenario.
    #[arg(long, value_name = "NAME", value_parser = parse_task, conflicts_with = "scenario")]
    pub task: Option<TaskName>,

    /// Maximum number of closed-loop episodes (on a task: N per evaluation of an N-instance
    /// training set). The GA of Table 2 stops by itself after 100 generations (1802
    /// evaluations).
    #[arg(long, value_name = "N", default_value_t = 2000)]
    pub budget: u64,

    /// Run seed: the optimizer's only source of randomness.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out/train")]
    pub out: PathBuf,

    /// Environment configuration file (.toml or .json); see `gfsclik config`.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Worker threads for evaluation (default: RAYON_NUM_THREADS, else one per core). Results do
    /// not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,

    /// Do not show progress on stderr.
    #[arg(long)]
    pub no_progress: bool,

    /// Print result.json to stdout instead of a summary table.
    #[arg(long)]
    pub json: bool,
}

/// Where a genome is evaluated: one scenario, or the whole Monte Carlo set.
#[derive(Debug, Clone, PartialEq)]
pub enum EvalTarget {
    /// One scenario.
    One(ScenarioId),
    /// Every Monte Carlo scenario (`mc`).
    MonteCarlo,
}

impl std::fmt::Display for EvalTarget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalTarget::One(id) => write!(f, "{id}"),
            EvalTarget::MonteCarlo => f.write_str("mc"),
        }
    }
}

fn parse_target(s: &str) -> Result<EvalTarget, gfsclik_env::EnvError> {
    if s == "mc" {
        Ok(EvalTarget::MonteCarlo)
    } else {
        s.parse().map(EvalTarget::One)
    }
}

/// Arguments of `gfsclik evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Genome JSON file (e.g. a training run's best_genome.json).
    #[arg(long, value_name = "FILE")]
    pub genome: PathBuf,

    /// Scenario (repeatable): `train`, `test`, `mc:<index>`, a task instance
    /// `<task>/<split>:<index>`, or `mc` for the whole Monte Carlo set. Default: train, test
    /// and mc.
    #[arg(long, value_name = "ID", value_parser = parse_target)]
    pub scenario: Vec<EvalTarget>,

    /// Evaluate on this task's training and held-out sets instead (`paper`, `paths`,
    /// `paths-accurate`, `payload` or `conveyor`; see `gfsclik tasks`). Not with --scenario.
    #[arg(long, value_name = "NAME", value_parser = parse_task, conflicts_with = "scenario")]
    pub task: Option<TaskName>,

    /// With --task: draw the held-out set, the genome's effort ratio against its RMSE ratio to
    /// plain CLIK per instance (`.png` or `.svg`).
    #[arg(long, value_name = "OUT.png|OUT.svg", requires = "task")]
    pub plot: Option<PathBuf>,

    /// Environment configuration file (.toml or .json); see `gfsclik config`.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Worker threads for the Monte Carlo runs (results do not depend on it).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,

    /// Do not show progress on stderr.
    #[arg(long)]
    pub no_progress: bool,

    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `gfsclik reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Seed of the GA run.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out/reproduce")]
    pub out: PathBuf,

    /// GA hyperparameters (.toml or .json) instead of Table 2, e.g. fewer generations for a
    /// quick check. The printed tables say when Table 2 was not used.
    #[arg(long, value_name = "FILE")]
    pub optimizer_config: Option<PathBuf>,

    /// Environment configuration file (.toml or .json); see `gfsclik config`.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Worker threads (results do not depend on it).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,

    /// Do not write figures (faster).
    #[arg(long)]
    pub no_plots: bool,

    /// Do not show progress on stderr.
    #[arg(long)]
    pub no_progress: bool,

    /// Print reproduce.json to stdout instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `gfsclik optimizers`.
#[derive(Debug, Args)]
pub struct OptimizersArgs {
    /// Load this plugin library too (repeatable).
    #[arg(long, value_name = "PATH")]
    pub plugin: Vec<PathBuf>,

    /// Print JSON (with each optimizer's default configuration) instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn parse_scenario(s: &str) -> Result<ScenarioId, gfsclik_env::EnvError> {
    s.parse()
}

fn parse_task(s: &str) -> Result<TaskName, gfsclik_env::EnvError> {
    s.parse()
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }
}
