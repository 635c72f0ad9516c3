"""gfsclik: learned gain scheduling of a redundant 3-DOF arm under closed-loop inverse kinematics.

The Rust core simulates the arm, its CLIK controller and the two fuzzy gain schedulers of
"Improving Redundant Manipulator Control with Genetic Fuzzy Systems"; this package exposes it as

- gymnasium environments, registered on import: ``GfsClik-v0`` (one step = one closed-loop
  episode; the action is a normalized 62-gene genome) and ``GfsClikSchedule-v0`` (the agent is
  the gain scheduler, one step per decision interval), each with a native vector env;
- the model: :class:`Arm`, :class:`Genome`, :func:`simulate`, :func:`evaluate_batch`;
- benchmark tasks (a training set and a held-out set of scenario instances): :func:`tasks`,
  :func:`evaluate_task`, :func:`evaluate_task_instances`, :func:`task_evaluation`, and
  ``task=`` on every environment;
- the Rust optimizers (GA, CMA-ES, random search, any plugin) behind :class:`Optimizer`;
- comparison studies and leaderboards in :mod:`gfsclik.bench` (``python -m gfsclik.bench``).

Every error raised by the package is a :class:`GfsClikError`.
"""

from gfsclik._core import (
    ENV_VERSION,
    FITNESS_VERSION,
    GENOME_LEN,
    OPTIMIZER_ABI_VERSION,
    ActionError,
    ConfigError,
    GenomeError,
    GfsClikError,
    OptimizerError,
    PluginError,
    ResetNeeded,
    StudyError,
    __version__,
)

# --- model: Arm, Genome, simulate, evaluate_batch -------------------------------------------
from gfsclik._core import (
    TRACE_COLUMNS,
    Arm,
    Genome,
    SimulationResult,
    evaluate_batch,
    simulate,
)

# --- benchmark tasks -------------------------------------------------------------------------
from gfsclik._core import evaluate_task, evaluate_task_instances, task_evaluation, tasks

# --- optimizers ------------------------------------------------------------------------------
from gfsclik.optimize import Optimizer, RunResult, available_optimizers, genome_space, run

# --- environments ----------------------------------------------------------------------------
from gfsclik.envs import GfsClikEnv, GfsClikScheduleEnv

# --- vector environments ---------------------------------------------------------------------
# (vector work package; the SB3 adapter lives in gfsclik.sb3, which needs stable-baselines3)
from gfsclik.vector import GfsClikScheduleVectorEnv, GfsClikVectorEnv

from gfsclik._registration import register_envs

register_envs()

__all__ = [
    "ENV_VERSION",
    "FITNESS_VERSION",
    "GENOME_LEN",
    "OPTIMIZER_ABI_VERSION",
    "ActionError",
    "ConfigError",
    "GenomeError",
    "GfsClikError",
    "OptimizerError",
    "PluginError",
    "ResetNeeded",
    "StudyError",
    "__version__",
    "register_envs",
    # model
    "Arm",
    "Genome",
    "SimulationResult",
    "TRACE_COLUMNS",
    "evaluate_batch",
    "simulate",
    # tasks
    "evaluate_task",
    "evaluate_task_instances",
    "task_evaluation",
    "tasks",
    # optimizers
    "Optimizer",
    "RunResult",
    "available_optimizers",
    "genome_space",
    "run",
    # environments
    "GfsClikEnv",
    "GfsClikScheduleEnv",
    # vector environments
    "GfsClikScheduleVectorEnv",
    "GfsClikVectorEnv",
]
