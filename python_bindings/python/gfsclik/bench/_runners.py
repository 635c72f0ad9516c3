"""The Python side of the study runner: ``kind = "sb3"`` and ``kind = "python"`` entries.

Every run has a budget in closed-loop **episodes**: one genome evaluation (a step of
``GfsClik-v0``, a candidate of an ask/tell optimizer) is one episode, and so is one whole episode
of ``GfsClikSchedule-v0`` (ended early by a violation or not). :func:`run_sb3` trains a
stable-baselines3 agent and :func:`run_python_optimizer` drives a Python ask/tell optimizer, each
for exactly ``budget`` episodes (fewer only if the optimizer finishes or the run is
interrupted), and returns a :class:`RunOutput`: the best-so-far curve of the TRUE fitness J
(``info["fitness"]``, whatever reward the agent is trained on), the solution (a genome, or the
trained policy) and, for a policy, its deterministic evaluation on every instance of the
task's training set and held-out set.

``task`` (default ``"paper"``): the benchmark task of the run. On ``paper`` the runners train
on the run's ``scenario`` and a policy is evaluated on ``[scenario]`` and ``[test_scenario,
mc:0, …]``, as the paper does; on another task (``paths``, ``paths-accurate``, ``payload``,
``conveyor``)
they train on the task's training set (:func:`gfsclik.tasks`) and a policy is evaluated on its
training and held-out sets. A Python optimizer's evaluation of a genome on an N-instance set
costs N episodes (:func:`gfsclik.evaluate_task`), so its budget buys ``budget // N``
evaluations.
"""

from __future__ import annotations

import importlib
import inspect
import json
import math
import os
import re
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np
import numpy.typing as npt

from gfsclik._config import ConfigLike
from gfsclik._core import (
    ConfigError,
    Genome,
    check_entry,
    check_integer,
    evaluate_batch,
    evaluate_task,
    tasks,
)

__all__ = [
    "RunOutput",
    "policy_set_metrics",
    "run_sb3",
    "run_python_optimizer",
]

#: The ``GfsClikSchedule-v0`` ``reward=`` (the core's transform) of each ``reward`` of an sb3
#: entry: ``raw`` is the env's untransformed ``neg_j``.
_SCHEDULE_ENV_REWARDS: Dict[str, str] = {"signed_log": "signed_log", "raw": "neg_j"}
#: Constructor arguments the runner sets itself.
_RESERVED_HYPERPARAMETERS = ("policy", "env", "seed", "device", "verbose", "_init_setup_model")


@dataclass
class RunOutput:
    """What one (entry, seed) run produced.

    Attributes:
        episodes: closed-loop episodes spent (``<= budget``).
        stop_reason: ``"budget_exhausted"``, ``"optimizer_finished"`` or ``"interrupted"``.
        curve: ``(episodes so far, best training J so far)``: a point at every improvement
            (the first episode is one), plus the final point at ``episodes``.
        solution: ``{"kind": "genome", "genome_raw": [62 floats]}`` or ``{"kind": "policy",
            "algorithm", "env", "decision_interval_steps", "path"}``.
        evaluation: policies only: ``{"train_set": [m, ...], "heldout": [m, ...]}``, one ``m =
            {"fitness", "effort", "rmse", "joint_limit_violated", "tracking_limit_exceeded"}``
            per instance of the task's training and held-out sets, in set order (whole
            trajectories, ``end_on_violation=False``; on ``paper`` the sets are
            ``[scenario]`` and ``[test_scenario, mc:0, …, mc:<monte_carlo_count − 1>]``).
            ``None`` for genomes.
        extra: JSON-able details (env steps, versions, the final deterministic policy's J...).
        wall_s: wall time of the training (not of the evaluation), s.
        setup_s: wall time of building the agent or optimizer (torch's one-off imports land
            here, not in ``wall_s``), s.
        threads: worker threads of the training: 1 for SB3 on one env (one torch thread); the
            rayon pool's size for ``evaluate_batch`` in Python optimizers and for SB3 on the
            native vector env (which steps its sub-envs on that pool).
    """

    episodes: int
    stop_reason: str
    curve: List[Tuple[int, float]]
    solution: Dict[str, Any]
    evaluation: Optional[Dict[str, Any]]
    extra: Dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    setup_s: float = 0.0
    threads: int = 1

    def to_dict(self) -> Dict[str, Any]:
        """Plain Python values (JSON-serializable)."""
        d = asdict(self)
        d["curve"] = [[int(e), float(j)] for e, j in self.curve]
        return d


# --- shared helpers --------------------------------------------------------------------------


def _check_int(value: Any, what: str, minimum: int, maximum: Optional[int] = None) -> int:
    # The package's one integer rule (`_core.check_integer`); no maximum: any 64-bit count.
    return check_integer(what, value, minimum, 2**64 - 1 if maximum is None else maximum)


def _checked_spec(entry: Any, kind: str) -> Dict[str, Any]:
    """The entry typed and checked by the study crate (``_core.check_entry``, the parser of a
    study file's entries), defaults filled in; a missing ``kind`` is this runner's."""
    if isinstance(entry, Mapping):
        given = entry.get("kind", kind)
        if given != kind:
            raise ConfigError(
                f"optimizer {entry.get('id')!r}: key `kind` = {given!r}: expected {kind!r}"
            )
        entry = {**entry, "kind": kind}
    try:
        text = json.dumps(entry, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"optimizer entry {entry!r} is not plain TOML/JSON data: {e}") from None
    spec: Dict[str, Any] = check_entry(text)
    return spec


class _Progress:
    """A tqdm bar on stderr counting episodes, best J in the postfix (or nothing)."""

    def __init__(
        self, enabled: bool, total: int, desc: str, unit: str = "ep", label: str = "best J"
    ) -> None:
        self.label = label
        self.bar: Any = None
        self.text: Any = None
        if not enabled:
            return
        try:
            from tqdm.auto import tqdm  # type: ignore[import-untyped]
        except ImportError:  # pragma: no cover - tqdm is in the dev env
            from gfsclik.optimize import _TextProgress

            self.text = _TextProgress(total, desc)
            return
        self.bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)

    def update(self, k: int, best: float) -> None:
        postfix = f"{self.label} {best:.6g}"
        if self.bar is not None:
            self.bar.set_postfix_str(postfix, refresh=False)
            self.bar.update(k)
        elif self.text is not None:
            self.text.update(k, postfix)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.text is not None:
            self.text.close()


class _Curve:
    """The best-so-far curve of the true J, one point per improvement; each value recorded
    costs ``per_value`` episodes (an evaluation on an N-instance set costs N)."""

    def __init__(self, per_value: int = 1) -> None:
        self.per_value = per_value
        self.episodes = 0
        self.best = math.inf
        self.points: List[Tuple[int, float]] = []

    def record(self, j: float) -> bool:
        self.episodes += self.per_value
        if not self.points or j < self.best:
            self.best = j
            self.points.append((self.episodes, j))
            return True
        return False

    def final(self) -> List[Tuple[int, float]]:
        out = list(self.points)
        if out and out[-1][0] != self.episodes:
            out.append((self.episodes, self.best))
        return out


#: The metrics a study records of an episode (the record's ``EpisodeMetrics``), taken from the
#: core's episode summary in the env's ``episode_result`` info.
_RECORDED_METRICS = ("fitness", "effort", "rmse", "joint_limit_violated", "tracking_limit_exceeded")


def _metrics(result: Mapping[str, Any]) -> Dict[str, Any]:
    """The recorded metrics of an episode's ``episode_result`` (the native summary)."""
    return {key: result[key] for key in _RECORDED_METRICS}


# --- tasks -----------------------------------------------------------------------------------


def _task_sets(task: Any, config: ConfigLike) -> Tuple[List[str], List[str]]:
    """The instance names of ``task``'s training and held-out sets under ``config``."""
    listed = tasks(config)
    for t in listed:
        if t["task"] == task:
            return list(t["train"]), list(t["heldout"])
    raise ConfigError(
        f"invalid parameter `task` = {task!r}: expected one of "
        f"{', '.join(repr(t['task']) for t in listed)}"
    )


def _paper_sets(
    scenario: str, test_scenario: str, monte_carlo_count: int
) -> Tuple[List[str], List[str]]:
    """The ``paper`` task's sets as a study lays them out: its own training and testing
    scenarios and Monte Carlo count."""
    return [scenario], [test_scenario] + [f"mc:{i}" for i in range(monte_carlo_count)]


def policy_set_metrics(
    predict: Callable[[npt.NDArray[np.float32]], Any],
    names: List[str],
    *,
    task: Optional[str] = None,
    split: str = "heldout",
    decision_interval: int = 1,
    normalize_actions: bool = True,
    config: ConfigLike = None,
    seed: int = 0,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> List[Dict[str, Any]]:
    """The recorded metrics of a per-step policy's episode on every scenario of ``names``, in
    order: whole trajectories of ``GfsClikSchedule-v0`` (``end_on_violation=False``), the
    action ``predict(obs)`` at every decision step.

    ``names`` are scenario names: an instance list of :func:`gfsclik.tasks` (with ``task`` and
    ``split`` set, the env is built on that set, so its instances are taken from the set
    rather than generated again) or any scenarios (``task=None``). The result is what
    :func:`gfsclik.task_evaluation` takes: the policy against plain CLIK on the set, as a
    genome's evaluation.
    """
    import gymnasium as gym

    kwargs: Dict[str, Any] = (
        {"scenario": names[0] if names else None} if task is None else {"task": task, "split": split}
    )
    env = gym.make(
        "GfsClikSchedule-v0",
        decision_interval=decision_interval,
        end_on_violation=False,
        normalize_actions=normalize_actions,
        config=config,
        disable_env_checker=True,
        **kwargs,
    )
    out: List[Dict[str, Any]] = []
    try:
        for name in names:
            obs, _ = env.reset(seed=seed, options={"scenario": name})
            while True:
                obs, _, terminated, truncated, info = env.step(predict(obs))
                if terminated or truncated:
                    break
            m = _metrics(info["episode_result"])
            out.append(m)
            if progress is not None:
                progress(m)
    finally:
        env.close()
    return out


# --- sb3 entries -----------------------------------------------------------------------------


@dataclass
class _Sb3Spec:
    eid: str
    algorithm: str
    env: str
    reward: str
    policy: str
    decision_interval_ms: Optional[float]
    hyperparameters: Dict[str, Any]
    #: Sub-envs of the native vector env (``gfsclik.sb3``); None: one gymnasium env.
    n_envs: Optional[int] = None


def _sb3_spec(entry: Any) -> _Sb3Spec:
    spec = _checked_spec(entry, "sb3")
    interval = spec.get("decision_interval_ms")
    n_envs = spec.get("n_envs")
    return _Sb3Spec(
        n_envs=None if n_envs is None else int(n_envs),
        eid=spec["id"],
        algorithm=spec["algorithm"],
        env=spec["env"],
        reward=spec["reward"],
        policy=spec["policy"],
        decision_interval_ms=None if interval is None else float(interval),
        hyperparameters=dict(spec["hyperparameters"]),
    )


def _control_dt(config: ConfigLike) -> float:
    """The control step dt (s) of this configuration, read from the env itself."""
    import gymnasium as gym

    env = gym.make(
        "GfsClikSchedule-v0", decision_interval=1, config=config, disable_env_checker=True
    )
    try:
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
        return float(info["time_s"])
    finally:
        env.close()


def _decision_interval_steps(spec: _Sb3Spec, config: ConfigLike) -> int:
    assert spec.decision_interval_ms is not None
    dt = _control_dt(config)
    steps = spec.decision_interval_ms * 1e-3 / dt
    k = int(round(steps))
    if k < 1 or abs(steps - k) > 1e-6 * max(1.0, steps):
        raise ConfigError(
            f"optimizer {spec.eid!r}: key `decision_interval_ms` = {spec.decision_interval_ms!r} "
            f"is not a whole number of control steps of dt = {dt * 1e3:g} ms: expected a "
            f"positive multiple of {dt * 1e3:g}"
        )
    return k


def _torch_module_attr(value: Any, module: Any, what: str, eid: str) -> Any:
    if not isinstance(value, str):
        return value
    obj = getattr(module, value, None)
    if obj is None or not inspect.isclass(obj):
        raise ConfigError(
            f"optimizer {eid!r}: hyperparameter `policy_kwargs.{what}` = {value!r} is unknown: "
            f"expected a class name of {module.__name__} (e.g. 'ReLU', 'Tanh' or 'Adam')"
        )
    return obj


def _sb3_kwargs(spec: _Sb3Spec, algo_cls: Any, action_dim: int) -> Dict[str, Any]:
    """The entry's hyperparameters as constructor arguments (TOML values converted)."""
    import torch

    where = f"optimizer {spec.eid!r}"
    params = inspect.signature(algo_cls.__init__).parameters
    valid = [p for p in params if p not in ("self",) + _RESERVED_HYPERPARAMETERS]
    kwargs: Dict[str, Any] = {}
    for key, value in spec.hyperparameters.items():
        if key in _RESERVED_HYPERPARAMETERS:
            raise ConfigError(
                f"{where}: hyperparameter `{key}` = {value!r} is set by the runner: remove it "
                "(the seed comes from the study, the device is the CPU)"
            )
        if key not in params:
            raise ConfigError(
                f"{where}: hyperparameter `{key}` = {value!r} is unknown for "
                f"stable_baselines3.{spec.algorithm}: expected one of {valid}"
            )
        if key == "policy_kwargs":
            if not isinstance(value, Mapping):
                raise ConfigError(
                    f"{where}: hyperparameter `policy_kwargs` = {value!r}: expected a table"
                )
            pk = dict(value)
            if "activation_fn" in pk:
                pk["activation_fn"] = _torch_module_attr(
                    pk["activation_fn"], torch.nn, "activation_fn", spec.eid
                )
            if "optimizer_class" in pk:
                pk["optimizer_class"] = _torch_module_attr(
                    pk["optimizer_class"], torch.optim, "optimizer_class", spec.eid
                )
            value = pk
        elif key == "train_freq" and isinstance(value, list):
            value = tuple(value)
            if (spec.n_envs or 1) > 1 and len(value) == 2 and value[1] == "episode":
                raise ConfigError(
                    f"{where}: hyperparameter `train_freq` = {list(value)!r} counts episodes, "
                    f"which SB3 allows on one env only, but `n_envs` = {spec.n_envs}: expected "
                    "a number of vector steps (e.g. 15: 120 transitions of 8 sub-envs, one "
                    "episode's worth at a decision every 50 ms) or n_envs = 1"
                )
        elif key == "action_noise" and value is not None:
            value = _action_noise(value, action_dim, spec.eid)
        kwargs[key] = value
    return kwargs


def _action_noise(value: Any, dim: int, eid: str) -> Any:
    """``action_noise = {type = "normal" | "ornstein_uhlenbeck", sigma = 0.1}`` (or a sigma)."""
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    kinds = {"normal": NormalActionNoise, "ornstein_uhlenbeck": OrnsteinUhlenbeckActionNoise}
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = {"type": "normal", "sigma": value}
    ok = isinstance(value, Mapping) and set(value) <= {"type", "sigma"}
    kind = value.get("type", "normal") if ok else None
    sigma = value.get("sigma", 0.1) if ok else None
    if (
        not ok
        or kind not in kinds
        or isinstance(sigma, bool)
        or not isinstance(sigma, (int, float))
        or not sigma >= 0
    ):
        raise ConfigError(
            f"optimizer {eid!r}: hyperparameter `action_noise` = {value!r}: expected a sigma "
            f">= 0 or a table {{ type = {' | '.join(repr(k) for k in kinds)}, sigma = <float> }}"
        )
    return kinds[kind](mean=np.zeros(dim), sigma=float(sigma) * np.ones(dim))


def _policy_file_name(eid: str, scenario: str, seed: int) -> str:
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", f"{eid}-{scenario}-seed{seed}")
    return safe + ".zip"


def _save_model_atomically(model: Any, directory: Path, name: str) -> str:
    directory.mkdir(parents=True, exist_ok=True)
    final = directory / name
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp.zip", dir=directory)
    os.close(fd)
    try:
        model.save(tmp)
        os.replace(tmp, final)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return str(final)


def _make_env(
    env_id: str,
    *,
    scenario: str,
    config: ConfigLike,
    reward: str,
    decision_interval: Optional[int] = None,
    end_on_violation: bool = True,
    task: str = "paper",
) -> Any:
    """The training env: on ``scenario`` for the paper task, else on ``task``'s training set."""
    import gymnasium as gym

    where: Dict[str, Any] = (
        {"scenario": scenario} if task == "paper" else {"task": task, "split": "train"}
    )
    if env_id == "GfsClik-v0":
        return gym.make(
            env_id, reward=reward, config=config, disable_env_checker=True, **where
        )
    return gym.make(
        env_id,
        **where,
        decision_interval=decision_interval,
        end_on_violation=end_on_violation,
        config=config,
        reward=_SCHEDULE_ENV_REWARDS[reward],
        disable_env_checker=True,
    )


def _action_recorder() -> Any:
    """The small gymnasium wrapper recording actions (built lazily: gymnasium is imported on
    demand)."""
    import gymnasium as gym

    class ActionRecorder(gym.Wrapper):  # type: ignore[type-arg]
        """Remembers the action actually passed to ``step`` (after SB3's clipping/scaling)."""

        last_action: Optional[npt.NDArray[Any]] = None

        def step(self, action: Any) -> Any:
            self.last_action = np.array(action, copy=True)
            return self.env.step(action)

    return ActionRecorder


def _vec_action_recorder(venv: Any) -> Any:
    """``venv`` wrapped to remember the actions passed to ``step_async`` (SB3's clipped or
    rescaled actions, one row per sub-env)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class VecActionRecorder(VecEnvWrapper):  # type: ignore[misc]
        """Remembers the last actions stepped."""

        last_actions: Optional[npt.NDArray[Any]] = None

        def reset(self) -> Any:
            return self.venv.reset()

        def step_async(self, actions: Any) -> None:
            self.last_actions = np.array(actions, copy=True)
            self.venv.step_async(actions)

        def step_wait(self) -> Any:
            return self.venv.step_wait()

    return VecActionRecorder(venv)


def _make_vec_env(
    spec: _Sb3Spec,
    n_envs: int,
    *,
    scenario: str,
    config: ConfigLike,
    k: Optional[int],
    task: str = "paper",
) -> Any:
    """The native SB3 vector env of ``n_envs`` sub-envs the entry trains on (on ``task``'s
    training set unless the task is ``paper``)."""
    from gfsclik.sb3 import GfsClikSb3VecEnv

    where: Dict[str, Any] = {"scenario": scenario} if task == "paper" else {"task": task}
    if spec.env == "GfsClik-v0":
        return GfsClikSb3VecEnv(
            spec.env, n_envs=n_envs, reward=spec.reward, config=config, **where
        )
    return GfsClikSb3VecEnv(
        spec.env,
        n_envs=n_envs,
        **where,
        decision_interval=k,
        end_on_violation=True,
        config=config,
        reward=_SCHEDULE_ENV_REWARDS[spec.reward],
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
    instance drawn from the env's seeded stream).

    With ``n_envs`` (the default on ``GfsClikSchedule-v0``: 8) the agent trains on the native
    vector env (:class:`gfsclik.sb3.GfsClikSb3VecEnv`, the sub-envs stepped in Rust), so one
    policy forward pass serves ``n_envs`` envs; without, on one gymnasium env. ``device="cpu"``,
    ``seed=seed`` on the model (sub-env ``i`` seeded ``seed + i``) and one torch thread for the
    run (restored after), so the same seed and ``n_envs`` give bit-identical results. A callback
    counts finished episodes across all sub-envs (every step of ``GfsClik-v0``; every ended
    episode of ``GfsClikSchedule-v0``), records each one's true J (``info["fitness"]``) and stops
    training exactly at ``budget``: episodes that end in the same vector step after the
    budget's last one are not counted (nor the unfinished episodes of the other sub-envs, whose
    steps the agent may already have learned from: fewer than ``n_envs`` episodes).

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
    spec = _sb3_spec(entry)
    budget = _check_int(budget, "budget", 1)
    seed = _check_int(seed, "seed", 0, 2**32 - 1)
    monte_carlo_count = _check_int(monte_carlo_count, "monte_carlo_count", 0)
    if task == "paper":
        train_set, heldout = _paper_sets(scenario, test_scenario, monte_carlo_count)
    else:
        train_set, heldout = _task_sets(task, config)

    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    k = _decision_interval_steps(spec, config) if spec.env == "GfsClikSchedule-v0" else None
    algo_cls = getattr(sb3, spec.algorithm)
    ActionRecorder = _action_recorder()

    base = _make_env(
        spec.env,
        scenario=scenario,
        config=config,
        reward=spec.reward,
        decision_interval=k,
        task=task,
    )
    recorder: Any = None
    n_envs = spec.n_envs
    if spec.env == "GfsClik-v0":
        total_timesteps = budget + (n_envs or 0)
    else:
        base.reset(seed=seed)
        # On a task the instances differ in length: the longest bounds every episode.
        decisions = int(
            base.unwrapped.episode_decisions
            if task == "paper"
            else base.unwrapped.max_episode_decisions
        )
        total_timesteps = (budget + (n_envs or 0)) * decisions
    if n_envs is not None:
        base.close()
        env: Any = _make_vec_env(
            spec, n_envs, scenario=scenario, config=config, k=k, task=task
        )
        if spec.env == "GfsClik-v0":
            env = recorder = _vec_action_recorder(env)
    elif spec.env == "GfsClik-v0":
        env = recorder = ActionRecorder(base)
    else:
        # The env's own reward transform (the core's `signed_log` or `neg_j`).
        env = base
    action_dim = int(np.prod(env.action_space.shape))
    kwargs = _sb3_kwargs(spec, algo_cls, action_dim)

    curve = _Curve()
    best_action: List[Optional[npt.NDArray[Any]]] = [None]
    bar: _Progress

    class EpisodeBudget(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            infos = self.locals["infos"]
            dones = self.locals["dones"]
            for i, (done, info) in enumerate(zip(dones, infos)):
                if not done or curve.episodes >= budget:
                    continue
                improved = curve.record(float(info["fitness"]))
                if improved and recorder is not None:
                    if n_envs is None:
                        assert recorder.last_action is not None
                        best_action[0] = recorder.last_action.copy()
                    else:
                        assert recorder.last_actions is not None
                        best_action[0] = recorder.last_actions[i].copy()
                bar.update(1, curve.best)
            return curve.episodes < budget

    old_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    stop_reason = "budget_exhausted"
    try:
        setup_start = time.perf_counter()
        try:
            model = algo_cls(
                spec.policy, env, seed=seed, device="cpu", verbose=0, **kwargs
            )
        except AssertionError as e:
            if "action space" in str(e):
                raise ConfigError(
                    f"optimizer {spec.eid!r}: key `algorithm` = {spec.algorithm!r} cannot handle "
                    f"the action space {env.action_space} of {spec.env}: {e}"
                ) from None
            raise ConfigError(
                f"optimizer {spec.eid!r}: invalid hyperparameters {spec.hyperparameters!r} "
                f"for stable_baselines3.{spec.algorithm}: {e}"
            ) from None
        except (TypeError, ValueError, KeyError) as e:
            raise ConfigError(
                f"optimizer {spec.eid!r}: invalid `policy` = {spec.policy!r} or hyperparameters "
                f"{spec.hyperparameters!r} for stable_baselines3.{spec.algorithm}: {e}"
            ) from None
        setup_s = time.perf_counter() - setup_start
        bar = _Progress(progress, budget, f"{spec.eid} seed {seed}")
        # The training time: model.learn only (building the model costs little, except for
        # torch's one-off imports on the first model of a process, kept out of wall_s).
        start = time.perf_counter()
        try:
            model.learn(total_timesteps=total_timesteps, callback=EpisodeBudget())
        except KeyboardInterrupt:
            if curve.episodes == 0:
                raise
            stop_reason = "interrupted"
        finally:
            bar.close()
        wall_s = time.perf_counter() - start
        if stop_reason != "interrupted" and curve.episodes != budget:
            raise RuntimeError(  # pragma: no cover - total_timesteps always covers the budget
                f"training ended after {curve.episodes} of {budget} episodes"
            )

        extra: Dict[str, Any] = {
            "env_steps": int(model.num_timesteps),
            "algorithm": spec.algorithm,
            "policy": spec.policy,
            "reward": spec.reward,
            "hyperparameters": spec.hyperparameters,
            "n_envs": 1 if n_envs is None else n_envs,
            "sb3_version": str(sb3.__version__),
            "torch_version": str(torch.__version__),
            "best_training_fitness": curve.best,
        }
        if task != "paper":
            extra["task"] = task
        evaluation: Optional[Dict[str, Any]]
        if spec.env == "GfsClik-v0":
            assert best_action[0] is not None
            single = base if n_envs is None else _make_env(
                spec.env, scenario=scenario, config=config, reward=spec.reward, task=task
            )
            options = None if task == "paper" else {"scenario": train_set[0]}
            obs, _ = single.reset(seed=seed, options=options)
            action, _ = model.predict(obs, deterministic=True)
            if single is not base:
                single.close()
            z = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
            final = Genome.from_normalized(z).to_vector()
            extra["final_policy_genome_raw"] = [float(v) for v in final]
            if task == "paper":
                genome = Genome.from_normalized(best_action[0].astype(np.float64)).to_vector()
                extra["final_policy_fitness"] = float(
                    evaluate_batch(final[None, :], scenario, config=config)[0]
                )
            else:
                genome = final
                extra["final_policy_fitness"] = float(
                    evaluate_task(final[None, :], task, "train", config=config)[0]
                )
            solution: Dict[str, Any] = {
                "kind": "genome",
                "genome_raw": [float(v) for v in genome],
            }
            evaluation = None
        else:
            assert k is not None
            path = None
            if policy_dir is not None:
                path = _save_model_atomically(
                    model,
                    Path(policy_dir),
                    _policy_file_name(spec.eid, scenario if task == "paper" else task, seed),
                )
            solution = {
                "kind": "policy",
                "algorithm": spec.algorithm,
                "env": spec.env,
                "decision_interval_steps": k,
                "path": path,
            }
            extra["decision_interval_steps"] = k
            evaluation = _evaluate_policy(
                model,
                spec=spec,
                k=k,
                task=task,
                sets=(train_set, heldout),
                config=config,
                seed=seed,
                progress=progress,
            )
            train_js = [m["fitness"] for m in evaluation["train_set"]]
            extra["final_policy_fitness"] = float(sum(train_js) / len(train_js))
    finally:
        torch.set_num_threads(old_threads)
        env.close()

    return RunOutput(
        episodes=curve.episodes,
        stop_reason=stop_reason,
        curve=curve.final(),
        solution=solution,
        evaluation=evaluation,
        extra=extra,
        wall_s=wall_s,
        setup_s=setup_s,
        threads=1 if n_envs is None else _rayon_threads(),
    )


def _evaluate_policy(
    model: Any,
    *,
    spec: _Sb3Spec,
    k: int,
    task: str,
    sets: Tuple[List[str], List[str]],
    config: ConfigLike,
    seed: int,
    progress: bool,
) -> Dict[str, Any]:
    """The deterministic policy on whole trajectories (``end_on_violation=False``) of every
    instance of the training set and the held-out set, in set order."""
    bar = _Progress(
        progress, len(sets[0]) + len(sets[1]), f"{spec.eid} seed {seed} evaluation",
        "scenario", "J",
    )

    def predict(obs: npt.NDArray[np.float32]) -> Any:
        return model.predict(obs, deterministic=True)[0]

    out: Dict[str, Any] = {}
    try:
        for key, split, names in (("train_set", "train", sets[0]), ("heldout", "heldout", sets[1])):
            out[key] = policy_set_metrics(
                predict,
                names,
                task=None if task == "paper" else task,
                split=split,
                decision_interval=k,
                config=config,
                seed=seed,
                progress=lambda m: bar.update(1, m["fitness"]),
            )
    finally:
        bar.close()
    return out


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
    """Drive the ``kind = "python"`` entry's ask/tell optimizer for at most ``budget`` episodes.

    The factory is called as ``factory(lower, upper, integer, seed, config)`` with the raw
    genome space of :func:`gfsclik.optimize.genome_space` (and ``budget=budget`` when it has a
    parameter named ``budget``: some optimizers, e.g. Nevergrad's NGOpt, plan for it); the
    optimizer is driven by
    :func:`gfsclik.optimize.run` with ``batch=True`` and the objective
    ``evaluate_batch(X, scenario, config=config)``, the Rust driver's budget semantics (a batch
    the budget cuts is evaluated in part and not told). The curve has a point at every
    improving episode (candidates count in batch order) plus the final point.

    On a task other than ``paper`` the objective is the training-set fitness
    ``evaluate_task(X, task, "train", config=config)`` (``scenario`` is not used): one
    evaluation costs N episodes (N the training set's size), so the optimizer gets
    ``budget // N`` evaluations, the curve's points are at ``k·N`` episodes (k the evaluation)
    and ``episodes`` is ``evaluations·N``.

    Raises:
        ConfigError: a bad entry (factory not ``module:attribute``, not importable, not
            callable, not returning an ask/tell object; a config the optimizer refuses), an
            unknown task, a budget below one evaluation.
    """
    from gfsclik.optimize import genome_space, run

    spec = _checked_spec(entry, "python")
    eid = spec["id"]
    budget = _check_int(budget, "budget", 1)
    seed = _check_int(seed, "seed", 0)
    per_eval = 1
    if task != "paper":
        per_eval = len(_task_sets(task, config)[0])
        if budget < per_eval:
            raise ConfigError(
                f"invalid budget = {budget}: expected at least {per_eval} closed-loop episodes: "
                f"one evaluation on the training set of {task!r} costs {per_eval}"
            )
    factory = _load_factory(spec["factory"], eid)
    opt_config = spec["config"]
    lower, upper, integer = genome_space()
    extra_args = {"budget": budget} if _takes_budget(factory) else {}
    try:
        optimizer = factory(lower, upper, integer, seed, dict(opt_config), **extra_args)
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

    values: List[float] = []

    def objective(X: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if task == "paper":
            j = evaluate_batch(X, scenario, config=config)
        else:
            j = evaluate_task(X, task, "train", config=config)
        values.extend(float(v) for v in j)
        return j

    result = run(optimizer, objective, budget // per_eval, batch=True, progress=progress)
    curve = _Curve(per_eval)
    for j in values[: result.evaluations]:
        curve.record(j)
    assert curve.best == result.best_fitness
    extra: Dict[str, Any] = {
        "optimizer": result.optimizer,
        "generations": result.generations,
        "factory": spec["factory"],
        "config": dict(opt_config),
    }
    if task != "paper":
        extra.update(
            task=task, evaluations=result.evaluations, episodes_per_evaluation=per_eval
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
        curve=curve.final(),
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


def _rayon_threads() -> int:
    """The size of rayon's global pool: RAYON_NUM_THREADS, else one per available core."""
    try:
        n = int(os.environ.get("RAYON_NUM_THREADS", "0"))
    except ValueError:
        n = 0
    if n > 0:
        return n
    try:
        return len(os.sched_getaffinity(0))  # type: ignore[attr-defined,unused-ignore]
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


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


def _training_scenario(run: Mapping[str, Any]) -> str:
    """The scenario a run trains on: the `paper` task's own; a generated task trains on its
    training set, named by ``task`` (the runners' ``scenario`` is then unused)."""
    return str(run["scenario"]) if run["task"] == "paper" else "train"


def train(
    entry: Mapping[str, Any], run: Mapping[str, Any], settings: Mapping[str, Any], progress: bool
) -> RunOutput:
    """The runner of ``sb3`` and ``python`` entries: trains planned run ``run`` (an element of
    ``StudyCore.plan()``) of ``entry`` (one of ``StudyCore.entries()``) with the study's
    ``settings`` (``budget``, ``config``, ``test_scenario``, ``monte_carlo_count``,
    ``policy_dir``) and returns its output; the study loop evaluates and records it."""
    if run["kind"] == "sb3":
        return run_sb3(
            entry["spec"],
            scenario=_training_scenario(run),
            task=run["task"],
            seed=run["seed"],
            progress=progress,
            **settings,
        )
    if run["kind"] == "python":
        return run_python_optimizer(
            entry["spec"],
            scenario=_training_scenario(run),
            task=run["task"],
            seed=run["seed"],
            budget=settings["budget"],
            config=settings["config"],
            progress=progress,
        )
    raise ConfigError(  # pragma: no cover - the Rust side knows only these kinds
        f"entry {run['optimizer']!r} has unknown kind {run['kind']!r}: "
        'expected "sb3" or "python"'
    )
