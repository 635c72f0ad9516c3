"""The Python side of the study runner: ``kind = "sb3"`` and ``kind = "python"`` entries.

A runner implements one thing, :func:`train`: it trains a planned run (an element of
``StudyCore.plan()``) on the sets, seed and budget the plan gives, and returns a
:class:`RunOutput`. It builds no set, writes no record and computes no metric: the study
crate evaluates the output and records it.

Every run has a budget in closed-loop **episodes**: one genome evaluation on one scenario (a
step of ``GfsClik-v0``, a candidate of an ask/tell optimizer) is one episode, and so is one
whole episode of ``GfsClikSchedule-v0`` (ended early by a violation or not); a genome
evaluation on an N-instance training set costs N. An ``sb3`` entry trains a
stable-baselines3 agent (:mod:`gfsclik.bench._sb3`), a ``python`` entry drives an ask/tell
optimizer through :func:`gfsclik.optimize.run`, each for exactly ``budget`` episodes (fewer
only if the optimizer finishes or the run is interrupted).

**The curve** is the same quantity for every entry kind (and for plugin runs): the best
training-set J of a candidate so far (the TRUE fitness J, whatever reward an agent is trained
on) against the training episodes spent. A Python optimizer's candidates are scored as it is
told them, the driver's curve (one point per evaluated batch), so its curve costs nothing; an
agent's candidate is its current deterministic policy, scored on the training set every
``budget / 10`` episodes and at the end, in episodes that are not learned from and not counted
in the budget (docs/STUDIES.md, *The curve*).

:func:`run_sb3` and :func:`run_python_optimizer` are the same runners called without a study
(the sets then come from :func:`gfsclik.tasks`, or the paper's layout).
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional

import numpy as np
import numpy.typing as npt

from gfsclik._config import ConfigLike
from gfsclik._core import (
    MAX_BUDGET,
    ConfigError,
    StudyError,
    check_integer,
    evaluate_batch,
    evaluate_task,
    tasks,
)

from ._common import (
    RunOutput,
    Target,
    _checked_spec,
    _rayon_threads,
    policy_set_metrics,
)

__all__ = [
    "RunOutput",
    "Target",
    "policy_set_metrics",
    "run_python_optimizer",
    "run_sb3",
    "train",
]

#: Seeds of a Python optimizer: any 64-bit integer; of an SB3 agent: 32 bits (SB3's seeding).
_SEED_MAX = 2**64 - 1
_SB3_SEED_MAX = 2**32 - 1






def _direct_target(
    task: Any, scenario: str, test_scenario: str, monte_carlo_count: Any, config: ConfigLike
) -> Target:
    """The target of a direct call (no plan): the task's sets from :func:`gfsclik.tasks`; on
    ``paper``, the layout a study gives it (``[scenario]`` and ``[test_scenario, mc:0, …]``)."""
    count = check_integer("monte_carlo_count", monte_carlo_count, 0, _SEED_MAX)
    if task == "paper":
        heldout = [test_scenario] + [f"mc:{i}" for i in range(count)]
        return Target("paper", scenario, (scenario,), tuple(heldout))
    listed = tasks(config)
    for t in listed:
        if t["task"] == task:
            return Target(str(task), "train", tuple(t["train"]), tuple(t["heldout"]))
    raise ConfigError(
        f"invalid parameter `task` = {task!r}: expected one of "
        f"{', '.join(repr(t['task']) for t in listed)}"
    )


def train(
    entry: Mapping[str, Any], run: Mapping[str, Any], settings: Mapping[str, Any], progress: bool
) -> RunOutput:
    """Trains one planned ``sb3`` or ``python`` run.

    Args:
        entry: the run's entry, an element of ``StudyCore.entries()`` (its ``spec`` is the
            entry typed and checked by the study crate).
        run: the planned run, an element of ``StudyCore.plan()``: ``kind``, ``task``,
            ``scenario``, ``seed``, ``train_instances``, ``heldout_instances``, ...
        settings: the study's ``budget`` and env ``config``, and ``policy_dir`` (where an
            agent on the per-step env is saved, or None).
        progress: progress bars on stderr.

    Raises:
        ConfigError: what only Python can see of the entry (see :func:`run_sb3`,
            :func:`run_python_optimizer`).
        StudyError: a run of another kind (plugin runs are the Rust runner's).
    """
    target = Target.of_run(run)
    kind = run["kind"]
    if kind == "sb3":
        return _train_sb3(
            entry["spec"], target, seed=run["seed"], budget=settings["budget"],
            config=settings["config"], progress=progress,
            policy_dir=settings.get("policy_dir"),
        )
    if kind == "python":
        return _train_python(
            entry["spec"], target, seed=run["seed"], budget=settings["budget"],
            config=settings["config"], progress=progress,
        )
    raise StudyError(
        f"entry {run['optimizer']!r} has kind {kind!r}: expected 'sb3' or 'python' (plugin runs "
        "are trained by the Rust runner)"
    )


# --- shared helpers --------------------------------------------------------------------------










# --- policies --------------------------------------------------------------------------------




# --- sb3 entries -----------------------------------------------------------------------------


def _train_sb3(
    entry: Mapping[str, Any],
    target: Target,
    *,
    seed: Any,
    budget: Any,
    config: ConfigLike,
    progress: bool,
    policy_dir: Optional[Path],
) -> RunOutput:
    budget = check_integer("budget", budget, 1, MAX_BUDGET)
    seed = check_integer("seed", seed, 0, _SB3_SEED_MAX)
    from ._sb3 import train_sb3

    return train_sb3(
        entry, target, seed=seed, budget=budget, config=config, progress=progress,
        policy_dir=policy_dir,
    )


def run_sb3(
    entry: Mapping[str, Any],
    *,
    scenario: str,
    seed: int,
    budget: int,
    config: ConfigLike = None,
    test_scenario: str = "test",
    monte_carlo_count: int = 200,
    progress: bool = False,
    policy_dir: Optional[Path] = None,
    task: str = "paper",
) -> RunOutput:
    """Train the ``kind = "sb3"`` entry for exactly ``budget`` episodes on ``scenario`` (task
    ``paper``) or on ``task``'s training set (the env with ``task=``: each episode on an
    instance drawn from the env's seeded stream). A study calls :func:`train` instead, with
    its plan's sets.

    With ``n_envs`` (the default on ``GfsClikSchedule-v0``: 8) the agent trains on the native
    vector env (:class:`gfsclik.sb3.GfsClikSb3VecEnv`, the sub-envs stepped in Rust), so one
    policy forward pass serves ``n_envs`` envs; without, on one gymnasium env. ``device="cpu"``,
    ``seed=seed`` on the model (sub-env ``i`` seeded ``seed + i``) and one torch thread for the
    run (restored after), so the same seed and ``n_envs`` give bit-identical results. A callback
    counts finished episodes across all sub-envs (every step of ``GfsClik-v0``; every ended
    episode of ``GfsClikSchedule-v0``) and stops training exactly at ``budget``: episodes that
    end in the same vector step after the budget's last one are not counted (nor the unfinished
    episodes of the other sub-envs, whose steps the agent may already have learned from: fewer
    than ``n_envs`` episodes). Every ``budget / 10`` episodes it scores the current
    deterministic policy on the training set for the curve (episodes the budget does not count).

    ``GfsClik-v0``: the solution is the genome of the best episode (the action actually passed
    to the env, decoded by ``Genome.from_normalized``); ``extra`` has the final deterministic
    policy's genome and J. On another task the instances differ from episode to episode, so
    the best episode says more about its instance than about the genome: the solution is then
    the final deterministic policy's genome (its action on the first training instance), and
    ``extra`` has its training-set fitness and the best episode's J.
    ``GfsClikSchedule-v0`` (trained with ``end_on_violation=True``): the solution is the final
    policy, evaluated deterministically with ``end_on_violation=False`` on every instance of
    the training set and the held-out set (on ``paper``: ``[scenario]`` and ``[test_scenario,
    mc:0 .. mc:<monte_carlo_count - 1>]``; ``monte_carlo_count`` and ``test_scenario`` are
    the paper task's only), and saved to ``policy_dir / "<id>-<scenario or task>-seed<seed>.zip"``
    (atomically) when ``policy_dir`` is given.

    Raises:
        ConfigError: a bad entry (unknown algorithm, env, reward, policy or hyperparameter; a
            missing, misplaced or non-multiple-of-dt ``decision_interval_ms``; an algorithm that
            cannot handle the action space), budget, seed, Monte Carlo count or task.
    """
    _checked_spec(entry, "sb3")
    check_integer("budget", budget, 1, MAX_BUDGET)
    check_integer("seed", seed, 0, _SB3_SEED_MAX)
    target = _direct_target(task, scenario, test_scenario, monte_carlo_count, config)
    return _train_sb3(
        entry, target, seed=seed, budget=budget, config=config, progress=progress,
        policy_dir=policy_dir,
    )


# --- python entries --------------------------------------------------------------------------


def _load_factory(factory: str, eid: str) -> Callable[..., Any]:
    # The study crate has checked the `module:attribute` form.
    module_name, attr = factory.split(":", 1)
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise ConfigError(
            f"optimizer {eid!r}: key `factory` = {factory!r}: cannot import module "
            f"{module_name!r}: {e}"
        ) from None
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ConfigError(
                f"optimizer {eid!r}: key `factory` = {factory!r}: module {module_name!r} has no "
                f"attribute {attr!r}"
            )
        obj = getattr(obj, part)
    if not callable(obj):
        raise ConfigError(
            f"optimizer {eid!r}: key `factory` = {factory!r} is a {type(obj).__name__}: "
            "expected a callable factory(lower, upper, integer, seed, config)"
        )
    return obj  # type: ignore[no-any-return]


def run_python_optimizer(
    entry: Mapping[str, Any],
    *,
    scenario: str,
    seed: int,
    budget: int,
    config: ConfigLike = None,
    progress: bool = False,
    task: str = "paper",
) -> RunOutput:
    """Drive the ``kind = "python"`` entry's ask/tell optimizer for at most ``budget`` episodes
    on ``scenario`` (task ``paper``) or ``task``'s training set. A study calls :func:`train`
    instead, with its plan's sets.

    The factory is called as ``factory(lower, upper, integer, seed, config)`` with the raw
    genome space of :func:`gfsclik.optimize.genome_space` (and ``budget=budget`` when it has a
    parameter named ``budget``: some optimizers, e.g. Nevergrad's NGOpt, plan for it); the
    optimizer is driven by :func:`gfsclik.optimize.run` (the Rust driver) with ``batch=True``
    and the objective ``evaluate_batch(X, scenario, config=config)``, the driver's budget
    semantics (a batch the budget cuts is evaluated in part and not told). The curve is the
    driver's: a point after every evaluated batch (episodes so far, best J so far), as for a
    plugin run.

    On a task other than ``paper`` the objective is the training-set fitness
    ``evaluate_task(X, task, "train", config=config)`` (``scenario`` is not used): one
    evaluation costs N episodes (N the training set's size), so the optimizer gets
    ``budget // N`` evaluations, the curve's points are at ``k·N`` episodes (k evaluations)
    and ``episodes`` is ``evaluations·N``.

    Raises:
        ConfigError: a bad entry (factory not ``module:attribute``, not importable, not
            callable, not returning an ask/tell object; a config the optimizer refuses), an
            unknown task, a budget below one evaluation.
    """
    _checked_spec(entry, "python")
    target = _direct_target(task, scenario, "test", 0, config)
    return _train_python(
        entry, target, seed=seed, budget=budget, config=config, progress=progress
    )


def _ask_tell_optimizer(
    spec: Mapping[str, Any], seed: int, budget: int
) -> Any:
    """The entry's factory called on the genome space: an object with ``ask`` and ``tell``."""
    from gfsclik.optimize import genome_space

    eid = spec["id"]
    factory = _load_factory(spec["factory"], eid)
    lower, upper, integer = genome_space()
    extra_args = {"budget": budget} if _takes_budget(factory) else {}
    try:
        optimizer = factory(lower, upper, integer, seed, dict(spec["config"]), **extra_args)
    except TypeError as e:
        raise ConfigError(
            f"optimizer {eid!r}: key `factory` = {spec['factory']!r} cannot be called as "
            f"factory(lower, upper, integer, seed, config): {e}"
        ) from e
    if not (callable(getattr(optimizer, "ask", None)) and callable(getattr(optimizer, "tell", None))):
        raise ConfigError(
            f"optimizer {eid!r}: factory {spec['factory']!r} returned a "
            f"{type(optimizer).__name__}: expected an object with ask() and tell(fitness)"
        )
    return optimizer


def _train_python(
    entry: Mapping[str, Any],
    target: Target,
    *,
    seed: Any,
    budget: Any,
    config: ConfigLike,
    progress: bool,
) -> RunOutput:
    """Drives the ``python`` entry (see :func:`run_python_optimizer`) on ``target``."""
    from gfsclik.optimize import run

    spec = _checked_spec(entry, "python")
    budget = check_integer("budget", budget, 1, MAX_BUDGET)
    seed = check_integer("seed", seed, 0, _SEED_MAX)
    per_eval = len(target.train)
    if budget < per_eval:
        raise ConfigError(
            f"invalid budget = {budget}: expected at least {per_eval} closed-loop episodes: "
            f"one evaluation on the training set of {target.task!r} costs {per_eval}"
        )
    optimizer = _ask_tell_optimizer(spec, seed, budget)

    def objective(X: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if target.is_paper:
            return evaluate_batch(X, target.scenario, config=config)
        return evaluate_task(X, target.task, "train", config=config)

    result = run(optimizer, objective, budget // per_eval, batch=True, progress=progress)
    extra: Dict[str, Any] = {
        "optimizer": result.optimizer,
        "generations": result.generations,
        "factory": spec["factory"],
        "config": dict(spec["config"]),
    }
    if not target.is_paper:
        extra.update(
            task=target.task, evaluations=result.evaluations, episodes_per_evaluation=per_eval
        )
    status = getattr(optimizer, "status", None)
    if callable(status):
        try:
            extra["status"] = _jsonable(status())
        except Exception:  # noqa: BLE001 - status is informational only
            pass
    return RunOutput(
        episodes=result.evaluations * per_eval,
        stop_reason=result.stop_reason,
        # The driver's curve, in evaluations: each costs `per_eval` episodes.
        curve=[(int(e) * per_eval, float(j)) for e, j in result.curve],
        solution={"kind": "genome", "genome_raw": [float(v) for v in result.best_x]},
        evaluation=None,
        extra=extra,
        wall_s=result.wall_s,
        threads=_rayon_threads(),
    )


def _takes_budget(factory: Callable[..., Any]) -> bool:
    """Whether the factory has a parameter named ``budget`` (a class: its ``__init__``)."""
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return False
    return "budget" in params




def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    return str(value)

