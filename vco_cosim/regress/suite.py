"""Regression suites (TOML): which rigs to run, which signals to compare, how tightly.

A suite file holds an optional ``[defaults]`` table and ``[[case]]`` entries::

    [defaults]
    signals = ["acceleration", "control", "displacement", "force"]
    rel_tol = 1e-3         # x the reference signal's range
    abs_tol = 0.0          # signal units
    time_tol = 5e-5        # s, tube widening in time (default: one simulation step)
    decimate = 10          # keep every 10th sample in the reference CSV
    [defaults.tolerance.displacement]   # per-signal abs_tol / rel_tol / time_tol
    abs_tol = 1e-12
    [defaults.config]      # base of every INLINE case config (any rig config section)
    simulation = { step = 5e-5, duration = 0.1 }

    [[case]]
    name = "sdof"                               # letters, digits, - _ .
    config = { structure = { preset = "sdof" } }  # inline tables, merged over defaults.config
    # config = "../examples/rco_lqr.toml"       # or a rig config file (TOML, .ssd, .ssp)
    override = { simulation = { duration = 0.1 } }  # merged on top of either (optional)
    reference = "references/sdof.csv"           # default references/<name>.csv
    # signals, abs_tol, rel_tol, time_tol, decimate, [case.tolerance.<signal>] as above

    [[case]]                                    # one case per controller kind
    name = "kinds"
    config = { structure = { preset = "rco" } }
    controller_kinds = "all"    # or a list; "all" = available_kinds() at --update time
    exclude_kinds = []
    reference = "references/kinds"              # a folder: one <kind>.csv per kind
    [case.controller_params.lqr]                # design parameters per kind (optional)
    Q = [1.0, 1.0, 1.5, 1.0]

Tables merge key by key, except ``controller``, which a later table replaces as a whole
(its keys depend on the kind). Paths resolve against the suite file's folder; paths
inside a config file against that file's folder. Tolerances: the most specific level wins
(defaults < defaults.tolerance.<signal> < case < case.tolerance.<signal>).
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.cosim.signals import RECORD_SIGNALS
from vco_cosim.errors import ConfigError, plain
from vco_cosim.regress.tube import Tolerance
from vco_cosim.tomlfile import read_toml

SIGNALS = RECORD_SIGNALS
DEFAULT_SIGNALS = ("acceleration", "control", "displacement", "force")
TOL_KEYS = ("abs_tol", "rel_tol", "time_tol")
DEFAULT_KEYS = ("signals", *TOL_KEYS, "decimate", "tolerance", "config")
CASE_KEYS = (
    "name",
    "description",
    "config",
    "override",
    "reference",
    "signals",
    *TOL_KEYS,
    "decimate",
    "tolerance",
    "controller_kinds",
    "exclude_kinds",
    "controller_params",
)
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass
class CaseSpec:
    """One ``[[case]]`` of a suite, checked; :func:`expand_case` makes the concrete runs."""

    name: str
    description: str
    doc: dict[str, Any]  # the rig configuration document, merged and overridden
    base_dir: Path
    source: str
    reference: Path  # a CSV, or a folder of <kind>.csv for a controller-kind case
    signals: tuple[str, ...]
    tolerances: dict[str, dict[str, float]]  # signal -> abs_tol/rel_tol/time_tol given
    decimate: int = 1
    kinds: list[str] | str | None = None  # None: the config's controller
    exclude_kinds: tuple[str, ...] = ()
    controller_params: dict[str, dict[str, Any]] = field(default_factory=dict)

    def tolerance(self, signal: str, step: float) -> Tolerance:
        """The tolerance of ``signal``; time_tol defaults to one simulation step."""
        t = self.tolerances.get(signal, {})
        return Tolerance(
            abs_tol=t.get("abs_tol", 0.0),
            rel_tol=t.get("rel_tol", 1e-3),
            time_tol=t.get("time_tol", step),
        )


@dataclass
class Suite:
    path: Path
    cases: list[CaseSpec]


def deep_merge(base: dict[str, Any], top: dict[str, Any], level: int = 0) -> dict[str, Any]:
    """``top`` over ``base``, tables key by key; a top-level ``controller`` replaces whole."""
    out = copy.deepcopy(base)
    for key, value in top.items():
        whole = level == 0 and key == "controller"
        if isinstance(value, dict) and isinstance(out.get(key), dict) and not whole:
            out[key] = deep_merge(out[key], value, level + 1)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_suite(path: str | Path) -> Suite:
    """Read and check a suite file (errors name the file, the case and the key)."""
    path = Path(path)
    return _SuiteReader(path.resolve()).read(read_toml(path, "suite file"))


class _SuiteReader:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.dir = path.parent

    def err(self, where: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.path.name}: {where}: {problem}")

    def read(self, doc: dict[str, Any]) -> Suite:
        for key in doc:
            if key not in ("defaults", "case"):
                raise self.err(f"[{key}]", "unknown section (allowed: defaults, case)")
        defaults = self.table(doc, "defaults", "[defaults]")
        self.keys(defaults, DEFAULT_KEYS, "[defaults]")
        cases = doc.get("case", [])
        if not isinstance(cases, list) or not cases:
            raise self.err("[[case]]", "the suite lists no cases")
        specs = [self.case(i, c, defaults) for i, c in enumerate(cases)]
        names = [s.name for s in specs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise self.err("[[case]] name", f"duplicate case name(s): {', '.join(dup)}")
        return Suite(self.path, specs)

    def table(self, d: dict[str, Any], key: str, where: str) -> dict[str, Any]:
        value = d.get(key, {})
        if not isinstance(value, dict):
            raise self.err(where, "must be a table")
        return value

    def keys(self, t: dict[str, Any], allowed: tuple[str, ...], where: str) -> None:
        for key in t:
            if key not in allowed:
                raise self.err(f"{where} {key}", f"unknown key (allowed: {', '.join(allowed)})")

    def case(self, i: int, c: Any, defaults: dict[str, Any]) -> CaseSpec:
        if not isinstance(c, dict):
            raise self.err(f"[[case]] #{i + 1}", "must be a table")
        name = c.get("name")
        if not isinstance(name, str) or not _NAME.match(name):
            raise self.err(
                f"[[case]] #{i + 1} name",
                f"must be a name of letters, digits, - _ . (got {name!r})",
            )
        where = f"case '{name}'"
        self.keys(c, CASE_KEYS, where)
        doc, base_dir, source = self.config(c, defaults, where)
        kinds, exclude, params = self.kinds(c, where)
        default_ref = f"references/{name}" + ("" if kinds is not None else ".csv")
        reference = self.dir / self.string(c, "reference", default_ref, where)
        return CaseSpec(
            name=name,
            description=self.string(c, "description", "", where),
            doc=doc,
            base_dir=base_dir,
            source=source,
            reference=reference.resolve(),
            signals=self.signals(c.get("signals", defaults.get("signals", DEFAULT_SIGNALS)), where),
            tolerances=self.tolerances(defaults, c, where),
            decimate=self.decimate(c.get("decimate", defaults.get("decimate", 1)), where),
            kinds=kinds,
            exclude_kinds=exclude,
            controller_params=params,
        )

    def string(self, c: dict[str, Any], key: str, default: str, where: str) -> str:
        value = c.get(key, default)
        if not isinstance(value, str):
            raise self.err(f"{where} {key}", f"must be a string, got {value!r}")
        return value

    def config(self, c: dict[str, Any], defaults: dict[str, Any], where: str) -> tuple:
        from vco_cosim.cosim.ssp import config_from_ssp, expand_ssp

        if "config" not in c:
            raise self.err(f"{where} config", "missing (a rig config file or inline tables)")
        given = c["config"]
        if isinstance(given, str):
            file = (self.dir / given).resolve()
            if not file.is_file():
                raise self.err(f"{where} config", f"no such file {file}")
            if file.suffix.lower() in (".ssd", ".ssp"):
                doc = config_from_ssp(file, {})
            else:
                try:
                    doc = tomllib.loads(file.read_text())
                except tomllib.TOMLDecodeError as exc:
                    raise self.err(
                        f"{where} config", f"{file.name}: not valid TOML ({exc})"
                    ) from None
            base_dir, source = file.parent, file.name
        elif isinstance(given, dict):
            base = self.table(defaults, "config", "[defaults] config")
            doc, base_dir, source = deep_merge(base, given), self.dir, f"{self.path.name} {where}"
        else:
            raise self.err(f"{where} config", f"must be a file name or a table, got {given!r}")
        doc = deep_merge(doc, self.table(c, "override", f"{where} override"))
        return expand_ssp(doc, base_dir), base_dir, source

    def kinds(self, c: dict[str, Any], where: str) -> tuple:
        from vco_cosim.control.design import available_kinds

        kinds = c.get("controller_kinds")
        exclude = c.get("exclude_kinds", [])
        params = self.table(c, "controller_params", f"{where} controller_params")
        known = available_kinds()
        if kinds is None:
            if "exclude_kinds" in c or params:
                raise self.err(where, "exclude_kinds and controller_params need controller_kinds")
            return None, (), {}
        names_ok = isinstance(kinds, list) and kinds and all(isinstance(k, str) for k in kinds)
        if kinds != "all" and not names_ok:
            raise self.err(
                f"{where} controller_kinds", f'must be "all" or a list of kind names, got {kinds!r}'
            )
        if not isinstance(exclude, list) or not all(isinstance(k, str) for k in exclude):
            raise self.err(f"{where} exclude_kinds", f"must be a list of names, got {exclude!r}")
        named = [*(kinds if isinstance(kinds, list) else []), *exclude, *params]
        for kind in named:
            if kind not in known:
                raise self.err(
                    f"{where} controller_kinds",
                    f"controller kind '{kind}' does not exist (available: {', '.join(known)})",
                )
        for kind, p in params.items():
            if not isinstance(p, dict):
                raise self.err(f"{where} controller_params.{kind}", "must be a table")
        return kinds, tuple(exclude), params

    def signals(self, value: Any, where: str) -> tuple[str, ...]:
        if isinstance(value, str) or not isinstance(value, list | tuple) or not value:
            raise self.err(f"{where} signals", f"must be a list of signal names, got {value!r}")
        for s in value:
            if s not in SIGNALS:
                raise self.err(
                    f"{where} signals", f"unknown signal {s!r} (known: {', '.join(SIGNALS)})"
                )
        return tuple(value)

    def decimate(self, value: Any, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise self.err(f"{where} decimate", f"must be an integer >= 1, got {plain(value)}")
        return value

    def tolerances(self, defaults: dict[str, Any], c: dict[str, Any], where: str) -> dict:
        out: dict[str, dict[str, float]] = {s: {} for s in SIGNALS}
        for table, label in ((defaults, "[defaults]"), (c, where)):
            general = self.tol_values(table, label)
            per = self.table(table, "tolerance", f"{label} tolerance")
            for s in SIGNALS:
                out[s].update(general)
            for s, t in per.items():
                if s not in SIGNALS:
                    raise self.err(
                        f"{label} tolerance.{s}", f"unknown signal (known: {', '.join(SIGNALS)})"
                    )
                if not isinstance(t, dict):
                    raise self.err(f"{label} tolerance.{s}", "must be a table")
                self.keys(t, TOL_KEYS, f"{label} tolerance.{s}")
                out[s].update(self.tol_values(t, f"{label} tolerance.{s}"))
        return out

    def tol_values(self, t: dict[str, Any], where: str) -> dict[str, float]:
        out = {}
        for key in TOL_KEYS:
            if key in t:
                v = t[key]
                if (
                    isinstance(v, bool)
                    or not isinstance(v, int | float)
                    or not (math.isfinite(v) and v >= 0)
                ):
                    raise self.err(f"{where} {key}", f"must be a number >= 0, got {plain(v)}")
                out[key] = float(v)
        return out
