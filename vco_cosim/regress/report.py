"""The regression report: a text table for the terminal, Markdown and HTML files with a PNG
plot (reference, tube, result, violation) of each failing signal.

``write_report(outcome, folder)`` builds ``report.md``, ``report.html`` and ``plots/`` in a
temporary sibling folder and renames it into place (:func:`vco_cosim.outputs.output_folder`:
an existing folder must be a previous regression report, or ``overwrite``), so a report is
never half written and never replaces what the tool did not write.
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import TYPE_CHECKING

from vco_cosim.outputs import output_folder
from vco_cosim.regress.runner import CaseOutcome, SuiteOutcome
from vco_cosim.regress.tube import SignalCheck

if TYPE_CHECKING:
    from matplotlib.figure import Figure

HEADER = ("case", "signal", "max violation", "x tol", "at t [s]", "result")


def rows(outcome: SuiteOutcome) -> list[tuple[str, ...]]:
    """One row per checked signal, one per case without checks (errors, notices)."""
    out = []
    for case in outcome.cases:
        if not case.checks:
            note = case.messages[0] if case.messages else ""
            out.append((case.name, "-", "-", "-", "-", f"{case.status} {note}".strip()))
        for c in case.checks:
            t = c.worst_time
            out.append(
                (
                    case.name,
                    c.signal,
                    _num(c.max_violation),
                    _num(c.relative_violation),
                    "-" if t is None else f"{t:.5g}",
                    "pass" if c.passed else "FAIL",
                )
            )
    return out


def _num(x: float) -> str:
    if x == 0.0:
        return "0"
    return "inf" if math.isinf(x) else f"{x:.3g}"


def text_table(outcome: SuiteOutcome) -> str:
    table = [HEADER, *rows(outcome)]
    widths = [max(len(r[i]) for r in table) for i in range(len(HEADER) - 1)]
    lines = []
    for r in table:
        cells = [r[i].ljust(widths[i]) for i in range(len(widths))]
        lines.append("  ".join([*cells, r[-1]]))
    lines.insert(1, "  ".join("-" * w for w in widths) + "  ------")
    return "\n".join(lines)


def summary_line(outcome: SuiteOutcome) -> str:
    n = len(outcome.cases)
    failed = len(outcome.failed)
    new = sum(c.status == "new" for c in outcome.cases)
    extra = f", {new} without reference" if new else ""
    verdict = "FAILED" if failed else "passed"
    return (
        f"{outcome.suite.name}: {n - failed}/{n} cases passed{extra} -> {verdict} "
        f"({outcome.wall_time_s:.1f} s)"
    )


# --- files -------------------------------------------------------------------------------


#: The command whose marker a report folder carries.
COMMAND = "regress"


def write_report(outcome: SuiteOutcome, folder: Path, overwrite: bool = False) -> Path:
    """Write report.md, report.html and plots/*.png into ``folder`` safely and atomically."""
    with output_folder(folder, COMMAND, inputs=suite_inputs(outcome), overwrite=overwrite) as tmp:
        write_report_into(outcome, tmp)
    return Path(folder).resolve()


def write_report_into(outcome: SuiteOutcome, tmp: Path) -> None:
    """The report's files in ``tmp`` (the temporary of an :func:`output_folder`)."""
    plots = _plots(outcome, tmp / "plots")
    (tmp / "report.md").write_text(markdown(outcome, plots))
    (tmp / "report.html").write_text(html_page(outcome, plots))


def suite_inputs(outcome: SuiteOutcome) -> list[Path]:
    """What a report folder must not hold: the suite file and the references."""
    return [Path(outcome.suite), *(Path(c.reference) for c in outcome.cases if c.reference)]


def _plot_name(case: str, signal: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in case) + f"__{signal}.png"


def _plots(outcome: SuiteOutcome, folder: Path) -> dict[tuple[str, str], str]:
    """A PNG per failing signal; (case, signal) -> path relative to the report."""
    failing = [(case, c) for case in outcome.cases for c in case.checks if not c.passed]
    if not failing:
        return {}
    from vco_cosim.report.plots import save_png

    folder.mkdir()
    out = {}
    for case, check in failing:
        name = _plot_name(case.name, check.signal)
        save_png(_figure(case.name, check), folder / name, dpi=90)
        out[(case.name, check.signal)] = f"plots/{name}"
    return out


def _figure(case: str, c: SignalCheck) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.8), layout="constrained")
    ax, bx = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    ax.fill_between(
        c.time, c.lower, c.upper, color="tab:blue", alpha=0.25, lw=0, label="tolerance tube"
    )
    ax.plot(c.time, c.reference, color="tab:blue", lw=0.8, label="reference")
    ax.plot(c.time, c.actual, color="tab:red", lw=0.8, label="actual")
    bad = c.violation > 0
    ax.plot(c.time[bad], c.actual[bad], "x", color="tab:red", ms=3, label="outside the tube")
    ax.set_ylabel(c.signal)
    ax.set_title(
        f"{case}: {c.signal} - {c.n_violations}/{c.time.size} points outside, max "
        f"violation {_num(c.max_violation)} ({_num(c.relative_violation)} x tol)",
        fontsize=9,
    )
    ax.legend(loc="upper right", fontsize=7)
    ax.grid(True, alpha=0.3)
    finite = c.violation.copy()
    finite[~(finite < math.inf)] = math.nan
    bx.plot(c.time, finite, color="tab:red", lw=0.8)
    bx.set_ylabel("violation")
    bx.set_xlabel("time [s]")
    bx.grid(True, alpha=0.3)
    return fig


def _case_details(case: CaseOutcome) -> list[str]:
    lines = [f"case: {case.description}"] if case.description else []
    lines.append(f"reference: `{case.reference}`")
    lines += [f"note: {m}" for m in case.messages]
    if case.changes:
        lines.append("changed since the reference was made:")
        lines += [f"  - {c}" for c in case.changes]
    return lines


def markdown(outcome: SuiteOutcome, plots: dict[tuple[str, str], str]) -> str:
    out = [
        "# Regression report",
        "",
        summary_line(outcome),
        "",
        "| " + " | ".join(HEADER) + " |",
        "|" + "---|" * len(HEADER),
    ]
    out += ["| " + " | ".join(r) + " |" for r in rows(outcome)]
    for case in outcome.failed + [c for c in outcome.cases if c.status == "new"]:
        out += ["", f"## {case.name}: {case.status}", ""]
        out += [f"- {line}" if not line.startswith("  ") else line for line in _case_details(case)]
        for c in case.checks:
            if not c.passed:
                out += [
                    "",
                    f"### {c.signal}",
                    "",
                    f"{c.n_violations} of {c.time.size} points outside the tube; "
                    f"max violation {_num(c.max_violation)} at t = {c.worst_time:.5g} s "
                    f"(tube half-width {c.delta:.3g}).",
                    "",
                    f"![{case.name} {c.signal}]({plots[(case.name, c.signal)]})",
                ]
    return "\n".join(out) + "\n"


def html_page(outcome: SuiteOutcome, plots: dict[tuple[str, str], str]) -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in HEADER)
    body = "".join(
        "<tr class='{}'>{}</tr>".format(
            "bad" if "FAIL" in r[-1] or "ERROR" in r[-1] else "",
            "".join(f"<td>{e(x)}</td>" for x in r),
        )
        for r in rows(outcome)
    )
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>Regression report</title>",
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}"
        "tr.bad td{background:#fdd}img{max-width:100%}</style></head><body>",
        f"<h1>Regression report</h1><p>{e(summary_line(outcome))}</p>",
        f"<table><tr>{head}</tr>{body}</table>",
    ]
    for case in outcome.failed + [c for c in outcome.cases if c.status == "new"]:
        items = "".join(
            f"<li>{e(line.strip().replace('`', ''))}</li>" for line in _case_details(case)
        )
        parts.append(f"<h2>{e(case.name)}: {e(case.status)}</h2><ul>{items}</ul>")
        for c in case.checks:
            if not c.passed:
                parts.append(
                    f"<h3>{e(c.signal)}</h3><p>{c.n_violations} of {c.time.size} "
                    f"points outside the tube; max violation {_num(c.max_violation)}"
                    f" at t = {c.worst_time:.5g} s</p>"
                    f"<img src='{e(plots[(case.name, c.signal)])}' alt='plot'>"
                )
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
