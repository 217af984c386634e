"""cabctl: control design for semi-active damping of suspended truck cabs.

The names below load their modules on first use, so ``import cabctl`` stays light and the
control laws of :mod:`controllers` can be imported before or after it.
"""

from __future__ import annotations

from cabctl.core.lazy import lazy_exports

__version__ = "0.1.0"

#: Public name -> the module that defines it (the curated top level; everything else is
#: imported from its module, e.g. ``from cabctl.linear.modes import coupled_modes``).
_EXPORTS = {
    # errors and names
    "ParameterError": "cabctl.core.errors",
    "SimulationError": "cabctl.core.errors",
    "MOUNT_NAMES": "cabctl.core.signals",
    "STATES": "cabctl.core.signals",
    # the cab
    "CabParams": "cabctl.cab.params",
    "Mount": "cabctl.cab.mount",
    "TruckParams": "cabctl.cab.truck",
    "AirSpring": "cabctl.cab.springs",
    "CubicSpring": "cabctl.cab.springs",
    "LinearSpring": "cabctl.cab.springs",
    "TabulatedSpring": "cabctl.cab.springs",
    "EndStop": "cabctl.cab.stops",
    "AntiRollBar": "cabctl.cab.linkage",
    "Rod": "cabctl.cab.linkage",
    # excitations
    "Sine": "cabctl.excitation.periodic",
    "Chirp": "cabctl.excitation.periodic",
    "Bump": "cabctl.excitation.bump",
    "RoadExcitation": "cabctl.excitation.road",
    "parse_excitation": "cabctl.excitation.spec",
    # the linear cab
    "natural_frequencies": "cabctl.linear.models",
    "state_space": "cabctl.linear.models",
    "subsystems": "cabctl.linear.models",
    "general_state_space": "cabctl.linear.models",
    "coupled_modes": "cabctl.linear.modes",
    "adverse_ratios": "cabctl.linear.ratios",
    "transmissibility": "cabctl.linear.response",
    "damping_locus": "cabctl.linear.locus",
    # the nonlinear cab and its simulation
    "CabModel": "cabctl.model.nonlinear",
    "RunSettings": "cabctl.sim.settings",
    "simulate": "cabctl.sim.simulation",
    "SimulationResult": "cabctl.sim.result",
    "classify": "cabctl.sim.classify",
    "OscillationThresholds": "cabctl.core.oscillation",
    "sweep": "cabctl.sim.batch",
    "SweepResult": "cabctl.sim.batch",
    "SensorSet": "controllers.sensing",
    # stability
    "stability": "cabctl.floquet",
    "stability_chart": "cabctl.floquet",
    "frequency_response": "cabctl.floquet",
    # design
    "compare_laws": "cabctl.design.suppress",
    "tune": "cabctl.design.tune",
    "run_study": "cabctl.design.study",
}
__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
