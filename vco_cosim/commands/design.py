"""`vco-cosim design CONFIG --out controller.json`: the controller as designed.

The design uses the actuator's NOMINAL model and the VCO only (never the structure):
``kind``, ``sample_time``, the discrete state-space ``A, B, C, D`` from measured
acceleration (m/s^2) to coil force (N) with u_k = C xi_k + D y_k, xi_{k+1} = A xi_k + B y_k,
and the design inputs and results under ``design`` (with ``written_by``, the marker that
lets a later `design` replace the file; :mod:`vco_cosim.outputs`). smc and adaptive-lqr are
not state-space blocks: their file holds ``kernel`` (the C kernel's exact parameters,
``control/cexport.py``) instead of A, B, C, D, from which ``export`` builds them.
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from vco_cosim.commands._common import (
    add_config_arguments,
    config_inputs,
    load_run_config,
    overwrite_allowed,
)
from vco_cosim.cosim.isolation import call_isolated, isolation_options
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.errors import DesignError
from vco_cosim.outputs import json_marker, output_file

if TYPE_CHECKING:
    from vco_cosim.cosim.config import RigConfig

NAME = "design"
HELP = "design the configured controller and write controller.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", required=True, help="controller.json to write")


def run(args: argparse.Namespace) -> int:
    cfg = load_run_config(args)
    inputs = config_inputs(cfg, args.config)
    overwrite = overwrite_allowed(args)
    with output_file(
        args.out, inputs=inputs, overwrite=overwrite, example="controller.json"
    ) as tmp:
        doc = call_isolated(designed, cfg, **isolation_options(cfg))
        design = doc.setdefault("design", {})
        design["band_hz"] = list(cfg.band)
        design["written_by"] = json_marker(NAME)
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
    order = f", order {len(doc['A'])}" if "A" in doc else ""
    print(f"{args.config}: {doc['kind']} controller{order}, Ts = {doc['sample_time']:g} s")
    print(f"written: {args.out}")
    return 0


def designed(cfg: RigConfig) -> dict:
    """controller.json content of ``cfg``'s controller (the rig gives the nominal actuator)."""
    with build_rig(cfg) as rig:
        controller = design_from_config(cfg, rig)
    if not hasattr(controller, "to_dict"):
        raise DesignError(f"controller kind {cfg.controller.get('kind')!r} cannot be exported")
    return controller.to_dict()
