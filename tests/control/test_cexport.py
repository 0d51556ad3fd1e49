"""The C controller kernel (control/c/vco_ctl.c) and write_c: the stand-alone C program
equals the Python block over 20,000 samples, for every library kind."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vco_cosim.control import cexport
from vco_cosim.control.base import DiscreteStateSpaceController
from vco_cosim.control.design import design_controller
from vco_cosim.errors import ConfigError

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")

TS = 5e-5  # 20 kHz
N_STEPS = 20_000
#: double kernel vs Python block, normwise over the run: both evaluate the same sums in
#: the same order, so what differs is rounding (~1e-16 per operation, a few hundred
#: operations deep through the state's memory): 1e-12 leaves a margin of > 1e3.
REL_TOL = 1e-12


def acceleration(n: int = N_STEPS, seed: int = 7) -> np.ndarray:
    """A synthetic measured acceleration: in-band tones (20-200 Hz) plus broadband noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    tones = sum(
        np.sin(2 * np.pi * f * t + p) for f, p in zip((23, 51, 147), (0.3, 1.1, 2.0), strict=True)
    )
    return 0.5 * tones + 0.05 * rng.standard_normal(n)


def python_commands(controller, y: np.ndarray) -> np.ndarray:
    controller.reset()
    return np.array([controller.step(float(v)) for v in y])


def c_commands(controller, y: np.ndarray, folder: Path, float32: bool = False) -> np.ndarray:
    """u from the stand-alone program write_c writes, built with gcc, y piped in."""
    files = cexport.write_c(controller, folder, float32=float32)
    sources = [str(p) for p in files if p.suffix == ".c"]
    exe = folder / "vco_ctl_test"
    cmd = ["gcc", "-std=c99", "-O2", "-Wall", "-Werror", "-o", str(exe), *sources, "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    text = "".join(f"{float(v)!r}\n" for v in y)
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    return np.array([float(v) for v in out.stdout.split()])


def relative_error(u_c: np.ndarray, u_py: np.ndarray) -> float:
    assert u_c.shape == u_py.shape
    return float(np.linalg.norm(u_c - u_py) / np.linalg.norm(u_py))


def test_params_start_with_version_kind_and_sample_time() -> None:
    c = DiscreteStateSpaceController([[0.5]], [[1.0]], [[2.0]], [[3.0]], TS)
    p = cexport.controller_params(c)
    assert p.tolist() == [cexport.VERSION, cexport.KIND_LINEAR, TS, 1, 0.5, 1.0, 2.0, 3.0]


def test_params_refuse_a_foreign_controller() -> None:
    class Own:
        sample_time, kind = TS, "mine"

    with pytest.raises(ConfigError, match="'mine' has no C kernel"):
        cexport.controller_params(Own())


def test_hex_literals_are_exact() -> None:
    values = np.array([0.1, -1e-300, 123456.789, 0.0])
    text = cexport.hex_literals(values)
    assert [float.fromhex(v.strip()) for v in text.split(",")] == values.tolist()


@needs_gcc
@pytest.mark.parametrize("kind", ["none", "lqr", "smc", "adaptive-lqr"])
def test_c_program_equals_the_python_block(kind: str, tmp_path: Path) -> None:
    controller = design_controller(kind, {}, TS)
    y = acceleration()
    u_py = python_commands(controller, y)
    u_c = c_commands(controller, y, tmp_path)
    if kind == "none":
        assert np.all(u_c == 0.0)
        return
    assert np.linalg.norm(u_py) > 0.0
    assert relative_error(u_c, u_py) <= REL_TOL


#: VCO-LQR-A with 40 evaluations of 500 samples and bounds that reach unstable gains
#: (θ < -1.5 or so), so the guard rejects updates: its C test (Routh-Hurwitz) must give
#: the verdicts of the Python one (eigenvalues), or θ, and then u, would part.
GUARDED = {"m": 500, "lower": -3.0, "upper": -0.9, "theta0": [-1.0] * 4, "a": 1e3, "d": 0.8,
           "guard": True}  # fmt: skip


@needs_gcc
@pytest.mark.parametrize(("relative", "a"), [(False, 1e3), (False, 10.0), (True, 0.2)])
def test_adaptive_lqr_c_program_equals_python_with_the_guard(relative, a, tmp_path) -> None:
    """Steps mostly saturated at d (a = 1e3), mostly not (a = 10; relative, a = 0.2)."""
    params = {**GUARDED, "relative": relative, "a": a}
    controller = design_controller("adaptive-lqr", params, TS)
    y = acceleration()
    u_py = python_commands(controller, y)
    history = controller.history
    assert len(history) == N_STEPS // (2 * GUARDED["m"])
    assert history["guard_rejected"].any() and not history["guard_rejected"].all()
    steps = history[[f"grad_{i}" for i in range(4)]].abs().to_numpy() * a
    assert (steps < GUARDED["d"]).any()  # some updates are not saturated
    assert relative_error(c_commands(controller, y, tmp_path), u_py) <= REL_TOL


@needs_gcc
def test_adaptive_lqr_with_tuning_off_keeps_theta0(tmp_path: Path) -> None:
    """OnlineTuning(enabled=False): a fixed gain (1 + θ0) K_initial in C as in Python."""
    from dataclasses import replace

    base = design_controller("adaptive-lqr", {"m": 500}, TS)
    tuning = replace(base.tuning, enabled=False, theta0=(0.2, -0.1, 0.3, 0.0))
    controller = type(base)(base.plant, base.K_initial, base.L, TS, tuning, base.meta)
    y = acceleration()
    u_py = python_commands(controller, y)
    assert controller.history.empty and controller.theta_applied.tolist() == [0.2, -0.1, 0.3, 0.0]
    assert relative_error(c_commands(controller, y, tmp_path), u_py) <= REL_TOL


@needs_gcc
def test_c_guard_agrees_with_the_eigenvalue_guard(tmp_path: Path) -> None:
    """vco_ctl_adaptive_stable vs AdaptiveLQRController.is_design_stable on random θ, away
    from the boundary (a pole with |Re s| > 1e-6 |s|: far outside the rounding of either)."""
    controller = design_controller("adaptive-lqr", {}, TS)
    lib, handle = _kernel_library(controller, tmp_path)
    plant = controller.plant
    verdicts = []
    for theta in np.random.default_rng(3).uniform(-3.0, 3.0, size=(400, 4)):
        s = np.linalg.eigvals(plant.A + plant.B2 @ controller.gain(theta))
        if np.min(np.abs(s.real) / np.abs(s)) < 1e-6:
            continue
        c_verdict = bool(lib.vco_ctl_adaptive_stable(handle, _c_doubles(theta)))
        assert c_verdict == controller.is_design_stable(theta), theta
        verdicts.append(c_verdict)
    assert len(verdicts) > 300 and 0 < sum(verdicts) < len(verdicts)


def _c_doubles(values: np.ndarray) -> ctypes.Array:
    return (ctypes.c_double * len(values))(*[float(v) for v in values])


def _kernel_library(controller, folder: Path) -> tuple[ctypes.CDLL, ctypes.Array]:
    """The kernel as a shared library, and a vco_ctl initialised with the controller."""
    lib_path = folder / "vco_ctl.so"
    ctl = [str(p) for p in cexport.kernel_sources() if p.suffix == ".c"]
    cmd = ["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib_path), *ctl, "-lm"]
    subprocess.run(cmd, check=True)
    lib = ctypes.CDLL(str(lib_path))
    params = cexport.controller_params(controller)
    handle = ctypes.create_string_buffer(1 << 16)
    lib.vco_ctl_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
    lib.vco_ctl_adaptive_stable.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    assert lib.vco_ctl_init(handle, _c_doubles(params), params.size) == 0
    return lib, handle


@needs_gcc
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["hinf", "hinf-robust", "h2hinf"])
def test_c_program_equals_the_python_block_synthesis_kinds(kind: str, tmp_path: Path) -> None:
    controller = design_controller(kind, {}, TS)
    y = acceleration()
    assert relative_error(c_commands(controller, y, tmp_path), python_commands(controller, y)) <= (
        REL_TOL
    )


@needs_gcc
def test_kernel_refuses_bad_params(tmp_path: Path) -> None:
    """vco_ctl_init's verdicts: short, wrong version, unknown kind, too large, too long."""
    c = DiscreteStateSpaceController([[0.5]], [[1.0]], [[2.0]], [[3.0]], TS)
    good = cexport.controller_params(c)
    cases = {
        1: good[:-1],
        2: np.r_[2.0, good[1:]],
        3: np.r_[good[:1], 9.0, good[2:]],
        4: np.r_[good[:3], 1000.0, good[4:]],
        6: np.r_[good, 0.0],
        0: good,
    }
    for expected, params in cases.items():
        assert _init_status(params, tmp_path) == expected


def _init_status(params: np.ndarray, folder: Path) -> int:
    src = folder / "init.c"
    src.write_text(
        '#include <stdio.h>\n#include "vco_ctl.h"\n'
        f"static const double p[] = {{{cexport.hex_literals(params)}}};\n"
        "int main(void) { static vco_ctl c; "
        f'printf("%d", vco_ctl_init(&c, p, {params.size})); return 0; }}\n'
    )
    exe = folder / "init"
    ctl = [str(p) for p in cexport.kernel_sources() if p.suffix == ".c"]
    inc = f"-I{cexport.C_DIR}"
    subprocess.run(["gcc", inc, "-o", str(exe), str(src), *ctl, "-lm"], check=True)
    return int(subprocess.run([str(exe)], capture_output=True, text=True).stdout)


class CompiledBlock:
    """The kernel written by write_c, built as a shared library: a controller block
    (sample_time, reset, step) for the master's Python loop."""

    def __init__(self, controller, folder: Path, float32: bool) -> None:
        files = cexport.write_c(controller, folder, float32=float32)
        sources = [str(p) for p in files if p.suffix == ".c" and p.name != cexport.TEST_FILE]
        lib_path = folder / "vco_ctl.so"
        cmd = ["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib_path), *sources, "-lm"]
        subprocess.run(cmd, check=True)
        self.lib = ctypes.CDLL(str(lib_path))
        real = ctypes.c_float if float32 else ctypes.c_double
        self.lib.vco_ctl_step.restype = real
        self.lib.vco_ctl_step.argtypes = [ctypes.c_void_p, real]
        self.lib.vco_ctl_reset.argtypes = [ctypes.c_void_p]
        params = (ctypes.c_double * cexport.controller_params(controller).size).in_dll(
            self.lib, "vco_ctl_params"
        )
        n = ctypes.c_long.in_dll(self.lib, "vco_ctl_n_params").value
        self.memory = ctypes.create_string_buffer(1 << 16)
        self.lib.vco_ctl_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
        assert self.lib.vco_ctl_init(self.memory, params, n) == 0
        self.sample_time = controller.sample_time

    def reset(self) -> None:
        self.lib.vco_ctl_reset(self.memory)

    def step(self, y: float) -> float:
        return float(self.lib.vco_ctl_step(self.memory, y))


#: the line a float32 controller must keep: its closed-loop peak reduction within 0.1 dB of
#: its float64 build's. (Rounding the coefficients to 24 bits moves the RCO's sampled loop
#: poles by ~1e-7 relative; the poles nearest z = 1 are |z| = 0.998, so the state's
#: rounding noise is amplified ~500x to ~3e-5 relative: far below 0.1 dB = 1.2 %.)
FLOAT32_DB = 0.1


def rco_config(kind: str):
    from vco_cosim.cosim.config import RigConfig

    return RigConfig.from_dict(
        {
            "simulation": {"step": TS, "duration": 2.0, "seed": 1},
            "structure": {"preset": "rco"},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0},
            "controller": {"kind": kind},
        },
        source="rco.toml",
    )


def peak_reduction(rig, cfg, controller) -> float:
    """reduction_db at the RCO's open-loop peak, from runs and their H1 estimates (as
    `vco-cosim frf --method estimate` computes it)."""
    from vco_cosim.analysis.frf import estimate_from_result, frf_db
    from vco_cosim.analysis.peaks import peak_table
    from vco_cosim.cosim.master import simulate

    est = {}
    for name, ctrl in (("open", None), ("closed", controller)):
        res = simulate(rig, ctrl, cfg.duration, cfg.step)
        assert res.stable, res.message
        f, h, _ = estimate_from_result(res.data)
        est[name] = frf_db(h)
    table = peak_table(f, est["open"], est["closed"], fmin=cfg.band[0], fmax=cfg.band[1])
    assert len(table) == 1
    return float(table["reduction_db"].iloc[0])


@needs_gcc
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["lqr", "smc", "adaptive-lqr"])
def test_float32_keeps_the_peak_reduction_on_the_rco(kind: str, fmus, tmp_path: Path) -> None:
    from vco_cosim.cosim.rig import build_rig
    from vco_cosim.cosim.runner import design_from_config

    cfg = rco_config(kind)
    with build_rig(cfg) as rig:
        controller = design_from_config(cfg, rig)
        reductions = {}
        for float32 in (False, True):
            folder = tmp_path / ("f32" if float32 else "f64")
            block = CompiledBlock(controller, folder, float32)
            reductions[float32] = peak_reduction(rig, cfg, block)
    assert reductions[False] < -10.0  # the controller attenuates the peak
    assert abs(reductions[True] - reductions[False]) <= FLOAT32_DB, reductions
