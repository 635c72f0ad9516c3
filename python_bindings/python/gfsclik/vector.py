"""Native vector environments: N sub-envs stepped in Rust, in parallel, interpreter released.

:class:`GfsClikVectorEnv` (``GfsClik-v0``) and :class:`GfsClikScheduleVectorEnv`
(``GfsClikSchedule-v0``) are what ``gymnasium.make_vec(id, num_envs=n,
vectorization_mode="vector_entry_point", **kwargs)`` builds. They equal
``gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make(id, **kwargs)] * n)`` step for step:
the same observations, rewards, terminations, autoresets (gymnasium 1.x ``NEXT_STEP``: the step
after an episode ended resets that sub-env, ignores its action and returns its first
observation with reward 0) and info values, because sub-env ``i`` reset with ``seed=s`` draws its
native seed exactly as the single env reset with ``seed=s + i`` does
(:func:`gfsclik._seeding.sub_env_seeds`).

The sub-envs, autoresets and parallel stepping are the Rust core's
``gfsclik_env::gym::vector::VectorEnv``; every sub-env is independent, so the results are
identical whatever the number of threads (rayon's global pool: set ``RAYON_NUM_THREADS`` before
the first step to choose it).

``info`` follows gymnasium's vector-info layout: every key present in some sub-env is an array
over the sub-envs with a boolean ``_key`` mask; keys present in no sub-env are absent. The
schedule env has ``effort``, ``penalty``, ``time_s``, ``kp``, ``kd`` for every sub-env that
stepped, and on terminal steps ``fitness`` and ``episode_result`` (a dict of arrays of the episode
metrics); the genome env has the episode metrics at the top level on the steps that ran
episodes. Optional metrics that did not happen (absent from a single env's info: no joint-limit
violation, no divergence, ...) are left out, their mask False.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gfsclik._config import ConfigLike, config_json
from gfsclik._core import (
    GENOME_LEN,
    ConfigError,
    GenomeVectorCore,
    ScheduleVectorCore,
)
from gfsclik._seeding import native_seed, sub_env_seeds

__all__ = ["GfsClikVectorEnv", "GfsClikScheduleVectorEnv", "native_sub_env_seeds"]

SeedLike = Union[None, int, Sequence[Optional[int]]]


def native_sub_env_seeds(seed: SeedLike, num_envs: int) -> List[Optional[int]]:
    """The native seeds of ``num_envs`` sub-envs for a vector ``reset(seed=seed)``.

    ``seed`` is ``None`` (every sub-env's stream continues), an int ``s`` (sub-env ``i`` behaves
    as a single env reset with ``seed=s + i``) or a list of one int-or-None per sub-env (as
    :class:`gymnasium.vector.SyncVectorEnv` accepts).
    """
    if seed is None or isinstance(seed, (int, np.integer)):
        return sub_env_seeds(None if seed is None else int(seed), num_envs)
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ConfigError(
            f"invalid parameter `seed` = a list of {len(seeds)} seeds: expected one per "
            f"sub-env ({num_envs}), an int or None"
        )
    return [None if s is None else native_seed(seeding.np_random(int(s))[0]) for s in seeds]


def _without_none(info: Dict[str, Any]) -> Dict[str, Any]:
    """``info`` without its ``None`` entries (recursively), for gymnasium's vector-info merge.

    An episode's optional metrics (``joint_limit``, ``divergence``, the violation times) are
    ``None`` when they did not happen. gymnasium's ``VectorEnv._add_info`` cannot merge ``None``
    in one sub-env with a dict in another (it crashes or corrupts the dict), so the vector info
    leaves such entries out and their ``_key`` mask says which sub-envs have them.
    """
    return {k: _without_none(v) if isinstance(v, dict) else v for k, v in info.items() if v is not None}


def _check_render_mode(render_mode: Optional[str]) -> None:
    if render_mode is not None:
        raise ConfigError(
            f"invalid parameter `render_mode` = {render_mode!r}: the native vector env does not "
            "render; expected None (use vectorization_mode=\"sync\" to render sub-envs)"
        )


def _single_spaces(
    module: str, cls: str, kwargs: Dict[str, Any]
) -> Optional[Tuple[spaces.Space, spaces.Space]]:
    """The single env's (observation, action) spaces, when its class is importable."""
    try:
        mod = __import__(module, fromlist=[cls])
        env_cls = getattr(mod, cls)
    except (ImportError, AttributeError):
        return None
    env = env_cls(**kwargs)
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


class _NativeVectorEnv(VectorEnv):
    """Shared logic of the two native vector envs (not public)."""

    metadata: Dict[str, Any] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    _core: Any

    def _setup(
        self,
        core: Any,
        single_observation_space: spaces.Space,
        single_action_space: spaces.Space,
    ) -> None:
        self._core = core
        self.num_envs = int(core.num_envs)
        self.single_observation_space = single_observation_space
        self.single_action_space = single_action_space
        self.observation_space = batch_space(single_observation_space, self.num_envs)
        self.action_space = batch_space(single_action_space, self.num_envs)
        self.render_mode = None

    def reset(
        self,
        *,
        seed: SeedLike = None,
        options: Optional[Dict[str, Any]] = None,
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Resets every sub-env (or those in ``options["reset_mask"]``); returns ``(obs, info)``.

        ``seed``: ``None`` continues each sub-env's stream; an int ``s`` seeds sub-env ``i`` as a
        single env reset with ``seed=s + i``; a list gives one seed (or ``None``) per sub-env.
        """
        if seed is None or isinstance(seed, (int, np.integer)):
            super().reset(seed=None if seed is None else int(seed))
        seeds = native_sub_env_seeds(seed, self.num_envs)
        mask = None
        if options is not None and not isinstance(options, Mapping):
            raise ConfigError(
                f"invalid parameter `options` = {options!r} (a {type(options).__name__}): "
                "expected None or a dict such as {'reset_mask': mask}"
            )
        if options:
            options = dict(options)
            if "reset_mask" in options:
                mask = options.pop("reset_mask")
                if (
                    not isinstance(mask, np.ndarray)
                    or mask.dtype != np.bool_
                    or mask.shape != (self.num_envs,)
                ):
                    raise ConfigError(
                        f"invalid parameter `options['reset_mask']` = {mask!r}: expected a bool "
                        f"numpy array of shape ({self.num_envs},)"
                    )
                if not mask.any():
                    raise ConfigError(
                        "invalid parameter `options['reset_mask']`: expected at least one True"
                    )
                mask = mask.tolist()
            if options:
                raise ConfigError(
                    f"invalid parameter `options` = {options!r}: the native vector env accepts "
                    "only `reset_mask`"
                )
        obs = self._core.reset(seeds, mask)
        return obs, self._scenario_info({}, mask)

    def step(
        self, actions: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Steps every sub-env: ``(obs, rewards, terminated, truncated, info)`` batched."""
        obs, rewards, terminated, truncated, info, finished = self._core.step(actions)
        for index, episode, _ in finished:
            self._add_info(info, self._episode_info(episode), index)
        return obs, rewards, terminated, truncated, self._scenario_info(info, None)

    def _scenario_info(
        self, info: Dict[str, Any], reset: Optional[List[bool]]
    ) -> Dict[str, Any]:
        """``info`` with ``scenario`` (and its ``_scenario`` mask), as a ``SyncVectorEnv`` of the
        single envs gives it: every sub-env's info names its episode's scenario at reset and on
        every step (the new episode's on an autoreset step); after a masked reset, only the
        reset sub-envs'."""
        names = self._core.scenarios()
        present = [True] * self.num_envs if reset is None else list(reset)
        info["scenario"] = np.array(
            [n if p else None for n, p in zip(names, present)], dtype=object
        )
        info["_scenario"] = np.array(present, dtype=np.bool_)
        return info

    def _episode_info(self, episode: Dict[str, Any]) -> Dict[str, Any]:
        raise NotImplementedError

    def scenarios(self) -> List[Optional[str]]:
        """The scenario name of each sub-env's current episode (``None`` before its first reset)."""
        return list(self._core.scenarios())

    def __repr__(self) -> str:
        return f"{type(self).__name__}(num_envs={self.num_envs})"


class GfsClikVectorEnv(_NativeVectorEnv):
    """``GfsClik-v0`` vectorized natively: each step runs one closed-loop episode per sub-env.

    ## Description
    ``num_envs`` copies of :class:`gfsclik.envs.genome_env.GfsClikEnv` owned and stepped by
    Rust, all episodes of a step in parallel with the interpreter released.

    ## Action Space
    ``Box(-1, 1, (num_envs, 62), float32)``: one normalized genome per sub-env.

    ## Observation Space
    ``(num_envs, 14)`` float32: each sub-env's scenario description (start pose, five points of
    the reference path, duration).

    ## Rewards
    −J of each episode (``reward="neg_j"``), −ln max(J, 1) (``"neg_log_j"``) or −ln(1 + J)
    (``"signed_log"``), as the single env; 0 on autoreset steps.

    ## Episode End
    Every episode lasts one step, so with ``NEXT_STEP`` autoreset the steps alternate between
    running episodes and resetting (actions ignored), exactly as
    :class:`gymnasium.vector.SyncVectorEnv` of the single env.

    ## Arguments
    ``num_envs``; ``scenario`` (``"train"``, default, ``"test"``, ``"mc:<i>"``,
    ``"<task>/<split>:<i>"``, ``"random"``, or a list of one per sub-env) or ``task`` with
    ``split`` (every sub-env draws an instance of the task's set per reset, from its own seeded
    stream; the set is built once and shared by the sub-envs); ``reward`` (``"neg_j"``,
    ``"neg_log_j"`` or ``"signed_log"``); ``config`` (None, dict or .toml/.json path);
    ``render_mode`` must be None.
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Union[None, str, Sequence[str]] = None,
        reward: str = "neg_j",
        config: ConfigLike = None,
        render_mode: Optional[str] = None,
        task: Optional[str] = None,
        split: str = "train",
    ) -> None:
        _check_render_mode(render_mode)
        text = config_json(config)
        core = GenomeVectorCore(num_envs, scenario, reward, text, "next_step", task, split)
        single = None
        if scenario is None or isinstance(scenario, str):
            # The action space does not depend on the scenario (the observation's is taken
            # from the core below): a task's set is not built again.
            single = _single_spaces(
                "gfsclik.envs.genome_env",
                "GfsClikEnv",
                {"scenario": scenario, "reward": reward, "config": config},
            )
        if single is None:
            single = (
                spaces.Box(-np.inf, np.inf, (int(core.observation_dim),), np.float32),
                spaces.Box(-1.0, 1.0, (GENOME_LEN,), np.float32),
            )
        self._setup(core, *single)

    def _episode_info(self, episode: Dict[str, Any]) -> Dict[str, Any]:
        return _without_none(episode)


class GfsClikScheduleVectorEnv(_NativeVectorEnv):
    """``GfsClikSchedule-v0`` vectorized natively: the agent schedules the gains of N arms.

    ## Description
    ``num_envs`` copies of :class:`gfsclik.envs.schedule_env.GfsClikScheduleEnv` owned and
    stepped by Rust in parallel with the interpreter released (about 0.5 µs per sub-env step).

    ## Action Space
    ``Box(-1, 1, (num_envs, 2), float32)``: each sub-env's normalized K_p and K_d multipliers,
    m = (a + 1)·gain_scale/2 (``normalize_actions=False``: the raw multipliers in
    ``[0, gain_scale]``), as the single env.

    ## Observation Space
    ``(num_envs, 13)`` float32: normalized tracking error and its rate, the two FIS inputs, the
    joint angles and speeds and the time fraction of each sub-env; ``(num_envs, 17)`` with
    ``task="conveyor"``, the belt's velocity, the signed time to the hand-over and whether the
    arm holds the object after them (the single env's table; bounds from the core).

    ## Rewards
    r = −τᵀτ·dt summed over the decision interval, minus the penalty of a limit first violated
    (``reward="neg_j"``), or sign(r)·ln(1 + |r|) (``"signed_log"``), as the single env; 0 on
    autoreset steps.

    ## Episode End
    At the end of the trajectory, at a divergence, or (``end_on_violation=True``) at the first
    limit violation; the next step resets that sub-env (``NEXT_STEP``).

    ## Arguments
    ``num_envs``; ``scenario`` (``"train"``, default, ``"test"``, ``"mc:<i>"``,
    ``"<task>/<split>:<i>"``, ``"random"``, or a list of one per sub-env) or ``task`` with
    ``split`` (as :class:`GfsClikVectorEnv`); ``decision_interval`` (control steps per action,
    default 1);
    ``end_on_violation`` (default True); ``normalize_actions`` (default True); ``reward``
    (``"neg_j"``, default, or ``"signed_log"``); ``config``; ``render_mode`` must be None.
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Union[None, str, Sequence[str]] = None,
        decision_interval: int = 1,
        end_on_violation: bool = True,
        config: ConfigLike = None,
        render_mode: Optional[str] = None,
        normalize_actions: bool = True,
        reward: str = "neg_j",
        task: Optional[str] = None,
        split: str = "train",
    ) -> None:
        _check_render_mode(render_mode)
        text = config_json(config)
        core = ScheduleVectorCore(
            num_envs,
            scenario,
            decision_interval,
            bool(end_on_violation),
            text,
            "next_step",
            bool(normalize_actions),
            reward,
            task,
            split,
        )
        single = None
        if scenario is None or isinstance(scenario, str):
            # The action space does not depend on the scenario (the observation's is taken
            # from the core below): a task's set is not built again.
            single = _single_spaces(
                "gfsclik.envs.schedule_env",
                "GfsClikScheduleEnv",
                {
                    "scenario": scenario,
                    "decision_interval": decision_interval,
                    "end_on_violation": end_on_violation,
                    "config": config,
                    "normalize_actions": normalize_actions,
                    "reward": reward,
                },
            )
        if single is None:
            low, high = core.action_bounds
            single = (
                spaces.Box(-np.inf, np.inf, (int(core.observation_dim),), np.float32),
                spaces.Box(np.float32(low), np.float32(high), (2,), np.float32),
            )
        # The observation's length and bounds are the core's: 17 entries on the conveyor task
        # (the belt's), which the single env above, on the default scenario, does not have.
        obs_low, obs_high = core.observation_bounds
        single = (spaces.Box(obs_low, obs_high, dtype=np.float32), single[1])
        self._setup(core, *single)

    def _episode_info(self, episode: Dict[str, Any]) -> Dict[str, Any]:
        # As the single env's terminal info: J at the top level, the metrics under
        # `episode_result` (not `episode`, which RecordEpisodeStatistics and SB3's Monitor own).
        return {"fitness": episode["fitness"], "episode_result": _without_none(episode)}
