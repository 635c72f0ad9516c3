"""The Rust optimizers from Python: :class:`Optimizer` (ask/tell) and the :func:`run` loop.

Any optimizer the ``gfsclik`` CLI can run is available here, selected the same way: the bundled
``"ga"`` (the paper's genetic algorithm), ``"cmaes"`` (CMA-ES with restarts) and ``"random"``
(uniform random search), a plugin found by name on the ``GFSCLIK_PLUGIN_PATH`` search path, or a
plugin library given by path (see ``docs/PLUGINS.md``). Fitness is always **minimised**.

Ask/tell by hand::

    import numpy as np
    import gfsclik

    opt = gfsclik.Optimizer("cmaes", bounds=[(-5, 5)] * 10, seed=1)
    while not opt.finished:
        X = opt.ask()                      # (batch, 10) float64; empty when finished
        if len(X) == 0:
            break
        opt.tell((X ** 2).sum(axis=1))     # one finite value per candidate

or let :func:`run` drive it with a budget::

    result = gfsclik.run(opt, lambda x: float((x ** 2).sum()), budget=2000)
    result.best_x, result.best_fitness, result.stop_reason

The fitness of the paper over the raw 62-gene genome is the space ``space="genome"``; with
:func:`gfsclik.evaluate_batch` as a batch objective this is what ``gfsclik train`` runs.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import (
    Any,
    Callable,
    Dict,
    List,
    Mapping,
    Optional,
    Protocol,
    Sequence,
    Tuple,
    Union,
    runtime_checkable,
)

import numpy as np
import numpy.typing as npt

from gfsclik._config import plain_json
from gfsclik._core import MAX_BUDGET, OptimizerCore, OptimizerError
from gfsclik._core import available_optimizers as _available_optimizers
from gfsclik._core import check_integer as _check_integer
from gfsclik._core import drive as _drive
from gfsclik._core import genome_space as _genome_space
from gfsclik._core import read_document as _read_document

__all__ = [
    "AskTellOptimizer",
    "Optimizer",
    "RunResult",
    "run",
    "available_optimizers",
    "genome_space",
]

PathLike = Union[str, "os.PathLike[str]"]

_U64_MAX = 2**64 - 1


def available_optimizers(
    plugin_paths: Optional[Sequence[PathLike]] = None,
) -> List[Dict[str, Any]]:
    """Every optimizer :class:`Optimizer` can select by name.

    The bundled ``ga``, ``cmaes`` and ``random``, then the plugin libraries found in the
    directories of ``GFSCLIK_PLUGIN_PATH`` (``:``-separated, like ``PATH``), then
    ``plugin_paths``: library files (which must load) or directories (scanned like the search
    path). A library on the search path that fails to load, or whose name is taken, is reported
    as a :class:`RuntimeWarning` and skipped, as the CLI does on stderr.

    Returns one dict per optimizer, in registration order: ``name``, ``description``,
    ``source`` (``"bundled"`` or ``"plugin"``), ``path`` (the library file, ``None`` if bundled),
    ``abi_version`` and ``default_config`` (a dict with every hyperparameter).

    Raises:
        PluginError: a file of ``plugin_paths`` that does not load, naming it and why.
    """
    paths = None if plugin_paths is None else [os.fspath(p) for p in _as_list(plugin_paths)]
    return _available_optimizers(paths)


def genome_space() -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """The search space of the raw 62-gene genome (Table 3 of the paper).

    Returns ``(lower, upper, integer_mask)``: float64, float64 and bool arrays of length 62
    (12 real membership-function vertices, then 50 integer rule consequents in 1..5), built from
    the core's gene specs, so ``Optimizer(name, space="genome")`` searches exactly what
    ``gfsclik train`` searches.
    """
    return _genome_space()


def _as_list(paths: Any) -> List[Any]:
    if isinstance(paths, (str, bytes, os.PathLike)):
        return [paths]
    return list(paths)


def _optimizer_arg(name_or_path: Any) -> str:
    if isinstance(name_or_path, os.PathLike):
        path = os.fspath(name_or_path)
        if not isinstance(path, str):
            raise OptimizerError(f"optimizer path {path!r} is not a str path")
        # A path object always means a file, even without a directory part.
        if os.sep not in path and (os.altsep is None or os.altsep not in path):
            path = os.curdir + os.sep + path
        return path
    if isinstance(name_or_path, str):
        if not name_or_path:
            raise OptimizerError(
                "optimizer name is empty: expected a name such as 'ga', 'cmaes', 'random', "
                "a plugin name or a path to a plugin library"
            )
        return name_or_path
    raise OptimizerError(
        f"optimizer is a {type(name_or_path).__name__}: expected a name (str) or a path to a "
        "plugin library"
    )


def _seed_arg(seed: Any) -> int:
    # The package's one integer rule (`_core.check_integer`, the Rust extraction).
    return _check_integer("seed", seed, 0, _U64_MAX, OptimizerError)


def _config_arg(config: Any) -> Optional[str]:
    if config is None:
        return None
    if isinstance(config, Mapping):
        return plain_json(config, "config", OptimizerError)
    if isinstance(config, (str, os.PathLike)):
        # The CLI's `--optimizer-config` reader; it raises OptimizerError naming the file.
        return _read_document(config, "optimizer config")
    raise OptimizerError(
        f"optimizer config is a {type(config).__name__}: expected None, a dict of "
        "hyperparameters or a path to a .toml/.json file"
    )


def _float_array(values: Any, what: str) -> npt.NDArray[np.float64]:
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError) as e:
        raise OptimizerError(f"{what} is not an array of numbers: {e}") from None
    if arr.dtype.kind not in "iuf":
        raise OptimizerError(f"{what} has dtype {arr.dtype}: expected real numbers")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _bool_mask(values: Any, n: int) -> npt.NDArray[np.bool_]:
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError) as e:
        raise OptimizerError(f"integer mask is not an array of bools: {e}") from None
    if arr.dtype != np.bool_:
        raise OptimizerError(
            f"integer mask has dtype {arr.dtype}: expected a bool mask with one entry per variable"
        )
    if arr.shape != (n,):
        raise OptimizerError(
            f"integer mask has shape {arr.shape}: expected ({n},), one bool per variable"
        )
    return np.ascontiguousarray(arr)


def _space_arrays(
    bounds: Any, space: Any, integer: Any
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], Optional[npt.NDArray[np.bool_]]]:
    if (bounds is None) == (space is None):
        raise OptimizerError(
            "give exactly one of bounds (an (n, 2) array or a sequence of (lower, upper) pairs) "
            "and space (\"genome\" or a (lower, upper[, integer]) tuple)"
        )
    if space is not None:
        if isinstance(space, str):
            if space != "genome":
                raise OptimizerError(
                    f"space = {space!r} is unknown: expected \"genome\" (the raw 62-gene genome) "
                    "or a (lower, upper[, integer]) tuple"
                )
            if integer is not None:
                raise OptimizerError(
                    "integer cannot be combined with space=\"genome\": its integer genes are fixed"
                )
            g_lower, g_upper, g_mask = genome_space()
            return g_lower, g_upper, g_mask
        if not isinstance(space, (tuple, list)) or len(space) not in (2, 3):
            raise OptimizerError(
                f"space is a {type(space).__name__}: expected \"genome\" or a "
                "(lower, upper[, integer]) tuple"
            )
        lower = _float_array(space[0], "space lower bounds")
        upper = _float_array(space[1], "space upper bounds")
        if lower.ndim != 1 or lower.shape != upper.shape:
            raise OptimizerError(
                f"space bounds have shapes {lower.shape} and {upper.shape}: expected two 1-D "
                "arrays of the same length"
            )
        if len(space) == 3:
            if integer is not None:
                raise OptimizerError("integer given twice: in space and as integer=")
            integer = space[2]
        space_mask = None if integer is None else _bool_mask(integer, lower.shape[0])
        return lower, upper, space_mask
    arr = _float_array(bounds, "bounds")
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise OptimizerError(
            f"bounds have shape {arr.shape}: expected (n, 2) with n >= 1, one (lower, upper) "
            "pair per variable"
        )
    mask = None if integer is None else _bool_mask(integer, arr.shape[0])
    return np.ascontiguousarray(arr[:, 0]), np.ascontiguousarray(arr[:, 1]), mask


class Optimizer:
    """A Rust optimizer (bundled or plugin) over a box of real and integer variables.

    Args:
        name_or_path: ``"ga"``, ``"cmaes"``, ``"random"``, the name of a plugin on
            ``GFSCLIK_PLUGIN_PATH`` or in ``plugin_paths``, or the path of a plugin library
            (a ``str`` containing a path separator or ending in ``.so``, or any path object).
        bounds: the box, an ``(n, 2)`` array or a sequence of ``(lower, upper)`` pairs (real
            variables need ``lower < upper``; integer ones ``lower <= upper``, both integral).
        space: instead of ``bounds``: ``"genome"`` for the raw 62-gene genome space of
            :func:`genome_space` (what ``gfsclik train`` searches), or a
            ``(lower, upper[, integer])`` tuple of arrays.
        seed: the run seed (an integer in 0..2^64-1), the optimizer's only source of randomness:
            the same optimizer, space, seed, configuration and told fitness values give
            bit-identical candidates, here and in the CLI.
        config: the optimizer's hyperparameters, a dict or a ``.toml``/``.json`` file; fields not
            given keep their defaults (:attr:`default_config`), unknown fields are errors.
        integer: with ``bounds``: a bool mask marking integer variables (candidates then hold
            integral values there).
        plugin_paths: extra plugin library files, or directories to scan, like the CLI's
            ``--plugin``.

    Raises:
        PluginError: an unknown name (the message lists the available ones), or a library that
            does not exist, does not load, lacks the entry symbol or has another ABI version,
            naming the file.
        OptimizerError: bad bounds, mask or seed, or a configuration the optimizer refuses
            (naming the field and its valid range).

    An optimizer may be used from any thread, one call at a time (the native instance is behind
    a lock). It is driven by strict ask/tell: :meth:`ask` once, then :meth:`tell` exactly that
    many finite fitness values, and so on, until :meth:`ask` returns an empty batch.
    """

    def __init__(
        self,
        name_or_path: Union[str, "os.PathLike[str]"],
        bounds: Any = None,
        *,
        space: Any = None,
        seed: int = 0,
        config: Union[None, Mapping[str, Any], PathLike] = None,
        integer: Any = None,
        plugin_paths: Optional[Sequence[PathLike]] = None,
    ) -> None:
        name = _optimizer_arg(name_or_path)
        lower, upper, mask = _space_arrays(bounds, space, integer)
        paths = None if plugin_paths is None else [os.fspath(p) for p in _as_list(plugin_paths)]
        self._native = OptimizerCore(
            name, lower, upper, mask, _seed_arg(seed), _config_arg(config), paths
        )
        self._name = self._native.name

    @property
    def _core(self) -> OptimizerCore:
        return self._native

    def ask(self) -> npt.NDArray[np.float64]:
        """The next batch of candidates, a fresh ``(batch, dimension)`` float64 array.

        An empty ``(0, dimension)`` batch means the optimizer has finished (:attr:`finished`).

        Raises:
            OptimizerError: the last batch has not been told yet, the optimizer failed, or it
                returned a candidate outside the space.
        """
        return self._core.ask()

    def tell(self, fitness: Any) -> None:
        """Tell the fitness (minimised) of every candidate of the last :meth:`ask`, in order.

        Args:
            fitness: a 1-D array or sequence of exactly as many finite real numbers as the last
                batch had candidates.

        Raises:
            OptimizerError: no batch is pending, the length differs, or a value is NaN or
                infinite (naming its index). After a refused ``tell`` the batch stays pending:
                tell it again with valid values.
        """
        arr = _float_array(fitness, "fitness")
        if arr.ndim != 1:
            raise OptimizerError(
                f"fitness has shape {arr.shape}: expected a 1-D array with one value per "
                "candidate of the last ask"
            )
        self._core.tell(arr)

    def status(self) -> Dict[str, Any]:
        """The optimizer's internal state (generation, best fitness, step size, ...), a dict."""
        return self._core.status()

    @property
    def name(self) -> str:
        """The optimizer's name (``"ga"``, ``"cmaes"``, ...)."""
        return self._core.name

    @property
    def description(self) -> str:
        """Its one-line description."""
        return self._core.description

    @property
    def source(self) -> str:
        """``"bundled"``, or ``"plugin"`` for a library loaded from a file."""
        return self._core.source

    @property
    def path(self) -> Optional[str]:
        """The plugin library file; ``None`` for a bundled optimizer."""
        return self._core.path

    @property
    def abi_version(self) -> int:
        """The plugin ABI version of its function table."""
        return self._core.abi_version

    @property
    def dimension(self) -> int:
        """Number of variables."""
        return self._core.dimension

    @property
    def seed(self) -> int:
        """The run seed."""
        return self._core.seed

    @property
    def default_config(self) -> Dict[str, Any]:
        """The optimizer's default hyperparameters (every field)."""
        return self._core.default_config

    @property
    def config(self) -> Dict[str, Any]:
        """The effective hyperparameters: the defaults with the given fields laid over."""
        return self._core.config

    @property
    def lower(self) -> npt.NDArray[np.float64]:
        """Lower bounds of the space."""
        return self._core.lower

    @property
    def upper(self) -> npt.NDArray[np.float64]:
        """Upper bounds of the space."""
        return self._core.upper

    @property
    def integer(self) -> npt.NDArray[np.bool_]:
        """Which variables are integers."""
        return self._core.integer

    @property
    def finished(self) -> bool:
        """Whether an :meth:`ask` has returned an empty batch."""
        return self._core.finished

    @property
    def pending(self) -> Optional[int]:
        """Candidates of the last :meth:`ask` not yet told, or ``None``."""
        return self._core.pending

    def __repr__(self) -> str:
        where = self.path if self.path is not None else self.source
        return (
            f"Optimizer({self.name!r}, source={where!r}, dimension={self.dimension}, "
            f"seed={self.seed})"
        )


@dataclass(frozen=True)
class RunResult:
    """The outcome of :func:`run`.

    Attributes:
        best_x: the best candidate evaluated (the first one, if fitness ties), float64.
        best_fitness: its fitness.
        evaluations: objective evaluations spent (never more than the budget).
        generations: batches evaluated (the last one may have been cut by the budget).
        stop_reason: ``"budget_exhausted"``, ``"optimizer_finished"`` or ``"interrupted"``
            (Ctrl-C, or the callback returned ``True``).
        curve: the anytime curve, ``(evaluations, best fitness so far)`` after each batch.
        optimizer: the optimizer's name.
        seed: its seed.
        wall_s: wall time of the run in seconds.
    """

    best_x: npt.NDArray[np.float64]
    best_fitness: float
    evaluations: int
    generations: int
    stop_reason: str
    curve: List[Tuple[int, float]] = field(default_factory=list)
    optimizer: str = ""
    seed: int = 0
    wall_s: float = 0.0

    def __repr__(self) -> str:
        """One line: the optimizer, the outcome and the sizes, not the whole curve and
        candidate (``to_dict()`` has everything)."""
        return (
            f"RunResult(optimizer={self.optimizer!r}, seed={self.seed}, "
            f"best_fitness={self.best_fitness:.6g}, evaluations={self.evaluations}, "
            f"generations={self.generations}, stop_reason={self.stop_reason!r}, "
            f"best_x=<{len(self.best_x)} values>, curve=<{len(self.curve)} points>, "
            f"wall_s={self.wall_s:.3g})"
        )

    def to_dict(self) -> Dict[str, Any]:
        """The result as plain Python values (JSON-serializable)."""
        return {
            "optimizer": self.optimizer,
            "seed": self.seed,
            "best_x": [float(v) for v in self.best_x],
            "best_fitness": self.best_fitness,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "stop_reason": self.stop_reason,
            "curve": [[e, f] for e, f in self.curve],
            "wall_s": self.wall_s,
        }


def _fmt_num(x: float) -> str:
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x))


def _scalar_fitness(value: Any, where: str) -> float:
    if isinstance(value, (bool, np.bool_)):
        raise OptimizerError(f"the objective returned a bool for {where}: expected a real number")
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return float(value)
    raise OptimizerError(
        f"the objective returned a {type(value).__name__} for {where}: expected a real number "
        "(with batch=True the objective takes the whole batch)"
    )


class _TextProgress:
    """Progress lines on stderr when tqdm is not installed (at most one per second)."""

    def __init__(self, total: int, desc: str) -> None:
        self.total = total
        self.desc = desc
        self.n = 0
        self.postfix = ""
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def update(self, k: int, postfix: str) -> None:
        self.n += k
        self.postfix = postfix
        now = time.monotonic()
        if now - self.last >= 1.0:
            self.last = now
            self._write(final=False)

    def _write(self, final: bool) -> None:
        line = f"{self.desc}: {self.n}/{self.total} evaluations, {self.postfix}"
        if self.tty:
            sys.stderr.write("\r" + line + ("\n" if final else ""))
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        self._write(final=True)


def _progress_bar(enabled: Optional[bool], total: int, desc: str) -> Any:
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm  # type: ignore[import-untyped]
    except ImportError:
        return _TextProgress(total, desc)
    return tqdm(total=total, desc=desc, unit="eval", file=sys.stderr, dynamic_ncols=True)


@runtime_checkable
class AskTellOptimizer(Protocol):
    """What :func:`run` drives: any object with ``ask()`` and ``tell(fitness)``.

    :class:`Optimizer` is one; so is any Python optimizer written to this protocol (e.g. a
    pycma wrapper). ``ask()`` returns the next batch as a ``(k, dimension)`` array of real
    numbers (an empty batch means the optimizer has finished); ``tell(fitness)`` receives a 1-D
    float64 array with the fitness (minimised) of each of those ``k`` candidates, in order.
    Optional attributes used when present: ``name`` (the progress bar label and
    :attr:`RunResult.optimizer`; default: the class name), ``seed`` (an int, for
    :attr:`RunResult.seed`; default 0) and ``status()`` (a dict for the callback's records;
    default ``{}``).
    """

    def ask(self) -> Any: ...

    def tell(self, fitness: Any) -> Any: ...


def _is_ask_tell(obj: Any) -> bool:
    return callable(getattr(obj, "ask", None)) and callable(getattr(obj, "tell", None))


def _optimizer_name(optimizer: Any) -> str:
    if isinstance(optimizer, Optimizer):
        return optimizer.name
    name = getattr(optimizer, "name", None)
    if isinstance(name, str) and name:
        return name
    return type(optimizer).__name__


def _optimizer_seed(optimizer: Any) -> int:
    if isinstance(optimizer, Optimizer):
        return optimizer.seed
    seed = getattr(optimizer, "seed", None)
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return int(seed)
    return 0


def _optimizer_status(optimizer: Any) -> Dict[str, Any]:
    if isinstance(optimizer, Optimizer):
        return optimizer.status()
    status = getattr(optimizer, "status", None)
    if callable(status):
        value = status()
        return dict(value) if isinstance(value, Mapping) else {"status": value}
    return {}


def _ask_batch(optimizer: Any, name: str, dimension: Optional[int]) -> npt.NDArray[np.float64]:
    """``optimizer.ask()`` of a Python optimizer as a checked ``(k, n)`` float64 array."""
    X = _float_array(optimizer.ask(), f"the batch asked from optimizer {name!r}")
    if X.size == 0:
        return X.reshape(0, dimension if dimension is not None else 0)
    if X.ndim != 2:
        raise OptimizerError(
            f"optimizer {name!r} asked a batch of shape {X.shape}: expected a 2-D "
            "(candidates, dimension) array"
        )
    if dimension is not None and X.shape[1] != dimension:
        raise OptimizerError(
            f"optimizer {name!r} asked a batch of shape {X.shape}: expected {dimension} "
            "columns, as in its earlier batches"
        )
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise OptimizerError(
            f"optimizer {name!r} asked candidate {int(bad[0])} with a non-finite value: "
            "expected finite numbers"
        )
    return X


class _CheckedAskTell:
    """A Python ask/tell optimizer as the driver receives it: every batch checked (a 2-D array
    of finite numbers, the same width every time) and converted to float64."""

    def __init__(self, optimizer: Any, name: str) -> None:
        self.optimizer = optimizer
        self.name = name
        self.dimension: Optional[int] = None

    def ask(self) -> npt.NDArray[np.float64]:
        X = _ask_batch(self.optimizer, self.name, self.dimension)
        self.dimension = int(X.shape[1])
        return X

    def tell(self, fitness: npt.NDArray[np.float64]) -> Any:
        return self.optimizer.tell(fitness)


def _native_core(optimizer: Any) -> Optional[OptimizerCore]:
    """The Rust instance of ``optimizer`` if the driver may call it directly (an
    :class:`Optimizer` whose ``ask``, ``tell`` and ``status`` are not overridden), else ``None``."""
    kind = type(optimizer)
    if isinstance(optimizer, Optimizer) and all(
        getattr(kind, method) is getattr(Optimizer, method) for method in ("ask", "tell", "status")
    ):
        return optimizer._core
    return None


def _observer(
    optimizer: Any,
    native: bool,
    bar: Any,
    callback: Optional[Callable[[Dict[str, Any]], Any]],
) -> Optional[Callable[[Dict[str, Any]], bool]]:
    """What the driver calls after each batch: the progress bar, then the callback (whose
    ``True`` stops the run); ``None`` when there is neither."""
    if bar is None and callback is None:
        return None

    def observe(record: Dict[str, Any]) -> bool:
        if bar is not None:
            postfix = f"gen {record['generation']} best {record['best_fitness']:.6g}"
            if isinstance(bar, _TextProgress):
                bar.update(record["batch_size"], postfix)
            else:
                bar.set_postfix_str(postfix, refresh=False)
                bar.update(record["batch_size"])
        if callback is None:
            return False
        if not native:  # a Python optimizer's status is shown as the Python value it is
            record["status"] = _optimizer_status(optimizer)
        return callback(record) is True

    return observe


def run(
    optimizer: Union[Optimizer, AskTellOptimizer],
    objective: Callable[..., Any],
    budget: int,
    *,
    batch: bool = False,
    progress: Optional[bool] = None,
    callback: Optional[Callable[[Dict[str, Any]], Any]] = None,
) -> RunResult:
    """Minimise ``objective`` with ``optimizer`` for at most ``budget`` evaluations.

    The loop is the Rust driver's, the one ``gfsclik train`` runs, with its budget semantics:
    before each batch, stop if the budget is spent; ask; an empty batch ends the run
    (``"optimizer_finished"``); when the budget does not cover the whole batch, only its first
    candidates are evaluated and the run ends **without telling** the optimizer
    (``"budget_exhausted"``; the optimizer is then left with a pending batch and cannot be asked
    again); otherwise the fitness values are told. So ``evaluations <= budget`` always, and
    with the same optimizer, seed, configuration and objective the best fitness and the curve
    equal the CLI's.

    Args:
        optimizer: a fresh :class:`Optimizer` (or one to continue), or any object with
            ``ask()`` and ``tell(fitness)`` methods (:class:`AskTellOptimizer`), driven the same
            way; its batches are checked (a 2-D array of finite numbers, the same width every
            time) and its ``name`` labels the progress bar (default: its class name).
        objective: ``f(x) -> float`` called once per candidate with a fresh 1-D float64 array;
            with ``batch=True``, ``f(X) -> array`` called once per batch with a fresh
            ``(k, dimension)`` float64 array, returning ``k`` values (e.g.
            ``lambda X: gfsclik.evaluate_batch(X, "train")`` on the genome space).
        budget: maximum number of evaluations, an integer in 1..=``MAX_BUDGET`` (10⁸, the
            bound of ``gfsclik train --budget``).
        batch: pass whole batches to the objective.
        progress: ``None`` (default) shows a progress bar on stderr only if stderr is a terminal;
            ``True`` always shows one; ``False`` never writes anything. The bar is tqdm's when
            tqdm is installed, else a line per second.
        callback: called after each batch with a dict: ``generation``, ``evaluations``,
            ``batch_size``, ``batch_best``, ``batch_mean``, ``best_fitness``, ``improved`` and
            ``status`` (the optimizer's :meth:`Optimizer.status`). Returning ``True`` stops the
            run with ``"interrupted"``.

    Returns:
        A :class:`RunResult` with the best candidate, its fitness and the anytime curve.

    Raises:
        OptimizerError: a bad budget; the objective returned a non-finite value (naming the
            candidate, the batch and the evaluation) or the wrong number of values; the
            optimizer failed; or no candidate was evaluated at all.
        Exception: whatever the objective, the callback or a Python optimizer's ``ask`` /
            ``tell`` raises, unchanged (the very exception object, re-raised once the driver
            has returned).

    Ctrl-C (``KeyboardInterrupt``) during a run returns the partial result, with
    ``stop_reason="interrupted"`` and the batches completed so far (the batch being evaluated
    is dropped and not told), like ``gfsclik train``; if no batch had been completed, the
    ``KeyboardInterrupt`` propagates.
    """
    if not isinstance(optimizer, Optimizer) and not _is_ask_tell(optimizer):
        raise OptimizerError(
            f"optimizer is a {type(optimizer).__name__}: expected a gfsclik.Optimizer "
            "(or an object with ask() and tell() methods)"
        )
    if not callable(objective):
        raise OptimizerError(f"objective is a {type(objective).__name__}: expected a callable")
    # `gfsclik train --budget`'s bound, with the package's one integer rule.
    budget = _check_integer("budget", budget, 1, MAX_BUDGET, OptimizerError)

    name = _optimizer_name(optimizer)
    core = _native_core(optimizer)
    native = core is not None
    driven = core if core is not None else _CheckedAskTell(optimizer, name)

    def evaluate(X: npt.NDArray[np.float64], generation: int, evaluations: int) -> Any:
        return _evaluate(objective, X, batch, generation, evaluations)

    bar = _progress_bar(progress, budget, name)
    start = time.perf_counter()
    try:
        outcome = _drive(
            driven,
            evaluate,
            budget,
            _observer(optimizer, native, bar, callback),
            status=native and callback is not None,
        )
    finally:
        if bar is not None:
            bar.close()
    return RunResult(
        best_x=outcome["best"],
        best_fitness=outcome["best_fitness"],
        evaluations=outcome["evaluations"],
        generations=outcome["generations"],
        stop_reason=outcome["stop_reason"],
        curve=outcome["curve"],
        optimizer=name,
        seed=_optimizer_seed(optimizer),
        wall_s=time.perf_counter() - start,
    )


def _evaluate(
    objective: Callable[..., Any],
    X: npt.NDArray[np.float64],
    batch: bool,
    generation: int,
    evaluations: int,
) -> npt.NDArray[np.float64]:
    """The driver's objective hook: the fitness of the fresh batch ``X`` (batch ``generation``,
    after ``evaluations``) from the user's ``objective``, as a checked 1-D float64 array."""
    k = X.shape[0]
    if batch:
        values = objective(X)
        try:
            fitness = np.asarray(values)
        except (TypeError, ValueError) as e:
            raise OptimizerError(
                f"the objective returned something that is not an array of numbers for batch "
                f"{generation}: {e}"
            ) from None
        if fitness.dtype.kind not in "iuf":
            raise OptimizerError(
                f"the objective returned an array of dtype {fitness.dtype} for batch "
                f"{generation}: expected real numbers"
            )
        if fitness.shape != (k,):
            raise OptimizerError(
                f"the objective returned {fitness.size} values of shape {fitness.shape} for a "
                f"batch of {k}: expected shape ({k},)"
            )
        fitness = np.array(fitness, dtype=np.float64)
    else:
        fitness = np.empty(k, dtype=np.float64)
        for i in range(k):
            where = f"candidate {i} of batch {generation} (evaluation {evaluations + i + 1})"
            fitness[i] = _scalar_fitness(objective(X[i].copy()), where)
    bad = np.flatnonzero(~np.isfinite(fitness))
    if bad.size:
        i = int(bad[0])
        raise OptimizerError(
            f"the objective returned {_fmt_num(float(fitness[i]))} for candidate {i} of batch "
            f"{generation} (evaluation {evaluations + i + 1}); expected a finite number "
            "(return a large finite penalty for a failed evaluation)"
        )
    return fitness
