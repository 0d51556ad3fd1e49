"""Report documents made of sections of pandas tables, written as XLSX, CSV, Markdown or HTML.

A :class:`Report` is a list of :class:`Section` s, each a list of captioned
:class:`Table` s. Writers keep numbers at full precision: XLSX cells hold Python floats
(openpyxl writes their round-trip repr), CSV uses pandas' shortest round-trip repr,
Markdown and HTML print ``repr(float)``. Every writer goes through
:mod:`vco_cosim.outputs`: the output is checked (never a file vco-cosim did not write,
unless ``overwrite``), built beside its target, marked (XLSX keywords, an HTML/Markdown
comment, the marker file of a CSV folder) and renamed into place.
"""

from __future__ import annotations

import contextlib
import html
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from vco_cosim.errors import ConfigError
from vco_cosim.outputs import output_file, output_folder, text_marker, xlsx_keywords

FORMATS = ("xlsx", "csv", "md", "html")
#: The command whose marker the report outputs carry.
COMMAND = "report"


@dataclass
class Table:
    """One table: a short machine name, a caption, the frame and an optional note."""

    name: str
    caption: str
    frame: pd.DataFrame
    note: str = ""


@dataclass
class Section:
    """A report section (an XLSX sheet, a Markdown/HTML heading)."""

    name: str
    title: str
    tables: list[Table] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class Report:
    title: str
    sections: list[Section] = field(default_factory=list)

    def section(self, name: str) -> Section:
        for s in self.sections:
            if s.name == name:
                return s
        raise KeyError(name)


# --- cell values ---------------------------------------------------------------------------


def cell_value(value: Any) -> Any:
    """A value openpyxl stores natively: float/int/bool/str/None (numpy scalars unwrapped)."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return None if math.isnan(value) else value
    if isinstance(value, complex):
        return repr(value)
    return str(value)


def text_value(value: Any) -> str:
    """A value as text at full precision (repr for floats)."""
    value = cell_value(value)
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _rows(frame: pd.DataFrame) -> Iterator[list[Any]]:
    for row in frame.itertuples(index=False, name=None):
        yield [cell_value(v) for v in row]


# --- writers ---------------------------------------------------------------------------------


@contextlib.contextmanager
def _full_precision_floats() -> Iterator[None]:
    """Make openpyxl write floats as ``repr`` (17 significant digits, exact round trip).

    openpyxl formats cell numbers with ``"%.16g"``, which loses the last bit of about
    half of all doubles; its cell writer looks ``safe_string`` up at call time, so it is
    swapped for the duration of one save.
    """
    import openpyxl.cell._writer as cell_writer

    original = cell_writer.safe_string

    def exact(value: Any) -> str:
        if isinstance(value, float) and math.isfinite(value):
            return repr(value)
        return original(value)

    cell_writer.safe_string = exact
    try:
        yield
    finally:
        cell_writer.safe_string = original


def _xlsx(report: Report, tmp: Path) -> None:
    from openpyxl import Workbook
    from openpyxl.styles import Font

    wb = Workbook()
    wb.remove(wb.active)
    wb.properties.creator = "vco-cosim"
    wb.properties.keywords = xlsx_keywords(COMMAND)
    bold = Font(bold=True)
    for section in report.sections:
        ws = wb.create_sheet(section.name[:31])
        ws.append([section.title])
        ws.cell(ws.max_row, 1).font = bold
        for note in section.notes:
            ws.append([note])
        for table in section.tables:
            ws.append([])
            ws.append([table.caption])
            ws.cell(ws.max_row, 1).font = bold
            if table.note:
                ws.append([table.note])
            ws.append([str(c) for c in table.frame.columns])
            for row in _rows(table.frame):
                ws.append(row)
    with _full_precision_floats():
        wb.save(tmp)


def _csv(report: Report, folder: Path) -> None:
    lines = [f"# {report.title}", ""]
    for section in report.sections:
        lines += [f"## {section.title}", *section.notes]
        for table in section.tables:
            name = f"{section.name}__{table.name}.csv"
            table.frame.to_csv(folder / name, index=False)
            lines.append(f"- {name}: {table.caption}" + (f" ({table.note})" if table.note else ""))
        lines.append("")
    (folder / "README.md").write_text("\n".join(lines))


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub-style Markdown table, floats at full precision."""

    def esc(s: str) -> str:
        return s.replace("|", "\\|").replace("\n", " ")

    head = "| " + " | ".join(esc(str(c)) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(esc(text_value(v)) for v in row) + " |" for row in _rows(frame)]
    return "\n".join([head, rule, *body])


def to_markdown(report: Report) -> str:
    out = [f"# {report.title}", ""]
    for section in report.sections:
        out += [f"## {section.title}", ""]
        out += [f"{n}\n" for n in section.notes]
        for table in section.tables:
            out += [f"### {table.caption}", ""]
            if table.note:
                out += [f"*{table.note}*", ""]
            out += [markdown_table(table.frame) if len(table.frame.columns) else "(empty)", ""]
    return "\n".join(out)


def _html_table(frame: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(text_value(v))}</td>" for v in row) + "</tr>"
        for row in _rows(frame)
    )
    return f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>{body}</tbody>\n</table>"


_CSS = (
    "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
    "table{border-collapse:collapse;margin:0.5em 0 1.5em}"
    "td,th{border:1px solid #bbb;padding:2px 8px;font-family:monospace;text-align:right}"
    "th{background:#eee}.note{color:#555;font-style:italic}"
)


def to_html(report: Report) -> str:
    title = html.escape(report.title)
    out = [
        f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{title}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{title}</h1>",
    ]
    for section in report.sections:
        out.append(f"<h2 id='{html.escape(section.name)}'>{html.escape(section.title)}</h2>")
        out += [f"<p>{html.escape(n)}</p>" for n in section.notes]
        for table in section.tables:
            out.append(f"<h3>{html.escape(table.caption)}</h3>")
            if table.note:
                out.append(f"<p class='note'>{html.escape(table.note)}</p>")
            out.append(_html_table(table.frame))
    out.append("</body></html>\n")
    return "\n".join(out)


def report_output(
    fmt: str, out: str | Path, *, inputs: Iterable[str | Path] = (), overwrite: bool = False
) -> contextlib.AbstractContextManager[Path]:
    """The checked output of a report (a folder for csv, else a file): a context yielding
    the temporary to write (:func:`write_report_to`), renamed into place on success."""
    if fmt not in FORMATS:
        raise ConfigError(f"report format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt == "csv":
        return output_folder(out, COMMAND, inputs=inputs, overwrite=overwrite)
    return output_file(out, inputs=inputs, overwrite=overwrite, example=f"report.{fmt}")


def write_report_to(report: Report, fmt: str, tmp: Path) -> None:
    """Write ``report`` as ``fmt`` into the temporary ``tmp`` of :func:`report_output`."""
    if fmt == "xlsx":
        _xlsx(report, tmp)
    elif fmt == "csv":
        _csv(report, tmp)
    elif fmt == "md":
        tmp.write_text(text_marker(COMMAND) + "\n" + to_markdown(report))
    else:
        page = to_html(report)
        head, rest = page.split("\n", 1)
        tmp.write_text(f"{head}\n{text_marker(COMMAND)}\n{rest}")


def write_report(
    report: Report,
    fmt: str,
    out: str | Path,
    *,
    inputs: Iterable[str | Path] = (),
    overwrite: bool = False,
) -> Path:
    """Write ``report`` as ``fmt`` (xlsx | csv (a folder) | md | html) to ``out``, safely."""
    with report_output(fmt, out, inputs=inputs, overwrite=overwrite) as tmp:
        write_report_to(report, fmt, tmp)
    return Path(out)
