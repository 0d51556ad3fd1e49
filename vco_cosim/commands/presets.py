"""`vco-cosim presets`: the library presets a config can name (`structure.preset = ...`)."""

from __future__ import annotations

import argparse
import json

from vco_cosim.cosim.presets import list_presets

NAME = "presets"
HELP = "list the structure, actuator and rig presets a config can name"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a JSON list")


def run(args: argparse.Namespace) -> int:
    rows = list_presets()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    width = max(len(r["name"]) for r in rows)
    for r in sorted(rows, key=lambda r: (r["role"], r["name"])):
        params = ", ".join(f"{k}={v:g}" for k, v in r["parameters"].items())
        overrides = f"  ({params})" if params else ""
        print(
            f"{r['name']:<{width}}  {r['role']:<9} fmu={r['fmu']:<14} {r['description']}{overrides}"
        )
    return 0
