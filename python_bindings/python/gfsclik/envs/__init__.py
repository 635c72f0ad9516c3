"""The single gymnasium environments of gfsclik.

- :class:`GfsClikEnv` (``GfsClik-v0``): one step is one whole closed-loop episode; the action is
  a normalized 62-gene genome of the genetic fuzzy system; reward −J.
- :class:`GfsClikScheduleEnv` (``GfsClikSchedule-v0``): the agent is the gain scheduler and sets
  the K_p and K_d multipliers every decision interval; per-step reward −τᵀτ·dt, so an
  episode's return is −J.

Both are registered with gymnasium on ``import gfsclik``.
"""

from gfsclik.envs.genome_env import GfsClikEnv
from gfsclik.envs.schedule_env import GfsClikScheduleEnv

__all__ = ["GfsClikEnv", "GfsClikScheduleEnv"]
