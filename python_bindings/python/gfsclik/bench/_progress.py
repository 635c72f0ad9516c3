"""What a study prints on stderr while it runs: notes (:func:`say`) and, for logs, a line per
finished run with the count, the run's time, the elapsed time and an ETA (:class:`RunLog`,
formatted by the study crate's ``run_done_line``, as ``gfsclik bench`` prints it). Every
runner of :mod:`gfsclik.bench` reports through this module, which imports none of them."""

from __future__ import annotations

import sys
import time
from typing import Any, Mapping

from gfsclik import _core


def say(enabled: bool, text: str) -> None:
    """Writes ``text`` as a line on stderr when ``enabled``."""
    if enabled:
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def describe(run: Mapping[str, Any]) -> str:
    """A planned run in a few words: ``ga on paths seed 2``."""
    return f"{run['optimizer']} on {run['scenario']} seed {run['seed']}"


class RunLog:
    """Counts a study's ``total`` runs as they finish and, when ``enabled``, prints a line for
    each (``[3/25] done: ga on paths seed 2 (run 41 s; elapsed 2 min 03 s, ETA 11 min 18 s)``),
    so that a study whose stderr goes to a log (no progress bars there) still shows how far it
    is and how long it will take."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total = total
        self.finished = 0
        self.enabled = enabled
        self._start = time.perf_counter()

    def done(self, run: Mapping[str, Any], run_s: float) -> None:
        """One more run finished, after ``run_s`` seconds of its own."""
        self.finished += 1
        say(
            self.enabled,
            _core.run_done_line(
                self.finished, self.total, describe(run), run_s,
                time.perf_counter() - self._start,
            ),
        )
