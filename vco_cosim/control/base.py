"""The controller-block contract (docs/architecture.md) and the discrete state-space block.

At sample t_k the block receives the measured acceleration y_k (which reflects the coil
force held over [t_{k-1}, t_k)) and returns the coil force u_k, held over [t_k, t_{k+1}):

    u_k = C xi_k + D y_k,    xi_{k+1} = A xi_k + B y_k.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vco_cosim.atomic import write_text
from vco_cosim.errors import ConfigError, SimulationError, plain
from vco_cosim.tomlfile import file_problem


@runtime_checkable
class Controller(Protocol):
    """A controller block: measured acceleration in, coil force command out."""

    sample_time: float

    def reset(self) -> None: ...

    def step(self, y: float) -> float: ...


def _matrix(name: str, value: ArrayLike, shape: tuple[int, int]) -> NDArray[np.float64]:
    """A float matrix of the given shape, finite, or ConfigError naming ``name``."""
    try:
        m = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"controller {name} is not a numeric matrix: {exc}") from exc
    if m.size == 0:
        m = m.reshape(shape)
    if m.shape != shape:
        raise ConfigError(f"controller {name} has shape {m.shape}, expected {shape}")
    if not np.all(np.isfinite(m)):
        raise ConfigError(f"controller {name} has non-finite entries")
    return m


def _order(a: ArrayLike) -> int:
    """Number of rows of A (0 for an empty A), or ConfigError if A is not numeric."""
    try:
        m = np.atleast_2d(np.asarray(a, dtype=float))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"controller A is not a numeric matrix: {exc}") from exc
    return m.shape[0] if m.size else 0


class DiscreteStateSpaceController:
    """Linear SISO controller u_k = C xi_k + D y_k, xi_{k+1} = A xi_k + B y_k at period Ts."""

    def __init__(
        self,
        A: ArrayLike,
        B: ArrayLike,
        C: ArrayLike,
        D: ArrayLike,
        Ts: float,
        meta: dict[str, Any] | None = None,
        kind: str = "state-space",
    ) -> None:
        if not (isinstance(Ts, int | float) and math.isfinite(Ts) and Ts > 0):
            raise ConfigError(f"controller sample_time must be finite and > 0, got {plain(Ts)}")
        n = _order(A)
        self.A = _matrix("A", A, (n, n))
        self.B = _matrix("B", B, (n, 1))
        self.C = _matrix("C", C, (1, n))
        self.D = _matrix("D", D, (1, 1))
        self.sample_time = float(Ts)
        self.kind = kind
        self.meta: dict[str, Any] = dict(meta or {})
        self._b = self.B[:, 0].copy()
        self._c = self.C[0, :].copy()
        self._d = float(self.D[0, 0])
        self._xi = np.zeros(n)

    @property
    def Ts(self) -> float:
        return self.sample_time

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def state(self) -> NDArray[np.float64]:
        return self._xi.copy()

    def reset(self) -> None:
        """Zero the controller state."""
        self._xi = np.zeros(self.order)

    def step(self, y: float) -> float:
        """Take y_k, return u_k = C xi_k + D y_k and advance xi_{k+1} = A xi_k + B y_k."""
        if not math.isfinite(y):
            raise SimulationError(f"controller input y is not finite ({plain(y)})")
        xi = self._xi
        u = float(self._c @ xi) + self._d * y
        self._xi = self.A @ xi + self._b * y
        return u

    def frequency_response(self, freq_hz: ArrayLike) -> NDArray[np.complex128]:
        """K(z) = C (zI - A)^-1 B + D at z = exp(j 2 pi f Ts)."""
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        z = np.exp(2j * np.pi * f * self.sample_time)
        eye = np.eye(self.order)
        out = [self._d + self._c @ np.linalg.solve(zi * eye - self.A, self._b) for zi in z]
        return np.array(out, dtype=complex)

    def poles(self) -> NDArray[np.complex128]:
        return np.linalg.eigvals(self.A) if self.order else np.zeros(0, dtype=complex)

    def to_dict(self) -> dict[str, Any]:
        """controller.json content; floats keep full precision (repr round-trip)."""
        return {
            "kind": self.kind,
            "sample_time": self.sample_time,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "design": self.meta,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DiscreteStateSpaceController:
        """Rebuild a controller from :meth:`to_dict` output (ConfigError on bad content)."""
        return controller_from_dict(data)  # type: ignore[return-value]


class NoController(DiscreteStateSpaceController):
    """The open loop: u = 0 (a zero-order state-space block)."""

    def __init__(self, Ts: float, meta: dict[str, Any] | None = None) -> None:
        empty = np.zeros((0, 0))
        super().__init__(empty, np.zeros((0, 1)), np.zeros((1, 0)), [[0.0]], Ts, meta, "none")

    def step(self, y: float) -> float:
        if not math.isfinite(y):
            raise SimulationError(f"controller input y is not finite ({plain(y)})")
        return 0.0


_REQUIRED_KEYS = ("kind", "sample_time", "A", "B", "C", "D")


def controller_from_dict(data: dict[str, Any]) -> DiscreteStateSpaceController:
    """Controller from controller.json content: kind "none" -> NoController, else linear."""
    if not isinstance(data, dict):
        raise ConfigError("controller description must be a JSON object")
    missing = [k for k in _REQUIRED_KEYS if k not in data]
    if missing:
        raise ConfigError(f"controller description lacks key(s): {', '.join(missing)}")
    unknown = sorted(set(data) - set(_REQUIRED_KEYS) - {"design"})
    if unknown:
        raise ConfigError(f"controller description has unknown key(s): {', '.join(unknown)}")
    meta = data.get("design") or {}
    if data["kind"] == "none":
        return NoController(data["sample_time"], meta)
    return DiscreteStateSpaceController(
        data["A"], data["B"], data["C"], data["D"], data["sample_time"], meta, str(data["kind"])
    )


def save_controller(controller: DiscreteStateSpaceController, path: str | Path) -> Path:
    """Write controller.json atomically (temp file + rename)."""
    return write_text(path, json.dumps(controller.to_dict(), indent=2) + "\n")


def load_controller(path: str | Path) -> DiscreteStateSpaceController:
    """Read controller.json (ConfigError naming the file on bad content)."""
    path = Path(path)
    problem = file_problem(path, "controller file")
    if problem:
        raise ConfigError(f"{path}: {problem}")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read controller: {exc}") from exc
    try:
        return controller_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
