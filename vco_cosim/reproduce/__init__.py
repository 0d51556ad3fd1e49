"""Thesis reproductions: each id (``fig2.4``, ``table3.2``, ...) gives rows of ours vs thesis.

A reproduction module registers a function with :func:`reproduction`; the function takes
an output folder (for figures and any intermediate files) and an options mapping, and
returns a :class:`Reproduction`. Each row holds descriptive keys (``controller``, ``erk``,
``peak_hz``, ...) plus ``thesis`` (number or None), ``ours`` (number or None) and ``unit``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.errors import ConfigError
from vco_cosim.jsonutil import json_safe

#: Modules that register reproductions, imported on first use.
REPRODUCTION_MODULES: tuple[str, ...] = ("chapter2", "chapter3", "chapter4", "chapter5")


@dataclass
class Reproduction:
    """The result of one reproduction: rows, figure files and free-text notes."""

    id: str
    title: str
    rows: list[dict[str, Any]]
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def as_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "title": self.title,
            "rows": [json_safe(r) for r in self.rows],
            "figures": [str(p) for p in self.figures],
            "notes": self.notes,
        }


def standard_error(values: Any) -> float:
    """Standard error of the mean of ``values`` (sample std, ddof 1, / sqrt n); NaN for n < 2."""
    import numpy as np

    x = np.asarray(values, dtype=float).reshape(-1)
    return float(np.std(x, ddof=1) / np.sqrt(x.size)) if x.size > 1 else float("nan")


ReproduceFunction = Callable[[Path, dict[str, Any]], Reproduction]
_REGISTRY: dict[str, tuple[str, ReproduceFunction]] = {}


def reproduction(id: str, title: str) -> Callable[[ReproduceFunction], ReproduceFunction]:
    """Register ``fn`` as the reproduction ``id``."""

    def deco(fn: ReproduceFunction) -> ReproduceFunction:
        _REGISTRY[id] = (title, fn)
        return fn

    return deco


def _load() -> None:
    for name in REPRODUCTION_MODULES:
        importlib.import_module(f"vco_cosim.reproduce.{name}")


def available() -> dict[str, str]:
    """id -> title of every registered reproduction."""
    _load()
    return {k: v[0] for k, v in sorted(_REGISTRY.items())}


def run_reproduction(id: str, out_dir: Path, options: dict[str, Any] | None = None) -> Reproduction:
    """Run the reproduction ``id``, writing its figures under ``out_dir``."""
    _load()
    if id not in _REGISTRY:
        raise ConfigError(f"unknown reproduction {id!r}; known: {', '.join(sorted(_REGISTRY))}")
    out_dir.mkdir(parents=True, exist_ok=True)
    return _REGISTRY[id][1](out_dir, dict(options or {}))
