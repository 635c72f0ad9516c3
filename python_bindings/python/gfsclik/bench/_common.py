"""What every runner of a study's ``sb3`` and ``python`` entries shares: the output a runner
hands back (:class:`RunOutput`), the sets it trains and is evaluated on (:class:`Target`), an
entry checked by the study crate, progress bars, a policy's episodes on a set
(:func:`policy_set_metrics`). Imported by :mod:`gfsclik.bench._runners` and
:mod:`gfsclik.bench._sb3`, importing neither."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np
import numpy.typing as npt

from gfsclik._config import ConfigLike
from gfsclik._core import (
    ConfigError,
    check_entry,
)


@dataclass
class RunOutput:
    """What one (entry, seed) run produced.

    Attributes:
        episodes: closed-loop training episodes spent (``<= budget``).
        stop_reason: ``"budget_exhausted"``, ``"optimizer_finished"`` or ``"interrupted"``.
        curve: ``(training episodes so far, best training-set J of a candidate so far)``: a
            Python optimizer's after every evaluated batch (the driver's curve), an agent's
            after every scoring of its current deterministic policy (every ``budget / 10``
            episodes and at the end); the last point is at ``episodes``.
        solution: ``{"kind": "genome", "genome_raw": [62 floats]}`` or ``{"kind": "policy",
            "algorithm", "env", "decision_interval_steps", "path"}``.
        evaluation: policies only: ``{"train_set": [m, ...], "heldout": [m, ...]}``, one ``m =
            {"fitness", "effort", "rmse", "joint_limit_violated", "tracking_limit_exceeded"}``
            per instance of the run's training and held-out sets, in set order (whole
            trajectories, ``end_on_violation=False``). ``None`` for genomes.
        extra: JSON-able details (env steps, versions, the final deterministic policy's J, an
            agent's ``curve_scores`` and the scoring episodes the budget does not count...).
        wall_s: wall time of the training (not of the evaluation, nor of an agent's curve
            scoring), s.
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


@dataclass(frozen=True)
class Target:
    """What a run trains on and is evaluated on, as the plan gives it.

    Attributes:
        task: the task's name (``"paper"``, ``"paths"``, ...).
        scenario: the ``paper`` task's training scenario (``"train"`` on another task, whose
            training set the envs and ``evaluate_task`` take by the task's name).
        train: the training set's instance names, in order.
        heldout: the held-out set's instance names, in order (a policy is evaluated on both).
    """

    task: str
    scenario: str
    train: Tuple[str, ...]
    heldout: Tuple[str, ...]

    @property
    def is_paper(self) -> bool:
        return self.task == "paper"

    @property
    def label(self) -> str:
        """The run's training target in a file name: the paper's scenario, or the task."""
        return self.scenario if self.is_paper else self.task

    @staticmethod
    def of_run(run: Mapping[str, Any]) -> "Target":
        """The target of a planned run (an element of ``StudyCore.plan()``)."""
        task = str(run["task"])
        return Target(
            task=task,
            scenario=str(run["scenario"]) if task == "paper" else "train",
            train=tuple(run["train_instances"]),
            heldout=tuple(run["heldout_instances"]),
        )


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


#: The metrics a study records of an episode (the record's ``EpisodeMetrics``), taken from the
#: core's episode summary in the env's ``episode_result`` info.
_RECORDED_METRICS = ("fitness", "effort", "rmse", "joint_limit_violated", "tracking_limit_exceeded")


def _metrics(result: Mapping[str, Any]) -> Dict[str, Any]:
    """The recorded metrics of an episode's ``episode_result`` (the native summary)."""
    return {key: result[key] for key in _RECORDED_METRICS}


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
