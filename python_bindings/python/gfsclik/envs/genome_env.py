"""``GfsClik-v0``: one step is one whole closed-loop episode; the action is a genome."""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from gfsclik._config import ConfigLike, config_json
from gfsclik._core import ConfigError, GenomeEnvCore
from gfsclik._seeding import native_seed
from gfsclik.envs.rendering import ArmRenderer, check_render_mode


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
    if not options:
        return None
    unknown = sorted(set(options) - {"scenario"})
    if unknown:
        raise ConfigError(
            f"invalid reset options {unknown}: the only option is 'scenario' "
            "(`train`, `test`, `mc:<index>` or `random`)"
        )
    scenario = options["scenario"]
    if scenario is not None and not isinstance(scenario, str):
        raise ConfigError(
            f"invalid reset option `scenario` = {scenario!r}: expected a scenario name "
            "(`train`, `test`, `mc:<index>` or `random`)"
        )
    return scenario


class GfsClikEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    A redundant planar 3-DOF arm tracks an end-effector reference under closed-loop inverse
    kinematics (CLIK) while two fuzzy inference systems schedule its PD gains, as in
    "Improving Redundant Manipulator Control with Genetic Fuzzy Systems". One episode of this
    environment is **one step**: the agent proposes a whole genetic fuzzy system (a 62-gene
    genome, normalized to [-1, 1]), the Rust core runs the closed-loop simulation of the
    scenario with it (6 s at 1 kHz for the training scenario) and returns its fitness J, the
    paper's eq. 15: the control effort ∫τᵀτ dt plus penalties for joint-limit, tracking and
    divergence violations. It is a contextual bandit: the observation describes the scenario,
    so a policy can adapt the genome to the task.

    ## Action Space

    ``Box(-1.0, 1.0, (62,), float32)``: the genome σ1…σ62 in normalized form (entry
    ``i`` is gene σ(i+1)). Each entry is dimensionless in [-1, 1] and is decoded by the core's
    shared decoder (the one behind :meth:`gfsclik.Genome.from_normalized` and the optimizers):
    real genes map affinely onto their range, rule genes onto five equal bins of the labels
    1…5 (VS, S, M, L, VL). The decoded meaning:

    | Num   | Gene (after decoding)                                     | Decoded range      |
    |-------|-----------------------------------------------------------|--------------------|
    | 0, 1  | FIS1 (K_p) input e: membership vertices a, b              | [0, 0.5], [0.5, 1] |
    | 2, 3  | FIS1 input ė: vertices a, b                               | [-1, 0], [0, 1]    |
    | 4, 5  | FIS1 output (K_p scale): vertices a, b                    | [0, 0.5], [0.5, 1] |
    | 6-11  | the same six vertices for FIS2 (K_d)                      | same               |
    | 12-36 | FIS1 rule outputs, entry 12 + 5·i_e + i_ė                 | label 1…5          |
    | 37-61 | FIS2 rule outputs, entry 37 + 5·i_e + i_ė                 | label 1…5          |

    Inputs e and ė are the normalised error magnitude and its rate (``scheduler.e_norm_m``,
    ``scheduler.edot_norm_mps``); an output u ∈ [0, 1] becomes the gain multiplier
    ``scheduler.gain_scale`` · u (paper: 2). The zero action is the neutral genome (every vertex
    at its midpoint, every rule M), whose gains are exactly the hand-tuned ones: plain CLIK.

    ## Observation Space

    ``Box(low, high, (14,), float32)``: a description of the scenario (constant over the
    episode; ``reset`` and ``step`` return equal, fresh arrays). L is the arm's reach
    (``arm.link_lengths_m`` summed, 0.9 m by default); N_max·dt the longest episode.

    | Num | Observation                           | Min    | Max      | Unit |
    |-----|---------------------------------------|--------|----------|------|
    | 0   | θ1(0), start angle of joint 1         | -4π    | 4π       | rad  |
    | 1   | θ2(0), start angle of joint 2         | -4π    | 4π       | rad  |
    | 2   | θ3(0), start angle of joint 3         | -4π    | 4π       | rad  |
    | 3   | x_d(0), reference x at t = 0          | -1.5 L | 1.5 L    | m    |
    | 4   | y_d(0), reference y at t = 0          | -1.5 L | 1.5 L    | m    |
    | 5   | x_d(T/4)                              | -1.5 L | 1.5 L    | m    |
    | 6   | y_d(T/4)                              | -1.5 L | 1.5 L    | m    |
    | 7   | x_d(T/2)                              | -1.5 L | 1.5 L    | m    |
    | 8   | y_d(T/2)                              | -1.5 L | 1.5 L    | m    |
    | 9   | x_d(3T/4)                             | -1.5 L | 1.5 L    | m    |
    | 10  | y_d(3T/4)                             | -1.5 L | 1.5 L    | m    |
    | 11  | x_d(T), the place point               | -1.5 L | 1.5 L    | m    |
    | 12  | y_d(T)                                | -1.5 L | 1.5 L    | m    |
    | 13  | T, duration of the trajectory         | 0      | N_max·dt | s    |

    (The reference samples are those of control steps ⌊N·i/4⌋ of the N-step episode.)

    ## Rewards

    ``reward = -J`` (``reward="neg_j"``, default) or ``-ln(max(J, 1))`` (``reward="neg_log_j"``,
    which compresses the 10¹⁰-10¹⁶ penalties). The transform changes the reward only: J itself
    is always ``info["fitness"]``, and rankings should use it.

    ## Starting State

    The scenario's start pose, at rest, off the reference path. ``scenario`` picks it:
    ``"train"`` / ``"test"`` (the paper's two), ``"mc:<i>"`` (Monte Carlo trajectory *i* of the
    seeded evaluation set, 0 ≤ i < ``monte_carlo.count``), or ``"random"``: a fresh Monte Carlo
    scenario per reset, generated with a seed drawn from the environment's seeded stream.

    ## Episode End

    Always after one step: ``terminated=True``, ``truncated=False``. A further ``step`` raises
    :class:`gfsclik.ResetNeeded`.

    ## Info

    The episode's metrics (``reset`` returns an empty dict): ``fitness`` (J), ``effort``
    (N²·m²·s), ``rmse`` (m), ``max_position_error`` (m), ``max_velocity_error`` (m/s),
    ``joint_limit_violated``, ``joint_limit`` (joint, time, angle, limits or None),
    ``position_violated`` / ``velocity_violated`` and their first times
    ``position_violation_time_s`` / ``velocity_violation_time_s`` (s or None), ``divergence``
    (time and reason, or None), ``penalties`` (dict of the four penalties), ``steps``,
    ``duration_s`` and ``scenario`` (the scenario id: ``train``, ``mc:17``, ``mc-seed:<seed>``).

    ## Seeding

    ``reset(seed=s)`` seeds ``self.np_random`` (gymnasium's rule) and reseeds the core's ChaCha8
    stream with ``native_seed(self.np_random)`` (``gfsclik._seeding``); ``reset()`` without a
    seed continues the stream (an env never seeded starts from the core's seed 0). Only
    ``scenario="random"`` draws from the stream. The native vector env applies the same rule to
    sub-env *i* with seed ``s + i``.

    ## Arguments

    ```python
    import gymnasium as gym
    env = gym.make("gfsclik:GfsClik-v0", scenario="train", reward="neg_j", config=None,
                   render_mode=None)
    ```

    * ``scenario``: ``"train"`` (default), ``"test"``, ``"mc:<i>"`` or ``"random"``;
      ``reset(options={"scenario": ...})`` overrides it for one episode.
    * ``reward``: ``"neg_j"`` (default) or ``"neg_log_j"``.
    * ``config``: None (the paper's settings), a dict of config sections, or a path to a
      ``.toml`` / ``.json`` config file (as the CLI's ``--config``).
    * ``render_mode``: None, ``"rgb_array"`` (an H×W×3 uint8 frame of the arm, the path it
      followed and the reference) or ``"human"`` (a pygame window). Rendering records the
      episode's trace, which costs a little time per step.

    Invalid actions (wrong shape, integer/boolean dtype, NaN, outside [-1, 1]) raise
    :class:`gfsclik.ActionError` naming the offending entry; nothing is clipped.

    ## Version History

    * v0: initial version (fitness version ``gfsclik.FITNESS_VERSION``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scenario: str = "train",
        reward: str = "neg_j",
        config: ConfigLike = None,
        render_mode: Optional[str] = None,
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self._kwargs: Dict[str, Any] = {
            "scenario": scenario,
            "reward": reward,
            "config": config,
            "render_mode": render_mode,
        }
        self.render_mode = render_mode
        self.spec = _own_spec("GfsClik-v0", self._kwargs)
        self._core = GenomeEnvCore(
            config_json(config), scenario, reward, record_trace=render_mode is not None
        )
        self.action_space = spaces.Box(-1.0, 1.0, (GenomeEnvCore.action_dim,), np.float32)
        low, high = self._core.observation_bounds
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._renderer: Optional[ArmRenderer] = None

    @property
    def scenario_name(self) -> Optional[str]:
        """The current episode's scenario id (``train``, ``mc:17``, ``mc-seed:<seed>``)."""
        return self._core.scenario_name

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode: returns the scenario observation and an empty info dict.

        ``options={"scenario": name}`` runs this episode on another scenario.
        """
        super().reset(seed=seed)
        scenario = _reset_scenario(options)
        obs = self._core.reset(
            native_seed(self.np_random) if seed is not None else None, scenario
        )
        if self.render_mode == "human":
            self.render()
        return obs, {}

    def step(
        self, action: np.ndarray
    ) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Runs the closed-loop episode with the genome ``action``; see the class docstring."""
        out = self._core.step(action)
        if self.render_mode == "human":
            self.render()
        return out

    def render(self) -> Optional[np.ndarray]:
        """The frame (``rgb_array``), or shows it (``human``); None without a render mode."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Pass render_mode="rgb_array" or "human" to the constructor.'
            )
            return None
        if self._renderer is None:
            self._renderer = ArmRenderer(render_fps=self.metadata["render_fps"])
        frame = self._renderer.frame(self._core.render_data())
        if self.render_mode == "human":
            self._renderer.show(frame, "GfsClik-v0")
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
