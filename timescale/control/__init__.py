"""The three schemes of the paper, all with actuator saturation: plain tracking (eq. 22),
Dahl and Nielsen (eqs. 38–42) and dynamic time scaling (eqs. 28, 31–35)."""

from timescale.control.base import Controller, Gains
from timescale.control.dahl_nielsen import DahlNielsenController
from timescale.control.time_scaling import TimeScalingController
from timescale.control.tracking import TrackingController

#: scheme name -> controller class; the names used in code, files and JSON alike
SCHEMES: dict[str, type[Controller]] = {
    "tracking": TrackingController,
    "dahl_nielsen": DahlNielsenController,
    "time_scaling": TimeScalingController,
}

__all__ = [
    "SCHEMES",
    "Controller",
    "DahlNielsenController",
    "Gains",
    "TimeScalingController",
    "TrackingController",
]
