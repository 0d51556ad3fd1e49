"""Library controllers as C: the flat parameter vector of the kernel ``c/vco_ctl.c`` and the
files of a stand-alone C controller.

The kernel (``c/vco_ctl.h`` documents the layout) runs every designed kind from one float64
array: ``[VERSION, kind, Ts, ...the kind's words]``. The compiled master loop
(cosim/fastpath.py) and exported controllers (``write_c``, the ``export`` command, the
controller FMUs) all run this one kernel, so a C block equals its Python block to rounding.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.atomic import write_text
from vco_cosim.control.adaptive_lqr import AdaptiveLQRController
from vco_cosim.control.smc import SMCController
from vco_cosim.errors import ConfigError

C_DIR = Path(__file__).with_name("c")
VERSION = 1
KIND_LINEAR, KIND_SMC, KIND_ADAPTIVE_LQR = 1, 2, 3
_SEED_LIMIT = 2**53  # a seed is a params word: exact in float64

#: what ``write_c`` writes besides the kernel sources
PARAMS_FILE, TEST_FILE = "vco_ctl_params.c", "vco_ctl_test.c"


def kernel_sources() -> list[Path]:
    """The kernel's C files (header first), to copy beside a program that uses it."""
    return [C_DIR / "vco_ctl.h", C_DIR / "vco_ctl.c"]


def _flat(value: Any) -> list[float]:
    return [float(v) for v in np.asarray(value, dtype=float).reshape(-1)]


def _linear_words(controller: Any) -> list[float]:
    """n, A (row-major), B, C, D of a discrete state-space block."""
    a = np.atleast_2d(np.asarray(controller.A, dtype=float))
    n = a.shape[0] if a.size else 0
    words = [float(n), *_flat(a.reshape(n, n)), *_flat(controller.B), *_flat(controller.C)]
    return [*words, float(np.asarray(controller.D, dtype=float).reshape(()))]


def _smc_words(controller: Any) -> list[float]:
    """Phi, G_y, G_u of the estimator, S, S A / (S B2), k''/(S B2), alpha, delta (smc.py)."""
    phi, gy, gu, s, sa, gain = controller._fast
    law = controller.law
    rows = [v for row in phi for v in row]
    return [*rows, *gy, *gu, *s, *sa, gain, float(law["alpha"]), float(law["delta"])]


def _adaptive_words(controller: Any) -> list[float]:
    """Design plant A, B2, observer A_o, B_u, L, K_initial, then the tuning (Table 5.1 and
    the switches) of a VCO-LQR-A block (adaptive_lqr.py)."""
    t = controller.tuning
    if not (isinstance(t.seed, int) and 0 <= t.seed < _SEED_LIMIT):
        raise ConfigError(f"adaptive-lqr seed must be an integer in [0, 2^53), got {t.seed!r}")
    p = controller.K_initial.size
    bounds = [*np.broadcast_to(t.lower, p), *np.broadcast_to(t.upper, p)]
    words = [*_flat(controller.plant.A), *_flat(controller.plant.B2), *_flat(controller._obs_a)]
    words += [*_flat(controller._obs_bu), *_flat(controller.L), *_flat(controller.K_initial)]
    words += [t.a, t.c, t.d, float(t.m), *bounds, *_flat(np.broadcast_to(t.theta0, p))]
    return [*words, float(t.seed), float(t.guard), float(t.relative), float(t.enabled)]


def controller_params(controller: Any, *, require_finite: bool = True) -> np.ndarray:
    """The kernel's parameter vector for a library controller (ConfigError otherwise, and
    for non-finite coefficients unless ``require_finite`` is False: the compiled loop runs
    them as the Python loop would, to the first non-finite command)."""
    kind = getattr(controller, "kind", None)
    head = [float(VERSION)]
    stored = getattr(controller, "kernel_params", None)
    if stored is not None:  # a law rebuilt from controller.json's "kernel" (export/stored.py)
        head, words = [], [float(v) for v in stored]
    elif isinstance(controller, SMCController):
        words = [float(KIND_SMC), float(controller.sample_time), *_smc_words(controller)]
    elif isinstance(controller, AdaptiveLQRController):
        words = [float(KIND_ADAPTIVE_LQR), float(controller.sample_time)]
        words += _adaptive_words(controller)
    elif all(hasattr(controller, name) for name in ("A", "B", "C", "D")):
        words = [float(KIND_LINEAR), float(controller.sample_time), *_linear_words(controller)]
    else:
        raise ConfigError(f"controller kind {kind!r} has no C kernel")
    params = np.array(head + words, dtype=float)
    if require_finite and not np.all(np.isfinite(params)):
        raise ConfigError(f"controller kind {kind!r} has non-finite parameters")
    return params


def kernel_entry(controller: Any) -> dict[str, Any]:
    """controller.json's ``kernel``: the version and the parameter vector (float64 words;
    JSON writes them with repr, so they read back exactly)."""
    return {"version": VERSION, "params": controller_params(controller).tolist()}


def hex_literals(values: np.ndarray, per_line: int = 3) -> str:
    """C99 hexadecimal floating literals of ``values`` (exact), comma-separated lines."""
    items = [float(v).hex() for v in values]
    lines = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n".join(f"    {line}" for line in lines)


def params_source(controller: Any, params: np.ndarray, float32: bool) -> str:
    """vco_ctl_params.c: the parameters and how to build and use the controller."""
    kind = getattr(controller, "kind", "state-space")
    precision = (
        "float (vco_ctl.h defines VCO_CTL_FLOAT32)"
        if float32
        else "double (-DVCO_CTL_FLOAT32 gives float)"
    )
    return f"""/*
 * Controller kind "{kind}", sample time {float(controller.sample_time)!r} s, written by
 * vco-cosim (vco_cosim/control/cexport.py). The parameters are exact (hexadecimal floats).
 *
 * Files: vco_ctl.h, vco_ctl.c (the kernel, C99 + libm, no allocation), this file, and
 * {TEST_FILE} (reads y from stdin, prints u). Build and check:
 *     cc -std=c99 -O2 vco_ctl.c {PARAMS_FILE} {TEST_FILE} -lm -o vco_ctl_test
 * Use: static vco_ctl c; vco_ctl_init(&c, vco_ctl_params, vco_ctl_n_params) == 0, then
 * every sample u_k = vco_ctl_step(&c, y_k) (measured acceleration in m/s^2, coil force
 * command in N, held until the next sample); vco_ctl_reset(&c) restarts it.
 * Precision: {precision}.
 */
const double vco_ctl_params[] = {{
{hex_literals(params)}
}};
const long vco_ctl_n_params = {params.size};
"""


TEST_SOURCE = r"""/* Reads one measured acceleration y per line from stdin, prints u with %.17g. */
#include <stdio.h>
#include <stdlib.h>

#include "vco_ctl.h"

extern const double vco_ctl_params[];
extern const long vco_ctl_n_params;

int main(void)
{
    static vco_ctl c;
    char line[256];
    int status = vco_ctl_init(&c, vco_ctl_params, vco_ctl_n_params);
    if (status != 0) {
        fprintf(stderr, "vco_ctl_init failed (%d)\n", status);
        return 2;
    }
    while (fgets(line, sizeof line, stdin)) {
        double y = strtod(line, NULL);
        printf("%.17g\n", (double)vco_ctl_step(&c, (vco_real)y));
    }
    return 0;
}
"""


FLOAT32_SWITCH = """/* written for single precision by vco-cosim export --float32 */
#ifndef VCO_CTL_FLOAT32
#define VCO_CTL_FLOAT32
#endif
"""


def write_c(controller: Any, out_dir: Path, float32: bool = False) -> list[Path]:
    """Write vco_ctl.h, vco_ctl.c, vco_ctl_params.c and vco_ctl_test.c into ``out_dir``
    (each atomically); the paths written. ``float32``: the header written selects single
    precision (vco_real = float); the parameters stay exact float64, rounded at init."""
    params = controller_params(controller)
    out_dir = Path(out_dir)
    header, body = kernel_sources()
    text = header.read_text()
    if float32:
        text = FLOAT32_SWITCH + text
    written = [write_text(out_dir / header.name, text)]
    written.append(write_text(out_dir / body.name, body.read_text()))
    written.append(write_text(out_dir / PARAMS_FILE, params_source(controller, params, float32)))
    written.append(write_text(out_dir / TEST_FILE, TEST_SOURCE))
    return written
