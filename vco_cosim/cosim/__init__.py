"""Co-simulation: slaves, port maps, rigs, the master loop, signals and configuration.

Public API: :func:`load_config` / :class:`RigConfig`, :func:`build_rig` / :class:`Rig`,
:func:`simulate` / :class:`SimulationResult`, :func:`run_config`, :func:`list_presets`.
"""

from vco_cosim.cosim.config import RigConfig, load_config
from vco_cosim.cosim.master import NullController, SimulationResult, performance_index, simulate
from vco_cosim.cosim.presets import list_presets
from vco_cosim.cosim.rig import Rig, build_rig
from vco_cosim.cosim.runner import design_from_config, run_config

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
