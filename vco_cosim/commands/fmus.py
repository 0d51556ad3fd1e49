"""`vco-cosim fmus`: list the library FMUs (roles, ports, parameters)."""

from __future__ import annotations

import argparse
import json

from vco_cosim.fmu.catalogue import catalogue

NAME = "fmus"
HELP = "list the library FMUs with their roles, ports and parameters"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a JSON list")


def format_catalogue() -> str:
    lines = []
    for e in catalogue():
        lines.append(f"{e.name}  [{e.role}]  {', '.join(e.fmi_types)}")
        if e.description:
            lines.append(f"    {e.description}")
        lines.append("    ports:      " + ", ".join(f"{r}={v}" for r, v in e.ports.items()))
        params = ", ".join(f"{k}={v:g}" for k, v in e.parameters.items())
        lines.append(f"    parameters: {params}")
        lines.append(f"    file:       {e.path}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps([e.as_json() for e in catalogue()], indent=2))
    else:
        print(format_catalogue())
    return 0
