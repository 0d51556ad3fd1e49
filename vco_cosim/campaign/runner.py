"""Run a sweep: local processes (spawn) or a Dask cluster, resumable, one row per run.

Layout of the output folder DIR:

- ``DIR/campaign.json`` - the sweep file, the base config and its hash, the swept keys;
- ``DIR/runs/<id>.json`` - one finished run's row, written atomically as it completes;
- ``DIR/results.csv`` - every finished row of this campaign, rebuilt from ``runs/``.

A rerun skips every run whose ``runs/<id>.json`` exists (``retry_failed`` reruns those
whose status is "error"), so an interrupted campaign completes the missing runs only. A
run's row depends on its configuration alone (the seed fixes the noise): the same run
gives the same figures locally or on a cluster, up to ``wall_time_s`` and
``real_time_factor``.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from vco_cosim.atomic import atomic_path, write_text
from vco_cosim.campaign.scheduler import connect_client
from vco_cosim.campaign.sweep import Sweep, apply_overrides, run_id
from vco_cosim.errors import ConfigError, VcoCosimError
from vco_cosim.jsonutil import json_safe

SCHEDULER_TIMEOUT_S = 5.0
TIMING_COLUMNS = ("wall_time_s", "real_time_factor")
_SCALARS = (
    "rms_acceleration",
    "rms_acceleration_true",
    "rms_control",
    "rms_disturbance",
    "stable",
    "steps",
    "step",
    "simulated_time_s",
    "wall_time_s",
    "real_time_factor",
    "fast_path",
    "message",
    "controller_kind",
)


@dataclass
class CampaignStats:
    """What one call of :func:`run_campaign` did."""

    total: int
    skipped: int
    executed: int
    failed: int
    results: Path


# --- one run (executed in a worker: a top-level, picklable function) ----------------------


def summary_figures(summary: dict[str, Any]) -> dict[str, Any]:
    """The scalar figures of a run's summary plus the statistics of its index L."""
    row = {k: summary[k] for k in _SCALARS if k in summary}
    L = np.asarray(summary.get("L", []), dtype=float)
    row["sum_L"] = float(L.sum()) if L.size else float("nan")
    row["mean_L"] = float(L.mean()) if L.size else float("nan")
    row["n_L"] = int(L.size)
    for key, value in (summary.get("actuator_nominal") or {}).items():
        row[f"actuator_nominal.{key}"] = value
    return row


def _summary(cfg: Any) -> dict[str, Any]:
    from vco_cosim.cosim.runner import run_config

    return run_config(cfg).summary()


def execute_run(
    base: dict[str, Any], base_dir: str, source: str, overrides: dict[str, Any]
) -> dict[str, Any]:
    """Run one configuration in an isolated worker (a crashing FMU fails this run only);
    never raises: a failure is a row with status "error"."""
    from vco_cosim.cosim.config import RigConfig
    from vco_cosim.cosim.isolation import call_isolated, isolation_options

    row: dict[str, Any] = {"run_id": run_id(overrides), "overrides": overrides}
    try:
        cfg = RigConfig.from_dict(apply_overrides(base, overrides), source, Path(base_dir))
        summary = call_isolated(_summary, cfg, **isolation_options(cfg))
    except Exception as exc:  # noqa: BLE001 - recorded, the campaign goes on
        kind = "" if isinstance(exc, VcoCosimError) else f"{type(exc).__name__}: "
        row.update(status="error", error=f"{kind}{exc}".strip())
        if not isinstance(exc, VcoCosimError):
            row["traceback"] = traceback.format_exc(limit=8)
        return json_safe(row)
    row.update(status="ok" if summary.get("stable", True) else "unstable", error="")
    row.update(summary_figures(summary))
    return json_safe(row)


# --- output folder -------------------------------------------------------------------------


def _write_json_atomic(path: Path, doc: dict[str, Any]) -> None:
    write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def prepare_folder(sweep: Sweep, out: Path) -> Path:
    """Create DIR/runs and campaign.json; refuse a DIR that holds another base config."""
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    manifest = out / "campaign.json"
    doc = {
        "sweep_file": str(sweep.source),
        "base_file": str(sweep.base_path),
        "base_hash": sweep.base_hash(),
        "keys": sweep.keys,
        "runs": len(sweep.runs),
        "base": sweep.base,
    }
    if manifest.is_file():
        try:
            old = json.loads(manifest.read_text())
        except json.JSONDecodeError:
            old = {}
        if old.get("base_hash") not in (None, doc["base_hash"]):
            raise ConfigError(
                f"{out}: holds a campaign on a different base configuration "
                f"({old.get('base_file')}); choose another --out"
            )
    _write_json_atomic(manifest, json_safe(doc))
    return runs


def read_row(path: Path) -> dict[str, Any] | None:
    """A stored row, or None when the file is unreadable (an interrupted write is never
    left behind, but a foreign file might be)."""
    try:
        row = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return row if isinstance(row, dict) and "status" in row else None


def results_table(sweep: Sweep, runs_dir: Path) -> pd.DataFrame:
    """One row per finished run of ``sweep`` (campaign order): id, swept keys, figures."""
    rows = []
    for overrides, rid in zip(sweep.runs, sweep.run_ids(), strict=True):
        row = read_row(runs_dir / f"{rid}.json")
        if row is None:
            continue
        flat = {"run_id": rid}
        for key in sweep.keys:
            value = overrides.get(key)
            flat[key] = json.dumps(value) if isinstance(value, list | dict) else value
        flat["status"], flat["error"] = row.get("status"), row.get("error", "")
        skip = {"run_id", "overrides", "status", "error", "traceback"}
        flat.update({k: v for k, v in row.items() if k not in skip})
        rows.append(flat)
    columns = ["run_id", *sweep.keys, "status", "error"]
    return pd.DataFrame(rows, columns=None if rows else columns)


def write_results(sweep: Sweep, out: Path) -> Path:
    """Rebuild DIR/results.csv from DIR/runs (atomically)."""
    table = results_table(sweep, out / "runs")
    path = out / "results.csv"
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False)
    return path


def pending_runs(sweep: Sweep, runs_dir: Path, retry_failed: bool = False) -> list[int]:
    """Indices of the runs still to do (no stored row, or a failed one to retry)."""
    todo = []
    for i, rid in enumerate(sweep.run_ids()):
        row = read_row(runs_dir / f"{rid}.json")
        if row is None or (retry_failed and row.get("status") == "error"):
            todo.append(i)
    return todo


# --- executors -----------------------------------------------------------------------------

Job = tuple[dict[str, Any], str, str, dict[str, Any]]


def _local(jobs: list[Job], workers: int) -> Iterator[dict[str, Any]]:
    from vco_cosim.outputs import children_ignore_ctrl_c

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        with children_ignore_ctrl_c():  # Ctrl-C is this process's to handle
            pending: set[Future] = {pool.submit(execute_run, *job) for job in jobs}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
        except BaseException:
            for fut in pending:
                fut.cancel()
            _stop_workers(pool)
            raise


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End the running runs at once (interrupted campaign: finished runs are kept)."""
    for proc in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()


def connect(address: str, timeout: float = SCHEDULER_TIMEOUT_S) -> Any:
    """A dask.distributed Client on ``address``, or VcoCosimError within ``timeout`` s,
    whatever listens there (:mod:`vco_cosim.campaign.scheduler`)."""
    return connect_client(address, timeout)


def _dask(jobs: list[Job], client: Any) -> Iterator[dict[str, Any]]:
    from dask.distributed import as_completed

    futures = [client.submit(execute_run, *job, pure=False) for job in jobs]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.cancel([f for f in futures if not f.done()])


def _progress(total: int, show: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc="campaign", unit="run", disable=not show, file=sys.stderr)


def run_campaign(
    sweep: Sweep,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = SCHEDULER_TIMEOUT_S,
    limit: int | None = None,
    retry_failed: bool = False,
    progress: bool = False,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> CampaignStats:
    """Run the missing runs of ``sweep`` into ``out`` and rebuild results.csv.

    ``limit`` caps the runs executed by this call (a partial campaign); ``workers`` the
    local processes (default: CPU count); ``scheduler`` runs on a Dask cluster instead,
    reached within ``scheduler_timeout`` s.
    """
    out = Path(out)
    client = connect(scheduler, scheduler_timeout) if scheduler else None
    try:
        return _run(sweep, out, workers, client, limit, retry_failed, progress, on_row)
    finally:
        if client is not None:
            client.close()


def _run(
    sweep: Sweep,
    out: Path,
    workers: int | None,
    client: Any,
    limit: int | None,
    retry_failed: bool,
    progress: bool,
    on_row: Callable[[dict[str, Any]], None] | None,
) -> CampaignStats:
    runs_dir = prepare_folder(sweep, out)
    todo = pending_runs(sweep, runs_dir, retry_failed)
    skipped = len(sweep.runs) - len(todo)
    if limit is not None:
        todo = todo[: max(int(limit), 0)]
    jobs = [(sweep.base, str(sweep.base_dir), sweep.base_path.name, sweep.runs[i]) for i in todo]
    executed = failed = 0
    if jobs:
        rows = _rows(jobs, workers, client)
        with _progress(len(jobs), progress) as bar:
            for row in rows:
                _write_json_atomic(runs_dir / f"{row['run_id']}.json", row)
                executed += 1
                failed += row.get("status") == "error"
                if on_row is not None:
                    on_row(row)
                bar.update(1)
    path = write_results(sweep, out)
    return CampaignStats(len(sweep.runs), skipped, executed, failed, path)


def _rows(jobs: list[Job], workers: int | None, client: Any) -> Iterable[dict]:
    if client is not None:
        return _dask(jobs, client)
    n = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    return _local(jobs, n)
