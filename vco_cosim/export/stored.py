"""Controllers that ``export`` rebuilds from controller.json's ``kernel`` entry.

The smc and adaptive-lqr laws are not state-space blocks: `vco-cosim design` stores them as
the C kernel's exact parameter vector (``kernel``: ``version`` and ``params``, the layout of
``control/c/vco_ctl.h``). :func:`load_exportable` reads either form; a ``kernel`` that is
malformed, of another version or not of the file's kind is a ConfigError naming the file
and the key.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.control import cexport
from vco_cosim.errors import ConfigError
from vco_cosim.tomlfile import file_problem

#: kinds whose controller.json holds only the kernel, and their kind word
KERNEL_KINDS = {"smc": cexport.KIND_SMC, "adaptive-lqr": cexport.KIND_ADAPTIVE_LQR}
_P = 4  # design plant states = tuning parameters (VCO_CTL_P)
#: words after [version, kind, Ts]: smc (vco_ctl.h), adaptive-lqr (its words, then the flags)
_WORDS = {
    cexport.KIND_SMC: _P * _P + 4 * _P + 3,
    cexport.KIND_ADAPTIVE_LQR: 2 * _P * _P + 4 * _P + 4 + 3 * _P + 4,
}
_M_WORD = 3 + 2 * _P * _P + 4 * _P + 3  # index of m in an adaptive-lqr vector


@dataclass
class StoredKernel:
    """A law given by its kernel parameters: enough for ``controller_params`` and export."""

    kind: str
    sample_time: float
    kernel_params: list[float]
    meta: dict[str, Any] = field(default_factory=dict)


def load_exportable(path: Path) -> Any:
    """The controller of ``path``: a StoredKernel for smc / adaptive-lqr, else the
    state-space block of :func:`vco_cosim.control.base.load_controller`."""
    from vco_cosim.control.base import load_controller

    data = _read_json(path)
    if not isinstance(data, dict) or data.get("kind") not in KERNEL_KINDS:
        return load_controller(path)
    return stored_kernel(data, path)


def _read_json(path: Path) -> Any:
    problem = file_problem(path, "controller file")
    if problem:
        raise ConfigError(f"{path}: {problem}")
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read controller: {exc}") from None


def stored_kernel(data: dict[str, Any], path: Path) -> StoredKernel:
    """The StoredKernel of an smc / adaptive-lqr controller.json (ConfigError naming the key)."""
    kind = data["kind"]
    ts = data.get("sample_time")
    if (
        isinstance(ts, bool)
        or not isinstance(ts, (int, float))
        or not (ts > 0 and math.isfinite(ts))
    ):
        raise ConfigError(f"{path}: key 'sample_time' must be a finite number > 0")
    entry = data.get("kernel")
    if entry is None:
        raise ConfigError(f"{path}: key 'kernel' missing (rewrite the file with vco-cosim design)")
    problem = kernel_problem(entry, KERNEL_KINDS[kind], float(ts))
    if problem:
        raise ConfigError(f"{path}: key 'kernel': {problem}")
    meta = data.get("design") if isinstance(data.get("design"), dict) else {}
    return StoredKernel(kind, float(ts), [float(v) for v in entry["params"]], meta)


def kernel_problem(entry: Any, kind_word: int, sample_time: float) -> str:
    """What is wrong with a ``kernel`` entry of the kind ``kind_word`` ("" if nothing)."""
    if not isinstance(entry, dict) or set(entry) != {"version", "params"}:
        return "must be an object with exactly 'version' and 'params'"
    if entry["version"] != cexport.VERSION or isinstance(entry["version"], bool):
        return (
            f"version {entry['version']!r} is not {cexport.VERSION} (rewrite with vco-cosim design)"
        )
    params = entry["params"]
    if not isinstance(params, list) or not all(_is_number(v) for v in params):
        return "'params' must be a list of finite numbers"
    if len(params) != 3 + _WORDS[kind_word]:
        return f"'params' has {len(params)} words, the layout has {3 + _WORDS[kind_word]}"
    head = [float(cexport.VERSION), float(kind_word), sample_time]
    if [float(v) for v in params[:3]] != head:
        return "'params' does not start with [version, kind, sample_time] of this file"
    if kind_word == cexport.KIND_ADAPTIVE_LQR:
        return _adaptive_problem(params)
    return ""


def _adaptive_problem(params: list[float]) -> str:
    m, seed, flags = params[_M_WORD], params[-4], params[-3:]
    if not (float(m).is_integer() and m >= 1):
        return f"'params': m = {m!r} is not an integer >= 1"
    if not (float(seed).is_integer() and 0 <= seed < 2**53):
        return f"'params': seed = {seed!r} is not an integer in [0, 2^53)"
    if any(v not in (0.0, 1.0) for v in flags):
        return "'params': guard, relative, enabled must be 0 or 1"
    return ""


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
