"""What a study prints on stderr while it runs, beside the line per finished run that the study
loop itself makes (count, time, elapsed, ETA; ``StudyCore.run``): notes (:func:`say`) and a
run's name (:func:`describe`). Every module of :mod:`gfsclik.bench` reports through this one,
which imports none of them."""

from __future__ import annotations

import sys
from typing import Any, Mapping


def say(enabled: bool, text: str) -> None:
    """Writes ``text`` as a line on stderr when ``enabled``."""
    if enabled:
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def describe(run: Mapping[str, Any]) -> str:
    """A planned run in a few words: ``ga on paths seed 2``."""
    return f"{run['optimizer']} on {run['scenario']} seed {run['seed']}"
