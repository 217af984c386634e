"""cabctl: control design for semi-active damping of suspended truck cabs.

The names below load their modules on first use, so ``import cabctl`` stays light and the
control laws of :mod:`controllers` can be imported before or after it.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_EXPORTS = {
    "MOUNT_NAMES": "cabctl.core.signals",
    "STATES": "cabctl.core.signals",
    "ParameterError": "cabctl.core.errors",
    "SimulationError": "cabctl.core.errors",
    "CabParams": "cabctl.cab.params",
    "Mount": "cabctl.cab.params",
    "AirSpring": "cabctl.cab.springs",
    "CubicSpring": "cabctl.cab.springs",
    "LinearSpring": "cabctl.cab.springs",
    "TabulatedSpring": "cabctl.cab.springs",
    "EndStop": "cabctl.cab.stops",
    "SimulationResult": "cabctl.sim.result",
    "simulate": "cabctl.sim.simulation",
    "SweepResult": "cabctl.sim.batch",
    "sweep": "cabctl.sim.batch",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'cabctl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
