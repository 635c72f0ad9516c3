"""Comparison studies: every optimizer (GA, CMA-ES, random search and plugins in Rust;
stable-baselines3 agents on both environments; Python ask/tell optimizers such as pycma) on
the same fitness, budget of closed-loop episodes and seeds, and the leaderboard made from them.

Run ``python -m gfsclik.bench --help`` for the study file and the command; docs/STUDIES.md for
a worked example. The plan, records, evaluation and leaderboard are the Rust study runner's
(the same code as ``gfsclik bench``); this package adds the Python runners.
"""

from gfsclik.bench._executors import RayOptions, StudyRunsFailed
from gfsclik.bench._runners import RunOutput, policy_set_metrics, run_python_optimizer, run_sb3
from gfsclik.bench._study import StudyInterrupted, check_study, compare_studies, run_study

__all__ = [
    "RayOptions",
    "RunOutput",
    "StudyRunsFailed",
    "StudyInterrupted",
    "check_study",
    "policy_set_metrics",
    "compare_studies",
    "run_python_optimizer",
    "run_sb3",
    "run_study",
]
