"""Reading a TOML input file with the one-line errors of the CLI (file named, no traceback)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from vco_cosim.errors import ConfigError


def read_toml(path: Path, what: str = "configuration file") -> dict[str, Any]:
    """The parsed document; ConfigError "PATH: no such WHAT" or "NAME: not valid TOML (…)"."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML ({exc})") from None
