"""Sweep files: a base rig configuration and a grid or a list of dotted-key overrides.

```toml
base = "rco_lqr.toml"                 # relative to the sweep file
[grid]                                # every combination is one run
"simulation.seed" = [1, 2, 3, 4]
"actuator.stiffness_error" = [-0.5, 0.0, 0.25, 0.5]
# or, instead of (or as well as) [grid]:
[[list]]                              # each table is one run
"simulation.seed" = 1
"actuator.stiffness_error" = 0.5
```

A dotted key descends through the tables of the base configuration; the rest of the key
after the last existing (or standard: ``parameters``, ``ports``) table is the leaf name,
so ``"rig.parameters.s.m"`` sets parameter ``s.m`` of ``[rig.parameters]``. Every
override is checked by applying it to the base and parsing the result with
:meth:`RigConfig.from_dict`; errors name the sweep file and the dotted key.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.cosim.config import SECTIONS, RigConfig
from vco_cosim.errors import ConfigError, DesignError, VcoCosimError, plain
from vco_cosim.tomlfile import file_problem, read_toml

SWEEP_KEYS = ("base", "grid", "list", "description")
_SUBTABLES = ("parameters", "ports")


@dataclass
class Sweep:
    """A checked campaign: the base config and one override mapping per run."""

    source: Path
    base_path: Path
    base: dict[str, Any]
    runs: list[dict[str, Any]]
    keys: list[str] = field(default_factory=list)
    description: str = ""

    @property
    def base_dir(self) -> Path:
        return self.base_path.parent

    def base_hash(self) -> str:
        return stable_hash(self.base)

    def run_ids(self) -> list[str]:
        return [run_id(ov) for ov in self.runs]


def stable_hash(obj: Any, length: int = 16) -> str:
    """Hex digest of the canonical JSON of ``obj`` (sorted keys): stable across runs."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def run_id(overrides: dict[str, Any]) -> str:
    """A run's id: the stable hash of its overrides."""
    return stable_hash(overrides)


def apply_overrides(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of ``base`` with every dotted key of ``overrides`` set."""
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        _set(out, key, copy.deepcopy(value))
    return out


def _set(doc: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node, depth = doc, 0
    while depth < len(parts) - 1:
        name = parts[depth]
        child = node.get(name)
        standard = (depth == 0 and name in SECTIONS) or name in _SUBTABLES
        if isinstance(child, dict):
            node = child
        elif child is None and standard:
            node = node.setdefault(name, {})
        else:
            break
        depth += 1
    node[".".join(parts[depth:])] = value


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file (ConfigError naming the file and key on bad input)."""
    path = Path(path)
    doc = read_toml(path, "sweep file")
    unknown = sorted(set(doc) - set(SWEEP_KEYS))
    if unknown:
        raise ConfigError(
            f"{path.name}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(SWEEP_KEYS)})"
        )
    base_path, base = _base(path, doc)
    grid, items = _grid_runs(path, doc.get("grid")), _list_runs(path, doc.get("list"))
    runs = grid + items
    _refuse_repeated_runs(path, len(grid), runs)
    if not runs:
        raise ConfigError(f"{path.name}: [grid] and [[list]] are empty: nothing to run")
    keys = list(dict.fromkeys(k for ov in runs for k in ov))
    sweep = Sweep(path.resolve(), base_path, base, runs, keys, str(doc.get("description", "")))
    validate(sweep)
    return sweep


def _base(path: Path, doc: dict[str, Any]) -> tuple[Path, dict[str, Any]]:
    name = doc.get("base")
    if not isinstance(name, str):
        raise ConfigError(f"{path.name}: base: missing (the base rig configuration file)")
    base_path = (path.resolve().parent / name).resolve()
    problem = file_problem(base_path, "configuration file")
    if problem:
        raise ConfigError(f"{path.name}: base: {problem}: {base_path}")
    return base_path, read_toml(base_path)


def _grid_runs(path: Path, grid: Any) -> list[dict[str, Any]]:
    if grid is None:
        return []
    if not isinstance(grid, dict):
        raise ConfigError(f"{path.name}: [grid] must be a table of key = [values]")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f'{path.name}: [grid] "{key}": must be a non-empty list of values')
    if not grid:
        return []
    for key, values in grid.items():
        seen: dict[str, int] = {}
        for i, value in enumerate(values, start=1):
            first = seen.setdefault(canonical(value), i)
            if first != i:
                raise ConfigError(
                    f'{path.name}: [grid] "{key}": value {_show(value)} is given twice '
                    f"(positions {first} and {i}); each value is one run, give it once"
                )
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]


def canonical(value: Any) -> str:
    """A value's identity as a run parameter: 1 and 1.0 are the same (TOML int or float),
    true and 1 are not; tables compare by content, whatever their key order."""

    def norm(v: Any) -> Any:
        if isinstance(v, bool) or not isinstance(v, int | float | list | dict):
            return v
        if isinstance(v, list):
            return [norm(x) for x in v]
        if isinstance(v, dict):
            return {k: norm(x) for k, x in v.items()}
        return float(v)

    return json.dumps(norm(value), sort_keys=True, default=str)


def _show(value: Any) -> str:
    """A value as TOML-ish text for messages (plain numbers, no numpy reprs)."""
    return json.dumps(value, default=str)


def _refuse_repeated_runs(path: Path, n_grid: int, runs: list[dict[str, Any]]) -> None:
    """Two runs with the same overrides would share one id (one row): refuse, naming them."""
    seen: dict[str, int] = {}
    for i, overrides in enumerate(runs):
        first = seen.setdefault(canonical(overrides), i)
        if first == i:
            continue
        where = [
            "a [grid] run" if j < n_grid else f"[[list]] entry {j - n_grid + 1}" for j in (first, i)
        ]
        raise ConfigError(
            f"{path.name}: {where[1]} repeats {where[0]} ({_show(overrides)}); "
            "each run must differ in at least one value"
        )


def _list_runs(path: Path, items: Any) -> list[dict[str, Any]]:
    if items is None:
        return []
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ConfigError(f"{path.name}: [[list]] must be an array of tables")
    for i, item in enumerate(items):
        if not item:
            raise ConfigError(f"{path.name}: [[list]] entry {i + 1} is empty")
    return [dict(item) for item in items]


def _check(sweep: Sweep, overrides: dict[str, Any], where: str, build: bool = False) -> None:
    """Parse base + overrides; with ``build``, also open the rig and design the controller."""
    try:
        cfg = RigConfig.from_dict(
            apply_overrides(sweep.base, overrides),
            source=sweep.base_path.name,
            base_dir=sweep.base_dir,
        )
        if build:  # opens the FMUs: isolated, a crash in fmi2Instantiate is an error here
            from vco_cosim.cosim.isolation import call_isolated, isolation_options

            call_isolated(_dry_build, cfg, **isolation_options(cfg))
    except VcoCosimError as exc:
        raise ConfigError(f"{sweep.source.name}: {where}: {exc}") from None


def _dry_build(cfg: RigConfig) -> None:
    """What the parser cannot check: FMU parameter names and ports, controller parameter
    names. A design that fails on a value (not a name) is left to the run, which records
    its error."""
    from vco_cosim.cosim.rig import build_rig
    from vco_cosim.cosim.runner import design_from_config

    with build_rig(cfg) as rig:
        try:
            design_from_config(cfg, rig)
        except DesignError as exc:
            if "unknown" in str(exc):
                raise


def validate(sweep: Sweep) -> None:
    """Check the base, every key alone (parsed and built), then every run (parsed)."""
    _check(sweep, {}, "base", build=True)
    checked: set[str] = set()
    for overrides in sweep.runs:
        for key, value in overrides.items():
            if "." not in key:
                raise ConfigError(
                    f'{sweep.source.name}: "{key}": a sweep key is dotted, e.g. "simulation.seed"'
                )
            _check(sweep, {key: value}, f'"{key}" = {plain(value)}', build=key not in checked)
            checked.add(key)
    for overrides in sweep.runs:
        where = "run " + ", ".join(f'"{k}" = {plain(v)}' for k, v in overrides.items())
        _check(sweep, overrides, where)
