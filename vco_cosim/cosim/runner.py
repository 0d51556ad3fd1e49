"""Run a configuration end to end: build the rig, design the controller, simulate."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import NullController, SimulationResult, simulate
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
    cfg: RigConfig, controller: Any | None = None, *, progress: bool = False
) -> SimulationResult:
    """Build the rig of ``cfg``, design its controller (unless given) and run it."""
    with build_rig(cfg) as rig:
        if controller is None:
            controller = design_from_config(cfg, rig)
        result = simulate(rig, controller, cfg.duration, cfg.step, progress=progress)
    result.extra["controller_kind"] = getattr(controller, "kind", type(controller).__name__)
    result.extra["actuator_nominal"] = dict(rig.actuator_nominal)
    _record_adaptation(result, controller)
    return result


def _record_adaptation(result: SimulationResult, controller: Any) -> None:
    """An online-tuned controller's records (θ per SPSA iteration, L̂ per evaluation
    (5.7)) become tables of the result, its final θ a figure of the summary."""
    for name in ("history", "evaluations"):
        table = getattr(controller, name, None)
        if isinstance(table, pd.DataFrame):
            result.tables[f"adaptation_{name}"] = table
    theta = getattr(controller, "theta", None)
    if theta is not None and result.tables:
        result.extra["theta_final"] = [float(v) for v in np.ravel(theta)]
