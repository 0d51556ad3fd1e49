"""Co-simulation: slaves, port maps, rigs, the master loop, signals and configuration.

Public API: :func:`load_config` / :class:`RigConfig`, :func:`build_rig` / :class:`Rig`,
:func:`simulate` / :class:`SimulationResult`, :func:`run_config`, :func:`list_presets`.
The names load on first use, so that importing one submodule (``isolation``, ``presets``)
does not import the master loop and pandas with it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vco_cosim.cosim.config import RigConfig, load_config
    from vco_cosim.cosim.master import (
        NullController,
        SimulationResult,
        performance_index,
        simulate,
    )
    from vco_cosim.cosim.presets import list_presets
    from vco_cosim.cosim.rig import Rig, build_rig
    from vco_cosim.cosim.runner import design_from_config, run_config

#: public name -> the submodule defining it
_WHERE = {
    "RigConfig": "config",
    "load_config": "config",
    "NullController": "master",
    "SimulationResult": "master",
    "performance_index": "master",
    "simulate": "master",
    "list_presets": "presets",
    "Rig": "rig",
    "build_rig": "rig",
    "design_from_config": "runner",
    "run_config": "runner",
}

__all__ = [
    "NullController",
    "Rig",
    "RigConfig",
    "SimulationResult",
    "build_rig",
    "design_from_config",
    "list_presets",
    "load_config",
    "performance_index",
    "run_config",
    "simulate",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
