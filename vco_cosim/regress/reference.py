"""Reference result files: a CSV of time + signals behind ``# key: json`` header lines.

The header records what made the reference (case, controller kind, step, decimation, the
configuration document, the FMU files' SHA-256, the tool version, the date), so that a
failing check can say what changed. Files are written atomically (temporary file in the
same folder, then renamed).
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
from typing import Any

import pandas as pd

from vco_cosim.atomic import write_text
from vco_cosim.errors import ConfigError

MAGIC = "# vco-cosim regression reference"
FLOAT_FORMAT = "%.10g"


def write_reference(path: Path, data: pd.DataFrame, meta: dict[str, Any]) -> bool:
    """Write ``data`` (time first) with the ``meta`` header, atomically.

    A file whose content differs only in ``created`` is left alone (no churn): False.
    """
    lines = [MAGIC]
    lines += [f"# {key}: {json.dumps(value, sort_keys=True)}" for key, value in meta.items()]
    body = data.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")
    text = "\n".join(lines) + "\n" + body
    if path.is_file() and _undated(path.read_text()) == _undated(text):
        return False
    write_text(path, text)
    return True


def _undated(text: str) -> list[str]:
    return [line for line in text.splitlines() if not line.startswith("# created: ")]


def read_reference(path: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """(data, meta) of a reference file; ConfigError naming the file if it is not one."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the reference ({exc.strerror})") from None
    if not text.startswith(MAGIC):
        raise ConfigError(f"{path}: not a vco-cosim regression reference")
    meta: dict[str, Any] = {}
    body = []
    for line in text.splitlines():
        if line.startswith("# ") and ": " in line:
            key, _, value = line[2:].partition(": ")
            try:
                meta[key] = json.loads(value)
            except json.JSONDecodeError:
                raise ConfigError(f"{path}: bad header line {line!r}") from None
        elif not line.startswith("#"):
            body.append(line)
    try:
        data = pd.read_csv(io.StringIO("\n".join(body)))
    except Exception as exc:
        raise ConfigError(f"{path}: not a readable CSV ({exc})") from None
    if "time" not in data.columns:
        raise ConfigError(f"{path}: no 'time' column")
    return data, meta


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def flatten(doc: Any, prefix: str = "") -> dict[str, Any]:
    """{"structure.parameters.k": 1e6, ...} of a nested configuration document."""
    if not isinstance(doc, dict):
        return {prefix: doc}
    out: dict[str, Any] = {}
    for key, value in doc.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict) and value:
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def config_changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Readable differences 'key: old -> new' between two configuration documents."""
    a, b = flatten(old), flatten(new)
    out = []
    for key in sorted(set(a) | set(b)):
        if a.get(key, "<unset>") != b.get(key, "<unset>"):
            out.append(f"{key}: {_show(a.get(key, '<unset>'))} -> {_show(b.get(key, '<unset>'))}")
    return out


def _show(value: Any) -> str:
    return value if isinstance(value, str) and value == "<unset>" else json.dumps(value)
