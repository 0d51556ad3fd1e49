"""Run a configuration end to end: build the rig, design the controller, simulate; with
:func:`record_run`, stream the record into a folder as it is computed (no pandas on that
path: :class:`~vco_cosim.cosim.record.RecordedRun` is re-exported here)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.atomic import write_csv
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import NullController, SimulationResult, simulate
from vco_cosim.cosim.record import RecordedRun, RecordSink, file_sink
from vco_cosim.cosim.rig import Rig, build_rig
from vco_cosim.errors import VcoCosimError

#: config key -> design parameter name, where the two differ
_ALIASES = {"kalman_noise_ratio": "noise_ratio"}


def controller_params(cfg: RigConfig) -> dict[str, Any]:
    """The design parameters of ``[controller]`` (plus ``band_hz`` from an explicit [band])."""
    params = {
        _ALIASES.get(k, k): v for k, v in cfg.controller.items() if k not in ("kind", "gain_scale")
    }
    if "band" in cfg.raw and "band_hz" not in params:
        params["band_hz"] = list(cfg.band)
    return params


def design_from_config(cfg: RigConfig, rig: Rig) -> Any:
    """The controller of ``cfg``, designed from the NOMINAL actuator and the VCO only.

    The structure is never consulted: that is the point of VCO-based model-free control.
    """
    params = controller_params(cfg)
    kind = cfg.controller.get("kind", "none")
    if kind == "none":
        return NullController(cfg.step)
    if kind == "fmu":  # a closed SSP rig's controller (vco-cosim export --ssp)
        from vco_cosim.export.fmu_controller import FmuController

        return FmuController(cfg.controller.get("fmu", ""))
    from vco_cosim.control.design import design_controller
    from vco_cosim.vco import ActuatorParams, VCOParams

    actuator = ActuatorParams(**rig.actuator_nominal)
    vco = VCOParams(**cfg.vco)
    try:
        controller = design_controller(kind, params, cfg.step, actuator, vco, force=cfg.force_vco)
    except VcoCosimError as exc:  # name the file and section, keep the error's kind
        raise type(exc)(f"{cfg.source}: [controller] {exc}") from None
    scale = cfg.controller.get("gain_scale", 1.0)
    return controller if scale == 1.0 else ScaledController(controller, scale)


class ScaledController:
    """A controller whose output is multiplied by ``scale`` (robustness and failure tests).

    A linear controller stays linear (C and D scaled), so the compiled loop still applies.
    """

    def __init__(self, inner: Any, scale: float) -> None:
        self.inner, self.scale = inner, float(scale)
        self.sample_time = inner.sample_time
        self.kind = f"{getattr(inner, 'kind', 'controller')} x {scale:g}"
        if all(hasattr(inner, m) for m in ("A", "B", "C", "D")):
            self.A, self.B = inner.A, inner.B
            self.C = np.asarray(inner.C, dtype=float) * self.scale
            self.D = np.asarray(inner.D, dtype=float) * self.scale

    def reset(self) -> None:
        self.inner.reset()

    def step(self, y: float) -> float:
        return self.scale * self.inner.step(y)


def run_config(
    cfg: RigConfig,
    controller: Any | None = None,
    *,
    progress: bool = False,
    sink: RecordSink | None = None,
) -> SimulationResult:
    """Build the rig of ``cfg``, design its controller (unless given) and run it; the
    record goes to ``sink`` (default: kept in memory as ``result.data``)."""
    with build_rig(cfg) as rig:
        if controller is None:
            controller = design_from_config(cfg, rig)
        result = simulate(rig, controller, cfg.duration, cfg.step, progress=progress, sink=sink)
    result.extra["controller_kind"] = getattr(controller, "kind", type(controller).__name__)
    result.extra["actuator_nominal"] = dict(rig.actuator_nominal)
    _record_adaptation(result, controller)
    return result


def record_run(
    cfg: RigConfig,
    controller: Any | None,
    folder: Path,
    fmt: str = "csv",
    progress: bool = False,
    processes: int = 1,
) -> RecordedRun:
    """Run ``cfg`` and stream its record into ``folder`` as it is computed.

    Writes ``timeseries.csv`` (or ``timeseries.parquet``) chunk by chunk and the further
    tables (``adaptation_*.csv``); memory does not grow with the duration. On any
    exception (KeyboardInterrupt and SystemExit included) the partial record file is
    removed before the exception goes on. ``processes=2``: a forked child formats half of
    the CSV (:func:`~vco_cosim.cosim.record.csv_text_in_two`), the same text.
    """
    with file_sink(Path(folder), fmt, processes) as sink:
        result = run_config(cfg, controller, progress=progress, sink=sink)
    files = [sink.path.name]
    for name, table in result.tables.items():
        write_csv(Path(folder) / f"{name}.csv", table)
        files.append(f"{name}.csv")
    assert result.stats is not None
    return RecordedRun(
        result.summary(), result.stable, result.message, result.stats.envelope(),
        result.tables, files,
    )  # fmt: skip


def _is_frame(table: Any) -> bool:
    pd = sys.modules.get("pandas")  # a table's maker imported it: no import here
    return pd is not None and isinstance(table, pd.DataFrame)


def _record_adaptation(result: SimulationResult, controller: Any) -> None:
    """An online-tuned controller's records (θ per SPSA iteration, L̂ per evaluation
    (5.7)) become tables of the result, its final θ a figure of the summary."""
    for name in ("history", "evaluations"):
        table = getattr(controller, name, None)  # made with pandas, imported when read
        if table is not None and _is_frame(table):
            result.tables[f"adaptation_{name}"] = table
    theta = getattr(controller, "theta", None)
    if theta is not None and result.tables:
        result.extra["theta_final"] = [float(v) for v in np.ravel(theta)]
