"""Controller designs (from the actuator model and the VCO alone) and their discrete blocks."""

from vco_cosim.control.base import (
    Controller,
    DiscreteStateSpaceController,
    NoController,
    controller_from_dict,
    load_controller,
    save_controller,
)
from vco_cosim.control.design import (
    LQR_MANUAL,
    available_kinds,
    design_controller,
    register,
)
from vco_cosim.control.estimator import DiscreteKalmanEstimator

__all__ = [
    "LQR_MANUAL",
    "Controller",
    "DiscreteKalmanEstimator",
    "DiscreteStateSpaceController",
    "NoController",
    "available_kinds",
    "controller_from_dict",
    "design_controller",
    "load_controller",
    "register",
    "save_controller",
]
