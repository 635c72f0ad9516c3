"""A stable-baselines3 ``VecEnv`` over the native vector cores (needs ``stable-baselines3``).

>>> from gfsclik.sb3 import make_sb3_vec_env
>>> venv = make_sb3_vec_env("GfsClikSchedule-v0", n_envs=8, seed=0, decision_interval=50)
>>> from stable_baselines3 import PPO
>>> PPO("MlpPolicy", venv, n_steps=64).learn(512)  # doctest: +SKIP

It behaves as ``DummyVecEnv`` of the single envs: a sub-env whose episode ends is reset in the
same step (SB3's convention), its ``infos[i]`` holds the terminal step's info plus
``terminal_observation`` and ``TimeLimit.truncated``; rewards are float32; ``seed(s)`` seeds
sub-env ``i`` with ``s + i`` at the next ``reset()``, the same rule as the gymnasium envs.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Type

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from gfsclik._config import config_json
from gfsclik._core import ConfigError, GenomeVectorCore, ScheduleVectorCore
from gfsclik.vector import GfsClikScheduleVectorEnv, GfsClikVectorEnv, native_sub_env_seeds

__all__ = ["GfsClikSb3VecEnv", "make_sb3_vec_env"]

_ENVS = {
    "GfsClik-v0": GfsClikVectorEnv,
    "GfsClikSchedule-v0": GfsClikScheduleVectorEnv,
}


def _env_id(env_id: str) -> str:
    return env_id.split(":", 1)[1] if ":" in env_id else env_id


class GfsClikSb3VecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``n_envs`` native sub-envs of ``env_id`` (``GfsClik-v0`` or
    ``GfsClikSchedule-v0``, optionally ``gfsclik:``-prefixed); ``kwargs`` are the single env's
    constructor arguments (scenario or task and split, reward / decision_interval,
    end_on_violation, config).

    The sub-envs are native, so ``get_attr`` knows ``render_mode``, ``observation_space``,
    ``action_space``, ``spec``, ``metadata``, ``scenario_name`` and any attribute set with
    ``set_attr``; ``env_method`` calls ``get_wrapper_attr`` and ``scenario_name``; no sub-env is
    wrapped (``env_is_wrapped`` is False for every wrapper).
    """

    def __init__(self, env_id: str, n_envs: int = 1, **kwargs: Any) -> None:
        name = _env_id(env_id)
        if name not in _ENVS:
            raise ConfigError(
                f"invalid parameter `env_id` = {env_id!r}: expected one of {sorted(_ENVS)}"
            )
        kwargs = dict(kwargs)
        if kwargs.pop("render_mode", None) is not None:
            raise ConfigError(
                "invalid parameter `render_mode`: the native SB3 VecEnv does not render; "
                "expected None"
            )
        # The gymnasium class builds the spaces exactly as the single env does.
        template = _ENVS[name](num_envs=1, **kwargs)
        config = config_json(kwargs.pop("config", None))
        if name == "GfsClik-v0":
            self._core: Any = GenomeVectorCore(
                n_envs,
                kwargs.pop("scenario", None),
                kwargs.pop("reward", "neg_j"),
                config,
                "same_step",
                kwargs.pop("task", None),
                kwargs.pop("split", "train"),
            )
        else:
            self._core = ScheduleVectorCore(
                n_envs,
                kwargs.pop("scenario", None),
                kwargs.pop("decision_interval", 1),
                bool(kwargs.pop("end_on_violation", True)),
                config,
                "same_step",
                bool(kwargs.pop("normalize_actions", True)),
                kwargs.pop("reward", "neg_j"),
                kwargs.pop("task", None),
                kwargs.pop("split", "train"),
            )
        self._schedule = name != "GfsClik-v0"
        self._spec = gymnasium.spec(name)
        self._attrs: List[Dict[str, Any]] = [{} for _ in range(int(self._core.num_envs))]
        self._actions: Optional[np.ndarray] = None
        super().__init__(
            int(self._core.num_envs),
            template.single_observation_space,
            template.single_action_space,
        )
        template.close()

    # --- VecEnv API ------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Resets every sub-env (with the seeds set by ``seed()``, used once); returns obs."""
        if any(opt for opt in self._options):
            raise ConfigError(
                f"invalid parameter `options` = {self._options!r}: the native sub-envs take no "
                "reset options"
            )
        obs = self._core.reset(native_sub_env_seeds(list(self._seeds), self.num_envs))
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Stores the actions for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Steps every sub-env: ``(obs, float32 rewards, dones, infos)``."""
        if self._actions is None:
            raise ConfigError("step_wait called without step_async: expected actions first")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info, finished = self._core.step(actions)
        infos: List[Dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if self._schedule:
            keys = [k for k in info if not k.startswith("_")]
            columns = [(k, info[k].tolist()) for k in keys]
            for i, d in enumerate(infos):
                for k, col in columns:
                    d[k] = col[i]
        for index, episode, final_obs in finished:
            d = infos[index]
            if self._schedule:
                d["fitness"] = episode["fitness"]
                d["episode_result"] = episode
            else:
                d.update(episode)
            d["terminal_observation"] = final_obs
        trunc = truncated.tolist()
        term = terminated.tolist()
        for i, d in enumerate(infos):
            d["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        dones = np.logical_or(terminated, truncated)
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Nothing to release (the sub-envs are freed with the object)."""

    def _known_attr(self, i: int, name: str) -> Any:
        if name in self._attrs[i]:
            return self._attrs[i][name]
        if name == "render_mode":
            return None
        if name in ("observation_space", "action_space"):
            return getattr(self, name)
        if name == "spec":
            return self._spec
        if name == "metadata":
            return {"render_modes": []}
        if name == "scenario_name":
            return self._core.scenarios()[i]
        raise AttributeError(f"sub-env {i} of {type(self).__name__} has no attribute {name!r}")

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> List[Any]:
        """The attribute ``attr_name`` of the sub-envs ``indices`` (default all)."""
        if not hasattr(self, "_core"):
            raise AttributeError(attr_name)
        return [self._known_attr(i, attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Stores ``value`` as attribute ``attr_name`` of the sub-envs (read by ``get_attr``)."""
        for i in self._get_indices(indices):
            self._attrs[i][attr_name] = value

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> List[Any]:
        """Calls ``get_wrapper_attr(name)`` or ``scenario_name()`` on the sub-envs."""
        out = []
        for i in self._get_indices(indices):
            if method_name == "get_wrapper_attr":
                out.append(self._known_attr(i, *method_args, **method_kwargs))
            elif method_name == "scenario_name":
                out.append(self._known_attr(i, "scenario_name"))
            else:
                raise AttributeError(
                    f"sub-env {i} of {type(self).__name__} has no method {method_name!r}"
                )
        return out

    def env_is_wrapped(
        self, wrapper_class: Type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> List[bool]:
        """False for every sub-env: native sub-envs carry no gymnasium wrapper."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        """No images: the native sub-envs do not render."""
        return [None for _ in range(self.num_envs)]


def make_sb3_vec_env(
    env_id: str, n_envs: int = 1, seed: Optional[int] = None, **kwargs: Any
) -> GfsClikSb3VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` native sub-envs of ``env_id``, seeded with ``seed`` (sub-env
    ``i`` gets ``seed + i`` at the first ``reset()``) when given."""
    venv = GfsClikSb3VecEnv(env_id, n_envs=n_envs, **kwargs)
    if seed is not None:
        venv.seed(seed)
    return venv

