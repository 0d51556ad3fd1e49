"""Run a regression suite: each case's rig, checked against (or recorded as) its reference.

A case with ``controller_kinds`` expands into one run per kind. With ``"all"`` the kinds
are those of :func:`available_kinds` when references are written (``update``) and those
with a reference file when checking: a recorded kind that no longer exists fails, an
available kind without a reference is a notice (a failure with ``strict``).
"""

from __future__ import annotations

import copy
import fnmatch
import os
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from vco_cosim.errors import ConfigError, VcoCosimError
from vco_cosim.regress.reference import (
    config_changes,
    file_sha256,
    read_reference,
    write_reference,
)
from vco_cosim.regress.suite import CaseSpec, Suite
from vco_cosim.regress.tube import SignalCheck, check_signal

PASS, FAIL, ERROR, NEW = "pass", "FAIL", "ERROR", "new"
WRITTEN, UNCHANGED = "written", "unchanged"


@dataclass
class Run:
    """One concrete run of a case (a case, or one controller kind of it)."""

    spec: CaseSpec
    name: str
    doc: dict[str, Any]
    reference: Path
    kind: str | None = None
    problem: str | None = None  # set: the run cannot happen (e.g. a vanished kind)


@dataclass
class CaseOutcome:
    name: str
    status: str
    reference: Path
    checks: list[SignalCheck] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    changes: list[str] = field(default_factory=list)  # config/FMU changes since the reference
    wall_time_s: float = 0.0
    description: str = ""

    @property
    def failed(self) -> bool:
        return self.status in (FAIL, ERROR)


@dataclass
class SuiteOutcome:
    suite: Path
    cases: list[CaseOutcome]
    update: bool = False
    wall_time_s: float = 0.0

    @property
    def failed(self) -> list[CaseOutcome]:
        return [c for c in self.cases if c.failed]

    @property
    def passed(self) -> bool:
        return not self.failed


# --- expansion ---------------------------------------------------------------------------


def expand_case(spec: CaseSpec, update: bool) -> list[Run]:
    """The concrete runs of ``spec`` (one per controller kind for a kinds case)."""
    if spec.kinds is None:
        return [Run(spec, spec.name, spec.doc, spec.reference)]
    from vco_cosim.control.design import available_kinds

    known = available_kinds()
    if spec.kinds != "all":
        kinds = list(spec.kinds)
    elif update:
        kinds = [k for k in known if k not in spec.exclude_kinds]
    else:
        recorded = sorted(p.stem for p in spec.reference.glob("*.csv"))
        kinds = recorded + [k for k in known if k not in recorded]
    return [_kind_run(spec, k, known, update) for k in kinds]


def _kind_run(spec: CaseSpec, kind: str, known: list[str], update: bool) -> Run:
    doc = copy.deepcopy(spec.doc)
    doc["controller"] = {"kind": kind, **copy.deepcopy(spec.controller_params.get(kind, {}))}
    run = Run(spec, f"{spec.name}/{kind}", doc, spec.reference / f"{kind}.csv", kind)
    if kind not in known:
        run.problem = (
            f"controller kind '{kind}' has a reference ({run.reference.name}) but "
            f"does not exist (available: {', '.join(known)}); run "
            "`vco-cosim regress --update` to drop it"
        )
    elif not update and not run.reference.is_file() and spec.kinds == "all":
        run.problem = NEW
    return run


def select_runs(suite: Suite, update: bool, patterns: list[str] | None) -> list[Run]:
    runs = [r for spec in suite.cases for r in expand_case(spec, update)]
    if patterns:
        runs = [
            r
            for r in runs
            if any(
                fnmatch.fnmatchcase(r.name, p) or fnmatch.fnmatchcase(r.spec.name, p)
                for p in patterns
            )
        ]
        if not runs:
            raise ConfigError(f"{suite.path.name}: no case matches {', '.join(patterns)}")
    return runs


# --- one run -----------------------------------------------------------------------------


@dataclass
class _Simulated:
    data: pd.DataFrame
    stable: bool
    message: str
    meta: dict[str, Any]


def simulate_run(run: Run) -> _Simulated:
    """Configure and simulate one run (its signals at full rate, plus the header meta)."""
    from vco_cosim.cosim.config import RigConfig
    from vco_cosim.cosim.isolation import call_isolated, isolation_options

    cfg = RigConfig.from_dict(run.doc, source=run.spec.source, base_dir=run.spec.base_dir)
    columns = ["time", *run.spec.signals]
    data, stable, message = call_isolated(_record, cfg, columns, **isolation_options(cfg))
    meta = {
        "case": run.name,
        "controller_kind": cfg.controller.get("kind", "none"),
        "step": cfg.step,
        "duration": cfg.duration,
        "decimate": run.spec.decimate,
        "signals": list(run.spec.signals),
        "config": _portable(run.doc, run.spec.base_dir),
        "fmus": _fmu_hashes(cfg),
        "vco_cosim": _version(),
        "created": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    return _Simulated(data, stable, message, meta)


def _record(cfg: Any, columns: list[str]) -> tuple[pd.DataFrame, bool, str]:
    """The run's ``columns``, stability and message (what crosses the isolation pipe)."""
    from vco_cosim.cosim.runner import run_config

    result = run_config(cfg)
    return result.data[columns].copy(), result.stable, result.message


def _portable(doc: dict[str, Any], base: Path) -> dict[str, Any]:
    """The document with absolute ``fmu`` paths made relative to ``base`` (for the header)."""
    out = copy.deepcopy(doc)
    for table in out.values():
        fmu = table.get("fmu") if isinstance(table, dict) else None
        if isinstance(fmu, str) and os.path.isabs(fmu):
            table["fmu"] = os.path.relpath(table["fmu"], base)
    return out


def _fmu_hashes(cfg: Any) -> dict[str, str]:
    from vco_cosim.cosim.presets import find_preset

    out = {}
    specs = [cfg.rig] if cfg.rig is not None else [cfg.structure, cfg.actuator]
    for spec in specs:
        path = spec.fmu if spec.fmu is not None else find_preset(spec.preset, spec.section).path
        out[Path(path).name] = file_sha256(path)
    return out


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("vco-cosim")
    except Exception:  # not installed: the source tree
        return "source"


def check_run(run: Run, strict: bool = False) -> CaseOutcome:
    """Simulate ``run`` and compare each signal with the reference's tube."""
    out = CaseOutcome(run.name, PASS, run.reference, description=run.spec.description)
    if run.problem == NEW:
        out.status = FAIL if strict else NEW
        out.messages.append(
            f"controller kind '{run.kind}' is available but has no reference; "
            "run `vco-cosim regress --update`"
        )
        return out
    if run.problem:
        out.status = FAIL
        out.messages.append(run.problem)
        return out
    if not run.reference.is_file():
        out.status = FAIL
        out.messages.append(f"no reference {run.reference}; run `vco-cosim regress --update`")
        return out
    try:
        ref, meta = read_reference(run.reference)
    except ConfigError as exc:
        out.status = FAIL
        out.messages.append(str(exc))
        return out
    t0 = time.perf_counter()
    try:
        sim = simulate_run(run)
    except VcoCosimError as exc:
        out.status, out.wall_time_s = ERROR, time.perf_counter() - t0
        out.messages.append(f"{type(exc).__name__}: {exc}")
        out.changes = config_changes(meta.get("config", {}), _portable(run.doc, run.spec.base_dir))
        return out
    out.wall_time_s = time.perf_counter() - t0
    _compare(run, ref, meta, sim, out)
    return out


def _compare(run: Run, ref: pd.DataFrame, meta: dict, sim: _Simulated, out: CaseOutcome) -> None:
    if not sim.stable:
        out.messages.append(f"the run is unstable: {sim.message}")
    t_ref, t_act = ref["time"].to_numpy(), sim.data["time"].to_numpy()
    step = float(meta.get("step", sim.meta["step"]))
    for signal in run.spec.signals:
        if signal not in ref.columns:
            out.messages.append(f"signal '{signal}' is not in the reference; run --update")
            out.status = FAIL
            continue
        tol = run.spec.tolerance(signal, step)
        out.checks.append(
            check_signal(
                signal, t_ref, ref[signal].to_numpy(), t_act, sim.data[signal].to_numpy(), tol
            )
        )
    if any(not c.passed for c in out.checks) or not sim.stable:
        out.status = FAIL
    out.changes = config_changes(meta.get("config", {}), sim.meta["config"])
    for name, digest in sim.meta["fmus"].items():
        old = meta.get("fmus", {}).get(name)
        if old != digest:
            out.changes.append(
                f"FMU {name}: " + ("new" if old is None else "file changed (SHA-256 differs)")
            )


# --- the suite ---------------------------------------------------------------------------


def check_suite(
    suite: Suite, patterns: list[str] | None = None, strict: bool = False
) -> SuiteOutcome:
    """Run every case of ``suite`` against its reference."""
    t0 = time.perf_counter()
    cases = [check_run(r, strict) for r in select_runs(suite, False, patterns)]
    return SuiteOutcome(suite.path, cases, False, time.perf_counter() - t0)


def update_suite(suite: Suite, patterns: list[str] | None = None) -> SuiteOutcome:
    """Run every case and write its reference; nothing is written unless all runs succeed.

    Each file is replaced atomically; in a kinds folder refreshed as a whole ("all"),
    references of kinds no longer run are removed.
    """
    t0 = time.perf_counter()
    runs = select_runs(suite, True, patterns)
    results: list[tuple[Run, _Simulated]] = []
    errors = []
    for run in runs:
        try:
            sim = simulate_run(run)
        except VcoCosimError as exc:
            errors.append(f"case '{run.name}': {type(exc).__name__}: {exc}")
            continue
        if not sim.stable:
            errors.append(
                f"case '{run.name}': the run is unstable ({sim.message}); a "
                "reference must be a stable run"
            )
        results.append((run, sim))
    if errors:
        raise ConfigError("no reference written:\n  " + "\n  ".join(errors))
    outcomes = [_write(run, sim) for run, sim in results]
    _drop_stale(suite, runs, patterns)
    return SuiteOutcome(suite.path, outcomes, True, time.perf_counter() - t0)


def _write(run: Run, sim: _Simulated) -> CaseOutcome:
    data = sim.data.iloc[:: run.spec.decimate].reset_index(drop=True)
    written = write_reference(run.reference, data, sim.meta)
    size = run.reference.stat().st_size
    status = WRITTEN if written else UNCHANGED
    return CaseOutcome(
        run.name, status, run.reference, messages=[f"{len(data)} rows, {size / 1024:.1f} KB"]
    )


def _drop_stale(suite: Suite, runs: list[Run], patterns: list[str] | None) -> None:
    """Remove <kind>.csv of kinds an "all" case no longer runs (whole-case updates only)."""
    for spec in suite.cases:
        if spec.kinds != "all" or (
            patterns and not any(fnmatch.fnmatchcase(spec.name, p) for p in patterns)
        ):
            continue
        kept = {r.reference for r in runs if r.spec is spec}
        for path in spec.reference.glob("*.csv"):
            if path.resolve() not in kept:
                path.unlink()
