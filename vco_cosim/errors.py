"""Errors that the CLI reports as one clear line and a non-zero exit (no traceback)."""

from __future__ import annotations


class VcoCosimError(Exception):
    """Base class: a user-facing error whose message names the file, key or variable."""


class ConfigError(VcoCosimError):
    """A configuration file has an unknown key or an impossible value."""


class FmuError(VcoCosimError):
    """An FMU cannot be used: not a zip, wrong FMI version, no binary, missing variable."""


class BuildError(VcoCosimError):
    """A Modelica model cannot be turned into an FMU."""


class SimulationError(VcoCosimError):
    """A simulation cannot run (the step is impossible for the FMU, a slave failed)."""


class DesignError(VcoCosimError):
    """A controller cannot be designed from the given weights or plant."""


def plain(value: object) -> str:
    """``value`` as a message shows it: numpy scalars and arrays (also inside lists and
    tuples) as the Python numbers and lists they hold (``nan``, ``0.5``, ``[1.0, 2.0]``;
    never ``np.float64(nan)``), other values by their repr."""
    return repr(_python(value))


def _python(value: object) -> object:
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return tolist()
    if isinstance(value, list | tuple):
        return type(value)(_python(v) for v in value)
    return value


class FmuFaultError(FmuError):
    """An FMU brought down or stalled the worker process that ran it (the tool survives)."""


class FmuCrashError(FmuFaultError):
    """The worker running the FMUs died (a signal such as SIGSEGV, or an exit) in a call."""


class FmuTimeoutError(FmuFaultError):
    """An FMI call did not return within ``[simulation] fmu_timeout`` seconds."""
