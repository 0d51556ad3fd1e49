"""A controller FMU (FMI 2.0 CS, as `vco-cosim export` writes) as the master's controller.

``step(y)`` drives it in the master's order: set ``acceleration`` = y_k, get ``u`` = u_k,
``doStep`` over one sample. The sample time is the FMU's DefaultExperiment stepSize.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import tempfile
from pathlib import Path
from typing import Any

from vco_cosim.errors import ConfigError, SimulationError, plain


class FmuController:
    """The master's controller interface (sample_time, kind, reset, step) over an FMU."""

    def __init__(self, path: str | Path) -> None:
        from fmpy import extract, read_model_description

        self.path = Path(path)
        where = f"[controller] fmu {self.path}"
        try:
            md = read_model_description(str(self.path))
        except Exception as exc:  # fmpy raises plain exceptions for bad archives
            raise ConfigError(f"{where}: not a readable FMU ({exc})") from None
        step = md.defaultExperiment.stepSize if md.defaultExperiment else None
        if md.fmiVersion != "2.0" or md.coSimulation is None or not step:
            raise ConfigError(f"{where}: not an FMI 2.0 Co-Simulation controller with a stepSize")
        self.sample_time = float(step)
        self.kind = "fmu"
        self._vr = self._references(md, where)
        self._unzip = tempfile.mkdtemp(prefix="vco-ctl-fmu-")
        extract(str(self.path), unzipdir=self._unzip)
        self._md = md
        self._fmu: Any = None
        self.reset()

    @staticmethod
    def _references(md: Any, where: str) -> tuple[int, int]:
        by_name = {v.name: v.valueReference for v in md.modelVariables}
        missing = [n for n in ("acceleration", "u") if n not in by_name]
        if missing:
            raise ConfigError(f"{where}: no variable {missing[0]!r}")
        return by_name["acceleration"], by_name["u"]

    def reset(self) -> None:
        """A fresh instance at t = 0 (the block's initial state)."""
        from fmpy.fmi2 import FMU2Slave

        self._free()
        self._fmu = FMU2Slave(
            guid=self._md.guid,
            unzipDirectory=self._unzip,
            modelIdentifier=self._md.coSimulation.modelIdentifier,
            instanceName="controller",
        )
        self._fmu.instantiate()
        self._fmu.setupExperiment(startTime=0.0)
        self._fmu.enterInitializationMode()
        self._fmu.exitInitializationMode()
        self._k = 0

    def step(self, y: float) -> float:
        """u_k for y_k; the FMU then advances one sample."""
        if not math.isfinite(y):
            raise SimulationError(f"controller input y is not finite ({plain(y)})")
        vr_y, vr_u = self._vr
        self._fmu.setReal([vr_y], [y])
        u = self._fmu.getReal([vr_u])[0]
        self._fmu.doStep(self._k * self.sample_time, self.sample_time)
        self._k += 1
        return u

    def _free(self) -> None:
        if self._fmu is not None:
            with contextlib.suppress(Exception):
                self._fmu.terminate()
                self._fmu.freeInstance()
            self._fmu = None

    def close(self) -> None:
        """Free the instance and the extracted files."""
        self._free()
        shutil.rmtree(self._unzip, ignore_errors=True)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()
