"""vco-cosim: VCO-based model-free active vibration control, studied by FMI co-simulation."""

from vco_cosim.paths import fmus_dir, modelica_dir, repo_root

__version__ = "0.1.0"
__all__ = ["__version__", "fmus_dir", "modelica_dir", "repo_root"]
