"""Run an exported SSP rig in libcosim (libcosimpy): fixed step, the structure's record."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _quiet() -> None:
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)


def _vr(execution, index: int, name: str) -> int:
    for var in execution.slave_variables(index):
        if var.name.decode() == name:
            return int(var.reference)
    raise KeyError(name)


def run_libcosim(ssp: Path, step: float, n_steps: int, signal: tuple[str, str]) -> np.ndarray:
    """``signal`` = (component, variable) at t_1 .. t_n of a fixed-step (``step``) run."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    _quiet()
    step_ns = round(step * 1e9)
    assert abs(step_ns * 1e-9 - step) <= 1e-12 * step, "step must be a whole number of ns"
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=step_ns)
    index = execution.slave_index_from_instance_name(signal[0])
    vr = _vr(execution, index, signal[1])
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 10)
    execution.add_observer(observer)
    observer.start_time_series(index, vr, CosimVariableType.REAL)
    assert execution.step(n_steps)
    _times, _steps, values = observer.time_series_real_samples(
        index, vr, from_step=1, sample_count=n_steps
    )
    return np.asarray(values, dtype=float)
