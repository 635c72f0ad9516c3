"""The ``kind = "sb3"`` runner: a stable-baselines3 agent trained for exactly a budget of
closed-loop episodes, on the training set the plan gives (:class:`~gfsclik.bench._runners.Target`).

Imported on demand by :func:`gfsclik.bench._runners.train` and
:func:`~gfsclik.bench._runners.run_sb3` (stable-baselines3 and torch are optional), so its
callback and wrappers are module-level classes, as SB3's own (``common/callbacks.py``).

One function per env kind builds what the agent trains on — :func:`_genome_env`,
:func:`_genome_vec_env`, :func:`_schedule_env`, :func:`_schedule_vec_env` —, :func:`_learn`
trains any of them under the :class:`EpisodeBudget` callback, and
:func:`_genome_agent_output` / :func:`_schedule_agent_output` turn the trained agent into a
solution.

**The curve.** A candidate of an agent is its current deterministic policy; it is scored on the
training set (mean J over the set: a genome env's genome through ``evaluate_batch`` /
``evaluate_task``, a per-step policy through :func:`~gfsclik.bench._runners.policy_set_metrics`)
at the curve's points, episodes ``⌈i · budget / 10⌉`` (i = 1..10: the last is the end of the
run, scored by the solution's own evaluation), and the curve is the best score so far against
the training episodes spent. The scoring episodes are not learned from and not counted in the
budget (as an ask/tell optimizer's evaluations cost nothing beyond the episodes it is told):
``extra["curve_scoring_episodes"]`` counts them and their time is kept out of ``wall_s`` (and
out of the record: ``extra`` is compared between runs, a time is not).
"""

from __future__ import annotations

import inspect
import os
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import gymnasium as gym
import numpy as np
import numpy.typing as npt
import stable_baselines3 as sb3
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.vec_env import VecEnvWrapper

from gfsclik._config import ConfigLike
from gfsclik._core import ConfigError, Genome, evaluate_batch, evaluate_task

from ._common import (
    RunOutput,
    Target,
    _checked_spec,
    _Progress,
    _rayon_threads,
    policy_set_metrics,
)

#: The ``GfsClikSchedule-v0`` ``reward=`` (the core's transform) of each ``reward`` of an sb3
#: entry: ``raw`` is the env's untransformed ``neg_j``.
_SCHEDULE_ENV_REWARDS: Dict[str, str] = {"signed_log": "signed_log", "raw": "neg_j"}
#: Constructor arguments the runner sets itself.
_RESERVED_HYPERPARAMETERS = ("policy", "env", "seed", "device", "verbose", "_init_setup_model")
#: The curve's points: the current policy is scored every ``budget / CURVE_POINTS`` episodes.
CURVE_POINTS = 10


# --- the entry -------------------------------------------------------------------------------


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


def _policy_kwargs(value: Any, where: str, eid: str) -> Dict[str, Any]:
    """``policy_kwargs`` with its torch class names resolved."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: hyperparameter `policy_kwargs` = {value!r}: expected a table")
    pk = dict(value)
    if "activation_fn" in pk:
        pk["activation_fn"] = _torch_module_attr(
            pk["activation_fn"], torch.nn, "activation_fn", eid
        )
    if "optimizer_class" in pk:
        pk["optimizer_class"] = _torch_module_attr(
            pk["optimizer_class"], torch.optim, "optimizer_class", eid
        )
    return pk


def _train_freq(value: Any, spec: _Sb3Spec, where: str) -> Any:
    """``train_freq = [n, "step" | "episode"]`` as SB3's tuple; episodes need one env."""
    if not isinstance(value, list):
        return value
    value = tuple(value)
    if (spec.n_envs or 1) > 1 and len(value) == 2 and value[1] == "episode":
        raise ConfigError(
            f"{where}: hyperparameter `train_freq` = {list(value)!r} counts episodes, "
            f"which SB3 allows on one env only, but `n_envs` = {spec.n_envs}: expected "
            "a number of vector steps (e.g. 15: 120 transitions of 8 sub-envs, one "
            "episode's worth at a decision every 50 ms) or n_envs = 1"
        )
    return value


def _sb3_kwargs(spec: _Sb3Spec, algo_cls: Any, action_dim: int) -> Dict[str, Any]:
    """The entry's hyperparameters as constructor arguments (TOML values converted)."""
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
            value = _policy_kwargs(value, where, spec.eid)
        elif key == "train_freq":
            value = _train_freq(value, spec, where)
        elif key == "action_noise" and value is not None:
            value = _action_noise(value, action_dim, spec.eid)
        kwargs[key] = value
    return kwargs


def _action_noise(value: Any, dim: int, eid: str) -> Any:
    """``action_noise = {type = "normal" | "ornstein_uhlenbeck", sigma = 0.1}`` (or a sigma)."""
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


# --- one run ---------------------------------------------------------------------------------


@dataclass
class _Run:
    """Everything one SB3 run is given: the entry, the plan's target, seed and budget."""

    spec: _Sb3Spec
    target: Target
    seed: int
    budget: int
    config: ConfigLike
    progress: bool
    policy_dir: Optional[Path]
    #: Control steps per decision (``GfsClikSchedule-v0``), else None.
    k: Optional[int] = None

    def where(self) -> Dict[str, Any]:
        """The single env's training source: the paper's scenario or the task's training set."""
        if self.target.is_paper:
            return {"scenario": self.target.scenario}
        return {"task": self.target.task, "split": "train"}

    def vec_where(self) -> Dict[str, Any]:
        """The vector env's training source."""
        if self.target.is_paper:
            return {"scenario": self.target.scenario}
        return {"task": self.target.task}


# --- the env the agent trains on, one function per env kind -----------------------------------


class ActionRecorder(gym.Wrapper):  # type: ignore[type-arg]
    """Remembers the action actually passed to ``step`` (after SB3's clipping/scaling)."""

    last_action: Optional[npt.NDArray[Any]] = None

    def step(self, action: Any) -> Any:
        self.last_action = np.array(action, copy=True)
        return self.env.step(action)

    def action(self, index: int) -> npt.NDArray[Any]:
        """The last action stepped (``index``: the sub-env, always 0 here)."""
        assert self.last_action is not None
        return self.last_action.copy()


class VecActionRecorder(VecEnvWrapper):  # type: ignore[misc]
    """A vector env that remembers the actions passed to ``step_async`` (SB3's clipped or
    rescaled actions, one row per sub-env)."""

    last_actions: Optional[npt.NDArray[Any]] = None

    def reset(self) -> Any:
        return self.venv.reset()

    def step_async(self, actions: Any) -> None:
        self.last_actions = np.array(actions, copy=True)
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        return self.venv.step_wait()

    def action(self, index: int) -> npt.NDArray[Any]:
        """The last action stepped in sub-env ``index``."""
        assert self.last_actions is not None
        return self.last_actions[index].copy()


@dataclass
class _TrainingEnv:
    """What the agent trains on and how many steps cover the budget."""

    env: Any
    total_timesteps: int
    #: The genome env's action recorder (the env itself), else None.
    recorder: Any = None


def _make_genome_env(run: _Run) -> Any:
    return gym.make(
        "GfsClik-v0",
        reward=run.spec.reward,
        config=run.config,
        disable_env_checker=True,
        **run.where(),
    )


def _make_schedule_env(run: _Run) -> Any:
    return gym.make(
        "GfsClikSchedule-v0",
        **run.where(),
        decision_interval=run.k,
        end_on_violation=True,
        config=run.config,
        reward=_SCHEDULE_ENV_REWARDS[run.spec.reward],
        disable_env_checker=True,
    )


def _episode_decisions(env: Any, run: _Run) -> int:
    """Decisions of the longest training episode (on a task the instances differ in length)."""
    env.reset(seed=run.seed)
    unwrapped = env.unwrapped
    if run.target.is_paper:
        return int(unwrapped.episode_decisions)
    return int(unwrapped.max_episode_decisions)


def _genome_env(run: _Run) -> _TrainingEnv:
    """``GfsClik-v0``, one gymnasium env: one step is one episode."""
    env = ActionRecorder(_make_genome_env(run))
    return _TrainingEnv(env, run.budget, env)


def _genome_vec_env(run: _Run, n_envs: int) -> _TrainingEnv:
    """``GfsClik-v0`` as the native vector env of ``n_envs`` sub-envs."""
    from gfsclik.sb3 import GfsClikSb3VecEnv

    _make_genome_env(run).close()  # the entry's env arguments checked as for one env
    venv = GfsClikSb3VecEnv(
        "GfsClik-v0", n_envs=n_envs, reward=run.spec.reward, config=run.config, **run.vec_where()
    )
    env = VecActionRecorder(venv)
    return _TrainingEnv(env, run.budget + n_envs, env)


def _schedule_env(run: _Run) -> _TrainingEnv:
    """``GfsClikSchedule-v0``, one gymnasium env, with its own reward transform."""
    env = _make_schedule_env(run)
    return _TrainingEnv(env, run.budget * _episode_decisions(env, run))


def _schedule_vec_env(run: _Run, n_envs: int) -> _TrainingEnv:
    """``GfsClikSchedule-v0`` as the native vector env of ``n_envs`` sub-envs."""
    from gfsclik.sb3 import GfsClikSb3VecEnv

    probe = _make_schedule_env(run)
    try:
        decisions = _episode_decisions(probe, run)
    finally:
        probe.close()
    env = GfsClikSb3VecEnv(
        "GfsClikSchedule-v0",
        n_envs=n_envs,
        **run.vec_where(),
        decision_interval=run.k,
        end_on_violation=True,
        config=run.config,
        reward=_SCHEDULE_ENV_REWARDS[run.spec.reward],
    )
    return _TrainingEnv(env, (run.budget + n_envs) * decisions)


def _training_env(run: _Run) -> _TrainingEnv:
    n_envs = run.spec.n_envs
    if run.spec.env == "GfsClik-v0":
        return _genome_env(run) if n_envs is None else _genome_vec_env(run, n_envs)
    return _schedule_env(run) if n_envs is None else _schedule_vec_env(run, n_envs)


# --- the curve and the budget ------------------------------------------------------------------


class CurveScorer:
    """The run's curve: ``score(model)`` (the current deterministic policy's mean J over the
    training set, costing ``cost`` episodes that the budget does not count) at episodes
    ``⌈i · budget / CURVE_POINTS⌉``, best so far."""

    def __init__(self, budget: int, score: Callable[[Any], float], cost: int) -> None:
        self.points = sorted({-(-i * budget // CURVE_POINTS) for i in range(1, CURVE_POINTS + 1)})
        self.score = score
        self.cost = cost
        #: ``(episodes, J)`` of every scoring, in order (not best-so-far).
        self.scores: List[Tuple[int, float]] = []
        self.scoring_episodes = 0
        self.scoring_s = 0.0

    def due(self, episodes: int) -> bool:
        """Whether a point at or below ``episodes`` has not been scored yet."""
        done = self.scores[-1][0] if self.scores else 0
        return any(done < p <= episodes for p in self.points)

    def score_now(self, episodes: int, model: Any) -> None:
        """Scores the current policy at ``episodes`` (the scoring episodes not counted)."""
        start = time.perf_counter()
        self.add(episodes, self.score(model))
        self.scoring_episodes += self.cost
        self.scoring_s += time.perf_counter() - start

    def add(self, episodes: int, j: float) -> None:
        """A score of ``episodes``: the final evaluation's, or one just measured (the final
        one replaces a scoring at the same count, of the same policy)."""
        if self.scores and self.scores[-1][0] == episodes:
            self.scores.pop()
        self.scores.append((episodes, float(j)))

    def curve(self) -> List[Tuple[int, float]]:
        """Best score so far at each scoring."""
        out: List[Tuple[int, float]] = []
        for e, j in self.scores:
            out.append((e, j if not out or j < out[-1][1] else out[-1][1]))
        return out


class EpisodeBudget(BaseCallback):  # type: ignore[misc]
    """Counts the episodes that end across all sub-envs and stops training exactly at
    ``budget`` (episodes ending in the same vector step after the budget's last one are not
    counted); remembers the best episode (its J, and through ``recorder`` its action); has
    ``scorer`` score the current policy at the curve's points before the last."""

    def __init__(
        self, budget: int, scorer: CurveScorer, bar: _Progress, recorder: Any = None
    ) -> None:
        super().__init__()
        self.budget = budget
        self.scorer = scorer
        self.bar = bar
        self.recorder = recorder
        self.episodes = 0
        self.best_episode_j = float("inf")
        self.best_action: Optional[npt.NDArray[Any]] = None

    def _on_step(self) -> bool:
        for i, (done, info) in enumerate(zip(self.locals["dones"], self.locals["infos"])):
            if not done or self.episodes >= self.budget:
                continue
            self.episodes += 1
            j = float(info["fitness"])
            if self.episodes == 1 or j < self.best_episode_j:
                self.best_episode_j = j
                if self.recorder is not None:
                    self.best_action = self.recorder.action(i)
            self.bar.update(1, self.best_episode_j)
        if self.episodes < self.budget and self.scorer.due(self.episodes):
            self.scorer.score_now(self.episodes, self.model)
        return self.episodes < self.budget


def _learn(
    run: _Run, training: _TrainingEnv, scorer: CurveScorer
) -> Tuple[Any, EpisodeBudget, Dict[str, Any]]:
    """Builds the agent on ``training`` and trains it under :class:`EpisodeBudget`. Returns
    the model, the callback and the timing (``setup_s``, ``wall_s``, ``stop_reason``)."""
    spec = run.spec
    algo_cls = getattr(sb3, spec.algorithm)
    env = training.env
    kwargs = _sb3_kwargs(spec, algo_cls, int(np.prod(env.action_space.shape)))
    setup_start = time.perf_counter()
    try:
        model = algo_cls(spec.policy, env, seed=run.seed, device="cpu", verbose=0, **kwargs)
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
    bar = _Progress(
        run.progress, run.budget, f"{spec.eid} seed {run.seed}", label="best episode J"
    )
    budget = EpisodeBudget(run.budget, scorer, bar, training.recorder)
    stop_reason = "budget_exhausted"
    # The training time: model.learn only (building the model costs little, except for
    # torch's one-off imports on the first model of a process, kept out of wall_s), without
    # the curve's scoring.
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=training.total_timesteps, callback=budget)
    except KeyboardInterrupt:
        if budget.episodes == 0:
            raise
        stop_reason = "interrupted"
    finally:
        bar.close()
    wall_s = time.perf_counter() - start - scorer.scoring_s
    if stop_reason != "interrupted" and budget.episodes != run.budget:
        raise RuntimeError(  # pragma: no cover - total_timesteps always covers the budget
            f"training ended after {budget.episodes} of {run.budget} episodes"
        )
    return model, budget, {"setup_s": setup_s, "wall_s": wall_s, "stop_reason": stop_reason}


def _extra(run: _Run, model: Any, budget: EpisodeBudget) -> Dict[str, Any]:
    spec = run.spec
    extra: Dict[str, Any] = {
        "env_steps": int(model.num_timesteps),
        "algorithm": spec.algorithm,
        "policy": spec.policy,
        "reward": spec.reward,
        "hyperparameters": spec.hyperparameters,
        "n_envs": 1 if spec.n_envs is None else spec.n_envs,
        "sb3_version": str(sb3.__version__),
        "torch_version": str(torch.__version__),
        "best_training_fitness": budget.best_episode_j,
    }
    if not run.target.is_paper:
        extra["task"] = run.target.task
    return extra


def _output(
    run: _Run,
    budget: EpisodeBudget,
    scorer: CurveScorer,
    timing: Dict[str, Any],
    solution: Dict[str, Any],
    evaluation: Optional[Dict[str, Any]],
    extra: Dict[str, Any],
) -> RunOutput:
    extra["curve_scores"] = [[e, j] for e, j in scorer.scores]
    extra["curve_scoring_episodes"] = scorer.scoring_episodes
    return RunOutput(
        episodes=budget.episodes,
        stop_reason=timing["stop_reason"],
        curve=scorer.curve(),
        solution=solution,
        evaluation=evaluation,
        extra=extra,
        wall_s=timing["wall_s"],
        setup_s=timing["setup_s"],
        threads=1 if run.spec.n_envs is None else _rayon_threads(),
    )


# --- genome env agents ------------------------------------------------------------------------


class _GenomePolicy:
    """The genome env agent's deterministic genome: its action on the first training instance
    (the paper's scenario), decoded, and that genome's mean J over the training set."""

    def __init__(self, run: _Run) -> None:
        self.run = run
        env = _make_genome_env(run)
        try:
            options = None if run.target.is_paper else {"scenario": run.target.train[0]}
            self.obs, _ = env.reset(seed=run.seed, options=options)
        finally:
            env.close()

    def genome(self, model: Any) -> npt.NDArray[np.float64]:
        action, _ = model.predict(self.obs, deterministic=True)
        z = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return Genome.from_normalized(z).to_vector()

    def fitness(self, genome: npt.NDArray[np.float64]) -> float:
        target, config = self.run.target, self.run.config
        if target.is_paper:
            return float(evaluate_batch(genome[None, :], target.scenario, config=config)[0])
        return float(evaluate_task(genome[None, :], target.task, "train", config=config)[0])

    def score(self, model: Any) -> float:
        return self.fitness(self.genome(model))


def _genome_agent_output(run: _Run) -> RunOutput:
    """An agent on ``GfsClik-v0`` (one env or the vector env). The solution is a genome: on
    ``paper`` the action of the best episode, on another task the final deterministic
    policy's genome (an episode's J says more about its instance than about the genome)."""
    policy = _GenomePolicy(run)
    training = _training_env(run)
    scorer = CurveScorer(run.budget, policy.score, len(run.target.train))
    try:
        model, budget, timing = _learn(run, training, scorer)
        extra = _extra(run, model, budget)
        final = policy.genome(model)
        extra["final_policy_genome_raw"] = [float(v) for v in final]
        extra["final_policy_fitness"] = policy.fitness(final)
        scorer.add(budget.episodes, extra["final_policy_fitness"])
        if run.target.is_paper:
            assert budget.best_action is not None
            genome = Genome.from_normalized(budget.best_action.astype(np.float64)).to_vector()
        else:
            genome = final
    finally:
        training.env.close()
    solution = {"kind": "genome", "genome_raw": [float(v) for v in genome]}
    return _output(run, budget, scorer, timing, solution, None, extra)


# --- per-step agents --------------------------------------------------------------------------


def _predictor(model: Any) -> Callable[[npt.NDArray[np.float32]], Any]:
    def predict(obs: npt.NDArray[np.float32]) -> Any:
        return model.predict(obs, deterministic=True)[0]

    return predict


def _set_fitness(
    run: _Run,
    model: Any,
    split: str,
    names: Any,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> List[Dict[str, Any]]:
    """The deterministic policy's metrics on every instance of ``names`` (whole trajectories)."""
    return policy_set_metrics(
        _predictor(model),
        list(names),
        task=None if run.target.is_paper else run.target.task,
        split=split,
        decision_interval=int(run.k or 1),
        config=run.config,
        seed=run.seed,
        progress=progress,
    )


def _mean_j(metrics: List[Dict[str, Any]]) -> float:
    js = [m["fitness"] for m in metrics]
    return float(sum(js) / len(js))


def _evaluate_policy(run: _Run, model: Any) -> Dict[str, Any]:
    """The deterministic policy on whole trajectories (``end_on_violation=False``) of every
    instance of the training set and the held-out set, in set order."""
    target = run.target
    bar = _Progress(
        run.progress, len(target.train) + len(target.heldout),
        f"{run.spec.eid} seed {run.seed} evaluation", "scenario", "J",
    )
    out: Dict[str, Any] = {}
    try:
        for key, split, names in (("train_set", "train", target.train),
                                  ("heldout", "heldout", target.heldout)):
            out[key] = _set_fitness(run, model, split, names, lambda m: bar.update(1, m["fitness"]))
    finally:
        bar.close()
    return out


def _schedule_agent_output(run: _Run) -> RunOutput:
    """An agent on ``GfsClikSchedule-v0`` (trained with ``end_on_violation=True``). The
    solution is the final policy, evaluated on both sets and saved to ``policy_dir``."""
    training = _training_env(run)
    scorer = CurveScorer(
        run.budget, lambda model: _mean_j(_set_fitness(run, model, "train", run.target.train)),
        len(run.target.train),
    )
    try:
        model, budget, timing = _learn(run, training, scorer)
        extra = _extra(run, model, budget)
        path = None
        if run.policy_dir is not None:
            name = _policy_file_name(run.spec.eid, run.target.label, run.seed)
            path = _save_model_atomically(model, Path(run.policy_dir), name)
        assert run.k is not None
        solution = {
            "kind": "policy",
            "algorithm": run.spec.algorithm,
            "env": run.spec.env,
            "decision_interval_steps": run.k,
            "path": path,
        }
        extra["decision_interval_steps"] = run.k
        evaluation = _evaluate_policy(run, model)
        extra["final_policy_fitness"] = _mean_j(evaluation["train_set"])
        scorer.add(budget.episodes, extra["final_policy_fitness"])
    finally:
        training.env.close()
    return _output(run, budget, scorer, timing, solution, evaluation, extra)


def train_sb3(
    entry: Any,
    target: Target,
    *,
    seed: int,
    budget: int,
    config: ConfigLike,
    progress: bool,
    policy_dir: Optional[Path],
) -> RunOutput:
    """Trains the ``sb3`` entry (see :func:`gfsclik.bench._runners.run_sb3`) on ``target``;
    ``seed`` and ``budget`` checked by the caller."""
    spec = _sb3_spec(entry)
    run = _Run(spec, target, seed, budget, config, progress, policy_dir)
    if spec.env == "GfsClikSchedule-v0":
        run.k = _decision_interval_steps(spec, config)
    old_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        if spec.env == "GfsClik-v0":
            return _genome_agent_output(run)
        return _schedule_agent_output(run)
    finally:
        torch.set_num_threads(old_threads)
