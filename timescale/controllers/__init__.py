"""The three schemes of the paper, all with actuator saturation: plain tracking (eq. 22),
Dahl and Nielsen (eqs. 38–42) and dynamic time scaling (eqs. 28, 31–35)."""

from timescale.controllers.base import Controller, Gains
from timescale.controllers.dahl_nielsen import DahlNielsenController
from timescale.controllers.time_scaling import TimeScalingController
from timescale.controllers.tracking import TrackingController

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
