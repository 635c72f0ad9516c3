"""The one rule that turns a gymnasium seed into the native core's seed.

``reset(seed=s)`` seeds ``self.np_random`` (gymnasium's rule) and then draws the native seed
from it with :func:`native_seed`; a ``reset()`` without a seed passes no seed, so the core's
own seeded stream continues. The native vector envs apply the same rule to sub-env ``i`` with
seed ``s + i`` (gymnasium's vector convention), so a vector env equals serial envs step for step.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from gymnasium.utils import seeding


def native_seed(np_random: np.random.Generator) -> int:
    """A 63-bit seed for the native core, drawn from ``np_random``."""
    return int(np_random.integers(0, 2**63 - 1, dtype=np.int64))


def sub_env_seeds(seed: Optional[int], num_envs: int) -> list:
    """Native seeds of ``num_envs`` sub-envs reset with ``seed`` (``None`` each when unseeded)."""
    if seed is None:
        return [None] * num_envs
    return [native_seed(seeding.np_random(seed + i)[0]) for i in range(num_envs)]
