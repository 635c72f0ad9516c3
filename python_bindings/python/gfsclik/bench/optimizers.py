"""Python ask/tell optimizers for ``kind = "python"`` study entries.

A study entry names a factory ``"module:attribute"``; the runner calls it as
``factory(lower, upper, integer, seed, config)`` (plus ``budget=`` when the factory has a
``budget`` parameter) with the raw genome space of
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

:class:`Nevergrad` (``NGOpt``, ``TwoPointsDE`` or any optimizer of Nevergrad's registry) and
:class:`Optuna` (``TPESampler`` or ``CmaEsSampler`` through ``study.ask()/tell()``) search the
same normalized space, the 50 rule genes as **discretized scalars**: each is a continuous
z ∈ [-1, 1] that the core's shared decoder bins to a consequent 1..5, exactly as for pycma, the
GA and CMA-ES. The consequents are ordinal (the output sets are ordered from the smallest to the
largest gain change), so a scalar keeps "3 is between 2 and 4", which a Nevergrad
``Choice`` / Optuna categorical (unordered, one-hot or softmax) would throw away; and one
encoding for every optimizer makes the board compare optimizers, not encodings.

.. code-block:: toml

    [[optimizers]]
    id = "ngopt"
    kind = "python"
    factory = "gfsclik.bench.optimizers:Nevergrad"
    config = { optimizer = "NGOpt", batch = 20 }

    [[optimizers]]
    id = "optuna-tpe"
    kind = "python"
    factory = "gfsclik.bench.optimizers:Optuna"
    config = { sampler = "TPESampler" }
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Mapping, Optional

import numpy as np
import numpy.typing as npt

from gfsclik._core import GENOME_LEN, ConfigError, Genome, check_integer

__all__ = ["Nevergrad", "Optuna", "PyCma"]


#: Seeds and counts of these adapters: any 64-bit integer (``_core.check_integer``, the
#: package's one integer rule, raises ConfigError naming the key otherwise).
_U64_MAX = 2**64 - 1


def _check_space(name: str, lower: Any, upper: Any, integer: Any) -> None:
    for what, arr in (("lower", lower), ("upper", upper), ("integer", integer)):
        if np.shape(arr) != (GENOME_LEN,):
            raise ConfigError(
                f"{name} searches the {GENOME_LEN}-gene genome space: `{what}` has shape "
                f"{np.shape(arr)}, expected ({GENOME_LEN},)"
            )


def _config(name: str, defaults: Mapping[str, Any], config: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    """``defaults`` with ``config`` laid over them; an unknown key is a ConfigError."""
    given = dict(config or {})
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ConfigError(
            f"unknown {name} config key(s) {unknown}: expected only {sorted(defaults)}"
        )
    return {**defaults, **given}


def _decode(z: Any) -> npt.NDArray[np.float64]:
    """Normalized candidates (k, 62) → raw genomes through the core's shared decoder (clipping
    only the rounding at the box's edges: the decoder refuses anything outside [-1, 1])."""
    z = np.clip(np.asarray(z, dtype=np.float64).reshape(-1, GENOME_LEN), -1.0, 1.0)
    if len(z) == 0:
        return np.empty((0, GENOME_LEN), dtype=np.float64)
    return np.stack([Genome.from_normalized(zi).to_vector() for zi in z])


def _log_fitness(fitness: Any, expected: int, name: str) -> List[float]:
    """``log10(J)`` of each candidate (the ranking is J's; the logarithm keeps model-based
    optimizers sane next to the 1e10-1e16 penalties)."""
    j = np.asarray(fitness, dtype=np.float64)
    if j.shape != (expected,):
        raise ConfigError(f"{name}.tell got fitness of shape {j.shape}: expected ({expected},)")
    return [float(v) for v in np.log10(np.maximum(j, 1e-300))]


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

        cfg = _config("PyCma", self.DEFAULTS, config)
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
        popsize = check_integer("popsize", cfg["popsize"], 2, _U64_MAX)
        seed = check_integer("seed", seed, 0, _U64_MAX)
        _check_space("PyCma", lower, upper, integer)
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
        # pycma's boundary handling keeps candidates in the box.
        return _decode(self._pending)

    def tell(self, fitness: Any) -> None:
        """The fitness J (minimised) of each candidate of the last :meth:`ask`, in order."""
        if self._pending is None:
            raise ConfigError("PyCma.tell called without a pending ask")
        self._es.tell(self._pending, _log_fitness(fitness, len(self._pending), "PyCma"))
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

class _Batched:
    """The ask/tell bookkeeping of an optimizer asked ``batch`` candidates at a time: a
    subclass says how to ask one (``_ask_one``), read its normalized genome (``_z``) and tell
    it a value (``_tell_one``)."""

    name = "batched"
    batch: int
    _pending: Optional[List[Any]] = None

    def _ask_one(self) -> Any:
        raise NotImplementedError

    def _z(self, candidate: Any) -> Any:
        raise NotImplementedError

    def _tell_one(self, candidate: Any, value: float) -> None:
        raise NotImplementedError

    def ask(self) -> npt.NDArray[np.float64]:
        """The next ``batch`` candidates as raw genomes, ``(batch, 62)`` (the same ones again
        until they are told)."""
        if self._pending is None:
            self._pending = [self._ask_one() for _ in range(self.batch)]
        return _decode([self._z(c) for c in self._pending])

    def tell(self, fitness: Any) -> None:
        """The fitness J (minimised) of each candidate of the last :meth:`ask`, in order; each
        is told ``log10(J)``."""
        if self._pending is None:
            raise ConfigError(f"{type(self).__name__}.tell called without a pending ask")
        values = _log_fitness(fitness, len(self._pending), type(self).__name__)
        for candidate, value in zip(self._pending, values):
            self._tell_one(candidate, value)
        self._pending = None


class Nevergrad(_Batched):
    """A Nevergrad optimizer (``NGOpt``, ``TwoPointsDE``, or any name of
    ``nevergrad.optimizers.registry``) over the normalized genome space z ∈ [-1, 1]^62.

    The parametrization is ``ng.p.Array(init=0, lower=-1, upper=1)`` (the neutral genome, plain
    CLIK's gains, is z = 0), its random state seeded with the run seed, and the optimizer is
    built with ``budget`` (the study's, which NGOpt's choice of algorithm depends on) and
    ``num_workers = batch``: each :meth:`ask` returns ``batch`` candidates, evaluated in
    parallel, and :meth:`tell` tells each its ``log10(J)``. The rule genes are discretized
    scalars (see the module docstring). Nevergrad never stops a run early.

    Args:
        lower, upper, integer: the raw genome space (checked to have 62 entries).
        seed: the run seed (an integer >= 0): ``numpy.random.RandomState(seed % 2**32)``.
        config: ``optimizer`` (default ``"NGOpt"``) and ``batch`` (int >= 1, default 20).
        budget: the run's budget in episodes (default: unknown to Nevergrad).
    """

    name = "nevergrad"

    #: The config keys and their defaults.
    DEFAULTS: Dict[str, Any] = {"optimizer": "NGOpt", "batch": 20}

    def __init__(
        self,
        lower: Any,
        upper: Any,
        integer: Any,
        seed: int,
        config: Optional[Mapping[str, Any]] = None,
        budget: Optional[int] = None,
    ) -> None:
        import nevergrad as ng  # type: ignore[import-untyped]

        cfg = _config("Nevergrad", self.DEFAULTS, config)
        self.batch = check_integer("batch", cfg["batch"], 1, _U64_MAX)
        name = cfg["optimizer"]
        if not isinstance(name, str) or name not in ng.optimizers.registry:
            raise ConfigError(
                f"invalid Nevergrad config `optimizer` = {name!r}: expected a name of "
                "nevergrad.optimizers.registry, e.g. 'NGOpt', 'TwoPointsDE', 'CMA', 'PSO'"
            )
        if budget is not None:
            budget = check_integer("budget", budget, 1, _U64_MAX)
        self.seed = check_integer("seed", seed, 0, _U64_MAX)
        _check_space("Nevergrad", lower, upper, integer)
        self.optimizer_name = name
        self.nevergrad_version = str(getattr(ng, "__version__", "unknown"))
        param = ng.p.Array(init=np.zeros(GENOME_LEN), lower=-1.0, upper=1.0)
        param.random_state = np.random.RandomState(self.seed % 2**32)
        self._opt = ng.optimizers.registry[name](
            parametrization=param, budget=budget, num_workers=self.batch
        )

    def _ask_one(self) -> Any:
        return self._opt.ask()

    def _z(self, candidate: Any) -> Any:
        return candidate.value

    def _tell_one(self, candidate: Any, value: float) -> None:
        self._opt.tell(candidate, value)

    def status(self) -> Dict[str, Any]:
        """The optimizer, the algorithm NGOpt chose (if any), asks and tells, and the version."""
        chosen = getattr(self._opt, "optim", None)
        return {
            "optimizer": self.optimizer_name,
            "chosen": None if chosen is None else type(chosen).__name__,
            "budget": self._opt.budget,
            "num_ask": int(self._opt.num_ask),
            "num_tell": int(self._opt.num_tell),
            "nevergrad_version": self.nevergrad_version,
        }


class Optuna(_Batched):
    """An Optuna sampler (``TPESampler`` or ``CmaEsSampler``, seeded with the run seed) driven
    through ``study.ask()`` / ``study.tell()`` over the normalized genome space: 62 float
    parameters ``z00 .. z61`` in [-1, 1] (the rule genes as discretized scalars, see the module
    docstring), each trial told its ``log10(J)``.

    Each :meth:`ask` asks ``batch`` trials before any is told (evaluated in parallel). For
    ``TPESampler`` the default is 1 (sequential TPE, as designed); for ``CmaEsSampler`` a batch is
    one generation, ``popsize`` (default 20), and it starts at Optuna's default, the box's center
    (z = 0: the neutral genome) with σ0 = 1/6 of the range. Optuna never stops a run early.

    Args:
        lower, upper, integer: the raw genome space (checked to have 62 entries).
        seed: the run seed (an integer >= 0), the sampler's ``seed`` (``seed % 2**32``).
        config: ``sampler`` (``"TPESampler"`` (default) or ``"CmaEsSampler"``), ``batch``
            (int >= 1; TPE only), ``popsize`` (int >= 2; CMA-ES only), ``n_startup_trials``
            (int >= 0, TPE's random trials first; Optuna's default 10).
    """

    name = "optuna"

    #: The samplers and their config keys with defaults.
    SAMPLERS: Dict[str, Dict[str, Any]] = {
        "TPESampler": {"batch": 1, "n_startup_trials": 10},
        "CmaEsSampler": {"popsize": 20},
    }

    def __init__(
        self,
        lower: Any,
        upper: Any,
        integer: Any,
        seed: int,
        config: Optional[Mapping[str, Any]] = None,
    ) -> None:
        import optuna

        given = dict(config or {})
        sampler_name = given.pop("sampler", "TPESampler")
        if sampler_name not in self.SAMPLERS:
            raise ConfigError(
                f"invalid Optuna config `sampler` = {sampler_name!r}: expected one of "
                f"{sorted(self.SAMPLERS)}"
            )
        cfg = _config(f"Optuna {sampler_name}", self.SAMPLERS[sampler_name], given)
        self.seed = check_integer("seed", seed, 0, _U64_MAX)
        _check_space("Optuna", lower, upper, integer)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sampler: Any
        if sampler_name == "TPESampler":
            self.batch = check_integer("batch", cfg["batch"], 1, _U64_MAX)
            startup = check_integer("n_startup_trials", cfg["n_startup_trials"], 0, _U64_MAX)
            sampler = optuna.samplers.TPESampler(
                seed=self.seed % 2**32, n_startup_trials=startup
            )
        else:
            self.batch = check_integer("popsize", cfg["popsize"], 2, _U64_MAX)
            sampler = optuna.samplers.CmaEsSampler(seed=self.seed % 2**32, popsize=self.batch)
        self.sampler_name = sampler_name
        self.optuna_version = str(optuna.__version__)
        self._study = optuna.create_study(direction="minimize", sampler=sampler)
        self._space: Dict[str, Any] = {
            f"z{i:02d}": optuna.distributions.FloatDistribution(-1.0, 1.0)
            for i in range(GENOME_LEN)
        }
        self._names = sorted(self._space)

    def _ask_one(self) -> Any:
        return self._study.ask(self._space)

    def _z(self, candidate: Any) -> Any:
        return [candidate.params[n] for n in self._names]

    def _tell_one(self, candidate: Any, value: float) -> None:
        self._study.tell(candidate, value)

    def status(self) -> Dict[str, Any]:
        """The sampler, the trials told and the version."""
        return {
            "sampler": self.sampler_name,
            "trials": len(self._study.trials),
            "optuna_version": self.optuna_version,
        }
