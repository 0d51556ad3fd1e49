"""The controller report: everything controller.json says about a design, as tables.

Sections: overview; design inputs (actuator nominal, VCO, band, weights and settings);
design checks ((A4), (2.17)-(2.20) for the band and controllability of (A_va, B_va2),
evaluated from the design inputs in well-scaled coordinates); the continuous design (when
recorded); the discrete state-space at full precision; gains; closed-loop poles (recorded
ones, and the design model closed with the discrete controller under the sampled-data
contract, recomputed); and the peak tables / summaries of result folders.

An smc or adaptive-lqr law (stored as its C kernel's parameters, export/stored.py) has no
state-space: its report shows the kernel's parameter vector instead, its surface and law
among the gains, and only the poles its design recorded (a nonlinear law has no linear
closed loop to recompute).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import scipy.linalg

from vco_cosim.analysis.frf import close_loop_sampled
from vco_cosim.control.base import controller_from_dict
from vco_cosim.errors import ConfigError, VcoCosimError, plain
from vco_cosim.export.stored import KERNEL_KINDS, stored_kernel
from vco_cosim.report.artefacts import artefact_frame
from vco_cosim.report.tables import Report, Section, Table
from vco_cosim.tomlfile import file_problem
from vco_cosim.vco import ActuatorParams, VCOParams, check_vco, design_plant

__all__ = [
    "build_controller_report",
    "controllability",
    "read_controller_document",
    "sampled_design_loop_poles",
]

DEFAULT_BAND = (50.0, 1000.0)
_UNITS = {"m0": "kg", "k0": "N/m", "c0": "N s/m", "mv": "kg", "kv": "N/m", "cv": "N s/m"}
#: design keys shown as gains: K, L (LQR/KF), S and the SMC law's k, k'', alpha, delta
_GAIN = re.compile(r"^(K|L|S|F|G|k)(_\w+|\d+|'+)?$|gain|law|^(alpha|delta|eta|rho)$")
_STRUCTURED = {"actuator", "vco", "band_hz", "method"}


# --- reading ---------------------------------------------------------------------------------


def read_controller_document(path: str | Path) -> dict[str, Any]:
    """controller.json content, checked; ConfigError naming the file and the key."""
    path = Path(path)
    problem = file_problem(path, "controller file")
    if problem:
        raise ConfigError(f"{path}: {problem}")
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: a controller description must be a JSON object")
    if is_kernel_law(doc):
        stored_kernel(doc, path)  # ConfigError naming the key
        if not isinstance(doc.get("design", {}), dict):
            raise ConfigError(f"{path}: key 'design' must be a JSON object")
        return doc
    for key in ("kind", "sample_time", "A", "B", "C", "D"):
        if key not in doc:
            raise ConfigError(f"{path}: missing key '{key}'")
    if not isinstance(doc.get("design", {}), dict):
        raise ConfigError(f"{path}: key 'design' must be a JSON object")
    try:
        controller_from_dict(doc)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return doc


# --- numerics --------------------------------------------------------------------------------


def design_models(design: dict[str, Any]) -> tuple[ActuatorParams, VCOParams, tuple, list[str]]:
    """Actuator, VCO and band recorded in ``design`` (defaults, with a note, if absent)."""
    notes = []
    act, vco = design.get("actuator"), design.get("vco")
    if not isinstance(act, dict):
        notes.append("actuator not recorded in design: Table 2.1 defaults used for the checks")
        act = {}
    if not isinstance(vco, dict):
        notes.append("VCO not recorded in design: Table 2.2 defaults used for the checks")
        vco = {}
    band = design.get("band_hz")
    if not (isinstance(band, list | tuple) and len(band) == 2):
        notes.append(f"band not recorded in design: {DEFAULT_BAND} Hz assumed")
        band = DEFAULT_BAND
    try:
        a = ActuatorParams(**{k: float(v) for k, v in act.items() if k in ("m0", "k0", "c0")})
        v = VCOParams(**{k: float(x) for k, x in vco.items() if k in ("mv", "kv", "cv")})
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"design actuator/vco: {exc}") from None
    return a, v, (float(band[0]), float(band[1])), notes


def _scaled_pair(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Diagonally balanced, time-scaled (A, B): T^-1 A T / w, T^-1 B / (w |T^-1 B|)."""
    a_bal, (scale, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    b_bal = b / scale[:, None]
    mags = np.abs(np.linalg.eigvals(a_bal))
    mags = mags[mags > 0]
    w = float(np.sqrt(mags.max() * mags.min())) if mags.size else 1.0
    return a_bal / w, b_bal / (w * np.linalg.norm(b_bal)), w


def controllability(a: Any, b: Any) -> tuple[pd.DataFrame, dict[str, float]]:
    """Controllability of (A, B) in balanced, time-scaled coordinates.

    Returns the modal (PBH) measure per eigenvalue, |w_i^H B| / (|w_i| |B|) with w_i the
    left eigenvector, and the rank and condition of the scaled controllability matrix.
    """
    a, b = np.asarray(a, float), np.asarray(b, float).reshape(len(a), -1)
    a_s, b_s, w = _scaled_pair(a, b)
    lam, left = scipy.linalg.eig(a_s, left=True, right=False)
    modal = [
        np.linalg.norm(left[:, i].conj() @ b_s) / (np.linalg.norm(left[:, i]) * np.linalg.norm(b_s))
        for i in range(lam.size)
    ]
    krylov = np.hstack([np.linalg.matrix_power(a_s, i) @ b_s for i in range(a.shape[0])])
    sv = np.linalg.svd(krylov, compute_uv=False)
    tol = max(krylov.shape) * np.finfo(float).eps * sv[0]
    frame = pd.DataFrame(
        {
            "eigenvalue_re": (lam * w).real,
            "eigenvalue_im": (lam * w).imag,
            "f_hz": np.abs(lam * w) / (2 * math.pi),
            "pbh_modal_measure": modal,
        }
    )
    figures = {
        "rank": int(np.sum(sv > tol)),
        "n": int(a.shape[0]),
        "condition_scaled": float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf,
        "time_scale_rad_s": w,
        "min_pbh_modal_measure": float(min(modal)) if modal else float("nan"),
    }
    return frame, figures


def sampled_design_loop_poles(
    controller: Any, actuator: ActuatorParams, vco: VCOParams
) -> np.ndarray:
    """Poles of the design plant (2.8) (exact ZOH at Ts) closed with the discrete controller
    under the project's sampled-data contract (y_k reflects inputs held over the previous
    step, see :func:`vco_cosim.analysis.frf.close_loop_sampled`)."""
    p = design_plant(actuator, vco)
    plant = (p.A, np.hstack([p.B2, p.B1]), p.Cy, np.array([[p.Du, p.Dw]]))
    a_cl, *_ = close_loop_sampled(plant, controller, controller.sample_time)
    return np.linalg.eigvals(a_cl)


def pole_frame(poles: Any, domain: str, ts: float) -> pd.DataFrame:
    """Poles with |.|, frequency and damping; ``domain`` "s" or "z" (s = ln z / Ts)."""
    z = np.sort_complex(np.asarray(poles, dtype=complex).ravel())
    with np.errstate(divide="ignore", invalid="ignore"):
        s = z if domain == "s" else np.log(z) / ts
        zeta = -s.real / np.abs(s)
    s = np.where(np.isfinite(s), s, np.nan)
    zeta = np.where(np.isfinite(zeta), zeta, np.nan)
    return pd.DataFrame(
        {
            "re": z.real,
            "im": z.imag,
            "abs": np.abs(z),
            "f_hz": np.abs(s) / (2 * math.pi),
            "zeta": zeta,
        }
    )


# --- sections --------------------------------------------------------------------------------


def _kv(rows: Sequence[tuple], columns: Sequence[str]) -> pd.DataFrame:
    return pd.DataFrame(list(rows), columns=list(columns))


def _is_numeric_list(v: Any) -> bool:
    return (
        isinstance(v, list)
        and bool(v)
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
    )


def _poles_key(key: str, v: Any) -> bool:
    return key.endswith("_poles") and isinstance(v, list)


def _setting_rows(design: dict[str, Any]) -> list[tuple[str, Any]]:
    """Weights and scalar settings: what is neither structured, a gain, poles nor a model."""
    rows = []
    for key, v in design.items():
        if key in _STRUCTURED or _poles_key(key, v) or _GAIN.search(key) or isinstance(v, dict):
            continue
        if _is_numeric_list(v):
            rows += [(f"{key}[{i}]", x) for i, x in enumerate(v)]
        elif isinstance(v, int | float | str | bool) or v is None:
            rows.append((key, v))
        else:
            rows.append((key, json.dumps(v)))
    return rows


def overview_section(doc: dict[str, Any], source: str) -> Section:
    ts = float(doc["sample_time"])
    design = doc.get("design", {})
    rows = [
        ("file", source),
        ("kind", str(doc["kind"])),
        ("sample_time_s", ts),
        ("sample_rate_hz", 1.0 / ts),
        _order_row(doc),
        ("method", design.get("method", "(not recorded)")),
    ]
    return Section(
        "overview", "Overview", [Table("overview", "Controller", _kv(rows, ["item", "value"]))]
    )


def _order_row(doc: dict[str, Any]) -> tuple[str, Any]:
    if is_kernel_law(doc):
        return ("law", f"nonlinear, {len(doc['kernel']['params'])} C-kernel parameter words")
    return ("order", len(doc["A"]))


def is_kernel_law(doc: dict[str, Any]) -> bool:
    """An smc / adaptive-lqr law stored as its kernel's parameter vector (a file of such a
    kind that carries A, B, C, D is read as a state-space block)."""
    return doc.get("kind") in KERNEL_KINDS and "A" not in doc


def inputs_section(design: dict[str, Any], models: tuple) -> Section:
    act, vco, band, notes = models
    rows = [("actuator", k, v, _UNITS[k]) for k, v in act.to_dict().items()]
    rows += [("vco", k, v, _UNITS[k]) for k, v in vco.to_dict().items()]
    rows += [("band", "lower", band[0], "Hz"), ("band", "upper", band[1], "Hz")]
    tables = [
        Table(
            "models",
            "Actuator nominal, VCO and band",
            _kv(rows, ["group", "parameter", "value", "unit"]),
        )
    ]
    settings = _setting_rows(design)
    tables.append(
        Table(
            "settings",
            "Weights and settings",
            _kv(settings, ["parameter", "value"]),
            "" if settings else "no weights or settings recorded",
        )
    )
    return Section("design_inputs", "Design inputs", tables, list(notes))


def checks_section(models: tuple) -> Section:
    act, vco, band, _ = models
    check = check_vco(act, vco, band)
    rows = [(c.name, c.lhs, c.rhs, c.passed, c.reason) for c in check.conditions]
    p = design_plant(act, vco)
    modal, fig = controllability(p.A, p.B2)
    verdict = fig["rank"] == fig["n"]
    rows.append(
        (
            "controllability (A_va, B_va2)",
            float(fig["rank"]),
            float(fig["n"]),
            verdict,
            f"rank {fig['rank']} of {fig['n']} in balanced, time-scaled coordinates; "
            f"condition {fig['condition_scaled']:.3g}, smallest modal PBH measure "
            f"{fig['min_pbh_modal_measure']:.3g}",
        )
    )
    cond = Table(
        "conditions",
        f"VCO conditions for the band {band[0]:g}-{band[1]:g} Hz",
        _kv(rows, ["condition", "lhs", "rhs", "passed", "reason"]),
        "each condition reads lhs > rhs",
    )
    ctrb_rows = [(k, v) for k, v in fig.items()]
    tables = [
        cond,
        Table(
            "controllability",
            "Controllability of (A_va, B_va2), scaled",
            _kv(ctrb_rows, ["figure", "value"]),
            "A balanced by a diagonal similarity, time scaled by the geometric mean "
            "of |eig(A)|; B normalised",
        ),
        Table(
            "modal_pbh",
            "Modal controllability (PBH) per eigenvalue",
            modal,
            "|w_i^H B| / (|w_i| |B|), w_i the left eigenvector; 0 = uncontrollable",
        ),
    ]
    verdict_note = "all design checks pass" if check.passed and verdict else "a check FAILS"
    return Section("design_checks", "Design checks", tables, [verdict_note])


def _model_dict(v: Any) -> bool:
    return isinstance(v, dict) and all(k in v for k in ("A", "B", "C", "D"))


def continuous_section(design: dict[str, Any]) -> Section:
    models = {k: v for k, v in design.items() if _model_dict(v)}
    section = Section("continuous_design", "Continuous design")
    if not models:
        section.notes.append(
            "The continuous-time design (compensator realisation) is not recorded in "
            "controller.json; the recorded continuous poles are in the poles section."
        )
    for key, m in models.items():
        section.tables += matrix_tables(m, prefix=f"{key}_", what=f"{key}: ")
    return section


def matrix_frame(m: Any, name: str) -> pd.DataFrame:
    arr = np.atleast_2d(np.asarray(m, dtype=float))
    if arr.size == 0:
        arr = arr.reshape(len(m) if isinstance(m, list) else 0, 0)
    frame = pd.DataFrame(arr, columns=[f"{name}[:, {j}]" for j in range(arr.shape[1])])
    frame.insert(0, "row", list(range(arr.shape[0])))
    return frame


def matrix_tables(m: dict[str, Any], prefix: str = "", what: str = "") -> list[Table]:
    return [Table(f"{prefix}{k}", f"{what}{k}", matrix_frame(m[k], k)) for k in "ABCD"]


def state_space_section(doc: dict[str, Any]) -> Section:
    ts = float(doc["sample_time"])
    tables = [
        Table(
            "sample_time",
            "Sample time",
            _kv([("Ts_s", ts), ("fs_hz", 1.0 / ts)], ["item", "value"]),
        )
    ]
    tables += matrix_tables(doc)
    note = (
        "u_k = C xi_k + D y_k, xi_{k+1} = A xi_k + B y_k (y: measured acceleration "
        "[m/s^2], u: coil force [N]); every entry at full double precision"
    )
    return Section("state_space", "Discrete state-space", tables, [note])


def kernel_section(doc: dict[str, Any]) -> Section:
    """The kernel's parameter vector, word by word (the layout of control/c/vco_ctl.h)."""
    words = doc["kernel"]["params"]
    frame = _kv([(i, float(v)) for i, v in enumerate(words)], ["word", "value"])
    note = (
        "words 0-2: format version, kind, sample time; then the law's matrices row by row "
        "as control/c/vco_ctl.h lays them out; every entry at full double precision"
    )
    return Section("kernel", "C-kernel parameters", [Table("kernel", "Parameters", frame)], [note])


def gains_section(design: dict[str, Any]) -> Section:
    tables = []
    for key, v in design.items():
        if not _GAIN.search(key) or _poles_key(key, v):
            continue
        if _is_numeric_list(v):
            frame = _kv([(f"{key}[{i}]", x) for i, x in enumerate(v)], ["entry", "value"])
        elif isinstance(v, list):
            frame = matrix_frame(v, key)
        elif isinstance(v, int | float) and not isinstance(v, bool):
            frame = _kv([(key, v)], ["entry", "value"])
        elif isinstance(v, dict):
            frame = _kv(
                [(k, x if isinstance(x, int | float) else json.dumps(x)) for k, x in v.items()],
                ["entry", "value"],
            )
        else:
            continue
        tables.append(Table(re.sub(r"\W", "_", key), key, frame))
    notes = [] if tables else ["no gain recorded in design"]
    return Section("gains", "Gains", tables, notes)


def poles_section(doc: dict[str, Any], models: tuple) -> Section:
    ts = float(doc["sample_time"])
    design = doc.get("design", {})
    tables = []
    for key, v in design.items():
        if not _poles_key(key, v):
            continue
        try:
            z = np.array([complex(p[0], p[1]) if isinstance(p, list) else complex(p) for p in v])
        except (TypeError, ValueError, IndexError):
            continue
        domain = "z" if "discrete" in key else "s"
        tables.append(Table(key, f"{key} (recorded, {domain}-plane)", pole_frame(z, domain, ts)))
    if is_kernel_law(doc):
        note = "a nonlinear law: no linear closed loop to recompute; see `vco-cosim run`"
        return Section("poles", "Closed-loop poles", tables, [note])
    controller = controller_from_dict(doc)
    poles = sampled_design_loop_poles(controller, models[0], models[1])
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    stable = radius < 1.0
    tables.append(
        Table(
            "sampled_design_loop",
            "Design plant (2.8) + discrete controller, sampled-data contract (recomputed, z-plane)",
            pole_frame(poles, "z", ts),
            f"exact ZOH of (2.8) at Ts; y_k reflects inputs held over the previous step; "
            f"spectral radius {plain(radius)}: {'stable' if stable else 'UNSTABLE'}",
        )
    )
    note = (
        "The VCO is virtual: its mode (above fs/2) and its feedthrough -1/mv are never "
        "closed through a sampler in the real loop, so the sampled design loop may be "
        "unstable while the structure loop is stable; see `vco-cosim robustness`."
    )
    return Section("poles", "Closed-loop poles", tables, [note])


def _summary_frame(path: Path) -> pd.DataFrame:
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    rows = [
        (k, v)
        for k, v in doc.items()
        if isinstance(v, int | float | str | bool) and k not in ("config",)
    ]
    if isinstance(doc.get("L"), list) and doc["L"]:
        rows.append(("sum_L", float(np.sum(doc["L"]))))
    return _kv(rows, ["figure", "value"])


def results_section(folders: Sequence[str | Path]) -> Section:
    section = Section("results", "Results")
    for i, folder in enumerate(folders):
        folder = Path(folder)
        if not folder.is_dir():
            raise ConfigError(f"{folder}: no such results folder (--results)")
        found = False
        for csv in sorted(folder.glob("peaks*.csv")):
            section.tables.append(
                Table(f"r{i}_{csv.stem}", f"{folder.name}: {csv.name}", pd.read_csv(csv))
            )
            found = True
        if (folder / "summary.json").is_file():
            section.tables.append(
                Table(
                    f"r{i}_summary",
                    f"{folder.name}: summary.json",
                    _summary_frame(folder / "summary.json"),
                )
            )
            found = True
        artefacts = artefact_frame(folder)
        if len(artefacts):
            section.tables.append(
                Table(f"r{i}_exported", f"{folder.name}: exported artefacts", artefacts)
            )
            found = True
        if not found:
            raise ConfigError(
                f"{folder}: holds no peaks.csv, summary.json or exported artefact (--results)"
            )
    return section


def _law_entries(doc: dict[str, Any]) -> dict[str, Any]:
    """A kernel law's own top-level entries (smc: the surface S and the law's gains)."""
    skip = {"kind", "sample_time", "kernel", "design", "A", "B", "C", "D"}
    return {k: v for k, v in doc.items() if k not in skip} if is_kernel_law(doc) else {}


def build_controller_report(path: str | Path, results: Sequence[str | Path] = ()) -> Report:
    """Read controller.json at ``path`` and build every section of its report."""
    doc = read_controller_document(path)
    design = doc.get("design", {}) or {}
    try:
        models = design_models(design)
    except VcoCosimError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    report = Report(f"Controller report: {Path(path).name} ({doc['kind']})")
    report.sections = [
        overview_section(doc, str(path)),
        inputs_section(design, models),
        checks_section(models),
        continuous_section(design),
        kernel_section(doc) if is_kernel_law(doc) else state_space_section(doc),
        gains_section(_law_entries(doc) | design),
        poles_section(doc, models),
    ]
    if results:
        report.sections.append(results_section(results))
    return report
