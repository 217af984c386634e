"""The cab description: parameters and their ranges, mounts, springs, stops, linkage, TOML.

:class:`CabParams` is the cab (:mod:`~cabctl.cab.params`); its mounts
(:mod:`~cabctl.cab.mount`) carry elastic elements (:mod:`~cabctl.cab.springs`) and end
stops (:mod:`~cabctl.cab.stops`), anti-roll bars and rods join them
(:mod:`~cabctl.cab.linkage`); the truck under it is :class:`TruckParams`
(:mod:`~cabctl.cab.truck`); every number is checked against :mod:`~cabctl.cab.ranges`;
:mod:`~cabctl.cab.state_limits` says which states a cab on its mounts can be in, and
:mod:`~cabctl.cab.vector` lays its numbers out as the input of a parametric compiled step.
"""

from cabctl.core.lazy import lazy_exports

#: Public name -> the module that defines it (loaded on first use).
_EXPORTS = {
    "AirSpring": "cabctl.cab.springs",
    "Axle": "cabctl.cab.truck",
    "FrameMode": "cabctl.cab.truck",
    "TruckParams": "cabctl.cab.truck",
    "AntiRollBar": "cabctl.cab.linkage",
    "CabParams": "cabctl.cab.params",
    "CubicSpring": "cabctl.cab.springs",
    "EndStop": "cabctl.cab.stops",
    "LinearSpring": "cabctl.cab.springs",
    "Mount": "cabctl.cab.mount",
    "Rod": "cabctl.cab.linkage",
    "TabulatedSpring": "cabctl.cab.springs",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
