"""The co-simulation master against the analysis model of its sampled-data contract.

Runs the monolithic rig FMU (rig_sdof) through ``vco_cosim.cosim.simulate`` with a linear
controller and checks the recorded acceleration against the discrete closed loop of
:func:`close_loop_sampled` built from :func:`linearize_fmu` of the same FMU.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.signal
from analysis_models import FS

from vco_cosim.analysis.frf import (
    close_loop_sampled,
    discrete_frf,
    frf_db,
    linearize_fmu,
    sweep_estimate,
)

TS = 1.0 / FS


class _Leaky:
    """u_k = C xi_k + D y_k, xi_{k+1} = A xi_k + B y_k: velocity feedback via a leaky integrator."""

    def __init__(self) -> None:
        self.A, self.B = np.array([[1 - 2 * np.pi * 5 * TS]]), np.array([[TS]])
        self.C, self.D = np.array([[200.0]]), np.array([[0.002]])
        self.sample_time = self.Ts = TS
        self.kind = "test-linear"
        self.reset()

    def reset(self) -> None:
        self.xi = 0.0

    def step(self, y: float) -> float:
        u = self.C[0, 0] * self.xi + self.D[0, 0] * y
        self.xi = self.A[0, 0] * self.xi + self.B[0, 0] * y
        return float(u)


def _run(path: Path, interpolation: str, controller: _Leaky | None):
    cosim = pytest.importorskip("vco_cosim.cosim")
    from vco_cosim.cosim.signals import DisturbanceSpec
    from vco_cosim.cosim.slaves import CoSimSlave

    rig = cosim.Rig.from_slaves(
        CoSimSlave(path, "rig"),
        step=TS,
        duration=2.0,
        disturbance=DisturbanceSpec(interpolation=interpolation),
    )
    t = np.arange(int(2.0 * FS) + 1) * TS
    sweep = scipy.signal.chirp(t, 1.0, 1.5, 1000.0, phi=-90.0) * (t < 1.5)  # starts at 0
    return cosim.simulate(rig, controller, disturbance=sweep, fast_path=False).data


@pytest.mark.parametrize(("interpolation", "hold"), [("hold", "zoh"), ("linear", "foh")])
@pytest.mark.parametrize("with_control", [False, True])
def test_master_record_matches_sampled_closed_loop(
    fmus: Path, interpolation: str, hold: str, with_control: bool
) -> None:
    path = fmus / "rig_sdof.fmu"
    if not path.exists():
        pytest.skip(f"{path} not built yet")
    ctrl = _Leaky() if with_control else None
    df = _run(path, interpolation, ctrl)
    plant = linearize_fmu(path, ["u", "F_disturbance"], ["a", "x", "v"])
    loop = close_loop_sampled(plant, ctrl, TS, disturbance_hold=hold)
    _, y, _ = scipy.signal.dlsim((*loop, TS), df["disturbance"].to_numpy())
    a = df["acceleration"].to_numpy()
    assert np.max(np.abs(y[:, 0] - a)) < 1e-6 * np.max(np.abs(a))
    f, h, _ = sweep_estimate(df["disturbance"], df["acceleration"], FS)
    band = (f > 50) & (f < 900)
    err = np.abs(frf_db(h[band]) - frf_db(discrete_frf(*loop, TS, f[band])))
    assert np.max(err) < 0.01
