"""Turns the ways a user can give a configuration into the JSON text the native core parses.

A configuration is ``None`` (the defaults), a ``dict`` with the sections of the core's config
(``arm``, ``controller``, ``scheduler``, ``fitness``, ``simulation``, ``monte_carlo``,
``plant``; only the values that change), or a path to a ``.toml`` / ``.json`` file in the same
format as the CLI's ``--config``. Unknown keys and bad values raise :class:`ConfigError` naming
them.

Files are not read here: a path goes to :func:`gfsclik._core.read_document`, the Rust reader the
CLI's ``--config`` and ``--optimizer-config`` use (``gfsclik_study::files::read_document``), so
a file means the same, and fails with the same message, in Python as on the command line. It
refuses files larger than its cap of 4 MiB (``MAX_DOCUMENT_BYTES``) before reading more.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Mapping, Optional, Type, Union

import numpy as np

from gfsclik._core import ConfigError, GfsClikError, check_integer, read_document

ConfigLike = Union[None, Mapping[str, Any], str, "os.PathLike[str]"]

#: Deepest nesting of a dict given as a configuration (docs/LIMITS.md): a configuration has
#: three levels; a deeper one is refused before Python's recursion limit is reached.
MAX_DEPTH = 32

_I64_MIN, _U64_MAX = -(2**63), 2**64 - 1


def plain_json(
    value: Mapping[str, Any], what: str = "config", error: Type[GfsClikError] = ConfigError
) -> str:
    """A dict of plain data (dicts with str keys, lists, str, bool, None, finite numbers) as
    JSON text for the Rust parser; anything else raises ``error`` naming the key path
    (``config.monte_carlo.seed``). Integers go through the package's one integer rule
    (``_core.check_integer``): any 64-bit integer, as TOML and JSON documents hold them; numpy
    scalars count as the numbers they hold. Nesting deeper than :data:`MAX_DEPTH` is refused."""
    return json.dumps(_plain(value, what, 0, error), allow_nan=False)


def _plain(value: Any, path: str, depth: int, error: Type[GfsClikError]) -> Any:
    if depth > MAX_DEPTH:
        raise error(
            f"{path.split('.')[0]} is nested deeper than {MAX_DEPTH} levels (at `{path[:80]}…`): "
            "expected a configuration of a few sections"
        )
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise error(f"`{path}` has a key {key!r} (a {type(key).__name__}): expected str keys")
            out[key] = _plain(item, f"{path}.{key}", depth + 1, error)
        return out
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{path}[{i}]", depth + 1, error) for i, v in enumerate(value)]
    if value is None or isinstance(value, (str, bool, np.bool_)):
        return bool(value) if isinstance(value, np.bool_) else value
    if isinstance(value, (int, np.integer)):
        return check_integer(path, value, _I64_MIN, _U64_MAX, error)
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise error(f"invalid argument `{path}` = {value}: expected a finite number")
        return float(value)
    raise error(
        f"`{path}` is a {type(value).__name__}: expected plain TOML/JSON data (a dict, list, "
        "str, bool, None or number)"
    )


def config_json(config: ConfigLike) -> Optional[str]:
    """The configuration as JSON text, or ``None`` for the defaults.

    A path is read and validated by the CLI's reader, which returns the whole configuration
    (defaults filled in); its errors (missing file, unsupported extension, a file over the cap,
    a parse error with the line, an unknown key, a bad value) raise :class:`ConfigError` naming
    the file.
    """
    if config is None:
        return None
    if isinstance(config, Mapping):
        return plain_json(config)
    if isinstance(config, (str, os.PathLike)):
        return read_document(config, "config")
    raise ConfigError(
        f"config is a {type(config).__name__}: expected None, a dict or a path to a .toml/.json file"
    )
