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
import os
from typing import Any, Mapping, Optional, Union

from gfsclik._core import ConfigError, read_document

ConfigLike = Union[None, Mapping[str, Any], str, "os.PathLike[str]"]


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
        try:
            return json.dumps(dict(config), allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"config cannot be written as JSON: {e}") from None
    if isinstance(config, (str, os.PathLike)):
        return read_document(config, "config")
    raise ConfigError(
        f"config is a {type(config).__name__}: expected None, a dict or a path to a .toml/.json file"
    )
