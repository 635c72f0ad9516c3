"""Turns the ways a user can give a configuration into the JSON text the native core parses.

A configuration is ``None`` (the defaults), a ``dict`` with the sections of the core's config
(``arm``, ``controller``, ``scheduler``, ``fitness``, ``simulation``, ``monte_carlo``,
``plant``; only the values that change), or a path to a ``.toml`` / ``.json`` file in the same
format as the CLI's ``--config``. Unknown keys and bad values raise :class:`ConfigError` naming
them.
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Union

from gfsclik._core import ConfigError

ConfigLike = Union[None, Mapping[str, Any], str, "os.PathLike[str]"]


def config_json(config: ConfigLike) -> Optional[str]:
    """The configuration as JSON text, or ``None`` for the defaults."""
    if config is None:
        return None
    if isinstance(config, Mapping):
        try:
            return json.dumps(dict(config), allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"config cannot be written as JSON: {e}") from None
    if isinstance(config, (str, os.PathLike)):
        path = os.fspath(config)
        if not os.path.isfile(path):
            raise ConfigError(f"config file {path!r} does not exist: expected a .toml or .json file")
        with open(path, "rb") as f:
            data = f.read()
        if path.endswith(".toml"):
            try:
                import tomllib  # Python >= 3.11
            except ModuleNotFoundError:  # pragma: no cover - Python 3.9/3.10
                try:
                    import tomli as tomllib  # type: ignore[no-redef]
                except ModuleNotFoundError:
                    raise ConfigError(
                        f"reading {path!r} needs Python >= 3.11 or the `tomli` package"
                    ) from None
            try:
                parsed = tomllib.loads(data.decode("utf-8"))
            except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
                raise ConfigError(f"malformed TOML in {path!r}: {e}") from None
            return json.dumps(parsed)
        if path.endswith(".json"):
            try:
                return json.dumps(json.loads(data))
            except (UnicodeDecodeError, ValueError) as e:
                raise ConfigError(f"malformed JSON in {path!r}: {e}") from None
        raise ConfigError(f"config file {path!r}: expected a .toml or .json extension")
    raise ConfigError(
        f"config is a {type(config).__name__}: expected None, a dict or a path to a .toml/.json file"
    )
