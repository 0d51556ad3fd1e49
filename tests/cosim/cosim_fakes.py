"""Python fake slaves: exact linear models behind the master's slave interface.

A :class:`LinearFake` integrates x' = A x + B w(t), y = C x + D w(t) exactly over a step,
with each input w_i(t) = value_i + slope_i (t - t_k) (slopes only where interpolation is
on), by the matrix exponential of the system augmented with the input and its slope. The
fakes let the master's logic be tested without FMUs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import expm

from vco_cosim.cosim.slaves import Slave, Variable
from vco_cosim.errors import SimulationError


class LinearFake(Slave):
    """An exact linear slave with named inputs, outputs and parameters."""

    interface = "fake"

    def __init__(
        self,
        name: str,
        inputs: Sequence[str],
        outputs: Sequence[str],
        params: dict[str, float],
        interpolate: bool = True,
    ) -> None:
        self.name = name
        self.source = f"{name}.fake"
        self.can_interpolate_inputs = interpolate
        self.params = dict(params)
        self.defaults = dict(params)
        names = [*inputs, *outputs, *params]
        causal = ["input"] * len(inputs) + ["output"] * len(outputs) + ["parameter"] * len(params)
        self.variables = {
            n: Variable(
                n,
                i,
                c,
                "fixed" if c == "parameter" else "continuous",
                "Real",
                None,
                str(params.get(n, 0.0)),
            )
            for i, (n, c) in enumerate(zip(names, causal, strict=True))
        }
        self.inputs, self.outputs = list(inputs), list(outputs)
        self.fail_at: float | None = None
        self.steps = 0
        self.reset()

    # model, to be defined by subclasses
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def reset(self) -> None:
        self.params = dict(self.defaults)
        self._initialized = False

    def set_parameters(self, values: dict[str, float]) -> None:
        assert not self._initialized
        self.params.update(values)

    def initialize(self, start_time: float) -> None:
        self.A, self.B, self.C, self.D = self.matrices()
        self.x = np.zeros(self.A.shape[0])
        self.w = np.zeros(len(self.inputs))
        self.s = np.zeros(len(self.inputs))
        self._cache: dict[float, np.ndarray] = {}
        self._initialized = True

    def _by_vr(self, vr: int) -> tuple[str, int]:
        name = [n for n, v in self.variables.items() if v.vr == vr][0]
        if name in self.inputs:
            return "in", self.inputs.index(name)
        return "out", self.outputs.index(name)

    def real_getter(self, vrs: Sequence[int]):
        idx = [self._by_vr(vr)[1] for vr in vrs]

        def get() -> list[float]:
            y = self.C @ self.x + self.D @ self.w
            return [float(y[i]) for i in idx]

        return get

    def real_setter(self, vrs: Sequence[int]):
        idx = [self._by_vr(vr)[1] for vr in vrs]

        def set_(*values: float) -> None:
            for i, v in zip(idx, values, strict=True):
                self.w[i] = v
                self.s[i] = 0.0

        return set_

    def slope_setter(self, vrs: Sequence[int]):
        idx = [self._by_vr(vr)[1] for vr in vrs]

        def set_(*slopes: float) -> None:
            for i, v in zip(idx, slopes, strict=True):
                self.s[i] = v if self.can_interpolate_inputs else 0.0

        return set_

    def _phi(self, h: float) -> np.ndarray:
        if h not in self._cache:
            n, m = self.B.shape
            M = np.zeros((n + 2 * m, n + 2 * m))
            M[:n, :n], M[:n, n : n + m] = self.A, self.B
            M[n : n + m, n + m :] = np.eye(m)
            self._cache[h] = expm(M * h)
        return self._cache[h]

    def do_step(self, t: float, h: float) -> None:
        if self.fail_at is not None and t >= self.fail_at:
            raise SimulationError(f"{self.source}: fmi2DoStep(t={t:.6g} s) returned fmi2Error")
        z = np.concatenate([self.x, self.w, self.s])
        z = self._phi(h) @ z
        n, m = self.B.shape
        self.x, self.w = z[:n], z[n : n + m]
        self.steps += 1

    def close(self) -> None:
        return None


class FakeSDOF(LinearFake):
    """SDOF structure: m q'' = -k q - c q' + F_actuator + F_disturbance; outputs x, v, a."""

    def __init__(self, m: float = 1.2, k: float = 1e6, c: float = 10.95, **kw) -> None:
        super().__init__(
            "structure",
            ["F_actuator", "F_disturbance"],
            ["x", "v", "a"],
            {"m": m, "k": k, "c": c},
            **kw,
        )

    def matrices(self):
        m, k, c = (self.params[n] for n in ("m", "k", "c"))
        A = np.array([[0.0, 1.0], [-k / m, -c / m]])
        B = np.array([[0.0, 0.0], [1 / m, 1 / m]])
        C = np.array([[1.0, 0.0], [0.0, 1.0], [-k / m, -c / m]])
        D = np.array([[0.0, 0.0], [0.0, 0.0], [1 / m, 1 / m]])
        return A, B, C, D


class FakeActuator(LinearFake):
    """Proof-mass actuator: F = k0 (x0 - x_h) + c0 (v0 - v_h) - u (Fig. 2.3 convention)."""

    def __init__(self, m0: float = 0.2031, k0: float = 3518.0, c0: float = 1.186, **kw) -> None:
        super().__init__(
            "actuator", ["u", "x_host", "v_host"], ["F"], {"m0": m0, "k0": k0, "c0": c0}, **kw
        )

    def matrices(self):
        m0, k0, c0 = (self.params[n] for n in ("m0", "k0", "c0"))
        A = np.array([[0.0, 1.0], [-k0 / m0, -c0 / m0]])
        B = np.array([[0.0, 0.0, 0.0], [1 / m0, k0 / m0, c0 / m0]])
        C = np.array([[k0, c0]])
        D = np.array([[-1.0, -k0, -c0]])
        return A, B, C, D


class FakeRig(LinearFake):
    """SDOF + actuator in one exact model: inputs u, F_disturbance; outputs x, v, a."""

    def __init__(self, m=1.2, k=1e6, c=10.95, m0=0.2031, k0=3518.0, c0=1.186, **kw) -> None:
        super().__init__(
            "rig",
            ["u", "F_disturbance"],
            ["x", "v", "a"],
            {"m": m, "k": k, "c": c, "m0": m0, "k0": k0, "c0": c0},
            **kw,
        )

    def matrices(self):
        p = self.params
        m, k, c, m0, k0, c0 = (p[n] for n in ("m", "k", "c", "m0", "k0", "c0"))
        # states: q, q', x0, v0; F = k0 (x0 - q) + c0 (v0 - q') - u
        rows_a = np.array(
            [
                [0, 1, 0, 0],
                [(-k - k0) / m, (-c - c0) / m, k0 / m, c0 / m],
                [0, 0, 0, 1],
                [k0 / m0, c0 / m0, -k0 / m0, -c0 / m0],
            ]
        )
        B = np.array([[0, 0], [-1 / m, 1 / m], [0, 0], [1 / m0, 0]])
        C = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], rows_a[1]])
        D = np.array([[0.0, 0], [0, 0], [-1 / m, 1 / m]])
        return rows_a.astype(float), B, C, D
