"""The cab description: parameters and their ranges, mounts, springs, stops, linkage, TOML.

:class:`CabParams` is the cab (:mod:`~cabctl.cab.params`); its mounts
(:mod:`~cabctl.cab.mount`) carry elastic elements (:mod:`~cabctl.cab.springs`) and end
stops (:mod:`~cabctl.cab.stops`), anti-roll bars and rods join them
(:mod:`~cabctl.cab.linkage`); every number is checked against :mod:`~cabctl.cab.ranges`;
:mod:`~cabctl.cab.state_limits` says which states a cab on its mounts can be in, and
:mod:`~cabctl.cab.vector` lays its numbers out as the input of a parametric compiled step.
"""

from cabctl.cab.linkage import AntiRollBar, Rod
from cabctl.cab.mount import Mount
from cabctl.cab.params import CabParams
from cabctl.cab.springs import AirSpring, CubicSpring, LinearSpring, TabulatedSpring
from cabctl.cab.stops import EndStop

__all__ = [
    "AirSpring",
    "AntiRollBar",
    "CabParams",
    "CubicSpring",
    "EndStop",
    "LinearSpring",
    "Mount",
    "Rod",
    "TabulatedSpring",
]
