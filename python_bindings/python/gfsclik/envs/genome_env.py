"""``GfsClik-v0``: one step is one whole closed-loop episode; the action is a genome."""

from __future__ import annotations

from typing import Any, Dict, List, Optional

import numpy as np
from gymnasium import spaces

from gfsclik._config import ConfigLike, config_json
from gfsclik._core import GenomeEnvCore
from gfsclik.envs._native import NativeEnv, _own_spec
from gfsclik.envs.rendering import RENDER_MODES, ArmRenderer, check_render_mode


class GfsClikEnv(NativeEnv):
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

    One of the core's reward transforms (``gfsclik_env::gym::RewardTransform``) of the episode's
    fitness J:

    | ``reward=``            | Reward            | Note                                           |
    |------------------------|-------------------|------------------------------------------------|
    | ``"neg_j"`` (default)  | −J                |                                                |
    | ``"neg_log_j"``        | −ln(max(J, 1))    | compresses the 10¹⁰-10¹⁶ penalties to ~23-37   |
    | ``"signed_log"``       | −ln(1 + J)        | sign(r)·ln(1 + \\|r\\|) of r = −J, as the per-step env's |

    The transform changes the reward only: J itself is always ``info["fitness"]``, and rankings
    should use it.

    ## Starting State

    The scenario's start pose, at rest, off the reference path. ``scenario`` picks it:
    ``"train"`` / ``"test"`` (the paper's two), ``"mc:<i>"`` (Monte Carlo trajectory *i* of the
    seeded evaluation set, 0 ≤ i < ``monte_carlo.count``), ``"<task>/<split>:<i>"`` (instance *i*
    of a benchmark task's set, :func:`gfsclik.tasks` lists them), or ``"random"``: a fresh Monte
    Carlo scenario per reset, generated with a seed drawn from the environment's seeded stream.

    Or ``task`` (``"paper"``, ``"paths"``, ``"paths-accurate"``, ``"payload"``,
    ``"conveyor"``) with ``split``
    (``"train"``, default, or ``"heldout"`` for evaluation): the set is built once, when the
    env is, and each reset draws an instance of it uniformly from the environment's seeded
    stream (``info["scenario"]`` and :attr:`scenario_name` name it, e.g. ``paths/train:3``;
    :attr:`instances` lists the set). The observation describes the instance drawn, as
    above, so a policy can adapt to it. The instance's rules are the task's: in
    ``paths-accurate`` the position penalty also applies above the instance's RMSE limit, in
    ``payload`` the plant carries an unknown payload and mass errors, in ``conveyor`` the
    reference meets a point moving on a belt and the plant carries the object between pick and
    place (the belt's state is not in the observation: the reference samples are).

    ## Episode End

    Always after one step: ``terminated=True``, ``truncated=False``. A further ``step`` raises
    :class:`gfsclik.ResetNeeded`.

    ## Info

    ``reset`` returns ``{"scenario": name}`` (the episode's scenario id, as below). After
    the step, the episode's metrics: ``fitness`` (J), ``effort``
    (N²·m²·s), ``rmse`` (m), ``max_position_error`` (m), ``max_velocity_error`` (m/s),
    ``joint_limit_violated``, ``joint_limit`` (joint, time, angle, limits or None),
    ``position_violated`` / ``velocity_violated`` and their first times
    ``position_violation_time_s`` / ``velocity_violation_time_s`` (s or None), ``divergence``
    (time and reason, or None), ``tracking_limit_exceeded`` (a tracking limit exceeded or the
    run diverged: the core's ``EpisodeResult::summary``, what studies record), ``penalties`` (dict of the four penalties), ``steps``,
    ``duration_s`` and ``scenario`` (the scenario id: ``train``, ``mc:17``, ``mc-seed:<seed>``,
    or a task's instance ``paths/train:3``).

    ## Seeding

    ``reset(seed=s)`` seeds ``self.np_random`` (gymnasium's rule) and reseeds the core's ChaCha8
    stream with ``native_seed(self.np_random)`` (``gfsclik._seeding``); ``reset()`` without a
    seed continues the stream (an env never seeded starts from the core's seed 0). Only
    ``scenario="random"`` and ``task=`` draw from the stream (one draw per reset). The native
    vector env applies the same rule to sub-env *i* with seed ``s + i``.

    ## Arguments

    ```python
    import gymnasium as gym
    env = gym.make("gfsclik:GfsClik-v0", scenario="train", reward="neg_j", config=None,
                   render_mode=None)
    env = gym.make("gfsclik:GfsClik-v0", task="paths")          # a task's training set
    ```

    * ``scenario``: ``"train"`` (default), ``"test"``, ``"mc:<i>"``, ``"<task>/<split>:<i>"`` or
      ``"random"``; ``reset(options={"scenario": ...})`` overrides it for one episode (an
      instance of the env's own set is taken from the set, not generated again).
    * ``task``: a benchmark task, instead of ``scenario`` (giving both is a
      :class:`gfsclik.ConfigError`); ``split``: its ``"train"`` (default) or ``"heldout"`` set
      (``"heldout-ood"`` too on ``noisy``, ``saturated`` and ``disturbed``).
    * ``reward``: ``"neg_j"`` (default), ``"neg_log_j"`` or ``"signed_log"`` (see Rewards).
    * ``config``: None (the paper's settings), a dict of config sections, or a path to a
      ``.toml`` / ``.json`` config file (as the CLI's ``--config``).
    * ``render_mode``: None, ``"rgb_array"`` (an H×W×3 uint8 frame of the arm, the path it
      followed and the reference; on the conveyor task also the belt and the object while the
      belt carries it) or ``"human"`` (a pygame window). Rendering records the
      episode's trace, which costs a little time per step.

    Invalid actions (wrong shape, integer/boolean dtype, NaN, outside [-1, 1]) raise
    :class:`gfsclik.ActionError` naming the offending entry; nothing is clipped.

    ## Version History

    * v0: initial version (fitness version ``gfsclik.FITNESS_VERSION``).
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}
    _env_id = "GfsClik-v0"

    def __init__(
        self,
        scenario: Optional[str] = None,
        reward: str = "neg_j",
        config: ConfigLike = None,
        render_mode: Optional[str] = None,
        task: Optional[str] = None,
        split: str = "train",
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self._kwargs: Dict[str, Any] = {
            "scenario": scenario,
            "reward": reward,
            "config": config,
            "render_mode": render_mode,
            "task": task,
            "split": split,
        }
        self.render_mode = render_mode
        self.spec = _own_spec("GfsClik-v0", self._kwargs)
        self._core = GenomeEnvCore(
            config_json(config),
            scenario,
            reward,
            record_trace=render_mode is not None,
            task=task,
            split=split,
        )
        self.action_space = spaces.Box(-1.0, 1.0, (GenomeEnvCore.action_dim,), np.float32)
        low, high = self._core.observation_bounds
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._renderer: Optional[ArmRenderer] = None

    @property
    def scenario_name(self) -> Optional[str]:
        """The current episode's scenario id (``train``, ``mc:17``, ``mc-seed:<seed>``,
        ``paths/train:3``)."""
        return self._core.scenario_name

    @property
    def instances(self) -> Optional[List[str]]:
        """The instance names of the task's set, in set order (None without ``task``)."""
        return self._core.instances
