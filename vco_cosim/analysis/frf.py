"""Frequency responses: estimates from time records, and exact sampled-data models.

Estimates (all return ``(freq_hz, H, coherence)``):

- :func:`h1_estimate` - Welch H1 = S_xy / S_xx for noise runs.
- :func:`sweep_estimate` - ratio of the Fourier transforms of a whole record, for sweep
  runs (the thesis's 1-1000 Hz linear sweep, section 4.7.1).
- :func:`estimate_from_result` - either of them on a ``simulate(...).data`` table.

Exact models:

- :func:`discrete_frf` - H(e^{jwTs}) of a discrete state-space.
- :func:`close_loop_sampled` - the sampled-data loop of the project's contract (see its
  docstring), from the disturbance to the measured acceleration.
- :func:`linearize_fmu` (re-exported from :mod:`vco_cosim.analysis.linearize`).

H1 bias at sharp peaks
----------------------
For white excitation E[H1](f) is the true FRF convolved with the normalised spectral
window |W|^2 of one segment (see :func:`h1_expected`). At a resonance with half-power
half-width zeta*fn this lowers the peak by a fraction of roughly (1/3)(df/(zeta fn))^2 (Hann
window, df = fs/nperseg). For the thesis's SDOF (146 Hz, zeta = 0.4 %, zeta*fn = 0.58 Hz)
the expected peak error of Hann H1 is -4.6 dB at df = 1.22 Hz, -2.0 dB at 0.61 Hz,
-0.67 dB at 0.31 Hz and -0.19 dB at 0.15 Hz. A 1-2 Hz resolution is therefore NOT enough
for 0.5 dB; the default here is df ~ 0.15 Hz (nperseg = 2^17 at 20 kHz) with 75 %
overlap. The random error of a noise run adds to this: with the defaults a 20 s record
gives a peak within about +-0.3 dB (measured in tests/analysis/test_analysis_frf.py);
records of a few seconds cannot hold such segments, so use a sweep
(:func:`sweep_estimate`, exact for a transient-complete record) when peak heights matter.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import scipy.linalg

from vco_cosim.analysis.linearize import linearize_fmu

__all__ = [
    "DEFAULT_RESOLUTION_HZ",
    "close_loop_sampled",
    "default_nperseg",
    "discrete_frf",
    "estimate_from_result",
    "foh_discretize",
    "frf_db",
    "h1_estimate",
    "h1_expected",
    "linearize_fmu",
    "sampled_plant",
    "spectral_radius",
    "sweep_estimate",
    "zoh_discretize",
]

StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
FrfEstimate = tuple[np.ndarray, np.ndarray, np.ndarray]
Hold = Literal["zoh", "foh"]

DEFAULT_RESOLUTION_HZ = 0.15
"""Target Welch resolution: keeps the H1 peak bias of a zeta = 0.4 % mode near 0.2 dB."""


# --------------------------------------------------------------------------- estimates


def default_nperseg(fs: float, n: int | None = None) -> int:
    """Welch segment length: the power of two nearest fs / DEFAULT_RESOLUTION_HZ.

    With ``n`` (record length) given and shorter, the largest power of two <= n is used
    and a warning says that the resolution (and so the peak bias) is coarser.
    """
    nperseg = 2 ** round(math.log2(fs / DEFAULT_RESOLUTION_HZ))
    if n is not None and n < nperseg:
        short = 2 ** int(math.floor(math.log2(n)))
        warnings.warn(
            f"record of {n} samples is shorter than the default Welch segment ({nperseg});"
            f" using {short} (resolution {fs / short:.3g} Hz): sharp peaks are biased low",
            RuntimeWarning,
            stacklevel=3,
        )
        nperseg = short
    return nperseg


def _as_signals(excitation: Any, response: Any) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(excitation, dtype=float).ravel()
    y = np.asarray(response, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"excitation ({x.size}) and response ({y.size}) differ in length")
    if x.size < 4:
        raise ValueError("records need at least 4 samples")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("excitation or response contains NaN/inf")
    return x, y


def h1_estimate(
    excitation: Any,
    response: Any,
    fs: float,
    nperseg: int | None = None,
    window: str | tuple = "hann",
    noverlap: int | None = None,
) -> FrfEstimate:
    """Welch H1 estimate H1 = S_xy / S_xx and the ordinary coherence.

    Defaults: ``nperseg`` from :func:`default_nperseg` (df ~ 0.15 Hz), Hann window,
    ``noverlap`` = 3/4 nperseg, no detrending. See the module docstring for the bias.
    """
    x, y = _as_signals(excitation, response)
    nperseg = default_nperseg(fs, x.size) if nperseg is None else min(int(nperseg), x.size)
    noverlap = (3 * nperseg) // 4 if noverlap is None else int(noverlap)
    kw = dict(fs=fs, window=window, nperseg=nperseg, noverlap=noverlap, detrend=False)
    import scipy.signal  # ~1 s to import: only where an estimate is made

    freq, sxx = scipy.signal.welch(x, **kw)
    _, syy = scipy.signal.welch(y, **kw)
    _, sxy = scipy.signal.csd(x, y, **kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = sxy / sxx
        coh = np.abs(sxy) ** 2 / (sxx * syy)
    return freq, h, np.clip(np.nan_to_num(coh), 0.0, 1.0)


def h1_expected(
    frf: Callable[[np.ndarray], np.ndarray],
    freq_hz: Any,
    fs: float,
    nperseg: int,
    window: str | tuple = "hann",
    lobes: int = 64,
) -> np.ndarray:
    """Expected H1 for white excitation: ``frf`` convolved with the normalised |W|^2.

    E[S_xy](f) = int |W(f - nu)|^2 H(nu) S_xx dnu, so the bias at a peak follows from the
    window alone; ``lobes`` bins of fs/nperseg either side are kept of the kernel.
    """
    import scipy.signal

    w = scipy.signal.get_window(window, nperseg)
    pad = 8
    kernel = np.abs(np.fft.fft(w, pad * nperseg)) ** 2
    nu = np.fft.fftfreq(pad * nperseg, 1.0 / fs)
    keep = np.abs(nu) <= lobes * fs / nperseg
    nu, kernel = nu[keep], kernel[keep] / kernel[keep].sum()
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    return np.array([np.sum(kernel * frf(fi + nu)) for fi in f])


def sweep_estimate(
    excitation: Any,
    response: Any,
    fs: float,
    nfft: int | None = None,
    floor_db: float = -40.0,
    nperseg: int | None = None,
) -> FrfEstimate:
    """FRF of a sweep run as the ratio of the Fourier transforms of the whole record.

    H(f) = Y(f) / X(f). Exact (the discrete FRF, no window bias) when the record is
    transient-complete: the loop starts at rest and the response to the excitation has
    decayed by the end (give a sweep a quiet tail of a few 1/(2 pi zeta fn)); a sweep that
    runs to the record's end leaves its ring-down truncated, which cost up to 0.5 dB at
    50-100 Hz and 0.05 dB at the peak for the zeta = 0.4 % SDOF (50-1000 Hz in 2 s;
    < 0.03 dB everywhere with a 0.5 s tail). Bins where
    |X|^2 is below ``floor_db`` of its maximum (outside the swept band) are NaN. The
    coherence is the Welch coherence of the same record (``nperseg`` as for
    :func:`h1_estimate`), interpolated onto the fine grid: a check of linearity and noise.
    """
    x, y = _as_signals(excitation, response)
    nfft = x.size if nfft is None else max(int(nfft), x.size)
    xf, yf = np.fft.rfft(x, nfft), np.fft.rfft(y, nfft)
    freq = np.fft.rfftfreq(nfft, 1.0 / fs)
    power = np.abs(xf) ** 2
    ok = power > power.max() * 10.0 ** (floor_db / 10.0)
    h = np.full(freq.shape, np.nan + 1j * np.nan)
    h[ok] = yf[ok] / xf[ok]
    if nperseg is None:
        nperseg = min(default_nperseg(fs), 2 ** int(math.floor(math.log2(x.size))))
    fw, _, coh_w = h1_estimate(x, y, fs, nperseg=nperseg)
    coh = np.interp(freq, fw, coh_w)
    coh[~ok] = 0.0
    return freq, h, coh


def estimate_from_result(
    data: Any,
    method: Literal["h1", "sweep"] = "h1",
    excitation: str = "disturbance",
    response: str = "acceleration",
    **options: Any,
) -> FrfEstimate:
    """FRF estimate from a result table (``simulate(...).data``): fs from its time column."""
    df = getattr(data, "data", data)
    for col in ("time", excitation, response):
        if col not in df.columns:
            raise KeyError(f"result table has no column {col!r}")
    steps = np.diff(df["time"].to_numpy(dtype=float))
    if steps.size == 0 or not np.all(steps > 0):
        raise ValueError("time column must increase with at least two samples")
    fs = 1.0 / float(np.median(steps))
    x, y = df[excitation].to_numpy(dtype=float), df[response].to_numpy(dtype=float)
    if method == "h1":
        return h1_estimate(x, y, fs, **options)
    if method == "sweep":
        return sweep_estimate(x, y, fs, **options)
    raise ValueError(f"method must be 'h1' or 'sweep', not {method!r}")


def frf_db(h: Any) -> np.ndarray:
    """Magnitude in dB, 20 log10 |H| (NaN stays NaN, zero gives -inf)."""
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(np.asarray(h)))


# ------------------------------------------------------------------------ exact models


def _abcd(sys: Any) -> StateSpace:
    """(A, B, C, D) as 2-D float arrays from a tuple or an object with A, B, C, D."""
    parts = (sys.A, sys.B, sys.C, sys.D) if hasattr(sys, "A") else tuple(sys)[:4]
    a, b, c, d = (np.atleast_2d(np.asarray(p, dtype=float)) for p in parts)
    if a.shape[0] != a.shape[1] or b.shape[0] != a.shape[0] or c.shape[1] != a.shape[0]:
        raise ValueError(f"inconsistent state-space shapes {a.shape} {b.shape} {c.shape}")
    if d.shape != (c.shape[0], b.shape[1]):
        raise ValueError(f"D has shape {d.shape}, expected {(c.shape[0], b.shape[1])}")
    return a, b, c, d


def discrete_frf(A: Any, B: Any, C: Any, D: Any, Ts: float, freq_hz: Any) -> np.ndarray:
    """H(z) = C (zI - A)^-1 B + D at z = exp(j 2 pi f Ts).

    Returns shape (nf,) for a SISO system, else (nf, ny, nu).
    """
    a, b, c, d = _abcd((A, B, C, D))
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    z = np.exp(2j * np.pi * f * Ts)
    n = a.shape[0]
    out = np.empty((f.size, *d.shape), dtype=complex)
    for start in range(0, f.size, 2048):
        zs = z[start : start + 2048]
        m = zs[:, None, None] * np.eye(n) - a
        out[start : start + 2048] = (
            c @ np.linalg.solve(m, np.broadcast_to(b, (zs.size, *b.shape))) + d
        )
    return out[:, 0, 0] if d.shape == (1, 1) else out


def spectral_radius(A: Any) -> float:
    """max |eig(A)|: a discrete loop x_{k+1} = A x_k is stable iff this is < 1 (no FRF, no
    reduction of a loop at or past 1: its response to a disturbance grows, it has no
    steady state to read a magnitude from). 0 for an empty A."""
    a = np.atleast_2d(np.asarray(A, dtype=float))
    return float(np.max(np.abs(np.linalg.eigvals(a)))) if a.size else 0.0


def zoh_discretize(A: Any, B: Any, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH: Phi = e^{A Ts}, Gamma = int_0^Ts e^{A s} ds B (one expm of [[A, B], [0, 0]])."""
    phi, gam, _ = foh_discretize(A, B, Ts)
    return phi, gam


def foh_discretize(A: Any, B: Any, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phi, Gamma and Lambda = int_0^Ts e^{A (Ts - s)} B s/Ts ds for an input ramping
    linearly over the step: x_{k+1} = Phi x_k + Gamma v_k + Lambda (v_{k+1} - v_k).

    One expm of [[A, B, 0], [0, 0, I/Ts], [0, 0, 0]] Ts (its blocks are Phi, Gamma, Lambda).
    """
    a, b = np.atleast_2d(np.asarray(A, float)), np.atleast_2d(np.asarray(B, float))
    n, m = b.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n], big[:n, n : n + m] = a, b
    big[n : n + m, n + m :] = np.eye(m) / Ts
    e = scipy.linalg.expm(big * Ts)
    return e[:n, :n], e[:n, n : n + m], e[:n, n + m :]


def sampled_plant(plant_c: Any, Ts: float, disturbance_hold: Hold = "zoh") -> StateSpace:
    """Discrete model of the plant as the master samples it: inputs [u_k, w_k], outputs y_k.

    The command u_k is held over [t_k, t_{k+1}); an output read at t_k sees the command
    held over [t_{k-1}, t_k), so its feedthrough D_u acts with u_{k-1} (an extra state).
    The disturbance is either held too (``"zoh"``: D_w acts with w_{k-1}), or ramps
    linearly from w_k to w_{k+1} (``"foh"``, the master's ``interpolation = "linear"``
    with FMUs that interpolate inputs: the input ends the step at w_k, so D_w acts with
    w_k). States: ZOH [x_k; u_{k-1}; w_{k-1}]; FOH [x_k - Lambda_w w_k; u_{k-1}], from
    x_{k+1} = Phi x_k + Gamma v_k + Lambda_w (w_{k+1} - w_k).
    """
    a, b, c, d = _abcd(plant_c)
    n, m = b.shape
    if m < 2:
        raise ValueError("plant_c needs inputs [u, w, ...]: at least two columns in B")
    phi, gam, lam = foh_discretize(a, b, Ts)
    if disturbance_hold == "zoh":
        a_s = scipy.linalg.block_diag(phi, np.zeros((m, m)))
        b_s = np.vstack([gam, np.eye(m)])
        return a_s, b_s, np.hstack([c, d]), np.zeros((c.shape[0], m))
    if disturbance_hold == "foh":
        lam_w = lam[:, 1:]
        a_s = scipy.linalg.block_diag(phi, np.zeros((1, 1)))
        b_w = phi @ lam_w + gam[:, 1:] - lam_w
        b_s = np.block([[gam[:, :1], b_w], [np.ones((1, 1)), np.zeros((1, m - 1))]])
        d_s = np.hstack([np.zeros((c.shape[0], 1)), c @ lam_w + d[:, 1:]])
        return a_s, b_s, np.hstack([c, d[:, :1]]), d_s
    raise ValueError(f"disturbance_hold must be 'zoh' or 'foh', not {disturbance_hold!r}")


def close_loop_sampled(
    plant_c: Any,
    controller: Any | None,
    Ts: float,
    all_outputs: bool = False,
    disturbance_hold: Hold = "zoh",
) -> StateSpace:
    """Discrete closed loop from the disturbance(s) w to the measured acceleration.

    Plant (continuous, monolithic - e.g. a rig FMU linearised by :func:`linearize_fmu`):
    x' = A x + B [u; w], [a; ...] = C x + D [u; w]; input 0 is the coil-force command u,
    the other inputs are disturbances, output 0 is the measured acceleration a.
    Controller (discrete, or None for the open loop u = 0):
    u_k = Cd xi_k + Dd y_k, xi_{k+1} = Ad xi_k + Bd y_k.

    Sampled-data contract (docs/architecture.md, "Master step order"): u_k and w_k are
    held over [t_k, t_{k+1}) (exact ZOH, x_{k+1} = Phi x_k + Gamma [u_k; w_k]); the output
    read at t_k reflects the inputs held over [t_{k-1}, t_k): y_k = C x_k + D [u_{k-1};
    w_{k-1}]. With the delayed inputs p_k = [u_{k-1}; w_{k-1}] as extra states
    (:func:`sampled_plant`), s_k = [x_k; p_k], y_k = [C1, D1] s_k (row 0), and the loop
    state z_k = [s_k; xi_k] obeys

        u_k      = Dd [C1, D1] s_k + Cd xi_k
        x_{k+1}  = Phi x_k + Gamma_u u_k + Gamma_w w_k,    p_{k+1} = [u_k; w_k]
        xi_{k+1} = Ad xi_k + Bd [C1, D1] s_k

    so w_k first shows in y_{k+1} (no direct term). ``disturbance_hold="foh"`` models a
    linearly interpolated disturbance instead (see :func:`sampled_plant`; then w_k acts
    on y_k directly). The separate-slave coupling error (actuator force held over the
    step) is not modelled. ``all_outputs`` returns every plant output row instead of
    row 0. Returns (A_cl, B_cl, C_cl, D_cl) with input w (all disturbance columns).
    """
    a_s, b_s, c_s, d_s = sampled_plant(plant_c, Ts, disturbance_hold)
    return _close_discrete((a_s, b_s, c_s, d_s), _controller_abcd(controller), all_outputs)


def _close_discrete(plant_d: StateSpace, ctrl: StateSpace, all_outputs: bool) -> StateSpace:
    """Close u = K(y) around a discrete plant with inputs [u, w], y = row 0, D_u = 0."""
    a_s, b_s, c_s, d_s = plant_d
    ad, bd, cd, dd = ctrl
    ns, nc = a_s.shape[0], ad.shape[0]
    cy, dyw = c_s[:1], d_s[:1, 1:]
    # u_k = k_z z_k + k_w w_k, y_k = y_z z_k + dyw w_k
    y_z = np.hstack([cy, np.zeros((1, nc))])
    k_z = dd @ y_z + np.hstack([np.zeros((1, ns)), cd])
    k_w = dd @ dyw
    a_cl = scipy.linalg.block_diag(a_s, ad) + np.vstack([b_s[:, :1] @ k_z, bd @ y_z])
    b_cl = np.vstack([b_s[:, 1:] + b_s[:, :1] @ k_w, bd @ dyw])
    rows = slice(None) if all_outputs else slice(0, 1)
    c_cl = np.hstack([c_s[rows], np.zeros((c_s[rows].shape[0], nc))])
    return a_cl, b_cl, c_cl, d_s[rows, 1:]


def _controller_abcd(controller: Any | None) -> StateSpace:
    """(Ad, Bd, Cd, Dd) of a SISO controller; None is the zero (open-loop) controller."""
    if controller is None:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
    parts = (
        (controller.A, controller.B, controller.C, controller.D)
        if hasattr(controller, "A")
        else tuple(controller)[:4]
    )
    ad, bd, cd, dd = (np.asarray(p, dtype=float) for p in parts)
    nc = int(round(np.sqrt(ad.size)))
    if ad.size != nc * nc or bd.size != nc or cd.size != nc or dd.size != 1:
        raise ValueError("controller must be SISO (acceleration in, force out) with square Ad")
    return ad.reshape(nc, nc), bd.reshape(nc, 1), cd.reshape(1, nc), dd.reshape(1, 1)
