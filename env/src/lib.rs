//! # gfsclik-env
//!
//! The pure core of gfsclik: a 3-DOF planar arm under closed-loop inverse kinematics (CLIK) whose
//! PD gains are scheduled by two fuzzy inference systems, as in "Improving Redundant Manipulator
//! Control with Genetic Fuzzy Systems". No I/O, no Python, no plugins.
//!
//! Data flows one way: [`scenario::Scenario`] → [`episode::PreparedScenario`] → per control step
//! [`control::Clik`] + a [`control::GainScheduler`] + the RK4 [`plant`] → [`episode::EpisodeResult`]
//! (effort, RMSE, violations, fitness J of eq. 15). [`gym`] wraps that as gym-style environments.
//!
//! Developer map: `arm/` kinematics and dynamics; `plant.rs` RK4; `trajectory.rs` reference
//! splines; `scenario.rs` training/testing/Monte Carlo; `control/` CLIK and schedulers;
//! `fuzzy.rs` the Mamdani FIS with exact centroid; `genome.rs` the 62-gene layout and its one
//! shared normalized decoder; `effects.rs` plant and sensor effects (noise, quantization, saturation, friction, pushes, delay; all off by default); `fitness.rs` eq. 15; `episode.rs` the loop; `task.rs` the benchmark tasks (training and held-out sets); `gym/` the envs (`gym/vector.rs` N of them stepped in parallel).
//!
//! ```
//! use gfsclik_env::{config::Config, control::ConstantScheduler, episode, scenario::ScenarioId};
//! let cfg = Config::default();
//! let scenario = ScenarioId::Train.build(&cfg).unwrap();
//! let prepared = episode::PreparedScenario::new(&cfg, &scenario).unwrap();
//! let result = episode::run(&prepared, &mut ConstantScheduler, false);
//! assert!(result.fitness.is_finite());
//! ```

pub mod arm;
pub mod config;
pub mod control;
pub mod effects;
pub mod episode;
pub mod error;
pub mod fitness;
pub mod fll;
pub mod fuzzy;
pub mod genome;
pub mod gym;
pub mod limits;
pub mod plant;
pub mod scenario;
pub mod task;
pub mod trajectory;

pub use error::{EnvError, Result};

/// Version of the environment's dynamics, controller and scenarios. Bump on any change that can
/// alter an episode's result.
pub const ENV_VERSION: &str = "1";
/// Version of the fitness definition (eq. 15, limits and penalties).
pub const FITNESS_VERSION: &str = "1";
