"""Actuator + VCO design model (2.8)-(2.12), T_xvx1 (2.5) and the VCO design checks."""

from vco_cosim.vco.checks import Condition, VCOCheck, check_vco
from vco_cosim.vco.model import (
    STATE_NAMES,
    DesignPlant,
    design_plant,
    natural_frequencies,
    resonance_frequencies_hz,
    txvx1,
    txvx1_coefficients,
)
from vco_cosim.vco.params import ActuatorParams, VCOParams

__all__ = [
    "STATE_NAMES",
    "ActuatorParams",
    "Condition",
    "DesignPlant",
    "VCOCheck",
    "VCOParams",
    "check_vco",
    "design_plant",
    "natural_frequencies",
    "resonance_frequencies_hz",
    "txvx1",
    "txvx1_coefficients",
]
