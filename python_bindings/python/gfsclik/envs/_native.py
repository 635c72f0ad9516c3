"""What the two single environments share: stepping the native core, rendering, pickling."""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, Mapping, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

from gfsclik._core import ConfigError
from gfsclik._seeding import native_seed
from gfsclik.envs.rendering import ArmRenderer


def _own_spec(env_id: str, kwargs: Dict[str, Any]) -> Optional[EnvSpec]:
    """The registered spec of ``env_id`` with these constructor arguments, so that an env built
    directly (not through ``gymnasium.make``, which sets its own) still knows how to rebuild
    itself, e.g. for the checker's test of the other render modes."""
    registered = gym.registry.get(env_id)
    if registered is None:
        return None
    own = {k: v for k, v in kwargs.items() if k != "render_mode"}
    return dataclasses.replace(registered, kwargs=own)


def _reset_scenario(options: Optional[Dict[str, Any]]) -> Optional[str]:
    """The per-episode scenario override of ``reset(options=...)`` (None = the env's own)."""
    if options is None:
        return None
    if not isinstance(options, Mapping):
        raise ConfigError(
            f"invalid reset options {options!r} (a {type(options).__name__}): expected None or "
            "a dict such as {'scenario': 'test'}"
        )
    if not options:
        return None
    unknown = sorted(set(options) - {"scenario"})
    if unknown:
        raise ConfigError(
            f"invalid reset options {unknown}: the only option is 'scenario' "
            "(`train`, `test`, `mc:<index>`, `<task>/<split>:<index>` or `random`)"
        )
    scenario = options["scenario"]
    if scenario is not None and not isinstance(scenario, str):
        raise ConfigError(
            f"invalid reset option `scenario` = {scenario!r}: expected a scenario name "
            "(`train`, `test`, `mc:<index>`, `<task>/<split>:<index>` or `random`)"
        )
    return scenario


class NativeEnv(gym.Env[np.ndarray, np.ndarray]):
    """Base of :class:`GfsClikEnv` and :class:`GfsClikScheduleEnv` (not public).

    A subclass sets ``_core`` (its native core, with ``step`` and ``render_data``),
    ``_kwargs`` (its constructor arguments, which are all a pickle stores), ``_renderer =
    None`` and ``_env_id`` (the window title).
    """

    _env_id: str
    _core: Any
    _kwargs: Dict[str, Any]
    _renderer: Optional[ArmRenderer]

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode: returns ``(observation, {"scenario": name})``; see the class
        docstring.

        ``options={"scenario": name}`` runs this episode on another scenario.
        """
        super().reset(seed=seed)
        scenario = _reset_scenario(options)
        obs = self._core.reset(
            native_seed(self.np_random) if seed is not None else None, scenario
        )
        if self.render_mode == "human":
            self.render()
        return obs, {"scenario": self._core.scenario_name}

    def step(
        self, action: np.ndarray
    ) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Steps the native core with ``action``; see the class docstring."""
        out = self._core.step(action)
        if self.render_mode == "human":
            self.render()
        return out  # type: ignore[no-any-return]

    def render(self) -> Optional[np.ndarray]:  # type: ignore[override]
        """The frame (``rgb_array``), or shows it (``human``); None without a render mode."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Pass render_mode="rgb_array" or "human" to the constructor.'
            )
            return None
        if self._renderer is None:
            self._renderer = ArmRenderer(render_fps=self.metadata["render_fps"])
        frame = self._renderer.frame(self._core.render_data(), getattr(self._core, "gains", None))
        if self.render_mode == "human":
            self._renderer.show(frame, self._env_id)
            return None
        return frame

    def close(self) -> None:
        """Closes the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> Dict[str, Any]:
        """Pickles the constructor arguments only: an unpickled env is fresh (needs reset)."""
        return dict(self._kwargs)

    def __setstate__(self, state: Dict[str, Any]) -> None:
        """Rebuilds the env from its constructor arguments."""
        self.__init__(**state)  # type: ignore[misc]
