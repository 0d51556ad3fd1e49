"""Reading input files with the one-line errors of the CLI (file named, no traceback)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from vco_cosim.errors import ConfigError


def file_problem(path: Path, what: str = "file") -> str:
    """Why ``path`` cannot be read as a ``what``: "no such WHAT", "is a folder, not a
    WHAT", or "" when it is a file."""
    path = Path(path)
    if path.is_file():
        return ""
    if path.is_dir():
        return f"is a folder, not {_article(what)} {what}"
    return f"no such {what}"


def _article(noun: str) -> str:
    """ "a" or "an" before ``noun`` (an acronym such as SSP is read letter by letter)."""
    first = noun.split()[0] if noun.split() else ""
    if first.isupper():
        return "an" if first[0] in "AEFHILMNORSX" else "a"
    return "an" if first[:1].lower() in "aeiou" else "a"


def read_toml(path: Path, what: str = "configuration file") -> dict[str, Any]:
    """The parsed document; ConfigError "PATH: no such WHAT", "PATH: is a folder, not a
    WHAT" or "NAME: not valid TOML (…)"."""
    path = Path(path)
    problem = file_problem(path, what)
    if problem:
        raise ConfigError(f"{path}: {problem}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the {what} ({exc})") from None
