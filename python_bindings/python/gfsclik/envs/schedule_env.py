"""``GfsClikSchedule-v0``: the agent is the gain scheduler, one step per decision interval."""

from __future__ import annotations

from typing import Any, Dict, List, Optional

import numpy as np
from gymnasium import spaces

from gfsclik._config import ConfigLike, config_json
from gfsclik._core import ScheduleEnvCore
from gfsclik.envs._native import NativeEnv, _own_spec
from gfsclik.envs.rendering import RENDER_MODES, ArmRenderer, check_render_mode


def _float32_at_most(x: float) -> np.float32:
    """The largest float32 not above ``x`` (so a Box bound never exceeds the core's range)."""
    f = np.float32(x)
    return np.nextafter(f, np.float32(-np.inf)) if float(f) > x else f


def _float32_at_least(x: float) -> np.float32:
    """The smallest float32 not below ``x``."""
    f = np.float32(x)
    return np.nextafter(f, np.float32(np.inf)) if float(f) < x else f


class GfsClikScheduleEnv(NativeEnv):
    """
    ## Description

    A redundant planar 3-DOF arm tracks an end-effector reference under closed-loop inverse
    kinematics (CLIK), as in "Improving Redundant Manipulator Control with Genetic Fuzzy
    Systems"; here the **agent is the gain scheduler**: every ``decision_interval`` control
    steps (1 ms each) it sets the multipliers of the CLIK controller's PD gains,
    K_p = m_p·K_p⁰ and K_d = m_d·K_d⁰, in place of the paper's two fuzzy systems. The per-step
    reward is minus the control effort of the interval, and a limit violation ends the
    episode with the paper's penalty, so the return of an episode is exactly −J of the same
    fitness (eq. 15) as ``GfsClik-v0`` and the optimizers.

    ## Action Space

    ``Box(-1.0, 1.0, (2,), float32)`` (default, ``normalize_actions=True``): entry a means the
    multiplier m = (a + 1)·gain_scale/2, ``gain_scale = scheduler.gain_scale`` (paper: 2), so
    a = 0 is m = 1, plain CLIK, and the whole range is m ∈ [0, gain_scale]. This is the space
    stable-baselines3 and both env checkers expect; the mapping is done in the core, exactly.

    | Num | Action                        | Min | Max | Unit          | Multiplier              |
    |-----|-------------------------------|-----|-----|---------------|-------------------------|
    | 0   | a_p, sets K_p = m_p·K_p⁰      | -1  | 1   | dimensionless | m_p = (a_p + 1)·gain_scale/2 |
    | 1   | a_d, sets K_d = m_d·K_d⁰      | -1  | 1   | dimensionless | m_d = (a_d + 1)·gain_scale/2 |

    With ``normalize_actions=False`` the action is the raw multipliers,
    ``Box(0.0, gain_scale, (2,), float32)``, and ``[1, 1]`` is plain CLIK (both checkers then
    warn that the space is not normalized). The action is held for the whole decision interval.

    ## Observation Space

    ``Box(low, high, (13,), float32)``, and ``Box(low, high, (17,), float32)`` on the
    ``conveyor`` task (``task="conveyor"`` or a ``"conveyor/<split>:<i>"`` scenario), whose
    belt adds rows 13-16. L is the arm's reach (0.9 m by default), e_norm =
    ``scheduler.e_norm_m`` (0.2 m), ė_norm = ``scheduler.edot_norm_mps`` (1 m/s), ω_div =
    ``fitness.divergence_joint_speed_radps`` (100 rad/s, above which a run counts as diverged).
    Rows 0-11 are what the controller measures, never the true state: on the ``noisy`` task
    (sensor noise, encoder quantization, speeds by finite differences) they are the noisy
    values the controller computes its torque from; elsewhere the measurement is exact.

    | Num | Observation                                           | Min          | Max         | Unit  |
    |-----|-------------------------------------------------------|--------------|-------------|-------|
    | 0   | e_x / e_norm, task-space error x_d − r₃ (x)           | -2.5 L/e_norm| 2.5 L/e_norm| 1     |
    | 1   | e_y / e_norm                                          | -2.5 L/e_norm| 2.5 L/e_norm| 1     |
    | 2   | ė_x / ė_norm, error rate (x)                          | -4 L ω_div/ė_norm | 4 L ω_div/ė_norm | 1 |
    | 3   | ė_y / ė_norm                                          | -4 L ω_div/ė_norm | 4 L ω_div/ė_norm | 1 |
    | 4   | FIS input e = ‖e‖ / e_norm, clamped                   | 0            | 1           | 1     |
    | 5   | FIS input ė = (d/dt)‖e‖ / ė_norm, clamped             | -1           | 1           | 1     |
    | 6   | θ1, joint 1 angle                                     | -4π          | 4π          | rad   |
    | 7   | θ2                                                    | -4π          | 4π          | rad   |
    | 8   | θ3                                                    | -4π          | 4π          | rad   |
    | 9   | θ̇1, joint 1 velocity                                  | -ω_div       | ω_div       | rad/s |
    | 10  | θ̇2                                                    | -ω_div       | ω_div       | rad/s |
    | 11  | θ̇3                                                    | -ω_div       | ω_div       | rad/s |
    | 12  | t / T, time fraction of the trajectory                | 0            | 1           | 1     |
    | 13  | belt velocity v·d (x), ``conveyor`` task only         | -v_max       | v_max       | m/s   |
    | 14  | belt velocity v·d (y), ``conveyor`` task only         | -v_max       | v_max       | m/s   |
    | 15  | (t − t_h) / T, signed time to the hand-over, ``conveyor`` task only | -1 | 1     | 1     |
    | 16  | 1 while the arm holds the object, else 0, ``conveyor`` task only | 0 | 1          | 1     |

    v_max = 2 m/s is the fastest belt a scenario may have; t_h is when the object changes hands
    (the meeting for a pick from the belt, the end of the ride for a place on it) and T the
    trajectory's duration. Row 16 follows the plant's own rule (the arm holds the object from
    the hand-over's control step on when it picks it, until then when it places it), also for
    a massless object. The layout is fixed when the env is built: a
    ``reset(options={"scenario": ...})`` that would change its length (a static scenario on a
    conveyor env or the reverse) raises :class:`gfsclik.ConfigError`. ``obs_dim`` and
    ``observation_names`` of the core (``self._core``) give the length and the entries' names.

    The errors are those the controller sees (its model's kinematics, which differ from the
    plant's under Monte Carlo mismatch). The bounds hold by construction except in states that
    already failed (a joint beyond ±4π, or faster than ω_div on the last step of a diverged
    episode); those entries are clipped to the bounds and non-finite ones read 0.

    ## Rewards

    The untransformed reward is ``r = −(Σ τᵀτ·dt + penalty)`` over the decision interval: the
    control effort (N²·m²·s) plus the penalties first incurred in it (joint limit Δ_JL = 10¹⁰,
    position and velocity tracking Δ_P = Δ_V = 10¹⁵, divergence; each paid at most once). The
    core's reward transform (``gfsclik_env::gym::RewardTransform``) makes the reward of it:

    | ``reward=``            | Reward                 | Return of a complete episode         |
    |------------------------|------------------------|--------------------------------------|
    | ``"neg_j"`` (default)  | r                      | −J                                   |
    | ``"signed_log"``       | sign(r)·ln(1 + \\|r\\|)   | the sum of the steps' −ln(1 − r)     |

    ``"signed_log"`` keeps small rewards nearly as they are and turns the 10¹⁰-10¹⁵ penalties
    into ~23-35, so they do not wreck value learning (the stable-baselines3 studies train on
    it). ``info["fitness"]`` is J whatever the reward.

    ## Starting State

    The scenario's start pose, at rest, off the reference path (t = 0). ``scenario`` picks it
    as in ``GfsClik-v0``: ``"train"``, ``"test"``, ``"mc:<i>"``, ``"<task>/<split>:<i>"`` or
    ``"random"`` (a fresh seeded Monte Carlo scenario per reset). Or, as in ``GfsClik-v0``,
    ``task`` with ``split``: each reset draws an instance of the task's set (built once) from
    the environment's seeded stream; ``info["episode_result"]["scenario"]`` and
    :attr:`scenario_name` name it, and the observation is the arm's state on it as above
    (its trajectory's duration sets T and the episode's length).

    ## Episode End

    ``terminated=True`` when the trajectory is finished (t = T: 6000 control steps for the
    training scenario, i.e. ⌈6000 / decision_interval⌉ steps), when the simulation diverges,
    or, with ``end_on_violation=True`` (default), at the first limit violation (its penalty is
    the last reward). ``truncated`` is always False: time is part of the task (add a
    ``TimeLimit`` for shorter episodes). A ``step`` after the end raises
    :class:`gfsclik.ResetNeeded`.

    ## Info

    Every step (cheap: five floats and the scenario's name): ``effort`` (N²·m²·s, this
    interval), ``penalty`` (this interval), ``time_s`` (simulated time after the step, s),
    ``kp``, ``kd`` (the multipliers applied), ``scenario`` (the episode's scenario or task
    instance, e.g. ``paths/train:3``). On the terminal step also ``fitness`` (the episode's J) and ``episode_result``: the
    episode's metrics, the same dict as ``GfsClik-v0``'s info (fitness, effort, rmse, max
    errors, violations, penalties, steps, duration, scenario id: ``scenario`` names the
    episode's scenario or task instance). ``reset`` returns ``{"scenario": name}``.

    ## Seeding

    As ``GfsClik-v0``: ``reset(seed=s)`` seeds ``self.np_random`` and reseeds the core with
    ``native_seed(self.np_random)``; ``reset()`` continues the core's stream (seed 0 if never
    seeded). The dynamics are deterministic; only ``scenario="random"`` and ``task=`` draw from
    the stream (one draw per reset).
    The native vector env applies the same rule to sub-env *i* with seed ``s + i``.

    ## Arguments

    ```python
    import gymnasium as gym
    env = gym.make("gfsclik:GfsClikSchedule-v0", decision_interval=1, end_on_violation=True,
                   scenario="train", config=None, render_mode=None, normalize_actions=True,
                   reward="neg_j")
    env = gym.make("gfsclik:GfsClikSchedule-v0", task="paths", split="heldout")
    ```

    * ``decision_interval``: control steps (1 ms) per action, 1 … 1 000 000 (default 1).
    * ``end_on_violation``: end the episode at the first violation (default True). When
      False the episode always runs to t = T and each penalty is paid once when incurred.
    * ``scenario``: ``"train"`` (default), ``"test"``, ``"mc:<i>"``, ``"<task>/<split>:<i>"`` or
      ``"random"``; ``reset(options={"scenario": ...})`` overrides it for one episode (an
      instance of the env's own set is taken from the set, not generated again).
    * ``task``: a benchmark task (``"paper"``, ``"paths"``, ``"paths-accurate"``,
      ``"payload"``, ``"conveyor"``) instead of ``scenario`` (both: :class:`gfsclik.ConfigError`); ``split``:
      its ``"train"`` (default) or ``"heldout"`` set, or on ``noisy``, ``saturated`` and
      ``disturbed`` also ``"heldout-ood"`` (drawn outside the training ranges).
    * ``config``: None, a dict of config sections, or a ``.toml`` / ``.json`` path.
    * ``render_mode``: None, ``"rgb_array"`` or ``"human"`` (pygame), drawn as ``GfsClik-v0``'s
      (the belt and its object on the conveyor task). Rendering records the end-effector path
      at every control step.
    * ``normalize_actions``: actions in [-1, 1] (default True) or raw multipliers in
      [0, gain_scale] (False).
    * ``reward``: ``"neg_j"`` (default) or ``"signed_log"`` (see Rewards).

    Invalid actions (wrong shape, integer/boolean dtype, NaN, outside the action space) raise
    :class:`gfsclik.ActionError` naming the value; nothing is clipped. ``step`` is a single
    call into the Rust core (about 1-2 µs per 1 ms control step through ``gymnasium.make``).

    ## Version History

    * v0: initial version (fitness version ``gfsclik.FITNESS_VERSION``).
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 50}
    _env_id = "GfsClikSchedule-v0"

    #: The native core (``gfsclik._core.ScheduleEnvCore``).
    _core: ScheduleEnvCore

    def __init__(
        self,
        decision_interval: int = 1,
        end_on_violation: bool = True,
        scenario: Optional[str] = None,
        config: ConfigLike = None,
        render_mode: Optional[str] = None,
        normalize_actions: bool = True,
        reward: str = "neg_j",
        task: Optional[str] = None,
        split: str = "train",
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self._kwargs: Dict[str, Any] = {
            "decision_interval": decision_interval,
            "end_on_violation": end_on_violation,
            "scenario": scenario,
            "config": config,
            "render_mode": render_mode,
            "normalize_actions": normalize_actions,
            "reward": reward,
            "task": task,
            "split": split,
        }
        self.render_mode = render_mode
        self.spec = _own_spec("GfsClikSchedule-v0", self._kwargs)
        # The core checks it (the package's one integer rule: ConfigError naming it).
        self._core = ScheduleEnvCore(
            config_json(config),
            scenario,
            decision_interval,
            bool(end_on_violation),
            record_path=render_mode is not None,
            normalize_actions=bool(normalize_actions),
            reward=reward,
            task=task,
            split=split,
        )
        low, high = self._core.action_bounds
        self.action_space = spaces.Box(
            _float32_at_least(low), _float32_at_most(high), (2,), np.float32
        )
        obs_low, obs_high = self._core.observation_bounds
        self.observation_space = spaces.Box(obs_low, obs_high, dtype=np.float32)
        self._renderer: Optional[ArmRenderer] = None
        if render_mode != "human":
            # The fast path: `env.step` is the native method itself (it validates the action,
            # refuses a step before reset and builds the fresh observation and info), so a
            # step through gymnasium.make costs the wrappers and one call.
            self.step = self._core.step  # type: ignore[method-assign]

    @property
    def scenario_name(self) -> Optional[str]:
        """The current episode's scenario id (``train``, ``mc:17``, ``mc-seed:<seed>``,
        ``paths/train:3``)."""
        return self._core.scenario_name

    @property
    def instances(self) -> Optional[List[str]]:
        """The instance names of the task's set, in set order (None without ``task``)."""
        return self._core.instances

    @property
    def max_episode_decisions(self) -> Optional[int]:
        """Steps of a whole episode on the longest instance of the task's set (None without
        ``task``)."""
        return self._core.max_episode_decisions

    @property
    def decision_interval(self) -> int:
        """Control steps per action."""
        return int(self._core.decision_interval_steps)

    @property
    def reward(self) -> str:
        """The reward transform: ``"neg_j"`` or ``"signed_log"``."""
        return self._core.reward

    @property
    def episode_decisions(self) -> Optional[int]:
        """Steps of a complete episode of the current scenario, ⌈control steps /
        ``decision_interval``⌉ (fewer when a violation ends it early); None before the first
        reset. ``reset(options={"scenario": ...})`` can change it from one episode to the next.
        """
        return self._core.episode_decisions
