"""Drive a controller FMU with fmpy directly (FMI 2 or 3): set acceleration, get u, doStep."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description

VR_Y, VR_U = 0, 1


class ControllerFmu:
    """One instance of an exported controller FMU, initialised at t = 0."""

    def __init__(self, path: Path, unzip_root: Path) -> None:
        self.md = read_model_description(str(path))
        unzip = extract(str(path), unzipdir=str(unzip_root / path.stem))
        cs = self.md.coSimulation
        if self.md.fmiVersion == "2.0":
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(
                guid=self.md.guid,
                unzipDirectory=unzip,
                modelIdentifier=cs.modelIdentifier,
                instanceName="ctl",
            )
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            self._set, self._get = self.fmu.setReal, self.fmu.getReal
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(
                guid=self.md.guid,
                unzipDirectory=unzip,
                modelIdentifier=cs.modelIdentifier,
                instanceName="ctl",
            )
            self.fmu.instantiate()
            self.fmu.enterInitializationMode(startTime=0.0)
            self._set, self._get = self.fmu.setFloat64, self.fmu.getFloat64
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def output(self, y: float) -> float:
        self._set([VR_Y], [y])
        return self._get([VR_U])[0]

    def step(self, h: float) -> None:
        self.fmu.doStep(self.t, h)
        self.t += h

    def run(self, ys: Sequence[float], ts: float) -> np.ndarray:
        """u_k for y_k, k = 0 .. n - 1, in the master's order (set y, get u, doStep Ts)."""
        out = np.empty(len(ys))
        for k, y in enumerate(ys):
            out[k] = self.output(float(y))
            self.step(ts)
        return out

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def run_controller_fmu(path: Path, unzip_root: Path, ys: Sequence[float], ts: float) -> np.ndarray:
    """u_k of a fresh instance of the FMU at ``path`` for y_k (ControllerFmu.run), closed after."""
    fmu = ControllerFmu(path, unzip_root)
    try:
        return fmu.run(ys, ts)
    finally:
        fmu.close()
