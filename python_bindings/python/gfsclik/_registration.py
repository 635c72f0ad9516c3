"""Registers the environments with gymnasium (on ``import gfsclik``).

gymnasium 1.x has no entry-point auto-registration, so ``import gfsclik`` registers and
``gymnasium.make("gfsclik:GfsClik-v0")`` imports the package for you.
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import gymnasium

#: (id, entry point, vector entry point, extra registration kwargs)
ENVS: Tuple[Tuple[str, str, str, Dict[str, Any]], ...] = (
    (
        "GfsClik-v0",
        "gfsclik.envs.genome_env:GfsClikEnv",
        "gfsclik.vector:GfsClikVectorEnv",
        {},
    ),
    (
        "GfsClikSchedule-v0",
        "gfsclik.envs.schedule_env:GfsClikScheduleEnv",
        "gfsclik.vector:GfsClikScheduleVectorEnv",
        {},
    ),
)


def register_envs() -> None:
    """Registers ``GfsClik-v0`` and ``GfsClikSchedule-v0``; a no-op when already registered."""
    for env_id, entry_point, vector_entry_point, kwargs in ENVS:
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=vector_entry_point,
            **kwargs,
        )
