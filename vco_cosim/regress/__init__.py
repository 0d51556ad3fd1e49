"""Regression checks of FMU co-simulation results against stored reference CSVs.

:func:`load_suite` reads a suite (TOML), :func:`check_suite` reruns its cases and compares
each signal with the tolerance tube around its reference (:mod:`vco_cosim.regress.tube`),
:func:`update_suite` (re)writes the references, :func:`write_report` writes the Markdown
and HTML report with plots of the failing signals. CLI: ``vco-cosim regress``.
"""

from vco_cosim.regress.report import text_table, write_report
from vco_cosim.regress.runner import CaseOutcome, SuiteOutcome, check_suite, update_suite
from vco_cosim.regress.suite import CaseSpec, Suite, load_suite
from vco_cosim.regress.tube import SignalCheck, Tolerance, check_signal, tube

__all__ = [
    "CaseOutcome",
    "CaseSpec",
    "SignalCheck",
    "Suite",
    "SuiteOutcome",
    "Tolerance",
    "check_signal",
    "check_suite",
    "load_suite",
    "text_table",
    "tube",
    "update_suite",
    "write_report",
]
