"""Derive the modal models of the aluminium plates Structure#1-#4 (thesis section 2.4.1).

Method: Rayleigh-Ritz on a Kirchhoff (thin) plate. The deflection is expanded as
``w(x, y) = sum_ij c_ij X_i(x) Y_j(y)`` with Legendre polynomials along the span x
(``xi = x / a``) and across the width y (free edges). The cantilever root is an elastic
clamp: unconstrained trial functions plus distributed translational and rotational springs
(``k_w`` [N/m per m], ``k_theta`` [N m/rad per m]) along x = 0. The plate held at both ends
has rigid clamps, imposed by the factor ``xi^2 (1 - xi)^2``. Added masses are point masses
(translational inertia only).
The generalised eigenproblem ``K c = omega^2 M c`` gives mass-normalised modes
(``c^T M c = 1``), so a force F at P enters mode i as ``phi_i(P) F``; the values at A
(disturbance) and B = C (actuator, accelerometer on the back face) are written into the
Modelica presets ``VCOCosim.Structures.Plate1``..``Plate4``.

Material: aluminium, E = 70 GPa, nu = 0.33, rho = 2700 kg/m^3. Thickness 10 mm.

Calibration (stated honestly; clamp, added-mass and sensor positions are not in the thesis):

* Structure#1-#3, cantilever 190 x 248 x 10 mm, clamped along a 190 mm edge, 248 mm free.
  A rigid clamp gives 139/413 Hz for the first bending/torsion modes, against the measured
  114-116/256-257 Hz (Tables 2.4, 4.5): a single rotational clamp spring cannot fit both
  (it raises the ratio f2/f1). The root is therefore an elastic clamp with distributed
  translational (k_w) and rotational (k_theta) springs along the whole edge, and these two
  numbers are fitted to Structure#1's two peaks (115, 257 Hz).
* Structure#2/#3 add 0.685 kg / 1.37 kg (two stacked 0.685 kg weights) as one point mass at
  M; M (2 coordinates) is fitted to Structure#2's two peaks (105, 227 Hz). Structure#3
  (97/216 Hz, Table 4.7; Table 2.4's "190 Hz" is read as a misprint) is then a prediction.
* Structure#4, 548 x 100 x 10 mm supported at both ends: simple supports on 548 mm would put
  the first mode at 81 Hz and rigid clamps at 179 Hz; the measured 224 Hz needs clamped ends
  with a shorter free span. Rigid clamps, free span fitted: 490 mm (about 29 mm of each end
  held in the clamp).
* A (disturbance) and B = C (actuator, accelerometer) are chosen off the centreline so that
  bending and torsion modes are both excited and observed.
* B = C of Structure#1-#3 is (220 mm, -70 mm), on the side of the centreline away from the
  added mass M. The thesis does not give B, but its measurements constrain it: the same
  controller reduced the first two peaks of every plate (Table 2.4, e.g. Structure#2's 225 Hz
  by 9.6 dB and Structure#3's 215 Hz by 17.2 dB), so B cannot lie near a nodal line of the
  first two modes of any of #1-#3. The mass moves the second mode's nodal line: the earlier
  choice (220 mm, +70 mm) had |phi_B| at 13 % of the mode's maximum over the plate for
  Structure#3's second mode (33 % for Structure#2's), and the single controller could not
  reduce that peak by 6 dB. At (220 mm, -70 mm) |phi_B| of each of the first two modes is
  >= 72 % of its maximum on all three plates (#1 85/72 %, #2 79/74 %, #3 73/76 %). x = 220 mm
  keeps the actuator footprint off the free edge (x = 248 mm). The price: the third mode of
  #2/#3 (403/380 Hz, not reported in the thesis) has its nodal line near the new B (11 %/2 %),
  so it is barely controlled there (it is not amplified either).

Damping: modal damping ratio zeta = 0.005 for every mode. The thesis gives no plate damping;
all its lumped models (Table 3.1/4.1: 10.95/(2 sqrt(1e6*1.2)), Table 3.5, Structure#5,
Table 5.2) have zeta ~= 0.005, so the plates use the same value.

Run ``python scripts/derive_plate_models.py`` to print the modal tables; ``--modelica``
prints the Modelica modifier text of each preset.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import legendre as npleg
from scipy.linalg import eigh

E_AL = 70.0e9  # Pa
NU_AL = 0.33
RHO_AL = 2700.0  # kg/m^3
ZETA = 0.005  # modal damping ratio of every plate mode (see module docstring)
F_MAX_KEEP = 3000.0  # Hz: keep modes up to here (band 50-1000 Hz, Section 2.2.1)


@dataclass
class PlateSpec:
    """Geometry, boundary conditions and points of one plate (x along the span, y across)."""

    name: str
    length: float  # m, free span a along x
    width: float  # m, b along y (y in [-b/2, b/2])
    thickness: float  # m
    ends: str  # "elastic_root" (cantilever, clamp springs at x = 0) or "clamped_both"
    k_w: float  # N/m per m of root edge, clamp translational stiffness (elastic_root)
    k_theta: float  # N m/rad per m of root edge, clamp rotational stiffness (elastic_root)
    point_a: tuple[float, float]  # disturbance (shaker/load cell) position A
    point_b: tuple[float, float]  # actuator B = accelerometer C position
    masses: list[tuple[float, tuple[float, float]]] = field(default_factory=list)
    measured: tuple[float, ...] = ()  # measured peaks [Hz] (Tables 2.4, 4.5-4.7)
    nx: int = 15  # polynomial terms along x
    ny: int = 12  # polynomial terms along y


def _basis_x(spec: PlateSpec, x: np.ndarray) -> list[np.ndarray]:
    """Values and x-derivatives (orders 0..2) of the span functions at points x."""
    a = spec.length
    xi = x / a
    # elastic root: no geometric constraint (the clamp springs act at x = 0);
    # clamped ends: w = dw/dx = 0 at x = 0 and x = a through the factor xi^2 (1 - xi)^2
    fac = [1.0] if spec.ends == "elastic_root" else [0.0, 0.0, 1.0, -2.0, 1.0]
    out = []
    for i in range(spec.nx):
        coef = np.zeros(i + 1)
        coef[i] = 1.0
        # Legendre on [-1, 1] in s = 2 xi - 1, as a power series in xi
        p_s = npleg.leg2poly(coef)
        p_xi = np.polynomial.Polynomial(p_s)(np.polynomial.Polynomial([-1.0, 2.0]))
        p = p_xi * np.polynomial.Polynomial(fac)
        out.append(np.stack([p(xi), p.deriv(1)(xi) / a, p.deriv(2)(xi) / a**2]))
    return out


def _basis_y(spec: PlateSpec, y: np.ndarray) -> list[np.ndarray]:
    """Values and y-derivatives (orders 0..2) of the width functions (free edges)."""
    half = spec.width / 2.0
    eta = y / half
    out = []
    for j in range(spec.ny):
        coef = np.zeros(j + 1)
        coef[j] = 1.0
        p = np.polynomial.Legendre(coef)
        out.append(np.stack([p(eta), p.deriv(1)(eta) / half, p.deriv(2)(eta) / half**2]))
    return out


def _gram(vals: list[np.ndarray], w: np.ndarray, p: int, q: int) -> np.ndarray:
    n = len(vals)
    g = np.empty((n, n))
    for i in range(n):
        for k in range(n):
            g[i, k] = np.sum(w * vals[i][p] * vals[k][q])
    return g


def assemble(spec: PlateSpec) -> tuple[np.ndarray, np.ndarray]:
    """Ritz stiffness and mass matrices of the plate (+ point masses, + clamp springs)."""
    d = E_AL * spec.thickness**3 / (12.0 * (1.0 - NU_AL**2))
    gx, wx = npleg.leggauss(40)
    xq = (gx + 1.0) * spec.length / 2.0
    wxq = wx * spec.length / 2.0
    yq = gx * spec.width / 2.0
    wyq = wx * spec.width / 2.0
    bx = _basis_x(spec, xq)
    by = _basis_y(spec, yq)
    ex = {(p, q): _gram(bx, wxq, p, q) for p, q in [(0, 0), (1, 1), (2, 2), (2, 0), (0, 2)]}
    ey = {(p, q): _gram(by, wyq, p, q) for p, q in [(0, 0), (1, 1), (2, 2), (2, 0), (0, 2)]}
    k = d * (
        np.kron(ex[2, 2], ey[0, 0])
        + np.kron(ex[0, 0], ey[2, 2])
        + NU_AL * (np.kron(ex[2, 0], ey[0, 2]) + np.kron(ex[0, 2], ey[2, 0]))
        + 2.0 * (1.0 - NU_AL) * np.kron(ex[1, 1], ey[1, 1])
    )
    if spec.ends == "elastic_root":
        # clamp of the cantilever root: distributed translational (k_w) and rotational
        # (k_theta) springs along the whole edge x = 0
        bx0 = _basis_x(spec, np.array([0.0]))
        d0 = np.array([b[0, 0] for b in bx0])
        d1 = np.array([b[1, 0] for b in bx0])
        k += spec.k_w * np.kron(np.outer(d0, d0), ey[0, 0])
        k += spec.k_theta * np.kron(np.outer(d1, d1), ey[0, 0])
    m = RHO_AL * spec.thickness * np.kron(ex[0, 0], ey[0, 0])
    for mass, pos in spec.masses:
        s = shape_row(spec, pos)
        m += mass * np.outer(s, s)
    return k, m


def shape_row(spec: PlateSpec, pos: tuple[float, float]) -> np.ndarray:
    """Row vector mapping Ritz coefficients to the deflection at pos = (x, y)."""
    bx = np.array([b[0, 0] for b in _basis_x(spec, np.array([pos[0]]))])
    by = np.array([b[0, 0] for b in _basis_y(spec, np.array([pos[1]]))])
    return np.kron(bx, by)


@dataclass
class ModalModel:
    """Mass-normalised modal data of a plate at A and B."""

    spec: PlateSpec
    freq: np.ndarray  # Hz
    phi_a: np.ndarray  # 1/sqrt(kg)
    phi_b: np.ndarray  # 1/sqrt(kg)
    all_freq: np.ndarray  # Hz, every Ritz eigenvalue (for convergence checks)


def modal_model(spec: PlateSpec, f_max: float = F_MAX_KEEP) -> ModalModel:
    """Solve the Ritz eigenproblem and keep the modes up to f_max."""
    k, m = assemble(spec)
    lam, vec = eigh(k, m)  # vec^T m vec = I: mass-normalised
    freq = np.sqrt(np.maximum(lam, 0.0)) / (2.0 * np.pi)
    keep = freq <= f_max
    ra = shape_row(spec, spec.point_a)
    rb = shape_row(spec, spec.point_b)
    phi_a = ra @ vec[:, keep]
    phi_b = rb @ vec[:, keep]
    # sign convention: phi_B > 0 for every mode (a mode's sign is arbitrary)
    sgn = np.where(phi_b < 0.0, -1.0, 1.0)
    return ModalModel(spec, freq[keep], phi_a * sgn, phi_b * sgn, freq)


def relative_amplitude(
    spec: PlateSpec, pos: tuple[float, float], n_modes: int = 2, grid: tuple[int, int] = (61, 41)
) -> np.ndarray:
    """|phi_i(pos)| / max over the plate of |phi_i| for the first n_modes modes (0 = nodal)."""
    k, m = assemble(spec)
    vec = eigh(k, m)[1][:, :n_modes]
    xs = np.linspace(0.0, spec.length, grid[0])
    ys = np.linspace(-spec.width / 2.0, spec.width / 2.0, grid[1])
    bx = np.array([b[0] for b in _basis_x(spec, xs)])  # (nx, len(xs))
    by = np.array([b[0] for b in _basis_y(spec, ys)])  # (ny, len(ys))
    # w(x_p, y_q) = sum_ij c_ij X_i(x_p) Y_j(y_q), c ordered as shape_row's kron(X, Y)
    peak = [np.max(np.abs(bx.T @ vec[:, i].reshape(spec.nx, spec.ny) @ by)) for i in range(n_modes)]
    return np.abs(shape_row(spec, pos) @ vec) / np.array(peak)


# --- the four plates -----------------------------------------------------------------------
# Calibrated constants (rounded results of ``--calibrate``, see the module docstring).
K_W_ROOT = 2.77e7  # N/m per m: clamp translational stiffness (fit to Structure#1 114-116/257 Hz)
K_THETA_ROOT = 3.65e5  # N m/rad per m: clamp rotational stiffness (same fit)
ADDED_MASS = 0.685  # kg (Structure#2); Structure#3 carries two of them stacked
MASS_POS = (0.099, 0.043)  # m (x from the root, y from the centreline): fit to Structure#2
SPAN_4 = 0.490  # m: free span of Structure#4 between rigid clamps (fit to 224 Hz)
CANT_A = (0.150, -0.060)  # m, Structure#1-#3 shaker / load cell (disturbance)
CANT_B = (0.220, -0.070)  # m, Structure#1-#3 actuator = accelerometer (damping point)
PLATE4_A = (0.120, -0.030)  # m, Structure#4 disturbance
PLATE4_B = (0.330, 0.030)  # m, Structure#4 actuator = accelerometer


def _cantilever(name: str, masses: list, measured: tuple[float, ...], **kw: float) -> PlateSpec:
    args = {"k_w": K_W_ROOT, "k_theta": K_THETA_ROOT} | kw
    return PlateSpec(
        name=name,
        length=0.248,
        width=0.190,
        thickness=0.010,
        ends="elastic_root",
        point_a=CANT_A,
        point_b=CANT_B,
        masses=masses,
        measured=measured,
        **args,
    )


def _plate4(span: float = SPAN_4) -> PlateSpec:
    return PlateSpec(
        name="Plate4",
        length=span,
        width=0.100,
        thickness=0.010,
        ends="clamped_both",
        k_w=0.0,
        k_theta=0.0,
        point_a=PLATE4_A,
        point_b=PLATE4_B,
        measured=(224.0,),
        nx=14,
        ny=6,
    )


def plate_specs() -> list[PlateSpec]:
    """Structure#1-#4 as used for the Modelica presets Plate1..Plate4."""
    return [
        _cantilever("Plate1", [], (114.0, 257.0)),
        _cantilever("Plate2", [(ADDED_MASS, MASS_POS)], (105.0, 228.0)),
        _cantilever("Plate3", [(2.0 * ADDED_MASS, MASS_POS)], (97.0, 216.0)),
        _plate4(),
    ]


def calibrate() -> None:
    """Redo the three fits behind K_W_ROOT/K_THETA_ROOT, MASS_POS and SPAN_4 and print them."""
    from scipy.optimize import brentq, least_squares

    def f_cant(p: np.ndarray) -> np.ndarray:
        spec = _cantilever("fit", [], (), k_theta=10 ** p[0], k_w=10 ** p[1])
        return modal_model(spec).freq[:2]

    r = least_squares(lambda p: np.log(f_cant(p) / [115.0, 257.0]), x0=[6.0, 8.0])
    print(
        f"clamp: k_theta = {10 ** r.x[0]:.4g} N m/rad/m, k_w = {10 ** r.x[1]:.4g} N/m/m "
        f"-> {f_cant(r.x)} Hz (targets 115, 257)"
    )

    def f_mass(p: np.ndarray) -> np.ndarray:
        spec = _cantilever("fit", [(ADDED_MASS, (p[0], p[1]))], ())
        return modal_model(spec).freq[:2]

    r = least_squares(
        lambda p: np.log(f_mass(p) / [105.0, 227.0]),
        x0=[0.15, 0.05],
        bounds=([0.0, 0.0], [0.248, 0.095]),
    )
    print(f"added mass position: {r.x} m -> {f_mass(r.x)} Hz (targets 105, 227)")
    span = brentq(lambda a: modal_model(_plate4(a)).freq[0] - 224.0, 0.4, 0.548)
    print(f"Structure#4 free span: {span:.4f} m (target first mode 224 Hz)")


def frf_peaks(mm: ModalModel, f_hi: float = 1000.0) -> list[tuple[float, float]]:
    """Peaks (Hz, dB re 1 m/s^2/N) of the accelerance A -> C below f_hi (cf. Figs. 2.12-2.15)."""
    f = np.linspace(10.0, f_hi, 100001)
    w = 2.0 * np.pi * f
    wn = 2.0 * np.pi * mm.freq
    res = (mm.phi_a * mm.phi_b)[None, :]
    h = np.sum(
        -(w[:, None] ** 2) * res / (wn**2 - w[:, None] ** 2 + 2j * ZETA * wn * w[:, None]), axis=1
    )
    mag = 20.0 * np.log10(np.abs(h))
    k = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] > mag[2:])) + 1
    return [(float(f[i]), float(mag[i])) for i in k]


def modelica_modifier(mm: ModalModel) -> str:
    """The modifier text of the Modelica preset class (n, f, zeta, phi_A, phi_B)."""

    def arr(v: np.ndarray, fmt: str) -> str:
        return "{" + ", ".join(format(x, fmt) for x in v) + "}"

    n = len(mm.freq)
    return (
        f"n={n},\n"
        f"    f={arr(mm.freq, '.6g')},\n"
        f"    zeta={arr(np.full(n, ZETA), 'g')},\n"
        f"    phi_A={arr(mm.phi_a, '.6g')},\n"
        f"    phi_B={arr(mm.phi_b, '.6g')}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modelica", action="store_true", help="print the Modelica modifiers")
    ap.add_argument("--calibrate", action="store_true", help="redo the calibration fits")
    args = ap.parse_args()
    if args.calibrate:
        calibrate()
    for spec in plate_specs():
        mm = modal_model(spec)
        plate_mass = RHO_AL * spec.length * spec.width * spec.thickness
        print(
            f"== {spec.name}: {spec.ends}, {spec.length * 1e3:.0f} x {spec.width * 1e3:.0f} x "
            f"{spec.thickness * 1e3:.0f} mm, mass of the free part {plate_mass:.3f} kg, "
            f"k_w {spec.k_w:.3g} N/m/m, k_theta {spec.k_theta:.3g} N m/rad/m, added {spec.masses}"
        )
        print(
            f"   A = {spec.point_a} m, B = C = {spec.point_b} m, measured peaks "
            f"{spec.measured} Hz, zeta = {ZETA}"
        )
        rel = ", ".join(f"{r:.0%}" for r in relative_amplitude(spec, spec.point_b))
        print(f"   |phi_B| of modes 1-2 relative to their maximum over the plate: {rel}")
        print("   mode   f [Hz]     phi_A [1/sqrt(kg)]  phi_B [1/sqrt(kg)]")
        for i, (f, pa, pb) in enumerate(zip(mm.freq, mm.phi_a, mm.phi_b, strict=True)):
            print(f"   {i + 1:4d} {f:9.2f}   {pa:+12.5f}        {pb:+12.5f}")
        peaks = ", ".join(f"{fp:.1f} Hz ({db:.1f} dB)" for fp, db in frf_peaks(mm))
        print(f"   accelerance A -> C peaks below 1 kHz: {peaks}")
        if args.modelica:
            print("   Modelica: extends ModalStructure(" + modelica_modifier(mm) + ");")


if __name__ == "__main__":
    main()
