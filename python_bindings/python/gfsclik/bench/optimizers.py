"""Python ask/tell optimizers for ``kind = "python"`` study entries.

A study entry names a factory ``"module:attribute"``; the runner calls it as
``factory(lower, upper, integer, seed, config)`` with the raw genome space of
:func:`gfsclik.optimize.genome_space`, the run seed and the entry's ``config`` table, and drives
the returned object with :func:`gfsclik.optimize.run` (``ask() -> (k, 62)`` raw genomes,
``tell(fitness)``; an empty batch means finished).

:class:`PyCma` is pycma's CMA-ES over the normalized genome space:

.. code-block:: toml

    [[optimizers]]
    id = "pycma"
    kind = "python"
    factory = "gfsclik.bench.optimizers:PyCma"
    config = { sigma0 = 0.3, popsize = 20 }
"""

from __future__ import annotations

import math
import operator
from typing import Any, Dict, List, Mapping, Optional

import numpy as np
import numpy.typing as npt

from gfsclik._core import GENOME_LEN, ConfigError, Genome

__all__ = ["PyCma"]


class PyCma:
    """pycma's ``CMAEvolutionStrategy`` over the normalized genome space z ∈ [-1, 1]^62.

    The search starts at the neutral genome (plain CLIK's gains), with box bounds [-1, 1]
    (pycma's boundary handling) and step size ``sigma0`` in normalized units; each candidate is
    decoded to a raw genome by the core's shared decoder (``Genome.from_normalized``), so the
    integer rule genes are handled by the decoder's bins. pycma ranks ``log10(J)`` (the ranking
    is J's; the logarithm keeps its diagnostics sane next to the 1e10-1e16 penalties).

    pycma's convergence criteria (tolfun, tolfunhist, tolx, tolxstagnation, tolstagnation,
    tolflatfitness, tolfacupx, maxiter, maxfevals) are switched off, so a run spends the whole
    budget; only the numerical-breakdown ones remain (tolconditioncov, tolupsigma,
    noeffectaxis, noeffectcoord), after which :meth:`ask` returns an empty batch (the run ends
    ``"optimizer_finished"``).

    Args:
        lower, upper, integer: the raw genome space (checked to have 62 entries; the normalized
            space needs nothing else).
        seed: the run seed (an integer >= 0); pycma's seed is ``seed % (2^32 - 1) + 1`` (pycma
            treats 0 as "seed from the clock"), and its normal samples come from a private
            ``numpy.random.Generator`` seeded with the run seed, so runs do not depend on (nor
            disturb the determinism of) numpy's global stream.
        config: ``sigma0`` (float > 0, default 0.3) and ``popsize`` (int >= 2, default 20);
            any other key is a :class:`gfsclik.ConfigError`.
    """

    name = "pycma"

    #: The config keys and their defaults.
    DEFAULTS: Dict[str, Any] = {"sigma0": 0.3, "popsize": 20}

    def __init__(
        self,
        lower: Any,
        upper: Any,
        integer: Any,
        seed: int,
        config: Optional[Mapping[str, Any]] = None,
    ) -> None:
        import cma  # type: ignore[import-untyped]

        cfg = dict(self.DEFAULTS)
        given = dict(config or {})
        unknown = sorted(set(given) - set(self.DEFAULTS))
        if unknown:
            raise ConfigError(
                f"unknown PyCma config key(s) {unknown}: expected only {sorted(self.DEFAULTS)}"
            )
        cfg.update(given)
        sigma0 = cfg["sigma0"]
        if (
            isinstance(sigma0, bool)
            or not isinstance(sigma0, (int, float))
            or not math.isfinite(sigma0)
            or not 0 < sigma0 <= 2
        ):
            raise ConfigError(
                f"invalid PyCma config `sigma0` = {sigma0!r}: expected a number in (0, 2] "
                "(step size in normalized genome units)"
            )
        popsize = cfg["popsize"]
        if isinstance(popsize, bool) or not isinstance(popsize, int) or popsize < 2:
            raise ConfigError(
                f"invalid PyCma config `popsize` = {popsize!r}: expected an integer >= 2"
            )
        if isinstance(seed, bool):
            raise ConfigError(f"invalid seed {seed!r}: expected an integer >= 0")
        try:
            seed = operator.index(seed)
        except TypeError:
            raise ConfigError(f"invalid seed {seed!r}: expected an integer >= 0") from None
        if seed < 0:
            raise ConfigError(f"invalid seed {seed!r}: expected an integer >= 0")
        for what, arr in (("lower", lower), ("upper", upper), ("integer", integer)):
            if np.shape(arr) != (GENOME_LEN,):
                raise ConfigError(
                    f"PyCma searches the {GENOME_LEN}-gene genome space: `{what}` has shape "
                    f"{np.shape(arr)}, expected ({GENOME_LEN},)"
                )
        self.seed = seed
        self.sigma0 = float(sigma0)
        self.popsize = popsize
        self.pycma_version = str(getattr(cma, "__version__", "unknown"))
        rng = np.random.default_rng(seed)

        def randn(*shape: int) -> npt.NDArray[np.float64]:
            return rng.standard_normal(shape)

        x0 = Genome.neutral().to_normalized()
        self._es = cma.CMAEvolutionStrategy(
            list(x0),
            self.sigma0,
            {
                "bounds": [-1.0, 1.0],
                "popsize": popsize,
                "seed": seed % (2**32 - 1) + 1,
                "randn": randn,
                "verbose": -9,
                "verb_log": 0,
                "verb_disp": 0,
                # No convergence criterion ends a run before its budget.
                "maxiter": math.inf,
                "maxfevals": math.inf,
                "timeout": math.inf,
                "tolfun": 0,
                "tolfunhist": 0,
                "tolfunrel": 0,
                "tolx": 0,
                "tolxstagnation": False,
                "tolstagnation": 0,
                "tolflatfitness": math.inf,
                "tolfacupx": math.inf,
            },
        )
        self._pending: Optional[List[Any]] = None
        self._stop: Dict[str, Any] = {}

    def ask(self) -> npt.NDArray[np.float64]:
        """The next population as raw genomes, ``(popsize, 62)``; empty once pycma stops."""
        if self._pending is None:
            stop = self._es.stop()
            if stop:
                self._stop = {str(k): v for k, v in dict(stop).items()}
                return np.empty((0, GENOME_LEN), dtype=np.float64)
            self._pending = self._es.ask()
        # pycma's boundary handling keeps candidates in the box; clip rounding at the edges
        # (the decoder refuses anything outside [-1, 1] rather than clamping it).
        z = np.clip(np.asarray(self._pending, dtype=np.float64), -1.0, 1.0)
        return np.stack([Genome.from_normalized(zi).to_vector() for zi in z])

    def tell(self, fitness: Any) -> None:
        """The fitness J (minimised) of each candidate of the last :meth:`ask`, in order."""
        if self._pending is None:
            raise ConfigError("PyCma.tell called without a pending ask")
        j = np.asarray(fitness, dtype=np.float64)
        if j.shape != (len(self._pending),):
            raise ConfigError(
                f"PyCma.tell got fitness of shape {j.shape}: expected ({len(self._pending)},)"
            )
        values = np.log10(np.maximum(j, 1e-300))
        self._es.tell(self._pending, [float(v) for v in values])
        self._pending = None

    def status(self) -> Dict[str, Any]:
        """Iterations, evaluations, step size and the stop conditions met (if any)."""
        return {
            "iterations": int(self._es.countiter),
            "evaluations": int(self._es.countevals),
            "sigma": float(self._es.sigma),
            "stop": dict(self._stop),
            "pycma_version": self.pycma_version,
        }
